//! In-process transport with a virtual clock and seeded faults: latency, jitter (and so
//! reordering), loss, duplication, partitions of one endpoint for a time window, and the network
//! split in two halves for a time window. The same
//! seed and the same traffic give the same deliveries, so a failing test names its seed.
//! May import: std, fastrand, transport.

use std::cell::RefCell;
use std::collections::{BTreeMap, VecDeque};
use std::net::{Ipv4Addr, SocketAddr};
use std::rc::Rc;

use super::{Transport, TransportError, MAX_DATAGRAM};

/// The fault knobs.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Faults {
    /// One-way latency (ms).
    pub latency_ms: u32,
    /// Extra random delay 0..=jitter (ms); packets overtake each other.
    pub jitter_ms: u32,
    /// Probability a datagram is lost.
    pub loss: f64,
    /// Probability a datagram is delivered twice.
    pub duplicate: f64,
    /// Endpoints cut off (both directions) during `[from_ms, until_ms)`.
    pub partitions: Vec<Partition>,
    /// The network split in two halves for a while.
    pub splits: Vec<Split>,
}

/// The network split in two for a while: datagrams between an endpoint of `side` and one
/// outside it are lost during `[from_ms, until_ms)`; each half still hears itself.
#[derive(Clone, Debug, PartialEq)]
pub struct Split {
    /// The endpoints of one half (the rest are the other).
    pub side: Vec<SocketAddr>,
    /// Start (ms).
    pub from_ms: u64,
    /// End (ms, exclusive).
    pub until_ms: u64,
}

/// One endpoint cut off for a while.
#[derive(Clone, Debug, PartialEq)]
pub struct Partition {
    /// The endpoint.
    pub addr: SocketAddr,
    /// Start (ms).
    pub from_ms: u64,
    /// End (ms, exclusive).
    pub until_ms: u64,
}

struct InFlight {
    from: SocketAddr,
    bytes: Vec<u8>,
}

struct Hub {
    now_ms: u64,
    rng: fastrand::Rng,
    faults: Faults,
    seq: u64,
    /// Per destination: (deliver at, sequence) -> datagram.
    queues: BTreeMap<SocketAddr, BTreeMap<(u64, u64), InFlight>>,
    delivered: u64,
    dropped: u64,
    /// Bytes sent to addresses without an endpoint (forged sources answered).
    bytes_to_nowhere: u64,
    /// Copies of the datagrams sent (from, to, bytes), the last [`TAP_KEEP`], when tapping.
    tap: Option<VecDeque<(SocketAddr, SocketAddr, Vec<u8>)>>,
}

/// Datagrams a tap keeps.
#[doc(hidden)]
pub const TAP_KEEP: usize = 4096;

impl Hub {
    fn cut(&self, addr: SocketAddr, at: u64) -> bool {
        self.faults
            .partitions
            .iter()
            .any(|p| p.addr == addr && p.from_ms <= at && at < p.until_ms)
    }

    /// Whether a split puts `a` and `b` on different sides at `at`.
    fn split(&self, a: SocketAddr, b: SocketAddr, at: u64) -> bool {
        self.faults
            .splits
            .iter()
            .any(|s| s.from_ms <= at && at < s.until_ms && s.side.contains(&a) != s.side.contains(&b))
    }
}

/// A shared in-memory network.
#[derive(Clone)]
pub struct MemoryNet {
    hub: Rc<RefCell<Hub>>,
}

impl MemoryNet {
    /// A network with the given faults, seeded.
    pub fn new(seed: u64, faults: Faults) -> MemoryNet {
        MemoryNet {
            hub: Rc::new(RefCell::new(Hub {
                now_ms: 0,
                rng: fastrand::Rng::with_seed(seed),
                faults,
                seq: 0,
                queues: BTreeMap::new(),
                delivered: 0,
                dropped: 0,
                bytes_to_nowhere: 0,
                tap: None,
            })),
        }
    }

    /// A new endpoint with address `10.0.0.<n>:7000`-style (never a real address: it lives here).
    pub fn endpoint(&self, n: u8) -> MemoryEndpoint {
        let addr = SocketAddr::from((Ipv4Addr::new(127, 77, 0, n), 7000));
        self.hub.borrow_mut().queues.entry(addr).or_default();
        MemoryEndpoint {
            hub: self.hub.clone(),
            addr,
        }
    }

