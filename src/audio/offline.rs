//! The offline mix: a race's sound as the game would play it, through the same scene and
//! mixer, with the listener on the chase camera of the followed car, rendered a tick at a time
//! (800 frames at 48 kHz) instead of by a sound card; a WAV writer (hound); and per 100 ms the
//! followed car's rpm, throttle and speed beside the mix's level in each ear. It hears views;
//! [`RaceViews`] runs a race of its own (owned, never one somebody else holds) to make them.
//! May import: audio::{mixer, scene, space}, render::camera, sim::{input, view, time}, sim, assets, hound, serde, thiserror.

use std::path::Path;

use serde::Serialize;
use thiserror::Error;

use crate::assets::Assets;
use crate::audio::mixer::{Mixer, Volumes, SAMPLE_RATE};
use crate::audio::scene::SoundScene;
use crate::audio::space::Listener;
use crate::render::camera::ChaseSmoother;
use crate::sim::input::FrameInputs;
use crate::sim::time::{DT, TICK_HZ};
use crate::sim::view::{CarFrame, RaceView};
use crate::sim::{Driver, Sim};

/// The longest offline mix (s): ten minutes of stereo at 48 kHz is 110 MiB as f32.
pub const MAX_SECONDS: f32 = 600.0;
/// Frames of sound per tick.
pub const FRAMES_PER_TICK: usize = (SAMPLE_RATE / TICK_HZ) as usize;
/// Ticks per statistics window (100 ms).
pub const WINDOW_TICKS: u32 = TICK_HZ / 10;

/// Why an offline mix failed.
#[derive(Debug, Error)]
pub enum OfflineError {
    /// The options are out of range.
    #[error("{0}")]
    Options(String),
    /// The race could not be built.
    #[error("race: {0}")]
    Race(String),
    /// The WAV file could not be written.
    #[error("writing {path}: {reason}")]
    Wav {
        /// The file.
        path: String,
        /// What went wrong.
        reason: String,
    },
}

/// What to render.
#[derive(Clone, Debug)]
pub struct OfflineOptions {
    /// Seconds of sound, 0 < s <= [`MAX_SECONDS`].
    pub seconds: f32,
    /// The car the camera (and the ears) follow.
    pub follow: u8,
    /// The volumes.
    pub volumes: Volumes,
}

/// One 100 ms window of the mix.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MixWindow {
    /// Seconds from the start of the sound to the window's start.
    pub t: f32,
    /// The race tick at the window's start.
    pub tick: u32,
    /// The followed car's engine speed (rpm, mean over the window).
    pub rpm: f32,
    /// Its firing frequency (Hz, mean): cylinders x rpm / 120.
    pub firing_hz: f32,
    /// Its throttle (mean).
    pub throttle: f32,
    /// Its speed (m/s, mean).
    pub speed: f32,
    /// The mix's RMS, left ear.
    pub rms_left: f32,
    /// The mix's RMS, right ear.
    pub rms_right: f32,
}

/// A rendered mix.
#[derive(Clone, Debug, Default)]
pub struct OfflineMix {
    /// Interleaved stereo at [`SAMPLE_RATE`].
    pub samples: Vec<f32>,
    /// Per 100 ms.
    pub windows: Vec<MixWindow>,
}

/// A bot race of `cars` cars (the embedded cars in turn) on `track`, three laps, no countdown.
pub fn bot_race(assets: &Assets, track: &str, cars: u8) -> Result<Sim, OfflineError> {
    if cars == 0 {
        return Err(OfflineError::Options("--cars must be at least 1".into()));
    }
    let names: Vec<&str> = assets.cars.keys().map(String::as_str).collect();
    let entries: Vec<(&str, Driver)> = (0..cars as usize)
        .map(|i| (names[i % names.len()], Driver::Bot))
        .collect();
    let setup = assets
        .setup(track, &entries, assets.laps_on(track, 3))
        .map_err(|e| OfflineError::Race(e.to_string()))?;
    Sim::new(&setup).map_err(|e| OfflineError::Race(e.to_string()))
}

/// A race's views tick by tick: the race owned and run here, silently up to `from_tick`, each
/// tick's inputs from `inputs` (bots drive themselves). Ends when the race is over.
pub struct RaceViews<F> {
    sim: Sim,
    inputs: F,
}

impl<F: FnMut(&Sim) -> FrameInputs> RaceViews<F> {
    /// The views of `sim`'s race from `from_tick` on.
    pub fn new(mut sim: Sim, mut inputs: F, from_tick: u32) -> RaceViews<F> {
        while sim.tick().0 < from_tick && !sim.is_over() {
            let frame = inputs(&sim);
            sim.step(&frame);
        }
        RaceViews { sim, inputs }
    }
}

impl<F: FnMut(&Sim) -> FrameInputs> Iterator for RaceViews<F> {
    type Item = RaceView;

    fn next(&mut self) -> Option<RaceView> {
        if self.sim.is_over() {
            return None;
        }
        let view = RaceView::of(&self.sim);
        let frame = (self.inputs)(&self.sim);
        self.sim.step(&frame);
        Some(view)
    }
}

