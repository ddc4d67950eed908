//! LAN discovery over UDP sockets: the host's [`Responder`] (answers queries, announces by
//! broadcast) and [`scan`], which `lockrace lan` and the join menu use to list games. The
//! packets and the answer limit are `net::discovery`'s.
//! May import: net::discovery, socket2 (not on wasm targets), std::{net, time}.

use std::io;
use std::net::{IpAddr, Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use crate::net::discovery::{AnswerLimiter, DiscoveryPacket, FoundGame, GameInfo, ANNOUNCE_MS, MAX_DISCOVERY};

/// Datagrams a responder reads per call, so a flood cannot stall the game loop.
const READ_PER_SERVE: usize = 64;

/// A UDP socket on `addr` that shares its port with other listeners (several hosts on one
/// machine each hear broadcasts) and may send broadcasts.
#[cfg(not(target_family = "wasm"))]
fn shared_socket(addr: SocketAddr) -> io::Result<UdpSocket> {
    use socket2::{Domain, Protocol, Socket, Type};
    let socket = Socket::new(Domain::for_address(addr), Type::DGRAM, Some(Protocol::UDP))?;
    socket.set_reuse_address(true)?;
    socket.set_broadcast(true)?;
    socket.set_nonblocking(true)?;
    socket.bind(&addr.into())?;
    Ok(socket.into())
}

/// wasm targets have no shared or broadcast sockets (WASI preview 1 has no sockets at all): LAN
/// discovery says so instead of failing to build. The replay verifier is what runs there.
#[cfg(target_family = "wasm")]
fn shared_socket(addr: SocketAddr) -> io::Result<UdpSocket> {
    Err(io::Error::new(
        io::ErrorKind::Unsupported,
        format!("LAN discovery on {addr} needs UDP broadcast sockets, which wasm targets lack"),
    ))
}

/// A host's discovery endpoint.
pub struct Responder {
    socket: UdpSocket,
    port: u16,
    announce: bool,
    last_announce: Option<u64>,
    limiter: AnswerLimiter,
    /// Queries answered.
    pub answered: u64,
    /// Datagrams ignored: malformed, foreign, or over the answer limit.
    pub ignored: u64,
}

impl Responder {
    /// Listens on `ip`'s discovery `port`. It announces by broadcast only when `ip` is not a
    /// loopback address (announcements are for a real LAN; on loopback it only answers).
    pub fn bind(ip: IpAddr, port: u16) -> io::Result<Responder> {
        let socket = shared_socket(SocketAddr::new(ip, port))?;
        Ok(Responder {
            socket,
            port,
            announce: ip.is_ipv4() && !ip.is_loopback(),
            last_announce: None,
            limiter: AnswerLimiter::default(),
            answered: 0,
            ignored: 0,
        })
    }

    /// Answers the queries waiting and announces `info` when due; never blocks.
    pub fn serve(&mut self, now: u64, info: &GameInfo) {
        let mut buf = [0u8; MAX_DISCOVERY + 1];
        for _ in 0..READ_PER_SERVE {
            let Ok((n, from)) = self.socket.recv_from(&mut buf) else {
                break;
            };
            match DiscoveryPacket::decode(&buf[..n]) {
                Ok(DiscoveryPacket::Query { nonce }) if self.limiter.allow(now, from.ip()) => {
                    let answer = DiscoveryPacket::Game {
                        nonce,
                        info: info.clone(),
                    };
                    // Never more than the query: a forged source is not amplified (a query is
                    // padded to the largest answer, so this holds for every valid description).
                    match answer.encode().filter(|bytes| bytes.len() <= n) {
                        Some(bytes) => {
                            let _ = self.socket.send_to(&bytes, from);
                            self.answered += 1;
                        }
                        None => self.ignored += 1,
                    }
                }
                // Announcements of other hosts, and anything else.
                Ok(DiscoveryPacket::Game { .. }) => {}
                _ => self.ignored += 1,
            }
        }
        if self.announce && self.last_announce.is_none_or(|t| now.saturating_sub(t) >= ANNOUNCE_MS) {
            self.last_announce = Some(now);
            let to = SocketAddr::new(IpAddr::V4(Ipv4Addr::BROADCAST), self.port);
            if let Some(bytes) = (DiscoveryPacket::Game {
                nonce: 0,
                info: info.clone(),
            })
            .encode()
            {
                let _ = self.socket.send_to(&bytes, to);
            }
        }
    }
}

/// Asks for games at `target` (a broadcast address and the discovery port, or one host) three
/// times over `timeout` and lists the answers, one per game address, in address order.
pub fn scan(target: SocketAddr, timeout: Duration) -> io::Result<Vec<FoundGame>> {
    let bind = if target.is_ipv4() {
        SocketAddr::from(([0, 0, 0, 0], 0))
    } else {
        SocketAddr::from(([0u16; 8], 0))
    };
    let socket = shared_socket(bind)?;
    let nonce = fastrand::u32(1..);
    let query = DiscoveryPacket::Query { nonce }.encode().expect("a query always fits");
    let start = Instant::now();
    let mut sent = 0u32;
    let mut found: std::collections::BTreeMap<SocketAddr, GameInfo> = std::collections::BTreeMap::new();
    let mut buf = [0u8; MAX_DISCOVERY + 1];
    while start.elapsed() < timeout {
        if start.elapsed() >= timeout / 3 * sent && sent < 3 {
            socket.send_to(&query, target)?;
            sent += 1;
        }
        match socket.recv_from(&mut buf) {
            Ok((n, from)) => {
                if let Ok(DiscoveryPacket::Game { nonce: got, info }) = DiscoveryPacket::decode(&buf[..n]) {
                    if got == nonce && found.len() < 256 {
                        found.insert(SocketAddr::new(from.ip(), info.port), info);
                    }
                }
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(5)),
            Err(e) => return Err(e),
        }
    }
    Ok(found.into_iter().map(|(addr, info)| FoundGame { addr, info }).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::discovery::RaceState;

    #[test]
    fn a_responder_on_loopback_answers_a_scan_aimed_at_it() {
        let probe = UdpSocket::bind("127.0.0.1:0").unwrap();
        let port = probe.local_addr().unwrap().port();
        drop(probe);
        let mut responder = Responder::bind("127.0.0.1".parse().unwrap(), port).unwrap();
        assert!(!responder.announce, "no broadcasts from a loopback host");
        let info = GameInfo {
            nick: "ann".into(),
            track: "arena".into(),
            players: 1,
            slots: 2,
            state: RaceState::Lobby,
            port: 7777,
            code_required: false,
            program: "t".into(),
        };
        let served = std::thread::scope(|s| {
            let scanner = s.spawn(|| scan(SocketAddr::from(([127, 0, 0, 1], port)), Duration::from_millis(600)));
            let start = Instant::now();
            while start.elapsed() < Duration::from_millis(700) {
                responder.serve(start.elapsed().as_millis() as u64, &info);
                std::thread::sleep(Duration::from_millis(2));
            }
            scanner.join().unwrap().unwrap()
        });
        assert_eq!(served.len(), 1, "{served:?}");
        assert_eq!(served[0].addr, SocketAddr::from(([127, 0, 0, 1], 7777)));
        assert_eq!(served[0].info, info);
        assert!(responder.answered >= 1);
    }

    /// Issue 41, item 7: eight 9-byte queries got 45-byte answers, five times their size, from
    /// a sender that proved nothing (a forged source makes the host a reflector). Now a query is
    /// padded to at least the largest answer, and no answer is larger than what it answers.
    #[test]
    fn regression_no_answer_is_larger_than_the_query_it_answers() {
        let probe = UdpSocket::bind("127.0.0.1:0").unwrap();
        let port = probe.local_addr().unwrap().port();
        drop(probe);
        let mut responder = Responder::bind("127.0.0.1".parse().unwrap(), port).unwrap();
        // The longest description there is: every name at its 32-byte cap.
        let info = GameInfo {
            nick: "n".repeat(32),
            track: "t".repeat(32),
            players: 64,
            // Slots cost one byte whatever their number (at most MAX_SLOTS, 16).
            slots: 16,
            state: RaceState::Racing,
            port: 65535,
            code_required: true,
            program: "p".repeat(32),
        };
        let asker = UdpSocket::bind("127.0.0.1:0").unwrap();
        asker.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
        let (mut sent, mut received, mut answers) = (0usize, 0usize, 0);
        for nonce in 1..=8u32 {
            let query = DiscoveryPacket::Query { nonce }.encode().unwrap();
            asker.send_to(&query, ("127.0.0.1", port)).unwrap();
            sent += query.len();
            let start = Instant::now();
            let mut buf = [0u8; MAX_DISCOVERY + 1];
            while start.elapsed() < Duration::from_millis(500) {
                // A query every 300 ms of the responder's clock: within its 4 a second.
                responder.serve(u64::from(nonce) * 300, &info);
                if let Ok((n, _)) = asker.recv_from(&mut buf) {
                    received += n;
                    answers += 1;
                    assert!(n <= query.len(), "a {n}-byte answer to a {}-byte query", query.len());
                    break;
                }
            }
        }
        assert_eq!(answers, 8, "every query answered ({received} bytes)");
        assert!(received <= sent, "{received} bytes out for {sent} in");
    }
}