    /// Advances the virtual clock.
    pub fn set_time(&self, now_ms: u64) {
        self.hub.borrow_mut().now_ms = now_ms;
    }

    /// Test aid for attacks: from now on keep copies of the datagrams sent (see
    /// [`MemoryNet::tapped`]).
    #[doc(hidden)]
    pub fn tap(&self) {
        self.hub.borrow_mut().tap.get_or_insert_with(VecDeque::new);
    }

    /// The datagrams the tap kept (from, to, bytes), oldest first.
    #[doc(hidden)]
    pub fn tapped(&self) -> Vec<(SocketAddr, SocketAddr, Vec<u8>)> {
        self.hub.borrow().tap.iter().flatten().cloned().collect()
    }

    /// Test aid for attacks: bytes the endpoints sent to addresses that have no endpoint here
    /// (what answers to forged source addresses cost).
    #[doc(hidden)]
    pub fn bytes_to_nowhere(&self) -> u64 {
        self.hub.borrow().bytes_to_nowhere
    }

    /// Test aid for attacks: delivers `bytes` to `to` now as if sent from `from` (any address,
    /// a forged one included), without drawing faults. Lost if `to` has no endpoint.
    #[doc(hidden)]
    pub fn inject(&self, from: SocketAddr, to: SocketAddr, bytes: &[u8]) {
        let mut guard = self.hub.borrow_mut();
        let hub = &mut *guard;
        hub.seq += 1;
        let key = (hub.now_ms, hub.seq);
        if let Some(q) = hub.queues.get_mut(&to) {
            q.insert(
                key,
                InFlight {
                    from,
                    bytes: bytes.to_vec(),
                },
            );
        }
    }

    /// Datagrams delivered and dropped so far.
    pub fn counts(&self) -> (u64, u64) {
        let hub = self.hub.borrow();
        (hub.delivered, hub.dropped)
    }
}

/// One endpoint of a [`MemoryNet`].
pub struct MemoryEndpoint {
    hub: Rc<RefCell<Hub>>,
    addr: SocketAddr,
}

impl Drop for MemoryEndpoint {
    /// The endpoint disappears: datagrams in flight to it are lost, later ones are dropped, as
    /// for a closed UDP port.
    fn drop(&mut self) {
        if let Ok(mut hub) = self.hub.try_borrow_mut() {
            if let Some(q) = hub.queues.remove(&self.addr) {
                hub.dropped += q.len() as u64;
            }
        }
    }
}

impl Transport for MemoryEndpoint {
    fn send_to(&mut self, to: SocketAddr, bytes: &[u8]) -> Result<(), TransportError> {
        if bytes.len() > MAX_DATAGRAM {
            return Err(TransportError::TooLarge { len: bytes.len() });
        }
        let mut guard = self.hub.borrow_mut();
        let hub = &mut *guard;
        let now = hub.now_ms;
        if let Some(tap) = hub.tap.as_mut() {
            if tap.len() >= TAP_KEEP {
                tap.pop_front();
            }
            tap.push_back((self.addr, to, bytes.to_vec()));
        }
        if !hub.queues.contains_key(&to) {
            hub.bytes_to_nowhere += bytes.len() as u64;
        }
        if !hub.queues.contains_key(&to) || hub.cut(self.addr, now) || hub.cut(to, now) || hub.split(self.addr, to, now)
        {
            hub.dropped += 1;
            return Ok(());
        }
        let copies = if hub.rng.f64() < hub.faults.loss {
            0
        } else if hub.rng.f64() < hub.faults.duplicate {
            2
        } else {
            1
        };
        if copies == 0 {
            hub.dropped += 1;
        }
        for _ in 0..copies {
            let max_jitter = hub.faults.jitter_ms;
            let jitter = if max_jitter > 0 { hub.rng.u32(0..=max_jitter) } else { 0 };
            let at = now + hub.faults.latency_ms as u64 + jitter as u64;
            hub.seq += 1;
            let seq = hub.seq;
            let datagram = InFlight {
                from: self.addr,
                bytes: bytes.to_vec(),
            };
            if let Some(q) = hub.queues.get_mut(&to) {
                q.insert((at, seq), datagram);
            }
        }
        Ok(())
    }

