//! Simulation time: the fixed tick. Owns `Tick`, `TICK_HZ` and `DT`.
//!
//! Wall time never enters the simulation; a tick is the only clock `sim` knows.
//! May import: serde.

use serde::{Deserialize, Serialize};

/// Simulation ticks per second.
pub const TICK_HZ: u32 = 60;

/// Length of one tick in seconds.
pub const DT: f32 = 1.0 / TICK_HZ as f32;

/// Length of one tick in milliseconds (the lockstep clock's unit).
pub const TICK_MS: f64 = 1000.0 / TICK_HZ as f64;

/// Seconds of race time in `ticks` ticks (for reports and rates; never fed back to a sim).
pub fn ticks_to_seconds(ticks: u32) -> f64 {
    f64::from(ticks) / f64::from(TICK_HZ)
}

/// A simulation tick number, counted from the race start (tick 0 is the initial state).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct Tick(pub u32);

impl Tick {
    /// The tick after this one.
    pub fn next(self) -> Tick {
        Tick(self.0.wrapping_add(1))
    }

    /// Seconds since tick 0, for display only.
    pub fn seconds(self) -> f32 {
        self.0 as f32 * DT
    }
}

impl std::fmt::Display for Tick {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}
