//! The canonical form the physics is put into every [`CANONICAL_TICKS`] ticks, and the compact
//! snapshot it allows.
//!
//! rapier's world holds much that a snapshot would have to carry for a restore to continue bit
//! for bit, and that the race itself hardly needs: the broad phase's tree (its shape orders the
//! contact pairs), the narrow phase's contact graph with its warm-start impulses, the islands,
//! the static colliders. So in the step that leads to a canonical tick, after the cars' controls
//! and before the physics, every peer throws those away alike: the world is rebuilt from the
//! one the race setup built ([`BlankWorld`], before its first step) and, for each moving body,
//! only what evolves ([`BodyRecord`]: pose, velocities, enabled, sleep state). The physics step
//! that follows is then that of a fresh world, on every peer the same, and a snapshot of the
//! canonical tick needs only those records and the sim's own state (cars, bots, race, race
//! control): a few kilobytes, where the whole world is some 30.
//!
//! What it costs the race: once every half second, the contact solver starts cold (no
//! warm-start), like at the start. Cars ride on ray-cast wheels, so this touches only bodies
//! in contact (a car against a barrier or a prop, a prop resting on the ground).
//! May import: rapier3d, glam, serde, postcard, sim (the `Sim` it canonicalizes and restores),
//! sim::{physics, snapshot, vehicle, bot, race, race_control, time}.

use glam::{Quat, Vec3};
use rapier3d::dynamics::RigidBodyActivation;
use rapier3d::math::Pose;
use rapier3d::prelude::{
    BroadPhaseBvh, ColliderSet, ImpulseJointSet, IntegrationParameters, IslandManager, MultibodyJointSet, NarrowPhase,
    PhysicsWorld, RigidBodySet, SoftBodySet,
};
use serde::{Deserialize, Serialize};

use crate::sim::bot::BotState;
use crate::sim::physics::Physics;
use crate::sim::race::RaceState;
use crate::sim::race_control::CarControl;
use crate::sim::snapshot::{Header, SnapshotError};
use crate::sim::time::Tick;
use crate::sim::vehicle::CarState;
use crate::sim::{Sim, SimState};

/// Every this many ticks (half a second) the physics is put into its canonical form, in the
/// step that leads to the tick. Snapshots of these ticks are compact.
pub const CANONICAL_TICKS: u32 = 30;

/// Whether `tick` is a canonical tick (tick 0, the race as built, is one too).
pub fn is_canonical(tick: u32) -> bool {
    tick.is_multiple_of(CANONICAL_TICKS)
}

/// The world the race setup built, before its first step: what every canonical world is
/// rebuilt from. Its static colliders share their shapes with the race's (rapier's shapes are
/// reference-counted), so keeping it costs little.
#[derive(Clone)]
pub struct BlankWorld {
    gravity: Vec3,
    parameters: IntegrationParameters,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    /// Bodies that are not fixed: one [`BodyRecord`] each.
    moving: u32,
}

/// What evolves of one moving body: all a canonical world keeps of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BodyRecord {
    /// Translation x, y, z, then the rotation's x, y, z, w.
    pub pose: [f32; 7],
    /// Linear velocity.
    pub linvel: [f32; 3],
    /// Angular velocity.
    pub angvel: [f32; 3],
    /// In the world (a car taken out before the start is not).
    pub enabled: bool,
    /// Sleep state and timers (rapier's own record of them, so a resting body falls asleep on
    /// the same tick whether or not the world was rebuilt under it).
    pub activation: RigidBodyActivation,
}

/// Farthest a body may be from the origin (m): tracks span a few kilometres.
const MAX_COORD: f32 = 1.0e5;
/// Fastest a body may move (m/s, rad/s).
const MAX_SPEED: f32 = 1.0e4;
/// Largest sleep threshold or timer (m/s, rad/s, s).
const MAX_ACTIVATION: f32 = 1.0e6;

impl BodyRecord {
    /// Whether it can be put into a world: bounded finite numbers and a unit rotation.
    fn is_sound(&self) -> bool {
        let a = &self.activation;
        let within = |values: &[f32], bound: f32| values.iter().all(|v| v.is_finite() && v.abs() <= bound);
        let [x, y, z, qx, qy, qz, qw] = self.pose;
        within(&[x, y, z], MAX_COORD)
            && within(&self.linvel, MAX_SPEED)
            && within(&self.angvel, MAX_SPEED)
            && within(
                &[
                    a.normalized_linear_threshold,
                    a.angular_threshold,
                    a.time_until_sleep,
                    a.time_since_can_sleep,
                ],
                MAX_ACTIVATION,
            )
            && ((qx * qx + qy * qy + qz * qz + qw * qw) - 1.0).abs() < 1e-3
    }
}

