//! Helpers shared by the integration tests: building bot races from the embedded assets,
//! listing source files.
#![allow(dead_code)]

pub mod keyboard_driver;

use lockrace::assets::Assets;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::{Driver, RaceSetup, Sim};

/// The two tracks every determinism test covers.
pub const TRACKS: [&str; 2] = ["circuit", "arena"];

/// A race of `cars` bots alternating coupe and hatch.
pub fn bot_setup(track: &str, cars: u8, laps: u8) -> RaceSetup {
    let assets = Assets::embedded().expect("embedded assets load");
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..cars).map(|i| (names[i as usize % 2], Driver::Bot)).collect();
    assets.setup(track, &slots, laps).expect("setup builds")
}

/// Runs `ticks` ticks and returns the hash every `every` ticks, as `(tick, hash)`.
pub fn hash_stream(sim: &mut Sim, ticks: u32, every: u32) -> Vec<(u32, u64)> {
    let frame = FrameInputs::neutral(sim.cars().len() as u8);
    let mut out = Vec::new();
    for _ in 0..ticks {
        let t = sim.step(&frame).tick.0;
        if t.is_multiple_of(every) {
            out.push((t, sim.state_hash()));
        }
    }
    out
}

/// Every `.rs` file under `dir`, recursively, appended to `out`.
pub fn rust_files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The lossy LAN the agreement tests race over: 20 ms latency, 10 ms jitter, 5 % loss.
pub fn lossy() -> lockrace::internals::transport::memory::Faults {
    lockrace::internals::transport::memory::Faults {
        latency_ms: 20,
        jitter_ms: 10,
        loss: 0.05,
        ..Default::default()
    }
}

/// Every peer of `out` ran to `tick` without an error and ends on the host's hash; returns the
/// host's final hash.
pub fn all_agree_at(out: &lockrace::harness::local::LocalOutcome, tick: u32) -> String {
    let peers: Vec<_> = out.peers.iter().map(|p| p.as_ref().expect("a peer vanished")).collect();
    for p in &peers {
        assert_eq!(p.error, None);
        assert_eq!((p.final_tick, &p.final_hash), (tick, &peers[0].final_hash));
    }
    peers[0].final_hash.clone()
}
