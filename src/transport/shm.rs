//! Shared-memory transport on iceoryx2 publish/subscribe, for many game instances on one machine.
//!
//! Every endpoint owns one inbox service, `lockrace/<run>/inbox/<n>`, and subscribes to it; to
//! send to endpoint `m` it publishes into `m`'s inbox (the publisher is opened on first use and
//! kept). A datagram travels as one fixed-size `#[repr(C)]` [`ShmFrame`] written directly into
//! the shared segment (zero-copy: iceoryx2 hands the receiver the same memory). Frames hold up
//! to [`MAX_DATAGRAM`] bytes, the limit of every transport; larger messages
//! (snapshots) are already split into chunks by the session. Semantics match UDP: an inbox that
//! overflows drops its oldest frames, a send to an endpoint that does not exist (yet, or any
//! more) is lost, and nothing is retransmitted.
//!
//! Endpoints are addressed like the other transports, by a `SocketAddr`: endpoint `n` of a run
//! is `127.88.<n / 256>.<n % 256>:1` (never a real address: it only names an inbox). The run id
//! in every service name keeps parallel runs apart; resources that a crashed run left behind
//! (dead iceoryx2 nodes) are removed when the next endpoint opens.
//!
//! May import: iceoryx2, std::net, transport. Never sim or net.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeState;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use super::{Transport, TransportError, MAX_DATAGRAM};

/// Most endpoints that may publish into one inbox (a host's inbox hears every peer).
#[doc(hidden)]
pub const MAX_ENDPOINTS: usize = 64;
/// Frames an inbox holds before the oldest is dropped (about 4 ticks of a 16-peer host).
#[doc(hidden)]
pub const INBOX_FRAMES: usize = 256;
/// How long an endpoint that could not be opened is left alone before the next try.
const RETRY_OPEN: Duration = Duration::from_millis(100);

/// One datagram in shared memory: who sent it, how long it is, and its bytes.
// The derive writes the `unsafe impl ZeroCopySend` that lets iceoryx2 place the type in shared
// memory; it checks `#[repr(C)]`, and every field is plain data without pointers, as required.
#[allow(unsafe_code)]
#[derive(Debug, ZeroCopySend)]
#[type_name("lockrace.ShmFrame.v1")]
#[repr(C)]
pub struct ShmFrame {
    /// Sender's endpoint number.
    pub from: u16,
    /// Valid bytes in `data`.
    pub len: u16,
    /// The datagram, `len` bytes of it meaningful.
    pub data: [u8; MAX_DATAGRAM],
}

impl Default for ShmFrame {
    fn default() -> Self {
        ShmFrame {
            from: 0,
            len: 0,
            data: [0; MAX_DATAGRAM],
        }
    }
}

#[doc(hidden)]
pub use super::{shm_endpoint_addr as endpoint_addr, shm_endpoint_of as endpoint_of};

fn shm_error(what: &str, e: impl std::fmt::Debug) -> TransportError {
    TransportError::Shm(format!("{what}: {e:?}"))
}

/// A run id usable in service names: 1 to 64 characters of `[A-Za-z0-9_-]`.
#[doc(hidden)]
pub fn valid_run_id(run: &str) -> bool {
    (1..=64).contains(&run.len()) && run.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_')
}

type Service = ipc::Service;

struct Outbox {
    publisher: Option<Publisher<Service, ShmFrame, ()>>,
    last_try: Option<Instant>,
}

/// One endpoint of a shared-memory run.
pub struct ShmTransport {
    node: iceoryx2::node::Node<Service>,
    run: String,
    me: u16,
    inbox: Subscriber<Service, ShmFrame, ()>,
    // Kept so the inbox service lives as long as this endpoint.
    _inbox_service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, ShmFrame, ()>,
    outboxes: BTreeMap<u16, Outbox>,
    stale_cleaned: usize,
    malformed: u64,
}

fn service_name(run: &str, n: u16) -> Result<ServiceName, TransportError> {
    ServiceName::new(&format!("lockrace/{run}/inbox/{n}")).map_err(|e| shm_error("service name", e))
}

