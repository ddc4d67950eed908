//! The deterministic simulation core: `Sim::new(&RaceSetup)`, `step(&FrameInputs)`,
//! `state_hash()`, `snapshot()`, `Sim::restore()`.
//!
//! Every peer that builds a `Sim` from the same setup and feeds it the same inputs computes the
//! same states, bit for bit. The rules that make it so (no wall clock, no threads, no hash-map
//! iteration, libm transcendentals, fixed iteration orders, integer inputs) are stated in
//! `docs/determinism.md` and enforced by `tests/core/layering.rs` and `clippy.toml`.
//!
//! May import: glam, rapier3d, serde, libm, postcard, xxhash-rust, thiserror, and `sim::*`.
//! Nothing else of the crate.
// The rules of clippy.toml (std transcendentals, hash maps, clocks) hold here.
#![deny(clippy::disallowed_methods, clippy::disallowed_types)]

// The sim's insides are crate-private; the binary, tests and fuzz targets reach them through
// `crate::internals::sim`. The types a view, a setup or a race result names are re-exported below.
pub(crate) mod bot;
pub(crate) mod canonical;
pub(crate) mod capped;
pub(crate) mod hash;
pub mod input;
pub(crate) mod physics;
pub(crate) mod race;
pub(crate) mod race_control;
pub(crate) mod respawn;
pub(crate) mod scenery;
pub mod setup;
pub(crate) mod snapshot;
mod state_check;
pub(crate) mod surface;
mod tick_hash;
pub mod time;
pub(crate) mod track;
pub(crate) mod validate;
pub(crate) mod vehicle;
pub mod view;

pub use race::{Championship, RaceEvent, RaceType, Standing};
pub use race_control::StartRules;
pub use respawn::Guide;
pub use snapshot::SnapshotError;
pub use state_check::StateParts;
pub use surface::SurfaceId;

use std::sync::Arc;

use glam::Vec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use bot::{BotState, BotView, Route};
use canonical::BlankWorld;
use hash::{hash_value, HashBreakdown, StreamHasher};
use input::{FrameInputs, PlayerInput};
use physics::Physics;
use race::RaceState;
use race_control::Anchor;
use race_control::CarControl;
use surface::{SurfaceSpec, SurfaceTable};
use time::Tick;
use track::{CheckpointOrder, TrackSpec};
use validate::SpecError;
use vehicle::spec::CarSpec;
use vehicle::{drivetrain, CarModel, CarState};

/// Who drives a car.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Driver {
    /// A player whose inputs come in `FrameInputs`.
    Human,
    /// A deterministic bot inside the sim.
    Bot,
}

/// One car of a race.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CarEntry {
    /// The car.
    pub car: CarSpec,
    /// Who drives it.
    pub driver: Driver,
}

/// Everything a race is built from. Every peer must hold an identical setup (compare
/// [`RaceSetup::fingerprint`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RaceSetup {
    /// The track.
    pub track: TrackSpec,
    /// Surfaces and the contact table.
    pub surfaces: SurfaceSpec,
    /// Cars in slot order; slot i starts on grid slot i.
    pub cars: Vec<CarEntry>,
    /// Laps to race.
    pub laps: u8,
    /// How the race starts (countdown, jump-start penalty).
    pub start: StartRules,
}

impl RaceSetup {
    /// Hash of the setup's canonical bytes.
    pub fn fingerprint(&self) -> u64 {
        hash_value(self)
    }
}

