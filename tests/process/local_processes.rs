//! `lockrace local`: separate OS processes of this binary racing over shared memory (iceoryx2),
//! bots driving, to the finish; and the cleanup of what a killed process leaves behind.
#![cfg(feature = "shm")]

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use lockrace::transport::shm::ShmTransport;

const EXE: &str = env!("CARGO_BIN_EXE_lockrace");

/// A process that holds a shared-memory endpoint is killed (SIGKILL, no chance to clean up);
/// its inbox stays behind until the next endpoint opens, which removes it.
fn stale_resources_of_a_killed_process_are_removed() {
    let run = format!("stale-{}", std::process::id());
    let mut child = Command::new(EXE)
        .args([
            "join",
            "--shm",
            &run,
            "--shm-endpoint",
            "5",
            "--max-seconds",
            "30",
            "--json",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start a joiner");
    let deadline = Instant::now() + Duration::from_secs(10);
    while !ShmTransport::inbox_exists(&run, 5).unwrap() {
        assert!(Instant::now() < deadline, "the joiner never opened its inbox");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().expect("kill");
    child.wait().expect("reap");
    assert!(
        ShmTransport::inbox_exists(&run, 5).unwrap(),
        "a SIGKILLed process leaves its inbox behind"
    );
    let fresh = ShmTransport::open(&format!("{run}-next"), 1).unwrap();
    assert!(fresh.stale_cleaned() >= 1, "nothing was cleaned");
    assert!(
        !ShmTransport::inbox_exists(&run, 5).unwrap(),
        "the dead process's inbox is still there"
    );
}

fn four_processes_race_to_the_finish_and_agree() {
    let out = Command::new(EXE)
        .args(["local", "--peers", "4", "--json"])
        .output()
        .expect("run lockrace local");
    let text = String::from_utf8_lossy(&out.stdout);
    let log = String::from_utf8_lossy(&out.stderr);
    let log = log.get(log.len().saturating_sub(3000)..).unwrap_or(&log);
    let summary: serde_json::Value = serde_json::from_str(text.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("no JSON summary ({e}): {text}\n{log}"));
    assert!(out.status.success(), "exit {}: {summary}\n{log}", out.status);
    assert_eq!(summary["agree"], true, "{summary}");
    let processes = summary["processes"].as_array().expect("processes");
    assert_eq!(processes.len(), 4);
    for p in processes {
        assert_eq!(p["finished"], true, "every car finished: {p}");
        assert_eq!(p["final_hash"], processes[0]["final_hash"]);
        assert!(p["packets_received"].as_u64().unwrap() > 100, "{p}");
    }
    assert_eq!(processes.iter().filter(|p| p["role"] == "host").count(), 1);
}

/// One test, so the two never overlap: another process opening an endpoint would clean the
/// killed one's resources before the check.
#[test]
fn shared_memory_runs_clean_up_and_race() {
    stale_resources_of_a_killed_process_are_removed();
    four_processes_race_to_the_finish_and_agree();
}

#[test]
fn local_rejects_bad_arguments_clearly() {
    let out = Command::new(EXE).args(["local", "--peers", "40"]).output().unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("40"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new(EXE)
        .args(["join", "--shm", "bad/id", "--shm-endpoint", "3"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("run id"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
