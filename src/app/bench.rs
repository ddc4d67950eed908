//! `lockrace bench sim`: microseconds per tick and the real-time factor for bot races of
//! 1, 4, 8 and 16 cars on the reference circuit. Reads the wall clock (benchmarks only).
//! May import: sim, assets, serde, std::time.

use std::time::Instant;

use serde::Serialize;

use crate::assets::{AssetError, Assets};
use crate::sim::input::FrameInputs;
use crate::sim::time::DT;
use crate::sim::{Driver, SetupError, Sim};

/// The reference circuit.
pub const REFERENCE_TRACK: &str = "circuit";

/// One row of the benchmark.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// Cars in the race.
    pub cars: u8,
    /// Ticks measured.
    pub ticks: u32,
    /// Mean microseconds per tick (step only).
    pub us_per_tick: f64,
    /// Median microseconds per tick (robust to other load on the machine).
    pub median_us: f64,
    /// Best 1-second window, microseconds per tick.
    pub best_window_us: f64,
    /// Mean microseconds to compute the state hash.
    pub us_per_hash: f64,
    /// Mean microseconds for a snapshot and a restore together.
    pub us_per_snapshot_restore: f64,
    /// Snapshot size (bytes).
    pub snapshot_bytes: usize,
    /// Simulated seconds per wall second.
    pub realtime_factor: f64,
}

/// Runs the benchmark for each car count: a warm-up, then `ticks` measured ticks.
pub fn bench_sim(car_counts: &[u8], ticks: u32) -> Result<Vec<BenchRow>, BenchError> {
    let assets = Assets::embedded()?;
    let names = ["coupe", "hatch"];
    let mut rows = Vec::new();
    for &cars in car_counts {
        let slots: Vec<(&str, Driver)> = (0..cars).map(|i| (names[i as usize % 2], Driver::Bot)).collect();
        let grid = assets.track(REFERENCE_TRACK)?.grid.len();
        if cars as usize > grid {
            continue;
        }
        let setup = assets.setup(REFERENCE_TRACK, &slots, 3)?;
        let mut sim = Sim::new(&setup)?;
        let frame = FrameInputs::neutral(cars);
        for _ in 0..120 {
            sim.step(&frame);
        }
        let mut total = 0.0f64;
        let mut best = f64::INFINITY;
        let mut window = 0.0f64;
        let mut samples = Vec::with_capacity(ticks as usize);
        for t in 0..ticks {
            let start = Instant::now();
            sim.step(&frame);
            let us = start.elapsed().as_secs_f64() * 1e6;
            samples.push(us);
            total += us;
            window += us;
            if (t + 1) % 60 == 0 {
                best = best.min(window / 60.0);
                window = 0.0;
            }
        }
        let hashes = 50;
        let start = Instant::now();
        let mut sink = 0u64;
        for _ in 0..hashes {
            sink ^= sim.state_hash();
        }
        let us_per_hash = start.elapsed().as_secs_f64() * 1e6 / hashes as f64;
        std::hint::black_box(sink);
        let start = Instant::now();
        let bytes = sim.snapshot();
        let restored = Sim::restore(&setup, &bytes).map_err(|e| BenchError::Snapshot(e.to_string()))?;
        let us_snap = start.elapsed().as_secs_f64() * 1e6;
        std::hint::black_box(restored.tick());
        let us_per_tick = total / ticks as f64;
        samples.sort_by(f64::total_cmp);
        let median_us = samples[samples.len() / 2];
        rows.push(BenchRow {
            cars,
            ticks,
            us_per_tick,
            median_us,
            best_window_us: if best.is_finite() { best } else { us_per_tick },
            us_per_hash,
            us_per_snapshot_restore: us_snap,
            snapshot_bytes: bytes.len(),
            realtime_factor: (DT as f64 * 1e6) / us_per_tick,
        });
    }
    Ok(rows)
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Assets.
    #[error(transparent)]
    Assets(#[from] AssetError),
    /// Setup.
    #[error("race setup: {0}")]
    Setup(#[from] SetupError),
    /// Snapshot.
    #[error("snapshot: {0}")]
    Snapshot(String),
}