/// Why a race setup cannot be simulated.
#[derive(Debug, Error, PartialEq)]
pub enum SetupError {
    /// The surface table is invalid.
    #[error("surfaces: {0}")]
    Surfaces(SpecError),
    /// The track is invalid.
    #[error("track {track:?}: {error}")]
    Track {
        /// Track name.
        track: String,
        /// The problem.
        error: SpecError,
    },
    /// A car is invalid.
    #[error("car {car:?} in slot {slot}: {error}")]
    Car {
        /// Slot.
        slot: u8,
        /// Car name.
        car: String,
        /// The problem.
        error: SpecError,
    },
    /// More cars than grid slots, or none.
    #[error("{cars} cars do not fit: the track's grid has {grid} slots (at least 1 car is needed)")]
    CarCount {
        /// Cars asked for.
        cars: usize,
        /// Grid slots.
        grid: usize,
    },
    /// Lap count out of range.
    #[error("laps must be between 1 and 100, got {0}")]
    Laps(u8),
    /// The start rules are out of range.
    #[error("start rules: {0}")]
    Start(SpecError),
}

/// The whole simulation state: what snapshots carry and hashes cover.
#[derive(Serialize, Deserialize)]
struct SimState {
    tick: Tick,
    physics: Physics,
    cars: Vec<CarState>,
    bots: Vec<BotState>,
    race: RaceState,
    /// Race control per car (holds, jump starts, respawns), in slot order.
    control: Vec<CarControl>,
}

/// What one step produced.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct StepEvents {
    /// The tick the sim is at after the step.
    pub tick: Tick,
    /// Race events of the step, in slot order.
    pub events: Vec<RaceEvent>,
}

/// A running race.
pub struct Sim {
    setup: RaceSetup,
    fingerprint: u64,
    surfaces: SurfaceTable,
    models: Vec<CarModel>,
    bot_line: Vec<Vec3>,
    /// A car outside them is put back on the track (see `race_control`).
    bounds: respawn::WorldBounds,
    state: SimState,
    /// The world as the setup built it, which canonical worlds are rebuilt from (shared by the
    /// sims restored from this one).
    blank: Arc<BlankWorld>,
    /// At a canonical tick: that tick and the compact snapshot payload of it (the state the
    /// physics was rebuilt from in the step that led to it).
    canonical: Option<(u32, Vec<u8>)>,
    /// Scratch for the step (the cars' positions after physics), kept so that a step does
    /// not allocate; never part of the state.
    positions: Vec<Vec3>,
}

/// A read-only view of one car, for HUDs, renderers and tests.
#[derive(Clone, Debug, PartialEq)]
#[doc(hidden)]
pub struct CarView {
    /// Chassis position.
    pub position: Vec3,
    /// Chassis orientation.
    pub rotation: glam::Quat,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Forward speed (m/s).
    pub speed: f32,
    /// Engine rpm.
    pub rpm: f32,
    /// Gear.
    pub gear: i8,
    /// In the world (false: taken out before the start, not drawn, not collided with).
    pub present: bool,
}

impl Sim {
    /// Validates the setup and builds the race at tick 0.
    pub fn new(setup: &RaceSetup) -> Result<Sim, SetupError> {
        let (surfaces, models) = Self::prepare(setup)?;
        let mut physics = Physics::new(setup.track.gravity);
        setup
            .track
            .build_terrain(&mut physics, &surfaces)
            .map_err(|error| SetupError::Track {
                track: setup.track.name.clone(),
                error,
            })?;
        let cars: Vec<CarState> = models
            .iter()
            .enumerate()
            .map(|(slot, m)| CarState::spawn(m, slot as u8, &setup.track.grid[slot], &mut physics))
            .collect();
        let state = SimState {
            tick: Tick(0),
            physics,
            bots: vec![BotState::default(); cars.len()],
            cars,
            race: RaceState::new(&setup.track, setup.cars.len() as u8, setup.laps),
            control: vec![CarControl::at_start(&setup.start); setup.cars.len()],
        };
        Ok(Sim {
            fingerprint: setup.fingerprint(),
            bot_line: setup.track.bot_line(),
            bounds: respawn::WorldBounds::of(&state.physics),
            setup: setup.clone(),
            surfaces,
            models,
            blank: Arc::new(BlankWorld::of(&state.physics)),
            state,
            canonical: None,
            positions: Vec::new(),
        })
    }