impl BlankWorld {
    /// The world as it stands (call it on the world the setup built, before its first step).
    pub fn of(physics: &Physics) -> BlankWorld {
        let w = &physics.world;
        BlankWorld {
            gravity: w.gravity,
            parameters: w.integration_parameters,
            islands: w.islands.clone(),
            broad_phase: w.broad_phase.clone(),
            narrow_phase: w.narrow_phase.clone(),
            bodies: w.bodies.clone(),
            colliders: w.colliders.clone(),
            multibody_joints: w.multibody_joints.clone(),
            soft_bodies: w.soft_bodies.clone(),
            moving: w.bodies.iter().filter(|(_, b)| !b.is_fixed()).count() as u32,
        }
    }

    /// How many records a world needs.
    pub fn moving(&self) -> u32 {
        self.moving
    }

    /// Whether a whole-state snapshot's world is this race's: the same bodies (each of the same
    /// kind) and colliders (each on the same body), the fixed ones where they were built with
    /// the same extent, and every moving body finite and bounded (as a compact record must be).
    /// Its contact caches and islands are its own: those only say how it got there.
    pub fn same_world(&self, physics: &Physics) -> Result<(), String> {
        let w = &physics.world;
        if w.bodies.len() != self.bodies.len() || w.colliders.len() != self.colliders.len() {
            return Err(format!(
                "{} bodies and {} colliders, the race has {} and {}",
                w.bodies.len(),
                w.colliders.len(),
                self.bodies.len(),
                self.colliders.len()
            ));
        }
        let bodies_match = self.bodies.iter().all(|(h, b)| {
            w.bodies
                .get(h)
                .is_some_and(|o| o.body_type() == b.body_type() && (!b.is_fixed() || o.position() == b.position()))
        });
        let colliders_match = self.colliders.iter().all(|(h, c)| {
            w.colliders.get(h).is_some_and(|o| {
                let fixed = c
                    .parent()
                    .is_none_or(|p| self.bodies.get(p).is_some_and(|b| b.is_fixed()));
                o.parent() == c.parent()
                    && (!fixed || (o.position() == c.position() && o.compute_aabb() == c.compute_aabb()))
            })
        });
        if !bodies_match || !colliders_match {
            return Err("its world is not this race's: a body or collider differs from the one built".into());
        }
        match records(physics).iter().position(|r| !r.is_sound()) {
            Some(i) => Err(format!(
                "moving body {i}: a non-finite or out-of-range pose, velocity or sleep timer"
            )),
            None => Ok(()),
        }
    }

    /// The bodies as built (handles and kinds), for checking a snapshot's cars against.
    pub fn bodies(&self) -> &RigidBodySet {
        &self.bodies
    }

    /// A world rebuilt from this one with each moving body (in the body set's order) put into
    /// the state of its record. The same records give the same world, bit for bit.
    pub fn rebuild(&self, records: &[BodyRecord]) -> Result<Physics, String> {
        if records.len() != self.moving as usize {
            return Err(format!(
                "{} moving bodies recorded, the race has {}",
                records.len(),
                self.moving
            ));
        }
        if let Some(i) = records.iter().position(|r| !r.is_sound()) {
            return Err(format!(
                "moving body {i}: a non-finite or out-of-range pose, velocity or sleep timer, or a rotation that is not a unit"
            ));
        }
        let mut world = PhysicsWorld::new();
        world.gravity = self.gravity;
        world.integration_parameters = self.parameters;
        world.islands = self.islands.clone();
        world.broad_phase = self.broad_phase.clone();
        world.narrow_phase = self.narrow_phase.clone();
        world.bodies = self.bodies.clone();
        world.colliders = self.colliders.clone();
        world.impulse_joints = ImpulseJointSet::new();
        world.multibody_joints = self.multibody_joints.clone();
        world.soft_bodies = self.soft_bodies.clone();
        let handles: Vec<_> = world
            .bodies
            .iter()
            .filter(|(_, b)| !b.is_fixed())
            .map(|(h, _)| h)
            .collect();
        for (handle, record) in handles.into_iter().zip(records) {
            let Some(body) = world.bodies.get_mut(handle) else {
                continue;
            };
            let [x, y, z, qx, qy, qz, qw] = record.pose;
            body.set_enabled(record.enabled);
            body.set_position(
                Pose::from_parts(Vec3::new(x, y, z), Quat::from_xyzw(qx, qy, qz, qw)),
                false,
            );
            body.set_linvel(Vec3::from(record.linvel), false);
            body.set_angvel(Vec3::from(record.angvel), false);
            // A body that slept goes in awake, already eligible for sleep (its timers say so):
            // in a fresh world every resting contact starts, and rapier wakes a sleeping body
            // at a contact's start, then steps it without the contact. Awake, its contacts are
            // solved in the step, and rapier puts it back to sleep at the step's end.
            let mut activation = record.activation;
            if activation.sleeping {
                activation.sleeping = false;
                activation.time_since_can_sleep = activation.time_since_can_sleep.max(activation.time_until_sleep);
            }
            *body.activation_mut() = activation;
        }
        Ok(Physics { world })
    }
}

