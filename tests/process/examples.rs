//! The examples (issue 24) run as a game built on the library would: the `host` example and two
//! `join` examples race over loopback UDP to one final hash, a `spectate` example watching from
//! the start ends on it too, and `verify_replay` passes a golden replay and fails a damaged one.
//! They are the binaries `cargo build --examples` (scripts/test.sh, before the tests) builds.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

use crate::support::free_port;

/// An example's binary, built beside this test's (target/<profile>/examples/NAME).
fn example(name: &str) -> Command {
    let exe = std::env::current_exe().unwrap();
    let path: PathBuf = exe.parent().unwrap().parent().unwrap().join("examples").join(name);
    assert!(
        path.exists(),
        "{} is not built: scripts/test.sh builds the examples first (`cargo build --examples`)",
        path.display()
    );
    Command::new(path)
}

fn spawn(mut command: Command) -> Child {
    command.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap()
}

/// The "final tick T hash H" an example printed, or the test fails with its output.
fn final_hash(child: Child) -> String {
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout
        .lines()
        .find_map(|l| l.split_once(" hash ").map(|(_, h)| h.trim().to_string()))
        .unwrap_or_else(|| panic!("no hash in {stdout}"))
}

#[test]
fn the_host_and_join_examples_race_to_one_hash_and_a_spectator_agrees() {
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let mut host = example("host");
    host.args([addr.as_str(), "3"]);
    let host = spawn(host);
    std::thread::sleep(std::time::Duration::from_millis(300));
    let joiners: Vec<Child> = ["ada", "bob"]
        .iter()
        .map(|nick| {
            let mut join = example("join");
            join.args([addr.as_str(), nick]);
            spawn(join)
        })
        .collect();
    let mut watch = example("spectate");
    watch.arg(&addr);
    let spectator = spawn(watch);
    let expected = final_hash(host);
    assert_eq!(expected.len(), 16, "{expected}");
    for joiner in joiners {
        assert_eq!(final_hash(joiner), expected);
    }
    assert_eq!(final_hash(spectator), expected);
}

#[test]
fn verify_replay_passes_a_golden_replay_and_fails_a_damaged_one() {
    let golden = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/replays/arena.lrr");
    let mut verify = example("verify_replay");
    let out = verify.arg(golden).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("agree; final hash"), "{stdout}");

    let mut bytes = std::fs::read(golden).unwrap();
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x40;
    let damaged = std::env::temp_dir().join(format!("lockrace-damaged-{}.lrr", std::process::id()));
    std::fs::write(&damaged, &bytes).unwrap();
    let out = example("verify_replay").arg(&damaged).output().unwrap();
    std::fs::remove_file(&damaged).ok();
    let code = out.status.code();
    assert!(
        code == Some(1) || code == Some(2),
        "a damaged replay must fail (1: diverges, 2: unreadable), got {code:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let missing = example("verify_replay").arg("/nonexistent.lrr").output().unwrap();
    assert_eq!(missing.status.code(), Some(2));
}
