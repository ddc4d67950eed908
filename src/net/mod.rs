//! The lockstep protocol, sans-I/O: packets and their codec (`messages`), and the `Session`
//! state machine (`session`) that is fed the time and the packets received and returns packets
//! to send and ordered requests for the app. Imports sim's public types and transport's limits;
//! never reads a clock or a socket.
//! May import: sim (input, hash types), transport (constants), serde, postcard, bitstream-io, lz4_flex, thiserror, tracing (events only), hmac, sha2.

// The codecs' and admission's insides: public for the fuzz targets and the tests, not API.
pub(crate) mod admission;
pub(crate) mod discovery;
pub(crate) mod frame_code;
pub(crate) mod messages;
pub(crate) mod secure;
pub mod session;