/// Renders `options.seconds` of a race from its `views` (one a tick; fewer if they end):
/// `surfaces` names the race's surfaces; `sink` receives each tick's interleaved stereo.
pub fn render(
    views: impl Iterator<Item = RaceView>,
    surfaces: &[String],
    options: &OfflineOptions,
    mut sink: impl FnMut(&[f32]) -> Result<(), OfflineError>,
) -> Result<Vec<MixWindow>, OfflineError> {
    if !(options.seconds > 0.0 && options.seconds <= MAX_SECONDS) {
        return Err(OfflineError::Options(format!(
            "seconds must be above 0 and at most {MAX_SECONDS}, got {}",
            options.seconds
        )));
    }
    let mut scene = SoundScene::new(surfaces);
    let mut mixer = Mixer::new(SAMPLE_RATE, options.volumes);
    let mut smoother = ChaseSmoother::default();
    let mut listener: Option<Listener> = None;
    let mut block = vec![0.0f32; FRAMES_PER_TICK * 2];
    let ticks = (options.seconds * TICK_HZ as f32).round() as usize;
    let mut windows = Vec::new();
    let mut acc = WindowSums::default();
    for (n, view) in views.take(ticks).enumerate() {
        let Some(follow) = view.cars.get(options.follow as usize) else {
            return Err(OfflineError::Options(format!(
                "--follow {} is not a slot of this race ({} cars)",
                options.follow,
                view.cars.len()
            )));
        };
        let smoothed = smoother.push(follow.position, follow.speed, DT);
        let camera = smoother.camera(smoothed, follow.rotation, follow.speed, DT, 0.0);
        let heard = Listener::on_camera(&camera, listener.as_ref(), DT);
        listener = Some(heard);
        let frame = scene.update(&view, None, &heard, options.follow);
        mixer.apply(&frame);
        mixer.render(&mut block);
        sink(&block)?;
        if acc.ticks == 0 {
            acc.first_tick = view.tick;
        }
        acc.add(follow, &block);
        if (n + 1) % WINDOW_TICKS as usize == 0 {
            windows.push(acc.window(windows.len()));
            acc = WindowSums::default();
        }
    }
    if acc.ticks > 0 {
        windows.push(acc.window(windows.len()));
    }
    Ok(windows)
}

/// Sums over a window's ticks.
#[derive(Default)]
struct WindowSums {
    first_tick: u32,
    ticks: u32,
    rpm: f32,
    firing: f32,
    throttle: f32,
    speed: f32,
    squares: [f64; 2],
    frames: u64,
}

impl WindowSums {
    fn add(&mut self, car: &CarFrame, block: &[f32]) {
        self.ticks += 1;
        self.rpm += car.rpm;
        self.firing += f32::from(car.sound.cylinders) * car.rpm / 120.0;
        self.throttle += car.throttle;
        self.speed += car.speed;
        for lr in block.chunks_exact(2) {
            self.squares[0] += f64::from(lr[0]) * f64::from(lr[0]);
            self.squares[1] += f64::from(lr[1]) * f64::from(lr[1]);
        }
        self.frames += (block.len() / 2) as u64;
    }

    fn window(&self, index: usize) -> MixWindow {
        let n = self.ticks.max(1) as f32;
        let frames = self.frames.max(1) as f64;
        MixWindow {
            t: index as f32 * 0.1,
            tick: self.first_tick,
            rpm: self.rpm / n,
            firing_hz: self.firing / n,
            throttle: self.throttle / n,
            speed: self.speed / n,
            rms_left: (self.squares[0] / frames).sqrt() as f32,
            rms_right: (self.squares[1] / frames).sqrt() as f32,
        }
    }
}

/// Neutral inputs for every slot of `sim` (bots drive themselves).
pub fn bots_only(sim: &Sim) -> FrameInputs {
    FrameInputs {
        inputs: vec![Default::default(); sim.cars().len()],
        retire: 0,
    }
}

/// Renders `options.seconds` of `views` into memory.
pub fn render_to_memory(
    views: impl Iterator<Item = RaceView>,
    surfaces: &[String],
    options: &OfflineOptions,
) -> Result<OfflineMix, OfflineError> {
    let mut samples = Vec::new();
    let windows = render(views, surfaces, options, |block| {
        samples.extend_from_slice(block);
        Ok(())
    })?;
    Ok(OfflineMix { samples, windows })
}

/// Renders `options.seconds` of `views` into a 48 kHz 16-bit stereo WAV at `path`, streaming
/// (nothing of the sound is held in memory).
pub fn render_to_wav(
    views: impl Iterator<Item = RaceView>,
    surfaces: &[String],
    options: &OfflineOptions,
    path: &Path,
) -> Result<Vec<MixWindow>, OfflineError> {
    let wav_error = |e: hound::Error| OfflineError::Wav {
        path: path.display().to_string(),
        reason: e.to_string(),
    };
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate: SAMPLE_RATE,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut writer = hound::WavWriter::create(path, spec).map_err(wav_error)?;
    let windows = render(views, surfaces, options, |block| {
        for s in block {
            writer
                .write_sample((s.clamp(-1.0, 1.0) * i16::MAX as f32) as i16)
                .map_err(wav_error)?;
        }
        Ok(())
    })?;
    writer.finalize().map_err(wav_error)?;
    Ok(windows)
}
