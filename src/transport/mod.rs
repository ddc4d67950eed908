//! Byte movers: the `Transport` trait that the lockstep session's packets travel over, and its
//! implementations (in-memory with seeded faults, UDP, shared memory). Never imports `sim` or
//! `net`.
//! May import: std::net, thiserror, fastrand, iceoryx2.

pub(crate) mod memory;
#[cfg(feature = "shm")]
#[cfg_attr(docsrs, doc(cfg(feature = "shm")))]
pub mod shm;
pub mod udp;

use std::net::SocketAddr;

use thiserror::Error;

/// The address of shared-memory endpoint `n`: `127.88.<n / 256>.<n % 256>:1`. It only names an
/// inbox (see `shm`); defined here so that code built without shared memory can name it.
pub fn shm_endpoint_addr(n: u16) -> SocketAddr {
    SocketAddr::from((std::net::Ipv4Addr::new(127, 88, (n >> 8) as u8, n as u8), 1))
}

/// The shared-memory endpoint an address names, if it is one.
pub fn shm_endpoint_of(addr: SocketAddr) -> Option<u16> {
    match addr {
        SocketAddr::V4(a) if a.port() == 1 && a.ip().octets()[..2] == [127, 88] => {
            let o = a.ip().octets();
            Some(u16::from_be_bytes([o[2], o[3]]))
        }
        _ => None,
    }
}

/// Largest datagram any transport carries (bytes): safe for UDP on any LAN without fragmentation.
pub const MAX_DATAGRAM: usize = 1200;

/// Why a transport operation failed.
#[derive(Debug, Error)]
pub enum TransportError {
    /// A datagram larger than [`MAX_DATAGRAM`].
    #[error("datagram of {len} bytes exceeds the {MAX_DATAGRAM}-byte limit")]
    TooLarge {
        /// Its length.
        len: usize,
    },
    /// The operating system refused.
    #[error("socket error: {0}")]
    Io(std::io::Error),
    /// An address this transport cannot reach (e.g. a UDP address given to shared memory).
    #[error("{0} is not an address of this transport")]
    Address(SocketAddr),
    /// Shared memory (iceoryx2) failed.
    #[error("shared memory: {0}")]
    Shm(String),
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<std::io::Error> for TransportError {
    fn from(e: std::io::Error) -> Self {
        TransportError::Io(e)
    }
}

/// Moves datagrams between addressed endpoints. Unreliable and unordered, like UDP.
pub trait Transport {
    /// Sends one datagram to `to`.
    fn send_to(&mut self, to: SocketAddr, bytes: &[u8]) -> Result<(), TransportError>;
    /// Receives one datagram if one is waiting: its length and sender. Never blocks.
    fn recv_from(&mut self, buf: &mut [u8]) -> Result<Option<(usize, SocketAddr)>, TransportError>;
    /// This endpoint's address, as peers see it.
    fn local_addr(&self) -> SocketAddr;
}

impl<T: Transport + ?Sized> Transport for Box<T> {
    fn send_to(&mut self, to: SocketAddr, bytes: &[u8]) -> Result<(), TransportError> {
        (**self).send_to(to, bytes)
    }
    fn recv_from(&mut self, buf: &mut [u8]) -> Result<Option<(usize, SocketAddr)>, TransportError> {
        (**self).recv_from(buf)
    }
    fn local_addr(&self) -> SocketAddr {
        (**self).local_addr()
    }
}
