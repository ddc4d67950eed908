//! `lockrace bench rollback`: what one rollback of the predicted sim costs (issue 42): the
//! confirmed sim forked ([`Sim::fork`]) and re-stepped a number of ticks, for bot races of 1, 4,
//! 8 and 16 cars on the reference circuit, beside one plain step. Reads the wall clock
//! (benchmarks only).
//! May import: sim, assets, tools::bench, serde, std::time.

use std::time::Instant;

use serde::Serialize;

use crate::assets::Assets;
use crate::sim::input::FrameInputs;
use crate::sim::{Driver, Sim};
use crate::tools::bench::{BenchError, REFERENCE_TRACK};

/// One car count's figures: medians over the runs of each run's median and 95th percentile,
/// with their range over the runs (never a best window).
#[derive(Clone, Debug, Serialize)]
pub struct RollbackRow {
    /// Cars in the race.
    pub cars: u8,
    /// Runs (fresh races).
    pub runs: u32,
    /// Ticks re-stepped by each rollback.
    pub resteps: u32,
    /// Rollbacks timed per run.
    pub samples: u32,
    /// The fork alone (us): median, p95.
    pub fork_us: (f64, f64),
    /// Fork and re-step (us): median, p95, and the medians' range over the runs.
    pub rollback_us: (f64, f64),
    /// Range over the runs of the rollback's median (us).
    pub rollback_median_range_us: (f64, f64),
    /// One plain step of the confirmed sim (us, median), for scale.
    pub step_us: f64,
}

/// Runs the benchmark: per car count, `runs` fresh races warmed up 300 ticks, each timing
/// `samples` rollbacks of `resteps` ticks, the confirmed race stepping on between them.
pub fn bench_rollback(
    car_counts: &[u8],
    resteps: u32,
    runs: u32,
    samples: u32,
) -> Result<Vec<RollbackRow>, BenchError> {
    if resteps == 0 || samples == 0 {
        return Err(BenchError::Sanity("resteps and samples must be at least 1".into()));
    }
    let assets = Assets::embedded()?;
    let names = ["coupe", "hatch"];
    let mut rows = Vec::new();
    for &cars in car_counts {
        if cars as usize > assets.track(REFERENCE_TRACK)?.grid.len() {
            continue;
        }
        let slots: Vec<(&str, Driver)> = (0..cars).map(|i| (names[i as usize % 2], Driver::Bot)).collect();
        let setup = assets.setup(REFERENCE_TRACK, &slots, 3)?;
        let mut per_run = Vec::new();
        for _ in 0..runs.max(1) {
            let mut sim = Sim::new(&setup).map_err(BenchError::Setup)?;
            per_run.push(one_run(&mut sim, cars, resteps, samples));
        }
        let median_of = |k: usize| median_and_range(per_run.iter().map(|r| r[k]).collect());
        let (rollback_median, rollback_median_range_us) = median_of(2);
        rows.push(RollbackRow {
            cars,
            runs: per_run.len() as u32,
            resteps,
            samples,
            fork_us: (median_of(0).0, median_of(1).0),
            rollback_us: (rollback_median, median_of(3).0),
            rollback_median_range_us,
            step_us: median_of(4).0,
        });
    }
    Ok(rows)
}

/// One race's figures: fork median, fork p95, rollback median, rollback p95, step median (us).
fn one_run(sim: &mut Sim, cars: u8, resteps: u32, samples: u32) -> [f64; 5] {
    let frame = FrameInputs::neutral(cars);
    for _ in 0..300 {
        sim.step(&frame);
    }
    let (mut forks, mut rollbacks, mut steps) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..samples {
        let start = Instant::now();
        let mut predicted = sim.fork();
        forks.push(start.elapsed().as_secs_f64() * 1e6);
        for _ in 0..resteps {
            predicted.step(&frame);
        }
        rollbacks.push(start.elapsed().as_secs_f64() * 1e6);
        std::hint::black_box(predicted.tick());
        let start = Instant::now();
        sim.step(&frame);
        steps.push(start.elapsed().as_secs_f64() * 1e6);
    }
    let (fork, rollback, step) = (quantiles(forks), quantiles(rollbacks), quantiles(steps));
    [fork.0, fork.1, rollback.0, rollback.1, step.0]
}

/// Median and 95th percentile of `values` (not empty).
fn quantiles(mut values: Vec<f64>) -> (f64, f64) {
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize];
    (at(0.5), at(0.95))
}

/// The median of `values` (not empty) and their range.
fn median_and_range(mut values: Vec<f64>) -> (f64, (f64, f64)) {
    values.sort_by(f64::total_cmp);
    (values[values.len() / 2], (values[0], values[values.len() - 1]))
}