/// The records of a world's moving bodies, in the body set's order.
pub fn records(physics: &Physics) -> Vec<BodyRecord> {
    physics
        .world
        .bodies
        .iter()
        .filter(|(_, b)| !b.is_fixed())
        .map(|(_, b)| {
            let pose = b.position();
            let (t, r, v, w) = (pose.translation, pose.rotation, b.linvel(), b.angvel());
            BodyRecord {
                pose: [t.x, t.y, t.z, r.x, r.y, r.z, r.w],
                linvel: v.into(),
                angvel: w.into(),
                enabled: b.is_enabled(),
                activation: *b.activation(),
            }
        })
        .collect()
}

/// A compact snapshot's payload as written: the sim's state in the middle of the step that
/// leads to the canonical tick (controls applied, physics not yet stepped), with the moving
/// bodies as records.
#[derive(Serialize)]
pub(crate) struct CompactRef<'a> {
    pub tick: Tick,
    pub cars: &'a [CarState],
    pub bots: &'a [BotState],
    pub race: &'a RaceState,
    pub control: &'a [CarControl],
    pub bodies: &'a [BodyRecord],
}

/// A compact snapshot's payload as read.
#[derive(Deserialize)]
pub(crate) struct Compact {
    pub tick: Tick,
    pub cars: Vec<CarState>,
    pub bots: Vec<BotState>,
    pub race: RaceState,
    pub control: Vec<CarControl>,
    pub bodies: Vec<BodyRecord>,
}

impl Sim {
    /// Puts the physics into its canonical form (in the step to a canonical tick, after the
    /// controls, before the physics) and keeps the compact snapshot payload of the tick.
    pub(super) fn canonicalize(&mut self) {
        let bodies = records(&self.state.physics);
        let canonical_tick = self.state.tick.0 + 1;
        let s = &self.state;
        let compact = CompactRef {
            tick: s.tick,
            cars: &s.cars,
            bots: &s.bots,
            race: &s.race,
            control: &s.control,
            bodies: &bodies,
        };
        // Serializing plain data into a Vec cannot fail; an empty payload would fail a restore
        // loudly.
        let payload = postcard::to_allocvec(&compact).unwrap_or_default();
        match self.blank.rebuild(&bodies) {
            Ok(physics) => {
                self.state.physics = physics;
                self.canonical = Some((canonical_tick, payload));
            }
            // Only a body gone non-finite can refuse (rapier then has it quarantined already);
            // the world goes on as it is, on every peer alike, and this tick has no compact
            // snapshot.
            Err(_) => self.canonical = None,
        }
    }

    /// The state in a compact snapshot's payload, checked against the setup it claims, with
    /// the world rebuilt from its records: the state of the middle of the step to the tick the
    /// header names.
    pub(super) fn decode_compact(&self, header: Header, payload: &[u8]) -> Result<SimState, SnapshotError> {
        let c: Compact = crate::sim::snapshot::decode_whole(payload)?;
        if !is_canonical(header.tick) || c.tick.0.checked_add(1) != Some(header.tick) {
            return Err(SnapshotError::Inconsistent(format!(
                "a compact snapshot of tick {} holds the step from tick {}: it must be a canonical tick's (every {CANONICAL_TICKS}), from the tick before",
                header.tick, c.tick.0
            )));
        }
        let physics = self.blank.rebuild(&c.bodies).map_err(SnapshotError::Inconsistent)?;
        let state = SimState {
            tick: c.tick,
            physics,
            cars: c.cars,
            bots: c.bots,
            race: c.race,
            control: c.control,
        };
        self.check_parts(&state, self.blank.bodies())?;
        Ok(state)
    }
}
