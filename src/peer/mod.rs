//! A running lockstep peer: the [`node::Node`] that owns a `Sim`, a `Session` and a
//! `Transport`; the input sources and scripts that drive it; the LAN and shared-memory processes
//! (`lockrace host / join / demo / local`); LAN discovery's sockets; and the headless `sim` loop.
//! The layer that reads the wall clock and does I/O for a peer.
//! May import: sim, net, transport, record, assets.

// Internals: public for the binary, the tools and the tests, not API (hidden from the docs).
pub(crate) mod discovery;
pub mod driver;
pub mod error;
pub(crate) mod headless;
pub(crate) mod input_script;
pub mod lan;
pub mod node;
pub mod plan;
pub(crate) mod predict;