    fn recv_from(&mut self, buf: &mut [u8]) -> Result<Option<(usize, SocketAddr)>, TransportError> {
        let mut guard = self.hub.borrow_mut();
        let hub = &mut *guard;
        let now = hub.now_ms;
        let cut = hub.cut(self.addr, now);
        let Some(queue) = hub.queues.get_mut(&self.addr) else {
            return Ok(None);
        };
        let Some((&key, _)) = queue.iter().next() else {
            return Ok(None);
        };
        if key.0 > now {
            return Ok(None);
        }
        let Some(d) = queue.remove(&key) else { return Ok(None) };
        if cut {
            hub.dropped += 1;
            return Ok(None);
        }
        hub.delivered += 1;
        let n = d.bytes.len().min(buf.len());
        buf[..n].copy_from_slice(&d.bytes[..n]);
        Ok(Some((n, d.from)))
    }

    fn local_addr(&self) -> SocketAddr {
        self.addr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drain(e: &mut MemoryEndpoint) -> Vec<Vec<u8>> {
        let mut out = Vec::new();
        let mut buf = [0u8; MAX_DATAGRAM];
        while let Some((n, _)) = e.recv_from(&mut buf).unwrap() {
            out.push(buf[..n].to_vec());
        }
        out
    }

    #[test]
    fn latency_holds_datagrams_until_due() {
        let net = MemoryNet::new(
            1,
            Faults {
                latency_ms: 20,
                ..Faults::default()
            },
        );
        let (mut a, mut b) = (net.endpoint(1), net.endpoint(2));
        a.send_to(b.local_addr(), b"hi").unwrap();
        net.set_time(19);
        assert!(drain(&mut b).is_empty());
        net.set_time(20);
        assert_eq!(drain(&mut b), vec![b"hi".to_vec()]);
    }

    #[test]
    fn loss_and_duplication_follow_the_seed() {
        let run = |seed| {
            let net = MemoryNet::new(
                seed,
                Faults {
                    loss: 0.3,
                    duplicate: 0.2,
                    jitter_ms: 5,
                    ..Faults::default()
                },
            );
            let (mut a, mut b) = (net.endpoint(1), net.endpoint(2));
            for i in 0..200u8 {
                a.send_to(b.local_addr(), &[i]).unwrap();
            }
            net.set_time(10);
            drain(&mut b)
        };
        let got = run(7);
        assert_eq!(got, run(7));
        assert!(got.len() > 100 && got.len() < 200, "{} delivered", got.len());
    }

    #[test]
    fn a_split_network_hears_only_its_own_half_until_it_heals() {
        let addr = |n: u8| SocketAddr::from(([127, 77, 0, n], 7000));
        let net = MemoryNet::new(
            1,
            Faults {
                splits: vec![Split {
                    side: vec![addr(1), addr(2)],
                    from_ms: 10,
                    until_ms: 50,
                }],
                ..Faults::default()
            },
        );
        let (mut a, mut b, mut c) = (net.endpoint(1), net.endpoint(2), net.endpoint(3));
        net.set_time(10);
        a.send_to(addr(2), b"same half").unwrap();
        a.send_to(addr(3), b"across").unwrap();
        c.send_to(addr(1), b"back across").unwrap();
        assert_eq!(drain(&mut b), vec![b"same half".to_vec()]);
        assert!(drain(&mut c).is_empty() && drain(&mut a).is_empty());
        net.set_time(50);
        a.send_to(addr(3), b"healed").unwrap();
        assert_eq!(drain(&mut c), vec![b"healed".to_vec()]);
    }

    #[test]
    fn a_partitioned_endpoint_hears_nothing() {
        let net = MemoryNet::new(
            1,
            Faults {
                partitions: vec![Partition {
                    addr: SocketAddr::from(([127, 77, 0, 2], 7000)),
                    from_ms: 0,
                    until_ms: 100,
                }],
                ..Faults::default()
            },
        );
        let (mut a, mut b) = (net.endpoint(1), net.endpoint(2));
        a.send_to(b.local_addr(), b"x").unwrap();
        assert!(drain(&mut b).is_empty());
        net.set_time(100);
        a.send_to(b.local_addr(), b"y").unwrap();
        assert_eq!(drain(&mut b), vec![b"y".to_vec()]);
        assert!(a.send_to(b.local_addr(), &[0u8; MAX_DATAGRAM + 1]).is_err());
    }
}
