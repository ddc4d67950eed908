//! Every error path of the command line that a test can reach without a network or a GPU: each
//! exits 2 with a line `lockrace: [error: ]...` that says each thing once. An error that names
//! its cause in its message and also returns it from `source()` is printed twice by the CLI's
//! chain ("not a directory: not a directory"); this test finds any such repeated clause.

use std::path::PathBuf;

use crate::support::{free_port, lockrace};

/// A scratch folder of this test's own.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("lockrace-cli-errors-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The clauses of an error line (split at ": "), and the first one said twice, if any.
fn repeated_clause(line: &str) -> Option<String> {
    let clauses: Vec<&str> = line.split(": ").map(str::trim).filter(|c| c.len() >= 6).collect();
    clauses
        .iter()
        .enumerate()
        .find(|(i, c)| clauses[i + 1..].contains(c))
        .map(|(_, c)| c.to_string())
}

#[test]
fn the_checker_finds_a_repeated_clause() {
    let doubled = "lockrace: error: /x: cannot read: not a directory: not a directory";
    assert_eq!(repeated_clause(doubled).as_deref(), Some("not a directory"));
    assert_eq!(
        repeated_clause("lockrace: error: /x: cannot read: not a directory"),
        None
    );
}

#[test]
fn every_reachable_cli_error_says_each_thing_once() {
    let dir = scratch("paths");
    let garbage = dir.join("garbage.lrr");
    std::fs::write(&garbage, b"not a replay at all").unwrap();
    let script = dir.join("inputs.jsonl");
    std::fs::write(&script, "{\"tick\": \"soon\"}\n").unwrap();
    let ticket = dir.join("ticket.json");
    std::fs::write(&ticket, "{\"slot\": ").unwrap();
    let broken_assets = dir.join("assets");
    std::fs::create_dir_all(broken_assets.join("cars")).unwrap();
    std::fs::write(broken_assets.join("cars/broken.ron"), "(name: \"broken\", mass: )").unwrap();
    let missing = dir.join("missing");
    let busy = std::net::UdpSocket::bind(("127.0.0.1", free_port())).unwrap();
    let busy_port = busy.local_addr().unwrap().port().to_string();
    let path = |p: &PathBuf| p.display().to_string();
    let golden_replay = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/replays/arena.lrr");
    let cases: Vec<Vec<String>> = vec![
        vec![
            "sim".into(),
            "--track".into(),
            "arena".into(),
            "--cars".into(),
            "40".into(),
        ],
        vec!["--assets".into(), path(&missing), "sim".into()],
        vec!["--assets".into(), path(&broken_assets), "sim".into()],
        vec!["sim".into(), "--track".into(), "nowhere".into()],
        vec!["sim".into(), "--inputs".into(), path(&missing)],
        vec!["sim".into(), "--inputs".into(), path(&script)],
        vec!["sim".into(), "--record".into(), path(&missing.join("deeper/race.lrr"))],
        vec!["replay".into(), "verify".into(), path(&missing)],
        vec!["replay".into(), "verify".into(), path(&garbage)],
        vec!["replay".into(), "info".into(), path(&garbage)],
        vec![
            "host".into(),
            "--bind".into(),
            "127.0.0.1".into(),
            "--port".into(),
            busy_port,
            "--no-discovery".into(),
        ],
        vec![
            "host".into(),
            "--track".into(),
            "rally".into(),
            "--laps".into(),
            "3".into(),
            "--no-discovery".into(),
        ],
        vec!["join".into(), "127.0.0.1:9".into(), "--ticket".into(), path(&ticket)],
        vec!["track".into(), "check".into(), path(&missing)],
        vec![
            "car".into(),
            "check".into(),
            path(&broken_assets.join("cars/broken.ron")),
        ],
        vec![
            "replay".into(),
            "hash".into(),
            "--tick".into(),
            "999999".into(),
            path(&golden_replay),
        ],
    ];
    let mut seen = Vec::new();
    for args in &cases {
        let out = lockrace().args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let line = stderr
            .lines()
            .rfind(|l| l.starts_with("lockrace: "))
            .unwrap_or_else(|| panic!("{args:?}: no error line (exit {:?}): {stderr}", out.status.code()));
        assert_eq!(out.status.code(), Some(2), "{args:?}: {line}");
        assert_eq!(repeated_clause(line), None, "{args:?} says a clause twice: {line}");
        seen.push(line.to_string());
    }
    // The errors are the ones meant, each naming what is wrong.
    for (k, must) in [
        (0, "40 cars"),
        (1, "missing"),
        (3, "nowhere"),
        (4, "input script"),
        (8, "garbage.lrr"),
        (10, "network"),
        (12, "ticket.json"),
        // Issue 41, item 7: it said "replay body is malformed".
        (15, "past the end of the replay"),
    ] {
        assert!(seen[k].contains(must), "{:?}: {}", cases[k], seen[k]);
    }
    drop(busy);
    let _ = std::fs::remove_dir_all(&dir);
}
