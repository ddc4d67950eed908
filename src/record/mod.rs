//! Recorded races: the replay format, its recorder and verifier, playback, ghosts, and desync forensics (the
//! field-by-field comparison of two states). Never imports `peer`: a replay is verified from
//! the sim and the assets alone.
//! May import: sim, assets, net::messages.

pub mod forensics;
pub mod ghost;
pub mod player;
pub mod replay;
