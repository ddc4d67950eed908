//! One conformance suite for every transport (memory, UDP, shared memory): what the lockstep
//! session relies on. Datagrams arrive whole and unaltered with the right sender, or not at all;
//! the size limit is enforced; receiving never blocks; sending to an endpoint that does not
//! exist is loss, not an error; an endpoint that appears later, or disappears and comes back,
//! is reached from then on; a burst is delivered without corruption or invention; and where a
//! transport promises order between two endpoints (memory without jitter, shared memory), the
//! order holds.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use lockrace::internals::transport::memory::{Faults, MemoryNet};
use lockrace::transport::udp::UdpTransport;
use lockrace::transport::{Transport, TransportError, MAX_DATAGRAM};

/// How a transport makes endpoints for the suite.
trait Fixture {
    /// A new endpoint with identity `n` (the same `n` again: the same address).
    fn endpoint(&mut self, n: u16) -> Box<dyn Transport>;
    /// Lets time pass so that what was sent can arrive.
    fn settle(&mut self);
    /// Whether datagrams between two endpoints keep their order.
    fn fifo(&self) -> bool;
}

struct Memory {
    net: MemoryNet,
    now: u64,
}

impl Fixture for Memory {
    fn endpoint(&mut self, n: u16) -> Box<dyn Transport> {
        Box::new(self.net.endpoint(n as u8))
    }
    fn settle(&mut self) {
        self.now += 10;
        self.net.set_time(self.now);
    }
    fn fifo(&self) -> bool {
        true
    }
}

/// UDP on loopback. Endpoint `n` keeps the port it first got, so it can come back on it.
struct Udp {
    ports: std::collections::BTreeMap<u16, u16>,
}

impl Fixture for Udp {
    fn endpoint(&mut self, n: u16) -> Box<dyn Transport> {
        let port = self.ports.get(&n).copied().unwrap_or(0);
        let t = UdpTransport::bind(SocketAddr::from(([127, 0, 0, 1], port))).expect("bind loopback");
        self.ports.insert(n, t.local_addr().port());
        Box::new(t)
    }
    fn settle(&mut self) {
        std::thread::sleep(Duration::from_millis(20));
    }
    fn fifo(&self) -> bool {
        false // not promised by UDP, though loopback usually keeps it
    }
}

#[cfg(feature = "shm")]
struct Shm {
    run: String,
}

#[cfg(feature = "shm")]
impl Fixture for Shm {
    fn endpoint(&mut self, n: u16) -> Box<dyn Transport> {
        Box::new(lockrace::transport::shm::ShmTransport::open(&self.run, n).expect("shm endpoint"))
    }
    fn settle(&mut self) {
        std::thread::sleep(Duration::from_millis(2));
    }
    fn fifo(&self) -> bool {
        true
    }
}

/// Everything waiting at `t`, bounded.
fn drain(t: &mut dyn Transport) -> Vec<(Vec<u8>, SocketAddr)> {
    let mut out = Vec::new();
    let mut buf = [0u8; MAX_DATAGRAM];
    let deadline = Instant::now() + Duration::from_secs(2);
    while out.len() < 10_000 && Instant::now() < deadline {
        match t.recv_from(&mut buf).expect("recv") {
            Some((n, from)) => out.push((buf[..n].to_vec(), from)),
            None => break,
        }
    }
    out
}

fn payload(i: usize, len: usize) -> Vec<u8> {
    (0..len).map(|k| (i * 31 + k * 7) as u8).collect()
}