impl ShmTransport {
    /// Opens endpoint `me` of run `run`, first removing what dead processes left behind.
    pub fn open(run: &str, me: u16) -> Result<ShmTransport, TransportError> {
        if !valid_run_id(run) {
            return Err(TransportError::Shm(format!(
                "run id `{run}` must be 1-64 characters of letters, digits, '-' and '_'"
            )));
        }
        // iceoryx2 reports recoverable failures (a peer not there yet) on stderr; they are
        // normal here and surface as loss.
        set_log_level(LogLevel::Fatal);
        let stale_cleaned = Self::remove_stale();
        let node = NodeBuilder::new()
            // Our own loop decides what Ctrl-C does; iceoryx2 must not swallow it.
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<Service>()
            .map_err(|e| shm_error("cannot create the iceoryx2 node", e))?;
        let service = Self::inbox_builder(&node, run, me)?
            .open_or_create()
            .map_err(|e| shm_error("cannot create this endpoint's inbox", e))?;
        let inbox = service
            .subscriber_builder()
            .buffer_size(INBOX_FRAMES)
            .create()
            .map_err(|e| shm_error("cannot subscribe to this endpoint's inbox", e))?;
        Ok(ShmTransport {
            node,
            run: run.to_string(),
            me,
            inbox,
            _inbox_service: service,
            outboxes: BTreeMap::new(),
            stale_cleaned,
            malformed: 0,
        })
    }

    fn inbox_builder(
        node: &iceoryx2::node::Node<Service>,
        run: &str,
        n: u16,
    ) -> Result<iceoryx2::service::builder::publish_subscribe::Builder<ShmFrame, (), Service>, TransportError> {
        Ok(node
            .service_builder(&service_name(run, n)?)
            .publish_subscribe::<ShmFrame>()
            .max_publishers(MAX_ENDPOINTS)
            .max_subscribers(2)
            .max_nodes(MAX_ENDPOINTS + 2)
            .subscriber_max_buffer_size(INBOX_FRAMES)
            .history_size(0)
            .enable_safe_overflow(true))
    }

    /// Removes the resources of iceoryx2 nodes whose process died; returns how many.
    fn remove_stale() -> usize {
        let mut dead = Vec::new();
        let _ = iceoryx2::node::Node::<Service>::list(Config::global_config(), |state| {
            if let NodeState::Dead(view) = state {
                dead.push(view);
            }
            CallbackProgression::Continue
        });
        dead.into_iter()
            .filter(|view| view.clone().try_remove_stale_resources().is_ok())
            .count()
    }

    /// Whether the inbox of endpoint `n` of run `run` exists (someone holds it, or a dead
    /// process left it behind). Does not clean anything.
    #[doc(hidden)]
    pub fn inbox_exists(run: &str, n: u16) -> Result<bool, TransportError> {
        use iceoryx2::service::Service as _;
        Service::does_exist(
            &service_name(run, n)?,
            Config::global_config(),
            MessagingPattern::PublishSubscribe,
        )
        .map_err(|e| shm_error("cannot look up the service", e))
    }

    /// Dead nodes (of any earlier run) this endpoint removed when it opened.
    #[doc(hidden)]
    pub fn stale_cleaned(&self) -> usize {
        self.stale_cleaned
    }

    /// Frames received that were not well-formed (length out of range), dropped.
    #[doc(hidden)]
    pub fn malformed(&self) -> u64 {
        self.malformed
    }

    /// This endpoint's number.
    pub fn endpoint(&self) -> u16 {
        self.me
    }

    fn publisher_to(&mut self, to: u16) -> Option<&Publisher<Service, ShmFrame, ()>> {
        let now = Instant::now();
        let outbox = self.outboxes.entry(to).or_insert(Outbox {
            publisher: None,
            last_try: None,
        });
        if outbox.publisher.is_none() && outbox.last_try.is_none_or(|t| now.duration_since(t) >= RETRY_OPEN) {
            outbox.last_try = Some(now);
            // `open`, not `open_or_create`: a send to an endpoint that does not exist is loss
            // and must not leave a service behind.
            outbox.publisher = Self::inbox_builder(&self.node, &self.run, to)
                .ok()
                .and_then(|b| b.open().ok())
                .and_then(|s| s.publisher_builder().max_loaned_samples(1).create().ok());
        }
        outbox.publisher.as_ref()
    }
}

