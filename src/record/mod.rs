//! Recorded races: the replay format, its recorder and verifier, playback, ghosts, and desync forensics (the
//! field-by-field comparison of two states). Never imports `peer`: a replay is verified from
//! the sim and the assets alone.
//! May import: sim, assets, net::messages.

// Internals: public for the binary, the tools and the tests, not API (hidden from the docs).
pub(crate) mod forensics;
pub(crate) mod ghost;
pub(crate) mod player;
pub mod replay;
