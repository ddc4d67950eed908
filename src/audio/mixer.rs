//! The mix: one engine, squeal and rumble voice per car, the wind, the one-shots; each car's
//! voices panned and attenuated as its [`Spatial`] says, gains gliding between updates so that
//! nothing clicks; the volumes; a soft limiter at the end. The device callback and the offline
//! render both call [`Mixer::render`]: one code path.
//! May import: audio::{dsp, effects, engine, scene, space}, serde.

use serde::{Deserialize, Serialize};

use crate::audio::dsp::lerp;
use crate::audio::effects::{OneShot, OneShotKind, Rumble, Squeal, Wind};
use crate::audio::engine::{EngineTables, EngineTarget, EngineVoice};
use crate::audio::scene::{CarSound, Cue, MixFrame};
use crate::audio::space::Spatial;

/// Samples a second of the offline mix and the default device rate.
pub const SAMPLE_RATE: u32 = 48_000;
/// Frames rendered between two parameter steps.
pub const BLOCK: usize = 64;
/// One-shots playing at once at most (the oldest give way).
pub const MAX_ONE_SHOTS: usize = 32;
/// Cars with a voice at most.
pub const MAX_CARS: usize = 64;

/// The volumes, 0..=1 each, and mute (saved with the settings).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Volumes {
    /// Everything.
    pub master: f32,
    /// The engines.
    pub engine: f32,
    /// Everything else: tyres, impacts, wind, beeps, clicks.
    pub effects: f32,
    /// Silence without losing the levels.
    pub muted: bool,
}

impl Default for Volumes {
    fn default() -> Volumes {
        Volumes {
            master: 0.8,
            engine: 0.8,
            effects: 0.8,
            muted: false,
        }
    }
}

impl Volumes {
    /// Every level clamped into 0..=1 (a NaN is 0).
    pub fn clamped(self) -> Volumes {
        let c = |v: f32| if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
        Volumes {
            master: c(self.master),
            engine: c(self.engine),
            effects: c(self.effects),
            muted: self.muted,
        }
    }

    /// The engines' and the effects' gains after master and mute.
    fn gains(self) -> (f32, f32) {
        if self.muted {
            (0.0, 0.0)
        } else {
            (self.master * self.engine, self.master * self.effects)
        }
    }
}

/// One car's voices.
#[derive(Clone, Debug)]
struct CarVoices {
    engine: EngineVoice,
    squeal: Squeal,
    rumble: Rumble,
    target: CarSound,
    /// The spatial gains reached (they glide to the target's).
    heard: Spatial,
    /// Whether the last update had the car (a car gone fades out).
    present: bool,
}

/// The mixer.
#[derive(Debug)]
pub struct Mixer {
    rate: f32,
    tables: EngineTables,
    cars: Vec<Option<CarVoices>>,
    wind: Wind,
    wind_level: f32,
    one_shots: Vec<OneShot>,
    volumes: Volumes,
    gains: (f32, f32),
    seed: u32,
    mono: [f32; BLOCK],
}

impl Mixer {
    /// A silent mixer at `rate` samples a second.
    pub fn new(rate: u32, volumes: Volumes) -> Mixer {
        let volumes = volumes.clamped();
        Mixer {
            rate: rate.max(8_000) as f32,
            tables: EngineTables::new(),
            cars: Vec::new(),
            wind: Wind::default(),
            wind_level: 0.0,
            one_shots: Vec::with_capacity(MAX_ONE_SHOTS),
            volumes,
            gains: volumes.gains(),
            seed: 1,
            mono: [0.0; BLOCK],
        }
    }

    /// Sets the volumes (they glide over a block).
    pub fn set_volumes(&mut self, volumes: Volumes) {
        self.volumes = volumes.clamped();
    }

    /// The volumes.
    pub fn volumes(&self) -> Volumes {
        self.volumes
    }

    /// One-shots playing now.
    #[doc(hidden)]
    pub fn one_shots(&self) -> usize {
        self.one_shots.len()
    }

    fn next_seed(&mut self) -> u32 {
        self.seed = self.seed.wrapping_add(0x9E37_79B9);
        self.seed
    }

    /// Takes an update: the cars' targets, the wind, and the cues that start now.
    pub fn apply(&mut self, frame: &MixFrame) {
        for voices in self.cars.iter_mut().flatten() {
            voices.present = false;
        }
        for car in frame.cars.iter().filter(|c| (c.slot as usize) < MAX_CARS) {
            let slot = car.slot as usize;
            if self.cars.len() <= slot {
                self.cars.resize_with(slot + 1, || None);
            }
            let needs_voice = self.cars[slot].as_ref().is_none_or(|v| v.target.timbre != car.timbre);
            if needs_voice {
                let seed = self.next_seed();
                self.cars[slot] = Some(CarVoices {
                    engine: EngineVoice::new(car.timbre, seed),
                    squeal: Squeal::new(seed ^ 0x51),
                    rumble: Rumble::new(seed ^ 0x52),
                    target: *car,
                    heard: car.spatial,
                    present: true,
                });
            }
            if let Some(voices) = self.cars[slot].as_mut() {
                voices.target = *car;
                voices.present = true;
            }
        }
        self.wind_level = frame.wind.clamp(0.0, 1.0);
        for cue in &frame.cues {
            self.cue(*cue);
        }
    }

