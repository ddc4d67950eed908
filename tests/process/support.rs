//! What the process tests share: the binary under test, a free loopback port, headless bot
//! hosts and joiners on loopback, a peer's JSON summary.

use std::process::{Child, Command, Stdio};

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

/// `lockrace host` on 127.0.0.1:`port`, 1 lap of the arena, bot-driven, `--json`.
pub fn host(port: u16, players: u8, extra: &[&str]) -> Child {
    host_on("arena", port, players, extra)
}

/// `lockrace host` as [`host`] on `track`.
pub fn host_on(track: &str, port: u16, players: u8, extra: &[&str]) -> Child {
    lockrace()
        .args([
            "host",
            "--bind",
            "127.0.0.1",
            "--port",
            &port.to_string(),
            "--no-discovery",
        ])
        .args(["--track", track, "--laps", "1", "--bot", "--headless", "--json"])
        .args(["--expect-players", &players.to_string(), "--max-seconds", "120"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap()
}

/// `lockrace join` of the host on 127.0.0.1:`port`, bot-driven, `--json`. It may take 240 s:
/// a bot that runs into a car parked for its away player or retired (the host killed in
/// `lan_resilience`) can lose half a minute getting free, and a 1-lap race then outlasted 120 s.
pub fn join(port: u16, nick: &str, extra: &[&str]) -> Child {
    lockrace()
        .args([
            "join",
            &format!("127.0.0.1:{port}"),
            "--nick",
            nick,
            "--bot",
            "--headless",
            "--json",
        ])
        .args(["--max-seconds", "240"])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}
