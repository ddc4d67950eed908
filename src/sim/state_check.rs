//! Checking a state that came from outside (a host's snapshot, a replay's keyframe) against the
//! race this sim was built from, before it is adopted: the counts, the race state, each car's
//! controls, gear, engine and wheels, each bot's timers, and for a whole-state snapshot that its
//! world is this race's own (the same bodies and colliders, the terrain where it was built) with
//! every moving body finite and bounded. A hostile snapshot is refused here, not trusted.
//! May import: rapier3d, sim::{canonical, snapshot, vehicle, bot, race, surface}.

use super::*;

/// Fastest a wheel may spin (rad/s: 2,000 is over 2,000 km/h on a 0.3 m wheel).
const MAX_WHEEL_SPIN: f32 = 2000.0;
/// Largest wheel angle a state may hold (rad; a spin angle is kept within a turn).
const MAX_WHEEL_ANGLE: f32 = 16.0;
/// Largest suspension compression or tyre load a state may hold (m, N).
const MAX_COMPRESSION: f32 = 10.0;
const MAX_LOAD: f32 = 1.0e7;

/// The parts of a state a test may edit before it is sealed as a snapshot
/// ([`Sim::snapshot_edited`]).
#[doc(hidden)]
pub struct StateParts<'a> {
    /// The physics world.
    pub physics: &'a mut Physics,
    /// The cars.
    pub cars: &'a mut [CarState],
    /// The bots' memories.
    pub bots: &'a mut [BotState],
    /// The race.
    pub race: &'a mut race::RaceState,
}

impl Sim {
    /// Test and fuzzing aid: a whole-state snapshot of this state with its race state edited by
    /// `edit` (sealed like a real one), to check what [`Sim::restore`] makes of well-formed but
    /// inconsistent states. Never called in a normal race.
    #[doc(hidden)]
    pub fn snapshot_with_race(&self, edit: impl FnOnce(&mut race::RaceState)) -> Vec<u8> {
        self.snapshot_edited(|parts| edit(parts.race))
    }

    /// [`Sim::snapshot_with_race`] for any part of the state: the world, the cars, the bots.
    #[doc(hidden)]
    pub fn snapshot_edited(&self, edit: impl FnOnce(StateParts<'_>)) -> Vec<u8> {
        // A deep copy through its own encoding (the physics world is not `Clone`).
        let bytes = postcard::to_allocvec(&self.state).unwrap_or_default();
        let Ok(mut state) = postcard::from_bytes::<SimState>(&bytes) else {
            return Vec::new();
        };
        edit(StateParts {
            physics: &mut state.physics,
            cars: &mut state.cars,
            bots: &mut state.bots,
            race: &mut state.race,
        });
        let payload = postcard::to_allocvec(&state).unwrap_or_default();
        snapshot::frame(
            snapshot::Header {
                tick: state.tick.0,
                setup: self.fingerprint,
                compact: false,
            },
            &payload,
        )
    }

    /// The state in a full snapshot's payload, checked against the setup it claims and the
    /// world this sim was built with.
    pub(super) fn decode_state(&self, header: snapshot::Header, payload: &[u8]) -> Result<SimState, SnapshotError> {
        let state: SimState = snapshot::decode_whole(payload)?;
        if state.tick.0 != header.tick {
            return Err(SnapshotError::Inconsistent(format!(
                "header says tick {} but the state is at tick {}",
                header.tick, state.tick.0
            )));
        }
        self.blank
            .same_world(&state.physics)
            .map_err(SnapshotError::Inconsistent)?;
        self.check_parts(&state, &state.physics.world.bodies)?;
        Ok(state)
    }

    /// Checks a decoded state against the setup: as many cars, bots, race records and race
    /// controls as the setup has cars, a race state that fits the track and the tick, each
    /// car's body a dynamic body of `bodies`, its controls, gear, engine and wheels in range and
    /// its wheels its model's, each bot's timers within their own bounds.
    pub(super) fn check_parts(
        &self,
        state: &SimState,
        bodies: &rapier3d::prelude::RigidBodySet,
    ) -> Result<(), SnapshotError> {
        let setup = &self.setup;
        let n = setup.cars.len();
        if state.cars.len() != n || state.bots.len() != n || state.race.cars.len() != n || state.control.len() != n {
            return Err(SnapshotError::Inconsistent(format!(
                "the setup has {n} cars, the state a different number"
            )));
        }
        state
            .race
            .check(&setup.track, n, setup.laps, state.tick.0)
            .map_err(SnapshotError::Inconsistent)?;
        for (slot, (car, model)) in state.cars.iter().zip(&self.models).enumerate() {
            let body_ok = bodies.get(car.body).is_some_and(|b| b.is_dynamic());
            if !body_ok || !self.car_is_sound(car, model) {
                return Err(SnapshotError::Inconsistent(format!(
                    "car {slot} does not match its spec"
                )));
            }
        }
        if let Some(slot) = state.bots.iter().position(|b| !b.is_sound()) {
            return Err(SnapshotError::Inconsistent(format!(
                "bot {slot}'s timers are out of range"
            )));
        }
        Ok(())
    }

    /// A car's controls within their travel, a gear its gearbox has, a finite engine speed up
    /// to twice its limit, its model's wheels each with finite, bounded spin, angles,
    /// compression and load on a surface that exists.
    fn car_is_sound(&self, car: &CarState, model: &CarModel) -> bool {
        let within = |v: f32, lo: f32, hi: f32| v.is_finite() && v >= lo && v <= hi;
        let controls = [car.steer, car.throttle, car.brake, car.handbrake, car.clutch];
        let top = vehicle::drivetrain::top_gear(&model.spec.gearbox);
        let surfaces = self.surfaces.count();
        controls.iter().all(|v| within(*v, -1.0, 1.0))
            && (-1..=top).contains(&car.gear)
            && within(car.engine_rpm, 0.0, 2.0 * model.spec.engine.max_rpm)
            && car.wheels.len() == model.wheels.len()
            && car.wheels.iter().all(|w| {
                within(w.omega, -MAX_WHEEL_SPIN, MAX_WHEEL_SPIN)
                    && within(w.spin_angle, -MAX_WHEEL_ANGLE, MAX_WHEEL_ANGLE)
                    && within(w.steer_angle, -MAX_WHEEL_ANGLE, MAX_WHEEL_ANGLE)
                    && within(w.compression, -MAX_COMPRESSION, MAX_COMPRESSION)
                    && within(w.load, 0.0, MAX_LOAD)
                    && usize::from(w.surface) < surfaces
            })
    }
}