fn conformance(f: &mut dyn Fixture, name: &str) {
    let mut a = f.endpoint(1);
    let mut b = f.endpoint(2);
    // Nothing waiting: recv returns at once.
    let start = Instant::now();
    assert!(drain(b.as_mut()).is_empty(), "{name}: spurious datagram");
    assert!(start.elapsed() < Duration::from_millis(500), "{name}: recv blocked");

    // Every size up to the limit arrives whole, with the sender's address.
    let sizes = [0usize, 1, 7, 100, 999, MAX_DATAGRAM - 1, MAX_DATAGRAM];
    for (i, &len) in sizes.iter().enumerate() {
        a.send_to(b.local_addr(), &payload(i, len)).expect("send");
    }
    f.settle();
    let got = drain(b.as_mut());
    assert_eq!(got.len(), sizes.len(), "{name}: lost datagrams on a clean link");
    for (i, &len) in sizes.iter().enumerate() {
        assert!(
            got.iter()
                .any(|(bytes, from)| *bytes == payload(i, len) && *from == a.local_addr()),
            "{name}: datagram {i} of {len} bytes missing or altered"
        );
    }
    if f.fifo() {
        let lens: Vec<usize> = got.iter().map(|(b, _)| b.len()).collect();
        assert_eq!(lens, sizes, "{name}: order not kept");
    }

    // Over the limit: a clear error, nothing sent.
    match a.send_to(b.local_addr(), &vec![0; MAX_DATAGRAM + 1]) {
        Err(TransportError::TooLarge { len }) => assert_eq!(len, MAX_DATAGRAM + 1),
        other => panic!("{name}: oversized datagram gave {other:?}"),
    }
    f.settle();
    assert!(drain(b.as_mut()).is_empty(), "{name}: oversized datagram delivered");

    // A burst: no corruption, no invention, (on these clean links) nearly everything.
    for i in 0..200 {
        a.send_to(b.local_addr(), &payload(i, 64)).expect("send");
    }
    f.settle();
    let got = drain(b.as_mut());
    assert!(
        got.len() >= 180 && got.len() <= 200,
        "{name}: {} of 200 in a burst",
        got.len()
    );
    for (bytes, _) in &got {
        assert!(
            (0..200).any(|i| *bytes == payload(i, 64)),
            "{name}: a datagram nobody sent"
        );
    }

    // An endpoint that does not exist yet: loss, not an error; once it exists it is reached.
    let c_addr = {
        let c = f.endpoint(3);
        c.local_addr()
    }; // endpoint 3 existed once to learn its address, and is gone again
    a.send_to(c_addr, b"into the void")
        .expect("sending to a missing endpoint is loss");
    f.settle();
    let mut c = f.endpoint(3);
    assert_eq!(c.local_addr(), c_addr);
    f.settle();
    let stale = drain(c.as_mut());
    assert!(
        stale.is_empty(),
        "{name}: a datagram sent while the endpoint was gone arrived later"
    );
    // The sender may cache that the peer was missing; within a short while sends reach it.
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut reached = false;
    while !reached && Instant::now() < deadline {
        a.send_to(c_addr, b"hello").expect("send");
        f.settle();
        reached = drain(c.as_mut()).iter().any(|(b, _)| b == b"hello");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(reached, "{name}: an endpoint that appeared later was not reached");

    // It disappears: sends are still fine; it comes back: reached again.
    drop(c);
    a.send_to(c_addr, b"gone").expect("send to a vanished endpoint");
    f.settle();
    let mut c = f.endpoint(3);
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut reached = false;
    while !reached && Instant::now() < deadline {
        a.send_to(c_addr, b"back").expect("send");
        f.settle();
        let got = drain(c.as_mut());
        assert!(
            !got.iter().any(|(b, _)| b == b"gone"),
            "{name}: stale datagram after return"
        );
        reached = got.iter().any(|(b, _)| b == b"back");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(reached, "{name}: an endpoint that came back was not reached");

    // Replies go back to the address the datagram came from.
    b.send_to(a.local_addr(), b"reply").expect("send");
    f.settle();
    let got = drain(a.as_mut());
    assert!(
        got.iter()
            .any(|(bytes, from)| bytes == b"reply" && *from == b.local_addr()),
        "{name}: reply"
    );
}

#[test]
fn memory_transport_conforms() {
    conformance(
        &mut Memory {
            net: MemoryNet::new(1, Faults::default()),
            now: 0,
        },
        "memory",
    );
}

#[test]
fn udp_transport_conforms() {
    conformance(
        &mut Udp {
            ports: Default::default(),
        },
        "udp",
    );
}

#[cfg(feature = "shm")]
#[test]
fn shm_transport_conforms() {
    conformance(
        &mut Shm {
            run: format!("conformance-{}", std::process::id()),
        },
        "shm",
    );
}

#[test]
fn a_lossy_memory_link_loses_but_never_alters() {
    let net = MemoryNet::new(
        9,
        Faults {
            loss: 0.3,
            duplicate: 0.1,
            jitter_ms: 5,
            ..Faults::default()
        },
    );
    let mut a = net.endpoint(1);
    let mut b = net.endpoint(2);
    for i in 0..500 {
        a.send_to(b.local_addr(), &payload(i, 32)).unwrap();
    }
    net.set_time(100);
    let got = drain(&mut b);
    assert!(got.len() > 250 && got.len() < 500, "{}", got.len());
    assert!(got.iter().all(|(bytes, _)| (0..500).any(|i| *bytes == payload(i, 32))));
}
