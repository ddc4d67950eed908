//! `lockrace bench audio` (feature `audio`): what the sound mix costs. A bot race of 1, 8 and
//! 16 cars is run once and its mix frames kept (the ears on car 0's chase camera), then only
//! the mixer is timed on them: milliseconds of mixing per second of sound (median and p95 over
//! the runs) and the 95th percentile of one tick's block (800 frames, what a device callback
//! of that size must finish in under 16.7 ms). Reads the wall clock (benchmarks only).
//! May import: audio, render::camera, sim, assets, tools::{bench, bench_snapshot}, serde, std::time.

use std::time::Instant;

use serde::Serialize;

use crate::assets::Assets;
use crate::audio::mixer::{Mixer, Volumes, SAMPLE_RATE};
use crate::audio::offline::{bot_race, FRAMES_PER_TICK};
use crate::audio::scene::{MixFrame, SoundScene};
use crate::audio::space::Listener;
use crate::render::camera::ChaseSmoother;
use crate::sim::input::FrameInputs;
use crate::sim::time::{DT, TICK_HZ};
use crate::sim::view::RaceView;
use crate::tools::bench::{BenchError, REFERENCE_TRACK};
use crate::tools::bench_snapshot::Spread;

/// One row: the mix of a race of `cars` cars.
#[derive(Clone, Debug, Serialize)]
pub struct AudioRow {
    /// Cars heard.
    pub cars: u8,
    /// Seconds of sound per run.
    pub seconds: u32,
    /// Runs.
    pub runs: u32,
    /// Milliseconds of mixing per second of sound: median over the runs.
    pub ms_per_s_median: f64,
    /// The same, 95th percentile.
    pub ms_per_s_p95: f64,
    /// One tick's block (us): median and 95th percentile over every block of every run.
    pub block_us: Spread,
    /// The share of one core the mix takes in real time (median, %).
    pub core_share_pct: f64,
}

/// The mix frames of `seconds` of a bot race of `cars` cars on the reference track.
fn frames_of(assets: &Assets, cars: u8, seconds: u32) -> Result<Vec<MixFrame>, BenchError> {
    let mut sim = bot_race(assets, REFERENCE_TRACK, cars).map_err(|e| BenchError::Sanity(e.to_string()))?;
    let mut scene = SoundScene::new(&sim.setup().surfaces.surfaces);
    let mut smoother = ChaseSmoother::default();
    let mut listener: Option<Listener> = None;
    let neutral = FrameInputs::neutral(cars);
    // Start a few seconds in, with the field moving.
    for _ in 0..3 * TICK_HZ {
        sim.step(&neutral);
    }
    let mut frames = Vec::new();
    for _ in 0..seconds * TICK_HZ {
        let view = RaceView::of(&sim);
        let car = &view.cars[0];
        let smoothed = smoother.push(car.position, car.speed, DT);
        let camera = smoother.camera(smoothed, car.rotation, car.speed, DT, 0.0);
        let heard = Listener::on_camera(&camera, listener.as_ref(), DT);
        listener = Some(heard);
        frames.push(scene.update(&view, None, &heard, 0));
        sim.step(&neutral);
    }
    Ok(frames)
}

/// Times the mixer on 1, 8 and 16 cars.
pub fn bench_audio(seconds: u32, runs: u32) -> Result<Vec<AudioRow>, BenchError> {
    let assets = Assets::embedded()?;
    let mut rows = Vec::new();
    for cars in [1u8, 8, 16] {
        let frames = frames_of(&assets, cars, seconds)?;
        let mut per_second = Vec::new();
        let mut blocks = Vec::new();
        let mut out = vec![0.0f32; FRAMES_PER_TICK * 2];
        for _ in 0..runs.max(1) {
            let mut mixer = Mixer::new(SAMPLE_RATE, Volumes::default());
            let start = Instant::now();
            for frame in &frames {
                let block = Instant::now();
                mixer.apply(frame);
                mixer.render(&mut out);
                blocks.push(block.elapsed().as_secs_f64() * 1e6);
            }
            per_second.push(start.elapsed().as_secs_f64() * 1e3 / f64::from(seconds));
            std::hint::black_box(&out);
        }
        let spread = Spread::of(per_second);
        rows.push(AudioRow {
            cars,
            seconds,
            runs: runs.max(1),
            ms_per_s_median: spread.median_us,
            ms_per_s_p95: spread.p95_us,
            block_us: Spread::of(blocks),
            core_share_pct: spread.median_us / 10.0,
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_bench_times_every_car_count() {
        let rows = bench_audio(1, 2).unwrap();
        assert_eq!(rows.iter().map(|r| r.cars).collect::<Vec<_>>(), [1, 8, 16]);
        for r in &rows {
            // Something was timed (a p95 below its median is impossible by construction, so
            // checking that proved nothing).
            let figures = [
                r.ms_per_s_median,
                r.ms_per_s_p95,
                r.block_us.median_us,
                r.block_us.p95_us,
            ];
            assert!(figures.iter().all(|f| f.is_finite() && *f > 0.0), "{r:?}");
        }
    }
}
