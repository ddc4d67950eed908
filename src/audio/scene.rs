//! From what the race shows to what the mix plays: each car's engine, squeal and rumble
//! targets and where it is heard from, the wind of the followed car, and the one-shots a tick
//! brings (gear changes, impacts from the view's contact impulses, the countdown, the finish).
//! It reads views only; the window feeds it every frame (with the picture's interpolated poses),
//! the offline render every tick.
//! May import: audio::{effects, engine, space}, sim::{view, vehicle::spec, surface}, glam.

use glam::{Quat, Vec3};

use crate::audio::effects::{ImpactKind, OneShotKind};
use crate::audio::engine::EngineTarget;
use crate::audio::space::{Listener, Spatial};
use crate::sim::vehicle::spec::Timbre;
use crate::sim::view::{Impacts, RaceView};

/// How much louder the followed car is than the others.
pub const FOLLOWED_GAIN: f32 = 1.6;
/// A contact impulse (N s in one tick) below this makes no sound.
pub const IMPACT_THRESHOLD: f32 = 300.0;
/// A tyre sliding slower than this (m/s) does not squeal.
pub const SQUEAL_SLIP: f32 = 2.0;
/// Surfaces (by name) that rumble under the wheels and hardly squeal.
pub const ROUGH_SURFACES: [&str; 6] = ["grass", "sand", "gravel", "dirt", "mud", "snow"];

/// How the followed car is heard: the ears ride with its camera, so its level does not fall
/// with the camera's distance (a chase camera 9 to 12 m back, a TV post 50 m off); it is panned
/// and Doppler-shifted as it is seen, and [`FOLLOWED_GAIN`] louder than a car that close.
fn followed(listener: &Listener, position: Vec3, velocity: Vec3) -> Spatial {
    let spatial = Spatial::of(listener, position, velocity);
    let level = spatial.left.hypot(spatial.right);
    if level < 1e-6 {
        // Beyond hearing range (a far camera): heard in the middle.
        return Spatial::centred(FOLLOWED_GAIN);
    }
    Spatial {
        left: spatial.left / level * FOLLOWED_GAIN,
        right: spatial.right / level * FOLLOWED_GAIN,
        doppler: spatial.doppler,
    }
}

/// What one car sounds like at one update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarSound {
    /// Slot.
    pub slot: u8,
    /// The engine's timbre.
    pub timbre: Timbre,
    /// The engine.
    pub engine: EngineTarget,
    /// Tyre squeal, 0..=1.
    pub squeal: f32,
    /// Squeal pitch (Hz).
    pub squeal_hz: f32,
    /// Surface rumble, 0..=1.
    pub rumble: f32,
    /// How fast the rumble beats (Hz).
    pub rumble_hz: f32,
    /// Where it is heard (the followed car's gain raised).
    pub spatial: Spatial,
}

/// A sound that starts at this update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Cue {
    /// A one-shot heard as `spatial`.
    Play {
        /// What plays.
        kind: OneShotKind,
        /// Where it is heard.
        spatial: Spatial,
    },
    /// The car in `slot` changed gear.
    Shift {
        /// Slot.
        slot: u8,
        /// Up (true) or down.
        up: bool,
    },
}

/// Everything the mix needs from one update.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MixFrame {
    /// Cars present, in slot order.
    #[doc(hidden)]
    pub cars: Vec<CarSound>,
    /// Wind at the listener, 0..=1.
    #[doc(hidden)]
    pub wind: f32,
    /// What starts now.
    #[doc(hidden)]
    pub cues: Vec<Cue>,
}

/// What a car was at the last tick, to tell what changed.
#[derive(Clone, Copy, Debug, Default)]
struct Memory {
    gear: i8,
    impacts: Impacts,
    finished: bool,
}

/// Turns views into mix frames; remembers the last tick to find the one-shots.
#[derive(Clone, Debug, Default)]
pub struct SoundScene {
    rough: Vec<bool>,
    last_tick: Option<u32>,
    cars: Vec<Memory>,
    lights: u8,
}

impl SoundScene {
    /// A scene for a race whose surfaces (ids in order) are named `surfaces`.
    pub fn new(surfaces: &[String]) -> SoundScene {
        SoundScene {
            rough: surfaces
                .iter()
                .map(|n| ROUGH_SURFACES.iter().any(|r| n.eq_ignore_ascii_case(r)))
                .collect(),
            ..SoundScene::default()
        }
    }

