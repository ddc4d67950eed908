//! lockrace: a deterministic lockstep peer-to-peer racing engine.
//!
//! Every peer runs the same fixed-step rapier physics on the same integer-quantized inputs and
//! so computes the same race, bit for bit. This crate holds the deterministic simulation core
//! ([`sim`]), the asset loader ([`assets`]), the lockstep protocol ([`net`]) and its byte movers
//! ([`transport`]), a running peer ([`peer`]), replays ([`record`]), the renderer ([`render`])
//! and the sound (`audio`); what a player runs (the game thread, the window and its screens),
//! the developer tools, the thesis's client/server model kept for comparison and the command
//! line are the binary's, and crate-private or hidden.
//! May import: nothing itself (it declares the modules).
//!
//! # The API
//!
//! What a game needs to embed the engine, by module (`docs/public-api.txt` lists every item):
//!
//! - [`assets`]: [`Assets`](assets::Assets) (embedded or a directory, validated,
//!   fingerprinted) builds a [`RaceSetup`](sim::RaceSetup) from track and car names;
//! - [`sim`]: [`Sim`](sim::Sim) steps a setup on [`FrameInputs`](sim::input::FrameInputs)
//!   (one [`PlayerInput`](sim::input::PlayerInput) per slot, integer-quantized), hashes and
//!   snapshots it; [`RaceView`](sim::view::RaceView) is what a picture, a HUD or the sound
//!   reads of one tick;
//! - [`net::session`]: [`Session`](net::session::Session), the sans-I/O lockstep protocol;
//! - [`peer`]: [`Node`](peer::node::Node) (a session, a sim and a
//!   [`Transport`](transport::Transport): UDP or shared memory), the
//!   [`Driver`](peer::driver::Driver) that runs a peer's races around it, and ready headless
//!   peers, [`run_host`](peer::lan::run_host) and [`run_join`](peer::lan::run_join);
//! - [`record::replay`]: [`Recorder`](record::replay::Recorder) writes a replay and
//!   [`verify`](record::replay::verify) re-simulates one and checks every recorded hash;
//! - behind features: the renderer, offscreen or into a window (`render`), the sound (`audio`),
//!   the shared-memory transport (`shm`, on by default).
//!
//! The examples (`examples/`) use this surface only; `docs/embedding.md` is the guide. What
//! the modules are built from (the physics and vehicle model, bots, hashing, snapshots, the wire
//! codecs, channel security, the road builder, the render pipelines, the window, the sound's
//! synthesis, the in-memory test network) is crate-private; the binary, the tests, the fuzz
//! targets and the benchmarks reach it through the hidden `internals` module, at the same path
//! under it (`lockrace::internals::sim::vehicle`).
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
pub(crate) mod client;
#[doc(hidden)]
pub mod harness;
#[doc(hidden)]
pub mod internals;
pub mod net;
pub mod peer;
pub mod record;
pub mod render;
pub mod sim;
#[doc(hidden)]
pub mod tools;
pub mod transport;
