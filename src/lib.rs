//! lockrace: a deterministic lockstep peer-to-peer racing engine.
//!
//! Every peer runs the same fixed-step rapier physics on the same integer-quantized inputs and
//! so computes the same race, bit for bit. This crate holds the deterministic simulation core
//! ([`sim`]), the asset loader ([`assets`]), the lockstep protocol ([`net`]) and its byte movers
//! ([`transport`]), a running peer ([`peer`]), replays and forensics ([`record`]), what a player
//! runs ([`client`]), developer tools ([`tools`]), the thesis's client/server model kept for
//! comparison (`baseline`) and the command line (`cli`).
//! May import: nothing itself (it declares the modules and re-exports the curated API).
//!
//! # The API
//!
//! What a game needs to embed the engine is re-exported here, at the crate root:
//!
//! - assets and setups: [`Assets`] (embedded or a directory, validated, fingerprinted) builds a
//!   [`RaceSetup`] from track and car names;
//! - the simulation: [`Sim`] steps a setup on [`FrameInputs`] (one [`PlayerInput`] per slot,
//!   integer-quantized), hashes and snapshots it; [`RaceView`] is what a picture, a HUD or the
//!   sound reads of one tick;
//! - the lockstep peer: [`Session`] (the sans-I/O protocol) and [`Node`] (a session, a sim and
//!   a [`Transport`]: UDP, shared memory or in-memory); [`run_host`] and [`run_join`] are ready
//!   headless peers configured by [`HostConfig`] and [`JoinConfig`];
//! - replays: [`verify_replay`] re-simulates one and checks every recorded hash;
//! - behind features: the offscreen renderer and the window (`render`), the sound (`audio`),
//!   the shared-memory transport (`shm`, on by default).
//!
//! The examples (`examples/`: `host`, `join`, `spectate`, `local_shm`, `verify_replay`) use this
//! surface only; `docs/embedding.md` is the guide. The command line's flags, the benchmarks,
//! the test harnesses, the client/server baseline and the modules' insides (the sim's physics,
//! bots, hashing and snapshots; the codecs; the recorder's forensics) are public for the binary
//! and the tests, and hidden from these docs.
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
#![deny(missing_docs)]
// docs.rs builds with every feature and `--cfg docsrs`: each gated item says which feature.
#![cfg_attr(docsrs, feature(doc_cfg))]

pub mod assets;
#[cfg(feature = "audio")]
#[cfg_attr(docsrs, doc(cfg(feature = "audio")))]
pub mod audio;
#[doc(hidden)]
pub mod baseline;
#[doc(hidden)]
pub mod cli;
pub mod client;
#[doc(hidden)]
pub mod harness;
pub mod net;
pub mod peer;
pub mod record;
pub mod render;
pub mod sim;
#[doc(hidden)]
pub mod tools;
pub mod transport;

pub use assets::{AssetError, Assets};
#[cfg(feature = "audio")]
pub use audio::{Listener, MixFrame, Mixer, SoundScene, Volumes};
pub use net::session::{Session, SessionConfig};
pub use peer::lan::{run_host, run_join, HostConfig, JoinConfig, LanError, LanSummary, Link};
pub use peer::node::{InputSource, Node, PeerResult};
pub use record::replay::{verify as verify_replay, ReplayError, VerifyReport};
pub use sim::input::{FrameInputs, PlayerInput};
pub use sim::time::{Tick, DT, TICK_HZ};
pub use sim::view::RaceView;
pub use sim::{Driver, RaceSetup, SetupError, Sim};
pub use transport::{Transport, TransportError};
