//! Byte movers: the `Transport` trait that the lockstep session's packets travel over, and its
//! implementations (in-memory with seeded faults, UDP). Never imports `sim` or `net`.
//! May import: std::net, thiserror, fastrand.

pub mod memory;
pub mod udp;

use std::net::SocketAddr;

use thiserror::Error;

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
    Io(#[from] std::io::Error),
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
