//! The library's log (issue 24): a race with injected desyncs, run under a JSON subscriber,
//! writes a warning for each desync at the tick it happened, the forensics report's path, and
//! the resync that repaired it at the interval's deep-hash tick, each inside its peer's span.
//!
//! A test binary of its own: tracing caches each call site's interest process-wide, and a test
//! thread without a subscriber registering call sites while this one installs its own can leave
//! a span disabled here (seen once in `tests/net`, where the lockstep tests run beside it).

use std::sync::{Arc, Mutex};

use lockrace::assets::Assets;
use lockrace::harness::local::LocalRace;
use lockrace::internals::transport::memory::Faults;

/// An `io::Write` into a buffer the test reads afterwards.
#[derive(Clone, Default)]
struct Captured(Arc<Mutex<Vec<u8>>>);

impl std::io::Write for Captured {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(bytes);
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The events whose message starts with `prefix`: (tick, the peer span's slot field).
fn events(lines: &[serde_json::Value], prefix: &str) -> Vec<(u64, String)> {
    lines
        .iter()
        .filter(|l| l["fields"]["message"].as_str().is_some_and(|m| m.starts_with(prefix)))
        .map(|l| {
            let tick = l["fields"]["tick"].as_u64().expect("a tick field");
            let slot = l["span"]["slot"].as_str().unwrap_or("no peer span").to_string();
            (tick, slot)
        })
        .collect()
}

#[test]
fn a_desync_and_its_repair_are_in_the_log_with_their_ticks() {
    let assets = Assets::embedded().unwrap();
    let dir = std::env::temp_dir().join(format!("lockrace-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let race = LocalRace {
        peers: 4,
        end_tick: Some(360),
        seed: 5,
        faults: Faults {
            latency_ms: 20,
            ..Faults::default()
        },
        desyncs: vec![(1, 100), (3, 250)],
        forensics_dir: Some(dir.clone()),
        ..LocalRace::default()
    };
    let out = Captured::default();
    let subscriber = tracing_subscriber::fmt()
        .json()
        .with_env_filter("info")
        .with_writer({
            let out = out.clone();
            move || out.clone()
        })
        .finish();
    let outcome = tracing::subscriber::with_default(subscriber, || race.run(&assets));
    std::fs::remove_dir_all(&dir).ok();
    assert!(outcome.peers.iter().flatten().all(|p| p.error.is_none()));
    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}")))
        .collect();
    let hash_every = race.deep_hash_every as u64;
    let deep = |t: u64| t.div_ceil(hash_every) * hash_every;

    let mut found = events(&lines, "desync: the host's per-tick hash differs");
    found.sort();
    assert_eq!(
        found,
        vec![(100, "Some(1)".to_string()), (250, "Some(3)".to_string())],
        "{text}"
    );
    for (tick, slot) in &found {
        let level = |prefix: &str| {
            lines
                .iter()
                .find(|l| l["fields"]["message"].as_str().is_some_and(|m| m.starts_with(prefix)))
                .map(|l| l["level"].clone())
        };
        assert_eq!(level("desync: the host's per-tick"), Some("WARN".into()));
        let reports: Vec<(u64, String)> = events(&lines, "desync report written");
        assert!(reports.contains(&(deep(*tick), slot.clone())), "{reports:?}");
        let resyncs = events(&lines, "resync: loaded the host's snapshot");
        assert!(resyncs.contains(&(deep(*tick), slot.clone())), "{resyncs:?}");
    }
    // The host says whom it sent a snapshot to, and who joined.
    assert_eq!(events(&lines, "resync asked").len(), 2, "{text}");
    let joined = lines.iter().filter(|l| l["fields"]["message"] == "joined").count();
    assert_eq!(joined, 3, "three joiners");
}
