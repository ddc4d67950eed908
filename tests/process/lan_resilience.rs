//! Real processes over loopback UDP surviving the real world: the host is killed mid-race and
//! the other three elect a new host and finish alike (one of them crashing after the migration
//! and coming back to the new host with its ticket); a peer is killed and restarted and takes
//! its slot back with its rejoin ticket; a wrong join code is refused with a clear error; 14
//! players race while one of them, behind a proxy, loses all traffic for 1.5 s.

use std::time::Duration;

use crate::support::{free_port, host, host_on, join, join_watched, lockrace, summary, Watched};

/// How long a peer may take to say it was welcomed or that its race runs (a loaded machine).
const SAY_WITHIN: Duration = Duration::from_secs(60);

#[test]
fn the_host_is_killed_mid_race_and_the_other_three_finish_alike() {
    let port = free_port();
    let dir = std::env::temp_dir().join(format!("lockrace-migrate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ticket = dir.join("c.json");
    let ticket_arg = ticket.to_str().unwrap().to_string();
    let mut host = host(port, 4, &[]);
    let fast = ["--timeout-ms", "1000"];
    // Slots in join order, each joiner waited for until welcomed: a 1 (the new host to be),
    // b 2, c 3.
    let a = join_watched(port, "a", &fast);
    a.wait_for("in the lobby: slot 1", SAY_WITHIN);
    let b = join_watched(port, "b", &fast);
    b.wait_for("in the lobby: slot 2", SAY_WITHIN);
    let mut c = join_watched(port, "c", &["--timeout-ms", "1000", "--ticket", &ticket_arg]);
    c.wait_for("in the lobby: slot 3", SAY_WITHIN);
    // Once every joiner's race runs, 6 s of it, then the host dies without a word.
    for p in [&a, &b, &c] {
        p.wait_for("the race is running", SAY_WITHIN);
    }
    std::thread::sleep(Duration::from_secs(6));
    host.kill().unwrap();
    host.wait().unwrap();
    // After the migration c crashes too and comes back with its ticket, which now names the
    // new host: the new host checks its token against the roster's digest. Waited for as it
    // happens (the ticket rewritten), not for a fixed time a loaded machine may overrun.
    let old = format!("\"host\":\"127.0.0.1:{port}\"");
    let started = std::time::Instant::now();
    let text = loop {
        let text = std::fs::read_to_string(&ticket).unwrap_or_default();
        if (text.contains("\"host\"") && !text.contains(&old)) || started.elapsed() > Duration::from_secs(30) {
            break text;
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(
        !text.contains(&old),
        "the ticket follows the new host within 30 s: {text}"
    );
    c.kill();
    let c = join_watched(port, "c", &["--timeout-ms", "1000", "--ticket", &ticket_arg]);
    let summaries: Vec<serde_json::Value> = [a, b, c].into_iter().map(Watched::summary).collect();
    let first = &summaries[0];
    let migrated = first["migrated_at"]
        .as_u64()
        .expect("the summary reports the migration tick");
    assert!(migrated > 60, "migrated at tick {migrated}");
    for s in &summaries {
        assert_eq!(s["finished"], true, "{s}");
        assert_eq!(s["final_hash"], first["final_hash"], "{s}");
        assert_eq!(s["final_tick"], first["final_tick"]);
        assert_eq!(s["standings"], first["standings"]);
    }
    for s in &summaries[..2] {
        assert_eq!(s["migrated_at"], first["migrated_at"]);
        assert_eq!(s["new_host_slot"], 1, "the lowest in-sync slot took over: {s}");
    }
    assert!(
        first["rejoins"].as_u64().unwrap() >= 1,
        "the new host took c back: {first}"
    );
    assert!(summaries[2]["resyncs"].as_u64().unwrap() >= 1, "c loaded a snapshot");
    let standings = first["standings"].as_array().unwrap();
    let old_host = standings.iter().find(|s| s["slot"] == 0).unwrap();
    assert_eq!(old_host["retired"], true, "the vanished host's car retired");
    let c_car = standings.iter().find(|s| s["slot"] == 3).unwrap();
    assert_eq!(c_car["retired"], false, "c's car waited for it: {c_car}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_killed_peer_restarts_and_takes_its_slot_back_and_a_wrong_code_is_refused() {
    let port = free_port();
    let dir = std::env::temp_dir().join(format!("lockrace-rejoin-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let ticket = dir.join("ticket.json");
    let ticket_arg = ticket.to_str().unwrap().to_string();
    let host = host(port, 3, &["--code", "RACE-42", "--timeout-ms", "1000", "--grace", "30"]);
    let mut a = join_watched(port, "alpha", &["--code", "race42", "--ticket", &ticket_arg]);
    let b = join(port, "beta", &["--code", "RACE42"]);
    // A joiner without the code learns it is wrong, and the race goes on without it.
    let wrong = lockrace()
        .args([
            "join",
            &format!("127.0.0.1:{port}"),
            "--code",
            "WRONG1",
            "--max-seconds",
            "20",
        ])
        .output()
        .unwrap();
    assert_eq!(wrong.status.code(), Some(2));
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert!(err.contains("wrong join code"), "{err}");
    // alpha crashes 2 s into its race and comes back 1.5 s later from a new port, with its
    // ticket.
    a.wait_for("the race is running", SAY_WITHIN);
    std::thread::sleep(Duration::from_secs(2));
    assert!(ticket.exists(), "alpha wrote its rejoin ticket once it had a slot");
    a.kill();
    std::thread::sleep(Duration::from_millis(1500));
    let a = join(port, "alpha", &["--code", "race42", "--ticket", &ticket_arg]);
    let summaries: Vec<serde_json::Value> = [host, a, b].into_iter().map(summary).collect();
    for s in &summaries {
        assert_eq!(s["finished"], true, "{s}");
        assert_eq!(s["final_hash"], summaries[0]["final_hash"], "{s}");
        assert_eq!(s["standings"], summaries[0]["standings"]);
    }
    let host_summary = &summaries[0];
    assert!(host_summary["rejoins"].as_u64().unwrap() >= 1, "{host_summary}");
    assert!(host_summary["auth"]["handshakes_completed"].as_u64().unwrap() >= 3);
    assert!(
        summaries[1]["resyncs"].as_u64().unwrap() >= 1,
        "the restarted peer loaded a snapshot"
    );
    let standings = host_summary["standings"].as_array().unwrap();
    assert!(
        standings.iter().all(|s| s["retired"] == false),
        "alpha's car was parked, not retired: {standings:?}"
    );
    assert!(!ticket.exists(), "the ticket is removed at the end");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn regression_a_joiner_without_migration_stops_when_its_host_is_killed() {
    // It waited for its whole --max-seconds (30 minutes by default) instead.
    let port = free_port();
    let mut host = host(port, 2, &[]);
    let joiner = join_watched(port, "solo", &["--no-migrate", "--timeout-ms", "1000"]);
    // Mid-race: a second into it.
    joiner.wait_for("the race is running", SAY_WITHIN);
    std::thread::sleep(Duration::from_secs(1));
    host.kill().unwrap();
    let _ = host.wait();
    let started = std::time::Instant::now();
    let (status, stderr) = joiner.exit();
    assert_eq!(status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("host lost"), "{stderr}");
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "it stopped after {:?}",
        started.elapsed()
    );
}

/// A UDP relay on loopback between one joiner and the host that drops everything, both ways,
/// while the test says so ([`Blackout::black_out_for`]): a cable pulled and plugged back in.
/// It stops by itself after `life` or when `stop` is set.
struct Blackout {
    port: u16,
    dropped: std::sync::Arc<std::sync::atomic::AtomicU64>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    dark: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: std::thread::JoinHandle<()>,
}

impl Blackout {
    fn start(host_port: u16, life: Duration) -> Blackout {
        use std::net::{SocketAddr, UdpSocket};
        use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
        use std::sync::Arc;
        let front = UdpSocket::bind("127.0.0.1:0").unwrap();
        let back = UdpSocket::bind("127.0.0.1:0").unwrap();
        front.set_nonblocking(true).unwrap();
        back.set_nonblocking(true).unwrap();
        let port = front.local_addr().unwrap().port();
        let host: SocketAddr = format!("127.0.0.1:{host_port}").parse().unwrap();
        let (stop, dropped) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
        let (stop2, dropped2) = (stop.clone(), dropped.clone());
        let dark = Arc::new(AtomicBool::new(false));
        let dark2 = dark.clone();
        let thread = std::thread::spawn(move || {
            let start = std::time::Instant::now();
            let mut joiner: Option<SocketAddr> = None;
            let mut buf = [0u8; 2048];
            while !stop2.load(Ordering::Relaxed) && start.elapsed() < life {
                let dark = dark2.load(Ordering::Relaxed);
                while let Ok((n, from)) = front.recv_from(&mut buf) {
                    joiner = Some(from);
                    if dark {
                        dropped2.fetch_add(1, Ordering::Relaxed);
                    } else {
                        let _ = back.send_to(&buf[..n], host);
                    }
                }
                while let Ok((n, _)) = back.recv_from(&mut buf) {
                    match joiner {
                        Some(to) if !dark => {
                            let _ = front.send_to(&buf[..n], to);
                        }
                        _ => {
                            dropped2.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        Blackout {
            port,
            dropped,
            stop,
            dark,
            thread,
        }
    }

    /// Drops everything, both ways, for `outage`.
    fn black_out_for(&self, outage: Duration) {
        use std::sync::atomic::Ordering;
        self.dark.store(true, Ordering::Relaxed);
        std::thread::sleep(outage);
        self.dark.store(false, Ordering::Relaxed);
    }

    /// Stops the relay; the datagrams it dropped.
    fn finish(self) -> u64 {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        self.thread.join().unwrap();
        self.dropped.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Issue 14's reproduction, as real processes: 14 players (the circuit seats 16) over loopback
/// UDP, one of them behind a relay that loses all traffic for 1.5 s mid-race. Before frame
/// batches were sized to the datagram, that joiner's catch-up batch (over 17 frames of 14 slots)
/// never fit a datagram and it timed out; now it catches up and all 14 end on one hash.
#[test]
fn fourteen_players_over_udp_one_blacked_out_for_a_second_and_a_half_end_alike() {
    let port = free_port();
    let host = host_on("circuit", port, 14, &[]);
    let relay = Blackout::start(port, Duration::from_secs(300));
    let dark = join_watched(relay.port, "dark", &[]);
    let mut joiners = Vec::new();
    for i in 1..13 {
        joiners.push(join(port, &format!("p{i}"), &[]));
    }
    // The race starts once all 14 are in and lasts about 31 s: 3 s into it, the relay loses
    // everything for 1.5 s.
    dark.wait_for("the race is running", SAY_WITHIN);
    std::thread::sleep(Duration::from_secs(3));
    relay.black_out_for(Duration::from_millis(1500));
    let host_summary = summary(host);
    let summaries: Vec<serde_json::Value> = std::iter::once(dark.summary())
        .chain(joiners.into_iter().map(summary))
        .collect();
    let dropped = relay.finish();
    assert!(dropped > 50, "the blackout dropped only {dropped} datagrams");
    for s in &summaries {
        assert_eq!(s["finished"], true, "{s}");
        assert_eq!(s["final_hash"], host_summary["final_hash"], "{s}");
        assert_eq!(s["final_tick"], host_summary["final_tick"]);
        assert_eq!(s["standings"], host_summary["standings"]);
    }
    let dark = &summaries[0];
    assert!(
        dark["stall_ticks"].as_u64().unwrap() > 30,
        "the blacked-out joiner never waited: {dark}"
    );
    assert_eq!(
        host_summary["oversized"], 0,
        "a datagram was too big to send: {host_summary}"
    );
    let standings = host_summary["standings"].as_array().unwrap();
    assert_eq!(standings.len(), 14);
    assert!(standings.iter().all(|s| s["retired"] == false), "{standings:?}");
}