    /// Starts a cue now (the window's menu clicks come this way too).
    #[doc(hidden)]
    pub fn cue(&mut self, cue: Cue) {
        match cue {
            Cue::Shift { slot, up } => {
                if let Some(Some(voices)) = self.cars.get_mut(slot as usize) {
                    voices.engine.shift(up);
                }
            }
            Cue::Play { kind, spatial } => self.play(kind, spatial),
        }
    }

    /// Plays a one-shot.
    #[doc(hidden)]
    pub fn play(&mut self, kind: OneShotKind, spatial: Spatial) {
        if self.one_shots.len() >= MAX_ONE_SHOTS {
            self.one_shots.remove(0);
        }
        let seed = self.next_seed();
        self.one_shots.push(OneShot::new(kind, spatial, seed, self.rate));
    }

    /// Renders interleaved stereo into `out` (its length even; an odd last sample is zeroed).
    pub fn render(&mut self, out: &mut [f32]) {
        out.fill(0.0);
        let rate = self.rate;
        for block in out.chunks_mut(BLOCK * 2) {
            let frames = block.len() / 2;
            let from = self.gains;
            let to = self.volumes.gains();
            self.gains = to;
            if from == (0.0, 0.0) && to == (0.0, 0.0) {
                // Silent: keep the voices' time moving without mixing them.
                self.advance_silently(frames);
                continue;
            }
            for voices in self.cars.iter_mut().flatten() {
                let mono = &mut self.mono[..frames];
                mono.fill(0.0);
                let target = if voices.present {
                    voices.target
                } else {
                    CarSound {
                        engine: EngineTarget {
                            load: 0.0,
                            ..voices.target.engine
                        },
                        squeal: 0.0,
                        rumble: 0.0,
                        spatial: Spatial {
                            left: 0.0,
                            right: 0.0,
                            ..voices.target.spatial
                        },
                        ..voices.target
                    }
                };
                let doppler = target.spatial.doppler;
                voices.engine.render(&self.tables, &target.engine, doppler, mono, rate);
                // The engines' share of the block, then the tyres' and the ground's at the
                // effects' level: scale the engine part first, add the rest scaled.
                mono.iter_mut().for_each(|s| *s *= 0.35);
                let mut effects = [0.0f32; BLOCK];
                let effects = &mut effects[..frames];
                voices
                    .squeal
                    .render(target.squeal, target.squeal_hz * doppler, effects, rate);
                voices.rumble.render(target.rumble, target.rumble_hz, effects, rate);
                let (h0, h1) = (voices.heard, glide(voices.heard, target.spatial));
                voices.heard = h1;
                for (i, frame) in block.chunks_exact_mut(2).enumerate() {
                    let t = (i as f32 + 1.0) / frames as f32;
                    let engine_gain = lerp(from.0, to.0, t);
                    let effects_gain = lerp(from.1, to.1, t);
                    let x = mono[i] * engine_gain + effects[i] * 0.4 * effects_gain;
                    frame[0] += x * lerp(h0.left, h1.left, t);
                    frame[1] += x * lerp(h0.right, h1.right, t);
                }
            }
            let effects_gain = 0.5 * (from.1 + to.1);
            if effects_gain > 0.0 {
                let mut wind = [0.0f32; BLOCK * 2];
                let wind = &mut wind[..frames * 2];
                self.wind.render(self.wind_level, wind, rate);
                for (o, w) in block.iter_mut().zip(wind.iter()) {
                    *o += w * 0.3 * effects_gain;
                }
                for shot in &mut self.one_shots {
                    shot.render(block, effects_gain, rate);
                }
            } else {
                self.advance_one_shots(frames);
            }
            self.one_shots.retain(|s| !s.done());
            // A soft limiter: transparent at normal levels, never past full scale (and never a
            // NaN to the device, whatever a view held).
            for s in block.iter_mut() {
                *s = if !s.is_finite() {
                    0.0
                } else if s.abs() < 0.5 {
                    *s
                } else {
                    s.signum() * (0.5 + 0.5 * ((s.abs() - 0.5) * 2.0).tanh())
                };
            }
        }
    }

    /// Moves every voice and one-shot on by `frames` without producing sound.
    fn advance_silently(&mut self, frames: usize) {
        self.advance_one_shots(frames);
        self.one_shots.retain(|s| !s.done());
        for voices in self.cars.iter_mut().flatten() {
            voices.heard = voices.target.spatial;
        }
    }

    fn advance_one_shots(&mut self, frames: usize) {
        let mut scratch = [0.0f32; BLOCK * 2];
        for shot in &mut self.one_shots {
            shot.render(&mut scratch[..frames * 2], 0.0, self.rate);
        }
    }
}

/// One block's step of the heard gains toward the target (a 20 ms glide at 48 kHz).
fn glide(from: Spatial, to: Spatial) -> Spatial {
    const STEP: f32 = 0.15;
    Spatial {
        left: lerp(from.left, to.left, STEP),
        right: lerp(from.right, to.right, STEP),
        doppler: to.doppler,
    }
}
