//! LAN discovery between two machines: two network namespaces this test creates, joined by a
//! veth pair (addresses of its own, nothing leaves them). `lockrace host` runs in one,
//! `lockrace lan` broadcasts from the other and must list the game. Where namespaces cannot be
//! made (not root, no iproute2), the documented fallback asks the host directly on loopback; in
//! CI (`LOCKRACE_CI=1`) missing namespaces fail the test instead (`LOCKRACE_NO_NETNS=1` takes the
//! fallback on purpose).

use std::process::{Command, Stdio};
use std::time::Duration;

fn exe() -> &'static str {
    env!("CARGO_BIN_EXE_lockrace")
}

fn ip(args: &[&str]) -> bool {
    Command::new("ip")
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Two namespaces joined by a veth pair, removed on drop.
struct Lan {
    host_ns: String,
    client_ns: String,
}

impl Lan {
    fn create(tag: u32) -> Option<Lan> {
        let lan = Lan {
            host_ns: format!("lrdisc-h{tag}"),
            client_ns: format!("lrdisc-c{tag}"),
        };
        let (h, c) = (lan.host_ns.as_str(), lan.client_ns.as_str());
        let (vh, vc) = (format!("lrh{tag}"), format!("lrc{tag}"));
        let subnet = 100 + (tag % 100);
        let ok = ip(&["netns", "add", h])
            && ip(&["netns", "add", c])
            && ip(&["link", "add", &vh, "type", "veth", "peer", "name", &vc])
            && ip(&["link", "set", &vh, "netns", h])
            && ip(&["link", "set", &vc, "netns", c])
            && ip(&["-n", h, "addr", "add", &format!("10.213.{subnet}.1/24"), "brd", "+", "dev", &vh])
            && ip(&["-n", c, "addr", "add", &format!("10.213.{subnet}.2/24"), "brd", "+", "dev", &vc])
            && ip(&["-n", h, "link", "set", "lo", "up"])
            && ip(&["-n", c, "link", "set", "lo", "up"])
            && ip(&["-n", h, "link", "set", &vh, "up"])
            && ip(&["-n", c, "link", "set", &vc, "up"])
            // The limited broadcast needs a route; inside the namespace it only reaches the veth.
            && ip(&["-n", h, "route", "add", "default", "dev", &vh])
            && ip(&["-n", c, "route", "add", "default", "dev", &vc]);
        ok.then_some(lan)
    }

    fn exec(&self, ns: &str) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns, exe()]);
        c
    }
}

impl Drop for Lan {
    fn drop(&mut self) {
        // Deleting a namespace deletes its end of the veth pair, and so the pair.
        ip(&["netns", "del", &self.host_ns]);
        ip(&["netns", "del", &self.client_ns]);
    }
}

fn host_args(bind: &str, discovery_port: u16) -> Vec<String> {
    [
        "host",
        "--bind",
        bind,
        "--port",
        "7777",
        "--discovery-port",
        &discovery_port.to_string(),
        "--track",
        "circuit",
        "--expect-players",
        "3",
        "--nick",
        "ann",
        "--code",
        "SECRET9",
        "--max-seconds",
        "20",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn check_listing(stdout: &[u8], expect_addr: &str) {
    let text = String::from_utf8_lossy(stdout);
    let games: serde_json::Value = serde_json::from_str(text.trim()).unwrap_or_else(|e| panic!("{e}: {text}"));
    let games = games.as_array().unwrap();
    assert_eq!(games.len(), 1, "{text}");
    let g = &games[0];
    assert_eq!(g["addr"], expect_addr, "{g}");
    assert_eq!(g["nick"], "ann");
    assert_eq!(g["track"], "circuit");
    assert_eq!(g["players"], 1);
    assert_eq!(g["slots"], 3);
    assert_eq!(g["state"], "Lobby");
    assert_eq!(g["code_required"], true);
    assert!(!text.contains("SECRET9"), "discovery carries no secrets: {text}");
}

#[test]
fn lan_lists_a_host_found_by_broadcast() {
    let tag = std::process::id() % 100_000;
    // LOCKRACE_NO_NETNS=1 takes the fallback on purpose (to test it).
    let forced_fallback = std::env::var_os("LOCKRACE_NO_NETNS").is_some();
    let lan = if forced_fallback { None } else { Lan::create(tag) };
    if std::env::var_os("LOCKRACE_CI").is_some() && !forced_fallback {
        assert!(
            lan.is_some(),
            "CI must be able to create network namespaces (root and iproute2) for the discovery test"
        );
    }
    match lan {
        Some(lan) => {
            let subnet = 100 + (tag % 100);
            let mut host = lan
                .exec(&lan.host_ns)
                .args(host_args("0.0.0.0", 7778))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(500));
            let out = lan
                .exec(&lan.client_ns)
                .args(["lan", "--timeout", "1.5", "--json"])
                .output()
                .unwrap();
            host.kill().ok();
            host.wait().ok();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            check_listing(&out.stdout, &format!("10.213.{subnet}.1:7777"));
        }
        None => {
            crate::skip::skipped("network namespaces unavailable: LAN broadcast not tested, the host asked directly on loopback (the documented fallback)");
            let port = std::net::UdpSocket::bind("127.0.0.1:0")
                .unwrap()
                .local_addr()
                .unwrap()
                .port();
            let mut args = host_args("127.0.0.1", port);
            args[4] = "0".into(); // any game port
            let mut host = Command::new(exe())
                .args(&args)
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            std::thread::sleep(Duration::from_millis(500));
            let out = Command::new(exe())
                .args(["lan", "--broadcast", "127.0.0.1", "--port", &port.to_string()])
                .args(["--timeout", "1.5", "--json"])
                .output()
                .unwrap();
            host.kill().ok();
            host.wait().ok();
            assert!(out.status.success());
            let text = String::from_utf8_lossy(&out.stdout).to_string();
            let addr = text
                .split("\"addr\":\"")
                .nth(1)
                .and_then(|r| r.split('"').next())
                .unwrap_or("");
            assert!(addr.starts_with("127.0.0.1:"), "{text}");
            check_listing(&out.stdout, addr);
        }
    }
}

#[test]
fn lan_rejects_bad_flags_clearly() {
    let out = Command::new(exe()).args(["lan", "--timeout", "0"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--timeout"));
    let out = Command::new(exe())
        .args(["host", "--code", "ab", "--expect-players", "1", "--max-seconds", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("join code"));
}
