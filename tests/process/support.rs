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
/// a bot that runs into a car parked for its away player can lose half a minute getting free
/// (a retired one, the host killed in `lan_resilience`, once did too: it now leaves the world),
/// and a 1-lap race then outlasted 120 s.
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

/// A peer whose stderr is read as it comes: the test waits for what it says (welcomed, the race
/// running, a migration) instead of a fixed time that a loaded machine may overrun.
pub struct Watched {
    /// The process (taken by [`Watched::summary`] and [`Watched::exit`]; killed on drop, so a
    /// failed wait leaves nothing running).
    child: Option<Child>,
    lines: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Drop for Watched {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Watched {
    /// Starts reading `child`'s stderr (it must be piped).
    pub fn new(mut child: Child) -> Watched {
        use std::io::BufRead;
        let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let stderr = child.stderr.take().expect("stderr piped");
        let sink = lines.clone();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stderr).lines().map_while(Result::ok) {
                sink.lock().unwrap().push(line);
            }
        });
        Watched {
            child: Some(child),
            lines,
        }
    }

    /// Kills it now (a crash, for the test).
    pub fn kill(&mut self) {
        let mut child = self.child.take().expect("running");
        child.kill().unwrap();
        child.wait().unwrap();
    }

    /// Waits until a line of stderr contains `needle` (polled every 50 ms, at most `limit`);
    /// fails the test with everything said so far if none does.
    pub fn wait_for(&self, needle: &str, limit: std::time::Duration) {
        let since = std::time::Instant::now();
        while since.elapsed() < limit {
            if self.lines.lock().unwrap().iter().any(|l| l.contains(needle)) {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        panic!(
            "no {needle:?} within {limit:?}; stderr so far:\n{}",
            self.lines.lock().unwrap().join("\n")
        );
    }

    /// Waits for it to exit: its status and all it said on stderr.
    pub fn exit(mut self) -> (std::process::ExitStatus, String) {
        let status = self.child.take().expect("running").wait().unwrap();
        // The reader ends with the pipe; give it a moment to take the last lines.
        let since = std::time::Instant::now();
        while std::sync::Arc::strong_count(&self.lines) > 1 && since.elapsed() < std::time::Duration::from_secs(5) {
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let said = self.lines.lock().unwrap().join("\n");
        (status, said)
    }

    /// The summary at its end, as [`summary`] (stderr as read so far in a failure).
    pub fn summary(mut self) -> serde_json::Value {
        let out = self.child.take().expect("running").wait_with_output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "a peer failed ({}): {stdout} {}",
            out.status,
            self.lines.lock().unwrap().join("\n")
        );
        serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
    }
}

/// [`join`], watched.
pub fn join_watched(port: u16, nick: &str, extra: &[&str]) -> Watched {
    Watched::new(join(port, nick, extra))
}