    fn prepare(setup: &RaceSetup) -> Result<(SurfaceTable, Vec<CarModel>), SetupError> {
        let surfaces = setup.surfaces.resolve().map_err(SetupError::Surfaces)?;
        setup.track.validate(&surfaces).map_err(|error| SetupError::Track {
            track: setup.track.name.clone(),
            error,
        })?;
        if setup.cars.is_empty() || setup.cars.len() > setup.track.grid.len() {
            return Err(SetupError::CarCount {
                cars: setup.cars.len(),
                grid: setup.track.grid.len(),
            });
        }
        if setup.laps == 0 || setup.laps > 100 {
            return Err(SetupError::Laps(setup.laps));
        }
        setup.start.validate().map_err(SetupError::Start)?;
        let models = setup
            .cars
            .iter()
            .enumerate()
            .map(|(slot, e)| {
                CarModel::new(&e.car, &surfaces).map_err(|error| SetupError::Car {
                    slot: slot as u8,
                    car: e.car.name.clone(),
                    error,
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok((surfaces, models))
    }

    /// Rebuilds the race from its setup at tick 0 (the admin's RESTART).
    pub fn restart(&mut self) {
        // The setup was validated when this Sim was built, so building it again cannot fail.
        if let Ok(fresh) = Sim::new(&self.setup) {
            *self = fresh;
        }
    }

    /// The setup this race was built from.
    pub fn setup(&self) -> &RaceSetup {
        &self.setup
    }

    /// The setup's fingerprint.
    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// The current tick.
    pub fn tick(&self) -> Tick {
        self.state.tick
    }

    /// The race state.
    #[doc(hidden)]
    pub fn race(&self) -> &RaceState {
        &self.state.race
    }

    /// Live standings.
    pub fn standings(&self) -> Vec<Standing> {
        self.state.race.standings()
    }

    /// Whether every car has finished.
    pub fn is_over(&self) -> bool {
        self.state.race.over
    }

    /// The physics state (read-only).
    #[doc(hidden)]
    pub fn physics(&self) -> &Physics {
        &self.state.physics
    }

    /// Car states (read-only), in slot order.
    #[doc(hidden)]
    pub fn cars(&self) -> &[CarState] {
        &self.state.cars
    }

    /// Bot memories, in slot order (meaningful for bot slots).
    #[doc(hidden)]
    pub fn bots(&self) -> &[BotState] {
        &self.state.bots
    }

    /// Car models, in slot order.
    #[doc(hidden)]
    pub fn models(&self) -> &[CarModel] {
        &self.models
    }

    /// A view of one car.
    #[doc(hidden)]
    pub fn car_view(&self, slot: u8) -> Option<CarView> {
        let car = self.state.cars.get(slot as usize)?;
        let body = self.state.physics.world.bodies.get(car.body)?;
        Some(CarView {
            position: body.translation(),
            rotation: *body.rotation(),
            velocity: body.linvel(),
            speed: car.forward_speed(&self.state.physics),
            rpm: car.engine_rpm,
            gear: car.gear,
            present: body.is_enabled(),
        })
    }

    /// Poses (position, orientation) of the movable props, in a fixed order (body creation
    /// order), for renderers and for streaming state (the client/server baseline).
    #[doc(hidden)]
    pub fn prop_poses(&self) -> Vec<(Vec3, glam::Quat)> {
        let cars: Vec<_> = self.state.cars.iter().map(|c| c.body).collect();
        self.state
            .physics
            .world
            .bodies
            .iter()
            .filter(|(h, b)| b.is_dynamic() && !cars.contains(h))
            .map(|(_, b)| (b.translation(), *b.rotation()))
            .collect()
    }

    /// Where the bot in `slot` heads: the racing line, or the nearest remaining gate.
    fn route_for<'a>(
        track: &'a TrackSpec,
        line: &'a [Vec3],
        race: &RaceState,
        slot: usize,
        position: Vec3,
    ) -> Route<'a> {
        match track.checkpoint_order {
            CheckpointOrder::Sequential => Route::Line(line),
            CheckpointOrder::Random => {
                let passed = race.cars[slot].passed;
                let finish = Vec3::from(track.finish.position);
                let remaining = || {
                    track
                        .checkpoints
                        .iter()
                        .enumerate()
                        .filter(move |(i, _)| passed & (1 << i) == 0)
                        .map(|(i, g)| (i, Vec3::from(g.position)))
                };
                let nearest_from = |from: Vec3, skip: Option<usize>| {
                    let mut best: Option<(f32, usize, Vec3)> = None;
                    for (i, p) in remaining() {
                        if Some(i) == skip {
                            continue;
                        }
                        let d = (p - from).length_squared();
                        if best.is_none_or(|(bd, _, _)| d < bd) {
                            best = Some((d, i, p));
                        }
                    }
                    best
                };
                match nearest_from(position, None) {
                    Some((_, i, target)) => {
                        let after = nearest_from(target, Some(i)).map_or(finish, |(_, _, p)| p);
                        Route::Goal { target, after }
                    }
                    None => Route::Goal {
                        target: finish,
                        after: finish + (finish - position),
                    },
                }
            }
        }
    }

    /// The input a bot with memory `bot` would give the car in `slot` now, computed from the
    /// state only. The sim drives its bot slots with this; a peer can also drive its own car
    /// with it (keeping `bot` itself) and send the result as its input.
    #[doc(hidden)]
    pub fn drive_bot(&self, slot: u8, bot: &mut BotState) -> PlayerInput {
        let slot = slot as usize;
        let (Some(car), Some(model)) = (self.state.cars.get(slot), self.models.get(slot)) else {
            return PlayerInput::default();
        };
        if self.state.tick.0 < self.setup.start.go_tick() {
            // On the grid a bot revs on the brake, which is no jump start.
            return PlayerInput {
                throttle: 200,
                brake: 255,
                ..PlayerInput::default()
            };
        }
        let body = &self.state.physics.world.bodies[car.body];
        let rot = *body.rotation();
        let view = BotView {
            position: body.translation(),
            forward: rot * Vec3::Z,
            left: rot * Vec3::X,
            up: rot * Vec3::Y,
            speed: car.forward_speed(&self.state.physics),
            gear: car.gear,
            top_gear: drivetrain::top_gear(&model.spec.gearbox),
            rpm: car.engine_rpm,
            min_rpm: model.spec.engine.min_rpm,
            max_rpm: model.spec.engine.max_rpm,
            max_steer: model.max_steer,
            finished: self.state.race.cars[slot].finished,
        };
        let route = Self::route_for(&self.setup.track, &self.bot_line, &self.state.race, slot, view.position);
        bot.drive(&view, route)
    }

    /// Advances the race by one tick with the confirmed inputs of every slot.
    pub fn step(&mut self, inputs: &FrameInputs) -> StepEvents {
        let now = self.state.tick.0;
        let next = self.state.tick.next();
        let mut events = Vec::new();
        for slot in 0..self.state.cars.len().min(64) {
            if inputs.retire & (1u64 << slot) != 0 && self.state.race.retire(slot as u8, &mut events) {
                // A retired car leaves the world, before the start (a knock-out's eliminated
                // car, a player gone from the grid) or during the race (a player gone for
                // good, a vanished host's car): left standing, it was an obstacle the others
                // drove into (bots lost half a minute getting free of one; issue 41, item 8).
                if let Some(body) = self.state.physics.world.bodies.get_mut(self.state.cars[slot].body) {
                    body.set_enabled(false);
                }
            }
        }
        for slot in 0..self.state.cars.len() {
            if !self.present(slot) {
                continue;
            }
            let racing = !self.state.race.cars[slot].finished && !self.state.race.cars[slot].retired;
            let input = match self.setup.cars[slot].driver {
                Driver::Human => inputs.get(slot as u8),
                Driver::Bot => {
                    let mut bot = std::mem::take(&mut self.state.bots[slot]);
                    let input = self.drive_bot(slot as u8, &mut bot);
                    self.state.bots[slot] = bot;
                    input
                }
            };
            if racing {
                self.race_control(slot, now, &input, &mut events);
            }
            let held = self.state.control[slot].held(now);
            let input = if held { race_control::held_input(input) } else { input };
            let model = &self.models[slot];
            self.state.cars[slot].update(model, input, held, &mut self.state.physics, &self.surfaces);
            if held {
                self.hold_in_place(slot);
            }
        }
        if canonical::is_canonical(next.0) {
            self.canonicalize();
        } else {
            self.canonical = None;
        }
        self.finish_step(events)
    }

    /// The rest of a step once the controls are applied: the physics, the race's progress and
    /// what it changes of race control. A compact snapshot's restore runs it too.
    fn finish_step(&mut self, mut events: Vec<RaceEvent>) -> StepEvents {
        let next = self.state.tick.next();
        self.state.physics.step(&self.surfaces);
        self.state.tick = next;
        self.positions.clear();
        let bodies = &self.state.physics.world.bodies;
        self.positions
            .extend(self.state.cars.iter().map(|c| bodies[c.body].translation()));
        self.state
            .race
            .update(&self.setup.track, next, &self.positions, &mut events);
        for e in &events {
            match *e {
                RaceEvent::Checkpoint { slot, index } => {
                    self.state.control[slot as usize].anchor = Anchor::Checkpoint(index)
                }
                RaceEvent::Lap { slot, .. } => self.state.control[slot as usize].anchor = Anchor::Finish,
                _ => {}
            }
        }
        StepEvents { tick: next, events }
    }

    /// The start and respawn rules for one racing car at tick `now`, before its controls are
    /// applied: a jump start is held back; a completed respawn hold moves the car, and so does
    /// leaving the world (off its edge, or fallen through it), hold or not.
    fn race_control(&mut self, slot: usize, now: u32, input: &PlayerInput, events: &mut Vec<RaceEvent>) {
        let at = self.state.physics.world.bodies[self.state.cars[slot].body].translation();
        let lost = !self.bounds.contains(at);
        let rules = self.setup.start;
        let control = &mut self.state.control[slot];
        if now < rules.go_tick() && !control.jump_start && StartRules::is_jump_start(input) {
            control.jump_start = true;
            control.penalise(now, rules.jump_start_penalty_ticks, race_control::HoldReason::JumpStart);
            events.push(RaceEvent::JumpStart { slot: slot as u8 });
        }
        if (control.count_respawn(input) || lost) && !control.held(now) {
            if let Some(pose) = self.respawn_pose(slot) {
                self.state.cars[slot].respawn(&self.models[slot], pose, &mut self.state.physics);
                // A bot starts afresh from where it is put (its old waypoint may lie across
                // the infield, behind another stretch's rails).
                self.state.bots[slot] = BotState::after_respawn();
                let control = &mut self.state.control[slot];
                control.respawns = control.respawns.saturating_add(1);
                control.penalise(now, race_control::RESPAWN_COST_TICKS, race_control::HoldReason::Respawn);
                events.push(RaceEvent::Respawned { slot: slot as u8 });
            } else {
                // Every spot taken: a button still held counts again (a bot that gave up holds
                // it until it is put back).
                self.state.control[slot].respawn_held = 0;
            }
        }
    }

    /// Whether the car in `slot` is in the world (not taken out before the start).
    fn present(&self, slot: usize) -> bool {
        self.state
            .cars
            .get(slot)
            .and_then(|c| self.state.physics.world.bodies.get(c.body))
            .is_some_and(|b| b.is_enabled())
    }

    /// Keeps a held car where it stands: its velocity over the ground and its yaw rate are
    /// cancelled after its tyre forces (a tyre model has no static friction, so locked wheels
    /// alone let a car creep centimetres over a 3 s countdown); it still settles on its springs.
    fn hold_in_place(&mut self, slot: usize) {
        let handle = self.state.cars[slot].body;
        if let Some(body) = self.state.physics.world.bodies.get_mut(handle) {
            let (v, w) = (body.linvel(), body.angvel());
            body.set_linvel(Vec3::new(0.0, v.y, 0.0), true);
            body.set_angvel(Vec3::new(w.x, 0.0, w.z), true);
        }
    }

    /// Where a respawn puts the car in `slot`: on the ground at the last gate it passed (its
    /// grid slot before the first), facing along the track (the racing line there, or toward
    /// the next gate on a random-order track), at the first spot across the gate with no
    /// other car within [`respawn::CLEARANCE`]. `None` when every spot is taken (a held
    /// button then counts its hold again).
    fn respawn_pose(&self, slot: usize) -> Option<respawn::Pose> {
        let track = &self.setup.track;
        let grid = &track.grid[slot];
        let (anchor, heading) = match self.state.control[slot].anchor {
            Anchor::Grid => {
                let yaw = grid.yaw_deg * core::f32::consts::PI / 180.0;
                (
                    Vec3::from(grid.position),
                    Vec3::new(libm::sinf(yaw), 0.0, libm::cosf(yaw)),
                )
            }
            Anchor::Checkpoint(i) => {
                let at = Vec3::from(track.checkpoints.get(i as usize)?.position);
                (at, self.heading_at(slot, at))
            }
            Anchor::Finish => {
                let at = Vec3::from(track.finish.position);
                (at, self.heading_at(slot, at))
            }
        };
        let others: Vec<Vec3> = self
            .state
            .cars
            .iter()
            .enumerate()
            // A car out of the world (retired, knocked out) holds no spot.
            .filter(|(i, _)| *i != slot && self.present(*i))
            .map(|(_, c)| self.state.physics.world.bodies[c.body].translation())
            .collect();
        respawn::find_spot(
            &self.state.physics,
            anchor,
            heading,
            &others,
            self.state.cars[slot].body,
        )
    }

    /// The track's direction at `at` for the car in `slot`: along the racing line near `at`
    /// (sequential order), or toward the car's next gate (random order).
    fn heading_at(&self, slot: usize, at: Vec3) -> Vec3 {
        let track = &self.setup.track;
        let toward = match track.checkpoint_order {
            CheckpointOrder::Sequential => respawn::along_line(&self.bot_line, at),
            CheckpointOrder::Random => match Self::route_for(track, &self.bot_line, &self.state.race, slot, at) {
                Route::Goal { target, .. } => target - at,
                Route::Line(line) => respawn::along_line(line, at),
            },
        };
        let flat = Vec3::new(toward.x, 0.0, toward.z);
        if flat.length_squared() > 1e-6 {
            flat.normalize()
        } else {
            Vec3::Z
        }
    }

    /// For tests of what a car hits: puts the car in `slot` on the ground under `at`, facing
    /// `heading` (horizontal), moving forward at `speed` (m/s). No race does this (a peer that
    /// did would desync), so it is hidden from the API.
    #[doc(hidden)]
    pub fn launch_car(&mut self, slot: u8, at: Vec3, heading: Vec3, speed: f32) -> Option<()> {
        let car = self.state.cars.get(slot as usize)?.body;
        let pose = respawn::find_spot(&self.state.physics, at, heading, &[], car)?;
        self.state.cars[slot as usize].respawn(&self.models[slot as usize], pose, &mut self.state.physics);
        let body = self.state.physics.world.bodies.get_mut(car)?;
        body.set_linvel(pose.rotation * Vec3::Z * speed, true);
        Some(())
    }

    /// Where the car in `slot` should go, for HUD hints (never fed back to a sim): its next gate,
    /// the track's direction where it is, and whether it is far off the racing line.
    pub fn guide(&self, slot: u8) -> Option<respawn::Guide> {
        let car = self.state.cars.get(slot as usize)?;
        let race = self.state.race.cars.get(slot as usize)?;
        let at = self.state.physics.world.bodies.get(car.body)?.translation();
        let track = &self.setup.track;
        let next_gate = match track.checkpoint_order {
            CheckpointOrder::Sequential => track
                .checkpoints
                .get(race.passed.count_ones() as usize)
                .unwrap_or(&track.finish)
                .position
                .into(),
            CheckpointOrder::Random => {
                match Self::route_for(track, &self.bot_line, &self.state.race, slot as usize, at) {
                    Route::Goal { target, .. } => target,
                    Route::Line(_) => track.finish.position.into(),
                }
            }
        };
        let off_line = match track.checkpoint_order {
            CheckpointOrder::Sequential => respawn::distance_to_line(&self.bot_line, at),
            CheckpointOrder::Random => 0.0,
        };
        Some(respawn::Guide {
            next_gate,
            direction: self.heading_at(slot as usize, at),
            off_track: off_line > respawn::OFF_TRACK,
        })
    }

    /// Race control of every car, in slot order (holds, jump starts, respawns).
    #[doc(hidden)]
    pub fn control(&self) -> &[CarControl] {
        &self.state.control
    }

    /// Test aid (`--inject-desync`): perturbs this peer's state once, as a real divergence
    /// would (the first car's velocity changes by 1 mm/s), so desync detection and resync can
    /// be exercised. Never called in a normal race.
    #[doc(hidden)]
    pub fn inject_desync(&mut self) {
        // The compact snapshot of this tick no longer describes the state.
        self.canonical = None;
        if let Some(car) = self.state.cars.first() {
            if let Some(body) = self.state.physics.world.bodies.get_mut(car.body) {
                let v = body.linvel();
                body.set_linvel(v + Vec3::new(0.001, 0.0, 0.0), true);
            }
        }
    }

    /// The state hash of the current tick, with its per-subsystem breakdown.
    #[doc(hidden)]
    pub fn hash_breakdown(&self) -> HashBreakdown {
        let s = &self.state;
        let cars = s
            .cars
            .iter()
            .zip(&s.bots)
            .map(|(car, bot)| {
                let body = &s.physics.world.bodies[car.body];
                hash_value(&(car, bot, body.position(), body.linvel(), body.angvel()))
            })
            .collect();
        // Race control enters the hash once any car has a record other than the plain start's,
        // so races that never use it (no countdown, no respawn) hash as they did before it
        // existed. The respawn anchor alone does not count: it only follows the checkpoint
        // progress that the race state (hashed here) already holds.
        let race = if s.control.iter().all(CarControl::is_idle) {
            hash_value(&(s.tick, &s.race))
        } else {
            hash_value(&(s.tick, &s.race, &s.control))
        };
        HashBreakdown::combine(s.tick.0, s.physics.digest(), cars, race)
    }

    /// The cheap per-tick hash: exactly the state that evolves, read in place without building
    /// any bytes (the tick; every moving body's pose, velocities and sleep flag as raw IEEE
    /// bits, in the body set's order; each car's drivetrain, wheels and controls and its bot;
    /// race state and race control). What it leaves out (static colliders, broad and narrow
    /// phase, islands) follows from what it covers by the next tick or never evolves, so a
    /// desync shows in it at the tick it happens. Peers compare it every tick; the deep
    /// [`Sim::state_hash`] stays for the hash interval, forensics and replays.
    pub fn tick_hash(&self) -> u64 {
        // Destructured without `..`: a field added to the state does not compile until it is
        // hashed here or named as left out.
        let SimState {
            tick,
            physics,
            cars,
            bots,
            race,
            control,
        } = &self.state;
        let mut h = StreamHasher::new();
        h.array(&tick.0.to_le_bytes());
        for (_, body) in physics.world.bodies.iter() {
            if body.is_fixed() {
                continue;
            }
            let pose = body.position();
            let (t, r, v, w) = (pose.translation, pose.rotation, body.linvel(), body.angvel());
            h.floats(&[t.x, t.y, t.z, r.x, r.y, r.z, r.w, v.x, v.y, v.z, w.x, w.y, w.z]);
            h.array(&[u8::from(body.is_sleeping())]);
        }
        for (car, bot) in cars.iter().zip(bots) {
            tick_hash::feed_car(&mut h, car, bot);
        }
        tick_hash::feed_race(&mut h, race);
        for car_control in control {
            tick_hash::feed_control(&mut h, car_control);
        }
        h.finish()
    }

    /// The combined state hash of the current tick.
    pub fn state_hash(&self) -> u64 {
        self.hash_breakdown().total
    }

    /// A copy of this race that steps on bit for bit as this one does on the same inputs: the
    /// rollback's predicted sim, re-stepped from the confirmed state (a clone in memory, no
    /// snapshot's encoding; `lockrace bench rollback` measures it).
    pub fn fork(&self) -> Sim {
        Sim {
            setup: self.setup.clone(),
            fingerprint: self.fingerprint,
            surfaces: self.surfaces.clone(),
            models: self.models.clone(),
            bot_line: self.bot_line.clone(),
            bounds: self.bounds,
            state: SimState {
                tick: self.state.tick,
                physics: self.state.physics.fork(),
                cars: self.state.cars.clone(),
                bots: self.state.bots.clone(),
                race: self.state.race.clone(),
                control: self.state.control.clone(),
            },
            blank: self.blank.clone(),
            canonical: self.canonical.clone(),
            positions: Vec::with_capacity(self.positions.capacity()),
        }
    }

    /// The state as a snapshot (see `snapshot` for the format): at a canonical tick (every
    /// [`canonical::CANONICAL_TICKS`]), the compact form of a few kilobytes; at any other, the
    /// whole state.
    pub fn snapshot(&self) -> Vec<u8> {
        let tick = self.state.tick.0;
        if let Some((_, payload)) = self.canonical.as_ref().filter(|(t, _)| *t == tick) {
            return snapshot::frame(
                snapshot::Header {
                    tick,
                    setup: self.fingerprint,
                    compact: true,
                },
                payload,
            );
        }
        // Serializing plain data into a Vec cannot fail; an empty payload would fail restore loudly.
        let payload = postcard::to_allocvec(&self.state).unwrap_or_default();
        snapshot::frame(
            snapshot::Header {
                tick,
                setup: self.fingerprint,
                compact: false,
            },
            &payload,
        )
    }

    /// Restores a race from a snapshot taken of a race with the same setup. Continues
    /// bit-identically to the race the snapshot was taken from.
    pub fn restore(setup: &RaceSetup, bytes: &[u8]) -> Result<Sim, SnapshotError> {
        // Checked before the race is built, so a foreign or damaged snapshot costs nothing.
        snapshot::unframe(bytes, setup.fingerprint())?;
        // The race as built gives what a restore reuses (surfaces, car models, the blank world).
        let built = Sim::new(setup).map_err(|e| SnapshotError::Inconsistent(e.to_string()))?;
        built.restore_like(bytes)
    }

    /// [`Sim::restore`] for a snapshot of this race's setup, reusing what this sim already
    /// built and checked from the setup (surfaces, car models, the bots' line, the blank world)
    /// instead of building it again. `self` is left as it was.
    #[doc(hidden)]
    pub fn restore_like(&self, bytes: &[u8]) -> Result<Sim, SnapshotError> {
        let (header, payload) = snapshot::unframe(bytes, self.fingerprint)?;
        let mut sim = Sim {
            fingerprint: self.fingerprint,
            bot_line: self.bot_line.clone(),
            bounds: self.bounds,
            setup: self.setup.clone(),
            surfaces: self.surfaces.clone(),
            models: self.models.clone(),
            blank: Arc::clone(&self.blank),
            state: if header.compact {
                self.decode_compact(header, payload)?
            } else {
                self.decode_state(header, payload)?
            },
            canonical: None,
            positions: Vec::new(),
        };
        if header.compact {
            // The state is that of the middle of the step to the canonical tick: finish it.
            sim.finish_step(Vec::new());
            sim.canonical = Some((header.tick, payload.to_vec()));
        }
        Ok(sim)
    }
}
