//! What the process tests share: the binary under test, a free loopback port, a peer's JSON
//! summary.

use std::process::{Child, Command};

/// The `lockrace` binary this test build made.
pub fn lockrace() -> Command {
    Command::new(env!("CARGO_BIN_EXE_lockrace"))
}

/// A UDP port on loopback that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Waits for a peer started with `--json` and returns its summary (the last stdout line);
/// fails the test if it did not exit successfully.
pub fn summary(child: Child) -> serde_json::Value {
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "a peer failed ({}): {stdout} {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}
