//! [`SetupDesc`]: a race described by names (track, laps, each slot's car and driver, the
//! start), what a host sends, a replay keeps and every peer builds the same `RaceSetup` from
//! with its own assets (`Assets::setup_of`); and [`MAX_SLOTS`], the most cars a race has.
//! May import: serde, sim::{capped, race_control}.

use serde::{Deserialize, Serialize};

use crate::sim::capped::at_most;
use crate::sim::race_control::StartRules;

/// Most player slots of a race (what one lockstep frame carries).
pub const MAX_SLOTS: usize = 16;

/// What race to build: every peer builds the same `RaceSetup` from it and its own assets.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SetupDesc {
    /// Track name.
    pub track: String,
    /// Laps.
    pub laps: u8,
    /// Per slot: car name and whether a bot drives it.
    #[serde(deserialize_with = "at_most::<_, _, MAX_SLOTS>")]
    pub cars: Vec<(String, bool)>,
    /// How the race starts (countdown and jump-start penalty; bounded by `Sim::new`).
    pub start: StartRules,
}
