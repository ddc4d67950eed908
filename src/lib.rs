//! lockrace: a deterministic lockstep peer-to-peer racing engine.
//!
//! Every peer runs the same fixed-step rapier physics on the same integer-quantized inputs and
//! so computes the same race, bit for bit. This crate holds the deterministic simulation core
//! ([`sim`]), the asset loader ([`assets`]), the lockstep protocol ([`net`]) and its byte movers
//! ([`transport`]), a running peer ([`peer`]), replays and forensics ([`record`]), what a player
//! runs ([`client`]), developer tools ([`tools`]), the thesis's client/server model kept for
//! comparison ([`baseline`]) and the command line ([`cli`]).
//! May import: nothing itself (it declares the modules).
//!
//! # A race in a few lines
//!
//! ```
//! use lockrace::assets::Assets;
//! use lockrace::sim::input::FrameInputs;
//! use lockrace::sim::{Driver, Sim};
//!
//! let assets = Assets::embedded()?;
//! let setup = assets.setup("circuit", &[("coupe", Driver::Bot), ("hatch", Driver::Bot)], 1)?;
//! let mut sim = Sim::new(&setup)?;
//! for _ in 0..120 {
//!     sim.step(&FrameInputs::neutral(2));
//! }
//! // Any peer with the same setup and inputs reaches the same hash.
//! let mut again = Sim::new(&setup)?;
//! for _ in 0..120 {
//!     again.step(&FrameInputs::neutral(2));
//! }
//! assert_eq!(sim.state_hash(), again.state_hash());
//!
//! // A snapshot restores the whole state; the race continues identically.
//! let restored = Sim::restore(&setup, &sim.snapshot())?;
//! assert_eq!(restored.state_hash(), sim.state_hash());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
// No unsafe code of our own; the one exception is iceoryx2's derive on the shared-memory frame
// (`transport::shm::ShmFrame`), allowed there alone.
#![deny(unsafe_code)]
// clippy.toml lists the deterministic core's forbidden methods and types; only `sim` denies them
// (the renderer, the tools and the app may use std's floats and clocks).
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]
#![warn(missing_docs)]

pub mod assets;
#[cfg(feature = "audio")]
pub mod audio;
pub mod baseline;
pub mod cli;
pub mod client;
#[doc(hidden)]
pub mod harness;
pub mod net;
pub mod peer;
pub mod record;
pub mod render;
pub mod sim;
pub mod tools;
pub mod transport;
