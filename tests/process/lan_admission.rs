//! Who gets into a LAN race, with real processes over loopback UDP: copies of a real joiner's
//! datagrams sent from another address get an address cookie back and no place (issue 15's
//! reproduction: the phantom took a player's place and the race never started); a host's
//! `--kick` refuses a joiner at the door with a clear error.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::support::{free_port, host, join, lockrace, summary};

/// A relay on loopback between one joiner and the host that keeps a copy of every datagram the
/// joiner sends. It stops by itself after `life` or when told.
struct Sniffer {
    port: u16,
    seen: Arc<Mutex<Vec<Vec<u8>>>>,
    stop: Arc<AtomicBool>,
    thread: std::thread::JoinHandle<()>,
}

impl Sniffer {
    fn start(host_port: u16, life: Duration) -> Sniffer {
        let front = UdpSocket::bind("127.0.0.1:0").unwrap();
        let back = UdpSocket::bind("127.0.0.1:0").unwrap();
        front.set_nonblocking(true).unwrap();
        back.set_nonblocking(true).unwrap();
        let port = front.local_addr().unwrap().port();
        let host: SocketAddr = format!("127.0.0.1:{host_port}").parse().unwrap();
        let (seen, stop) = (Arc::new(Mutex::new(Vec::new())), Arc::new(AtomicBool::new(false)));
        let (seen2, stop2) = (seen.clone(), stop.clone());
        let thread = std::thread::spawn(move || {
            let start = Instant::now();
            let mut joiner = None;
            let mut buf = [0u8; 2048];
            while !stop2.load(Ordering::Relaxed) && start.elapsed() < life {
                while let Ok((n, from)) = front.recv_from(&mut buf) {
                    joiner = Some(from);
                    let mut seen = seen2.lock().unwrap();
                    if seen.len() < 64 {
                        seen.push(buf[..n].to_vec());
                    }
                    let _ = back.send_to(&buf[..n], host);
                }
                while let Ok((n, _)) = back.recv_from(&mut buf) {
                    if let Some(to) = joiner {
                        let _ = front.send_to(&buf[..n], to);
                    }
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        Sniffer {
            port,
            seen,
            stop,
            thread,
        }
    }

    fn finish(self) {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap();
    }
}

/// Issue 15's reproduction: a copy of a real joiner's first datagram (and of its Join with the
/// host's cookie), sent from another source port, took a player's place and the race waited for
/// that phantom forever. Now each copy gets at most one small cookie back and no slot; the race
/// starts when the second real joiner arrives, with exactly three cars, and all end alike.
#[test]
fn copies_of_a_joiners_datagrams_from_another_port_get_a_cookie_and_no_place() {
    let port = free_port();
    let host = host(port, 3, &[]);
    std::thread::sleep(Duration::from_millis(300));
    let sniffer = Sniffer::start(port, Duration::from_secs(100));
    let first = join(sniffer.port, "alpha", &[]);
    // Wait (bounded) for alpha's first Join and its Join with the cookie.
    let start = Instant::now();
    while sniffer.seen.lock().unwrap().len() < 2 && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(10));
    }
    let copies: Vec<Vec<u8>> = sniffer.seen.lock().unwrap().iter().take(2).cloned().collect();
    assert_eq!(copies.len(), 2, "alpha sent no Join through the relay");
    // The phantom: copies from a socket of its own.
    let phantom = UdpSocket::bind("127.0.0.1:0").unwrap();
    phantom.set_read_timeout(Some(Duration::from_millis(300))).unwrap();
    let (mut sent, mut answers, mut answered_bytes) = (0usize, 0usize, 0usize);
    for copy in &copies {
        phantom.send_to(copy, format!("127.0.0.1:{port}")).unwrap();
        sent += copy.len();
        let mut buf = [0u8; 2048];
        let mut this_copy = 0;
        while let Ok((n, _)) = phantom.recv_from(&mut buf) {
            this_copy += 1;
            answered_bytes += n;
            // A cookie: header, the Cookie variant, 16 bytes.
            assert_eq!(n, 7 + 1 + 16, "the phantom got more than a cookie: {:?}", &buf[..n]);
        }
        assert!(this_copy <= 1, "{this_copy} answers to one copy");
        answers += this_copy;
    }
    assert!(answers >= 1, "not even a cookie came back");
    assert!(answered_bytes <= sent, "{answered_bytes} bytes back for {sent}");
    // The second real joiner arrives; the race starts and ends with the three real players.
    std::thread::sleep(Duration::from_millis(500));
    let second = join(port, "beta", &[]);
    let summaries: Vec<serde_json::Value> = [host, first, second].into_iter().map(summary).collect();
    sniffer.finish();
    // Nothing more came to the phantom after its copies (no lobby, no roster).
    let mut buf = [0u8; 2048];
    phantom.set_nonblocking(true).unwrap();
    assert!(phantom.recv_from(&mut buf).is_err(), "the phantom was sent more later");
    for s in &summaries {
        assert_eq!(s["finished"], true, "{s}");
        assert_eq!(s["final_hash"], summaries[0]["final_hash"], "{s}");
    }
    let standings = summaries[0]["standings"].as_array().unwrap();
    assert_eq!(standings.len(), 3, "{standings:?}");
    assert!(summaries[0]["cookies_sent"].as_u64().unwrap() >= 3, "{}", summaries[0]);
}

/// A scripted host refuses a nick at the door (`--kick`), and the joiner says why and stops.
#[test]
fn a_kicked_nick_is_refused_with_a_clear_error() {
    let port = free_port();
    let host = host(port, 2, &["--kick", "mallory"]);
    std::thread::sleep(Duration::from_millis(300));
    let refused = lockrace()
        .args([
            "join",
            &format!("127.0.0.1:{port}"),
            "--nick",
            "mallory",
            "--max-seconds",
            "20",
        ])
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(2));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("removed by the host"), "{err}");
    let real = join(port, "alice", &[]);
    let summaries: Vec<serde_json::Value> = [host, real].into_iter().map(summary).collect();
    assert_eq!(summaries[0]["final_hash"], summaries[1]["final_hash"]);
    assert_eq!(summaries[0]["standings"].as_array().unwrap().len(), 2);
}
