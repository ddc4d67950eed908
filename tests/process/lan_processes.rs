//! Separate processes over loopback UDP: `lockrace host` and two `lockrace join`, bots driving,
//! one joiner with an injected desync. They finish the race with equal hashes, the desync is
//! detected and repaired, the host restarts the race (`--restart-at`) after it, and each
//! `--json` summary carries the documented fields.

use std::process::Stdio;

use crate::support::lockrace;

#[test]
fn host_and_joiners_as_processes_agree_after_a_repaired_desync() {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let dir = std::env::temp_dir().join(format!("lockrace-lan-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let replay = dir.join("host.lrr");
    let host = lockrace()
        .args([
            "host",
            "--bind",
            "127.0.0.1",
            "--port",
            &port.to_string(),
            "--track",
            "arena",
            "--laps",
            "1",
        ])
        .args([
            "--expect-players",
            "3",
            "--bot",
            "--headless",
            "--json",
            "--max-seconds",
            "120",
            "--restart-at",
            "420",
        ])
        .arg("--record")
        .arg(&replay)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let join = |extra: &[&str]| {
        lockrace()
            .args(["join", &addr, "--bot", "--headless", "--json", "--max-seconds", "120"])
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap()
    };
    let dir_arg = dir.to_str().unwrap().to_string();
    let a = join(&[
        "--nick",
        "alpha",
        "--car",
        "coupe",
        "--inject-desync",
        "300",
        "--forensics-dir",
        &dir_arg,
    ]);
    let b = join(&["--nick", "beta", "--car", "hatch"]);
    let summaries: Vec<serde_json::Value> = [host, a, b]
        .into_iter()
        .map(|child| {
            let out = child.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "a peer failed: {}",
                String::from_utf8_lossy(&out.stdout)
            );
            serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().last().unwrap()).unwrap()
        })
        .collect();
    for s in &summaries {
        for field in [
            "final_tick",
            "final_hash",
            "standings",
            "desyncs_detected",
            "resyncs",
            "bytes_sent",
            "bytes_received",
            "packets_sent",
            "packets_received",
            "packets_rejected",
            "rtt_ms",
            "input_delay_ticks",
            "stall_ticks",
        ] {
            assert!(s.get(field).is_some(), "summary lacks {field}: {s}");
        }
        assert_eq!(s["final_hash"], summaries[0]["final_hash"], "{s}");
        assert_eq!(s["final_tick"], summaries[0]["final_tick"]);
        assert_eq!(s["finished"], true);
        // Race number 1: the restart of race 0, which every peer dropped at its tick 420.
        assert_eq!(s["race"], 1, "{s}");
    }
    assert_eq!(summaries[1]["desyncs_detected"], 1, "{}", summaries[1]);
    assert!(summaries[1]["resyncs"].as_u64().unwrap() >= 1);
    assert_eq!(summaries[2]["desyncs_detected"], 0);
    // The desynced joiner wrote a report of the very tick (in the abandoned run); the host's
    // replay of the restarted race verifies from a fresh tick 0 and ends on the agreed hash.
    let reports = summaries[1]["desync_reports"].as_array().unwrap();
    assert_eq!(reports.len(), 1, "{}", summaries[1]);
    assert!(reports[0].as_str().unwrap().starts_with(dir.to_str().unwrap()));
    let verify = lockrace()
        .args(["replay", "verify", "--json"])
        .arg(&replay)
        .output()
        .unwrap();
    assert!(verify.status.success(), "{}", String::from_utf8_lossy(&verify.stdout));
    let v: serde_json::Value = serde_json::from_slice(&verify.stdout).unwrap();
    assert_eq!(v["final_hash"], summaries[0]["final_hash"]);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_joiner_with_other_assets_or_a_bad_host_gets_a_clear_error() {
    let out = lockrace()
        .args(["join", "127.0.0.1:9", "--max-seconds", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("did not end")
            || String::from_utf8_lossy(&out.stderr).contains("no answer")
    );
    let out = lockrace().args(["join", "not-an-address"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = lockrace()
        .args(["host", "--expect-players", "3", "--bots", "14", "--track", "arena"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("grid has 16 slots"));
}
