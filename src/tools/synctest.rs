//! `lockrace synctest`: runs a race and at every tick (1) restores the snapshot of R ticks ago
//! and re-simulates those R ticks, and (2) steps a second, independent simulation fed the same
//! inputs; both must match the main run's hash. On the first mismatch it stops and names the
//! tick, the subsystem and the field that differ.
//! May import: sim, assets, record::forensics, peer::node, thiserror.

use std::collections::VecDeque;

use serde::Serialize;

use crate::assets::{AssetError, Assets};
use crate::peer::node::InputSource;
use crate::record::forensics::{compare, DesyncReport};
use crate::sim::input::FrameInputs;
use crate::sim::snapshot::SnapshotError;
use crate::sim::{Driver, SetupError, Sim};

/// Why a sync test could not run (a mismatch is not an error: it is the report's finding).
#[derive(Debug, thiserror::Error)]
pub enum SyncTestError {
    /// The track or a car is not in the asset set.
    #[error(transparent)]
    Assets(#[from] AssetError),
    /// The race cannot be built as a sim.
    #[error(transparent)]
    Setup(#[from] SetupError),
    /// A snapshot taken during the run does not restore (a determinism bug in itself).
    #[error("a snapshot of this run does not restore: {0}")]
    Restore(SnapshotError),
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<SnapshotError> for SyncTestError {
    fn from(e: SnapshotError) -> Self {
        SyncTestError::Restore(e)
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct SyncTestConfig {
    /// Track.
    pub track: String,
    /// Cars (slot 0 follows a seeded input pattern, the rest are bots).
    pub cars: u8,
    /// Ticks to run.
    pub ticks: u32,
    /// Rollback distance (ticks).
    pub rollback: u32,
}

/// The outcome.
#[derive(Clone, Debug, Serialize)]
pub struct SyncTestReport {
    /// Ticks simulated by the main run.
    pub ticks: u32,
    /// Rollback-and-resimulate checks done.
    pub rollbacks: u32,
    /// Final hash of the main run.
    pub final_hash: String,
    /// The first mismatch: which check failed and what differs.
    pub mismatch: Option<SyncMismatch>,
}

/// A failed check.
#[derive(Clone, Debug, Serialize)]
pub struct SyncMismatch {
    /// `rollback` (restore + re-simulate) or `independent` (second simulation).
    pub check: &'static str,
    /// Where the states differ.
    pub report: DesyncReport,
}

/// Runs the sync test.
pub fn run(config: &SyncTestConfig, assets: &Assets) -> Result<SyncTestReport, SyncTestError> {
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..config.cars)
        .map(|i| (names[i as usize % 2], if i == 0 { Driver::Human } else { Driver::Bot }))
        .collect();
    let setup = assets.setup(&config.track, &slots, assets.laps_on(&config.track, 3))?;
    let mut main = Sim::new(&setup)?;
    let mut twin = Sim::new(&setup)?;
    let pattern = InputSource::Pattern(7);
    let rollback = config.rollback.max(1);
    // (tick the snapshot is of, snapshot) and the frames stepped since.
    let mut snapshots: VecDeque<(u32, Vec<u8>)> = VecDeque::new();
    let mut frames: VecDeque<FrameInputs> = VecDeque::new();
    let mut rollbacks = 0;
    for _ in 0..config.ticks {
        snapshots.push_back((main.tick().0, main.snapshot()));
        let mut frame = FrameInputs::neutral(config.cars);
        frame.inputs[0] = pattern.input(0, main.tick().0);
        frames.push_back(frame.clone());
        main.step(&frame);
        twin.step(&frame);
        if main.state_hash() != twin.state_hash() {
            return Ok(mismatch("independent", &main, &twin, config.ticks, rollbacks));
        }
        while snapshots.len() as u32 > rollback {
            snapshots.pop_front();
            frames.pop_front();
        }
        if snapshots.len() as u32 == rollback {
            let (_, bytes) = &snapshots[0];
            let mut replay = Sim::restore(&setup, bytes)?;
            for f in &frames {
                replay.step(f);
            }
            rollbacks += 1;
            if replay.state_hash() != main.state_hash() {
                return Ok(mismatch("rollback", &main, &replay, config.ticks, rollbacks));
            }
        }
    }
    Ok(SyncTestReport {
        ticks: main.tick().0,
        rollbacks,
        final_hash: crate::sim::hash::hex(main.state_hash()),
        mismatch: None,
    })
}

fn mismatch(check: &'static str, expected: &Sim, actual: &Sim, ticks: u32, rollbacks: u32) -> SyncTestReport {
    SyncTestReport {
        ticks: ticks.min(expected.tick().0),
        rollbacks,
        final_hash: crate::sim::hash::hex(expected.state_hash()),
        mismatch: Some(SyncMismatch {
            check,
            report: compare(expected, actual),
        }),
    }
}