    /// The mix of `view` heard by `listener`, following `follow`; `poses` (the picture's
    /// interpolated car poses, in slot order) place the cars where they are drawn.
    pub fn update(
        &mut self,
        view: &RaceView,
        poses: Option<&[(Vec3, Quat)]>,
        listener: &Listener,
        follow: u8,
    ) -> MixFrame {
        let new_tick = self.last_tick != Some(view.tick);
        // A seek or a new race: start over without the cues of a jump.
        let jumped = self
            .last_tick
            .is_none_or(|t| view.tick < t || view.tick > t.saturating_add(30));
        if jumped {
            self.cars = vec![Memory::default(); view.cars.len()];
            for (slot, (memory, car)) in self.cars.iter_mut().zip(&view.cars).enumerate() {
                memory.gear = car.gear;
                memory.impacts = car.impacts;
                memory.finished = view.race.cars.get(slot).is_some_and(|c| c.finished);
            }
        }
        self.cars.resize(view.cars.len(), Memory::default());
        let mut frame = MixFrame::default();
        for (slot, car) in view.cars.iter().enumerate() {
            let slot = slot as u8;
            if !car.present {
                continue;
            }
            let position = poses.and_then(|p| p.get(slot as usize)).map_or(car.position, |p| p.0);
            let spatial = if slot == follow {
                followed(listener, position, car.velocity)
            } else {
                Spatial::of(listener, position, car.velocity)
            };
            // A view is trusted for nothing: a non-finite value is silence, not a NaN voice.
            let finite = |v: f32| if v.is_finite() { v } else { 0.0 };
            let range = (car.max_rpm - car.min_rpm).max(1.0);
            let rpm_share = finite((car.rpm - car.min_rpm) / range).clamp(0.0, 1.0);
            let (mut squeal_peak, mut squeal_sum, mut rough, mut grounded) = (0.0f32, 0.0f32, 0usize, 0usize);
            for wheel in car.wheels.iter().filter(|w| w.contact) {
                grounded += 1;
                let on_rough = self.rough.get(wheel.surface as usize).copied().unwrap_or(false);
                rough += usize::from(on_rough);
                let squeal = ((wheel.slip - SQUEAL_SLIP) / 8.0).clamp(0.0, 1.0) * if on_rough { 0.25 } else { 1.0 };
                squeal_peak = squeal_peak.max(squeal);
                squeal_sum += squeal;
            }
            let squeal = if grounded > 0 {
                0.6 * squeal_peak + 0.4 * squeal_sum / grounded as f32
            } else {
                0.0
            };
            let speed = finite(car.speed).abs().min(200.0);
            let rumble = if car.wheels.is_empty() {
                0.0
            } else {
                rough as f32 / car.wheels.len() as f32 * (speed / 15.0).min(1.0)
            };
            frame.cars.push(CarSound {
                slot,
                timbre: car.sound.timbre,
                engine: EngineTarget {
                    firing_hz: f32::from(car.sound.cylinders) * finite(car.rpm).clamp(0.0, 30_000.0) / 120.0,
                    load: finite(car.throttle).clamp(0.0, 1.0),
                    rpm_share,
                    limiter: car.rpm >= car.max_rpm * 0.985 && car.throttle > 0.5,
                },
                squeal,
                squeal_hz: 700.0 + 500.0 * squeal,
                rumble,
                rumble_hz: 6.0 + 1.5 * speed,
                spatial,
            });
            if slot == follow {
                frame.wind = (speed / 70.0).powi(2).min(1.0);
            }
            if new_tick && !jumped {
                self.cues_of(slot, view, spatial, &mut frame.cues);
            }
            let memory = &mut self.cars[slot as usize];
            memory.gear = car.gear;
            memory.impacts = car.impacts;
        }
        if new_tick {
            self.countdown(view, jumped, &mut frame.cues);
            if let Some(finished) = view.race.cars.get(follow as usize).map(|c| c.finished) {
                let memory = self.cars.get_mut(follow as usize);
                if let Some(memory) = memory {
                    if finished && !memory.finished && !jumped {
                        frame.cues.push(Cue::Play {
                            kind: OneShotKind::Finish,
                            spatial: Spatial::centred(1.0),
                        });
                    }
                    memory.finished = finished;
                }
            }
        }
        self.last_tick = Some(view.tick);
        frame
    }

    /// The gear change and impacts of the car in `slot` at this tick.
    fn cues_of(&self, slot: u8, view: &RaceView, spatial: Spatial, cues: &mut Vec<Cue>) {
        let car = &view.cars[slot as usize];
        let memory = &self.cars[slot as usize];
        if car.gear != memory.gear {
            cues.push(Cue::Shift {
                slot,
                up: car.gear > memory.gear,
            });
        }
        let hits = [
            (ImpactKind::Car, car.impacts.car, memory.impacts.car),
            (ImpactKind::Wall, car.impacts.wall, memory.impacts.wall),
            (ImpactKind::Prop, car.impacts.prop, memory.impacts.prop),
        ];
        for (kind, now, before) in hits {
            // A new hit, not the same contact pressing on: well above the last tick's.
            if now > IMPACT_THRESHOLD && now > 2.0 * before {
                let strength = ((now / IMPACT_THRESHOLD).log10() / 1.6).clamp(0.1, 1.0);
                cues.push(Cue::Play {
                    kind: OneShotKind::Impact { kind, strength },
                    spatial,
                });
            }
        }
    }

    /// A beep as each start light goes out, a higher one at the start.
    fn countdown(&mut self, view: &RaceView, jumped: bool, cues: &mut Vec<Cue>) {
        if view.start.countdown_ticks == 0 {
            self.lights = 0;
            return;
        }
        let lights = view.start.lights_at(view.tick);
        let changed = lights != self.lights || (jumped && view.tick == 0);
        if changed && (lights > 0 || self.lights > 0) && (!jumped || view.tick == 0) {
            cues.push(Cue::Play {
                kind: OneShotKind::Beep { go: lights == 0 },
                spatial: Spatial::centred(1.0),
            });
        }
        self.lights = lights;
    }
}
