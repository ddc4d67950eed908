//! UDP transport over `std::net::UdpSocket`, non-blocking.
//! May import: std::net, transport.

use std::io::ErrorKind;
use std::net::{SocketAddr, UdpSocket};

use super::{Transport, TransportError, MAX_DATAGRAM};

/// A non-blocking UDP socket.
pub struct UdpTransport {
    socket: UdpSocket,
    local: SocketAddr,
}

impl UdpTransport {
    /// Binds to `addr` (port 0 picks a free port).
    pub fn bind(addr: SocketAddr) -> Result<UdpTransport, TransportError> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        let local = socket.local_addr()?;
        Ok(UdpTransport { socket, local })
    }
}

impl Transport for UdpTransport {
    fn send_to(&mut self, to: SocketAddr, bytes: &[u8]) -> Result<(), TransportError> {
        if bytes.len() > MAX_DATAGRAM {
            return Err(TransportError::TooLarge { len: bytes.len() });
        }
        match self.socket.send_to(bytes, to) {
            Ok(_) => Ok(()),
            // A full send buffer is loss, which the protocol tolerates.
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(()),
            Err(e) => Err(e.into()),
        }
    }

    fn recv_from(&mut self, buf: &mut [u8]) -> Result<Option<(usize, SocketAddr)>, TransportError> {
        match self.socket.recv_from(buf) {
            Ok((n, from)) => Ok(Some((n, from))),
            Err(e) if e.kind() == ErrorKind::WouldBlock => Ok(None),
            // ICMP port-unreachable from a peer that left shows up as a reset: not fatal.
            Err(e) if e.kind() == ErrorKind::ConnectionReset => Ok(None),
            Err(e) => Err(e.into()),
        }
    }

    fn local_addr(&self) -> SocketAddr {
        self.local
    }
}