impl Transport for ShmTransport {
    fn send_to(&mut self, to: SocketAddr, bytes: &[u8]) -> Result<(), TransportError> {
        if bytes.len() > MAX_DATAGRAM {
            return Err(TransportError::TooLarge { len: bytes.len() });
        }
        let Some(dest) = endpoint_of(to) else {
            return Err(TransportError::Address(to));
        };
        let from = self.me;
        let Some(publisher) = self.publisher_to(dest) else {
            return Ok(()); // nobody there: lost, as a datagram to a closed port
        };
        let mut sample = publisher.loan().map_err(|e| shm_error("cannot loan a frame", e))?;
        let frame = sample.payload_mut();
        frame.from = from;
        frame.len = bytes.len() as u16;
        frame.data[..bytes.len()].copy_from_slice(bytes);
        if sample.send().is_err() {
            // The receiver went away: forget the publisher and reopen later.
            self.outboxes.remove(&dest);
        }
        Ok(())
    }

    fn recv_from(&mut self, buf: &mut [u8]) -> Result<Option<(usize, SocketAddr)>, TransportError> {
        loop {
            let Some(sample) = self
                .inbox
                .receive()
                .map_err(|e| shm_error("cannot read the inbox", e))?
            else {
                return Ok(None);
            };
            let frame = sample.payload();
            let len = frame.len as usize;
            if len > MAX_DATAGRAM || len > buf.len() {
                self.malformed += 1;
                continue;
            }
            buf[..len].copy_from_slice(&frame.data[..len]);
            return Ok(Some((len, endpoint_addr(frame.from))));
        }
    }

    fn local_addr(&self) -> SocketAddr {
        endpoint_addr(self.me)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_round_trip_and_foreign_ones_are_refused() {
        for n in [0u16, 1, 255, 256, 4097, u16::MAX] {
            assert_eq!(endpoint_of(endpoint_addr(n)), Some(n));
        }
        assert_eq!(endpoint_of("127.0.0.1:1".parse().unwrap()), None);
        assert_eq!(endpoint_of("127.88.0.1:2".parse().unwrap()), None);
        assert!(valid_run_id("run-42_a"));
        assert!(!valid_run_id("a/b") && !valid_run_id("") && !valid_run_id(&"x".repeat(65)));
    }

    #[test]
    fn two_endpoints_exchange_datagrams_and_foreign_addresses_are_errors() {
        let run = format!("unit-{}", std::process::id());
        let mut a = ShmTransport::open(&run, 1).unwrap();
        let mut b = ShmTransport::open(&run, 2).unwrap();
        a.send_to(b.local_addr(), b"hello").unwrap();
        a.send_to(b.local_addr(), &[7u8; MAX_DATAGRAM]).unwrap();
        let mut buf = [0u8; MAX_DATAGRAM];
        assert_eq!(b.recv_from(&mut buf).unwrap(), Some((5, a.local_addr())));
        assert_eq!(&buf[..5], b"hello");
        assert_eq!(b.recv_from(&mut buf).unwrap(), Some((MAX_DATAGRAM, a.local_addr())));
        assert_eq!(b.recv_from(&mut buf).unwrap(), None);
        assert!(matches!(
            a.send_to("127.0.0.1:9".parse().unwrap(), b"x"),
            Err(TransportError::Address(_))
        ));
        assert!(matches!(
            a.send_to(b.local_addr(), &[0; MAX_DATAGRAM + 1]),
            Err(TransportError::TooLarge { .. })
        ));
        // Nobody at endpoint 9: lost, not an error.
        a.send_to(endpoint_addr(9), b"x").unwrap();
    }
}
