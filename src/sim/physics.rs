//! The rapier world: owns the `PhysicsWorld` state (bodies, colliders, joints, islands, broad
//! and narrow phase) and steps it with the surface-pair contact table applied through physics
//! hooks. The pipeline is scratch: rapier's serde skips it, so snapshots and hashes never see it.
//! May import: rapier3d, glam, serde, sim::{surface, time, hash}.

use rapier3d::prelude::{
    ActiveHooks, BroadPhaseBvh, BvhOptimizationStrategy, ContactModificationContext, IntegrationParameters,
    PhysicsHooks, PhysicsWorld,
};
use serde::{Deserialize, Serialize};

use crate::sim::hash::StreamHasher;
use crate::sim::surface::{SurfaceId, SurfaceTable};
use crate::sim::time::DT;

/// Solver iterations per step.
pub const SOLVER_ITERATIONS: usize = 2;

/// Hooks every simulated collider enables: the contact table sets friction and restitution.
pub const ACTIVE_HOOKS: ActiveHooks = ActiveHooks::MODIFY_SOLVER_CONTACTS;

/// What a collider's `user_data` says about it: its surface, and whether it belongs to a car.
pub mod collider_tag {
    use crate::sim::surface::SurfaceId;

    const KIND_TERRAIN: u128 = 1 << 16;
    const KIND_CAR: u128 = 2 << 16;
    const KIND_MASK: u128 = 0xff << 16;

    /// Tag of a terrain collider.
    pub fn terrain(surface: SurfaceId) -> u128 {
        KIND_TERRAIN | surface as u128
    }

    /// Tag of a collider of the car in `slot`.
    pub fn car(surface: SurfaceId, slot: u8) -> u128 {
        KIND_CAR | ((slot as u128) << 24) | surface as u128
    }

    /// The surface a tag names.
    pub fn surface(tag: u128) -> SurfaceId {
        (tag & 0xffff) as SurfaceId
    }

    /// The car slot a tag names, if it is a car's.
    pub fn car_slot(tag: u128) -> Option<u8> {
        (tag & KIND_MASK == KIND_CAR).then_some(((tag >> 24) & 0xff) as u8)
    }
}

/// The physics state of a race.
#[derive(Serialize, Deserialize)]
pub struct Physics {
    /// rapier's world; its pipelines are `#[serde(skip)]` scratch.
    pub world: PhysicsWorld,
}

/// Sets each contact's friction and restitution from the pair table.
struct SurfaceHooks<'a> {
    table: &'a SurfaceTable,
}

impl PhysicsHooks for SurfaceHooks<'_> {
    fn modify_solver_contacts(&self, context: &mut ContactModificationContext) {
        let a = collider_tag::surface(context.colliders[context.collider1].user_data);
        let b = collider_tag::surface(context.colliders[context.collider2].user_data);
        let contact = self.table.contact(a, b);
        if let Some(m) = context.rigid_mut() {
            *m.friction = contact.friction;
            *m.restitution = contact.restitution;
        }
    }
}

impl Physics {
    /// An empty world with the given gravity and the fixed tick as its step.
    pub fn new(gravity: [f32; 3]) -> Physics {
        let mut world = PhysicsWorld::new();
        world.gravity = gravity.into();
        world.integration_parameters = IntegrationParameters {
            dt: DT,
            // Cars are single bodies with few contacts: two iterations keep stacks of props
            // stable and halve the solver's share of the tick.
            num_solver_iterations: SOLVER_ITERATIONS,
            ..IntegrationParameters::default()
        };
        // A race scene is small (tens of broad-phase leaves) with most of its moving leaves
        // changing every tick: rapier's incremental optimizer would then rebuild subtrees every
        // step (~15% of a tick). A degraded tree of this size costs far less than that.
        world.broad_phase = BroadPhaseBvh::with_optimization_strategy(BvhOptimizationStrategy::None);
        Physics { world }
    }

    /// A copy of the world that steps on exactly as this one does: every set and phase
    /// cloned (the track's shapes are shared), the pipelines fresh, as a restored snapshot's
    /// are (they are scratch: rapier leaves them out of its own serialization).
    pub fn fork(&self) -> Physics {
        let w = &self.world;
        let mut world = PhysicsWorld::new();
        world.gravity = w.gravity;
        world.integration_parameters = w.integration_parameters;
        world.islands = w.islands.clone();
        world.broad_phase = w.broad_phase.clone();
        world.narrow_phase = w.narrow_phase.clone();
        world.bodies = w.bodies.clone();
        world.colliders = w.colliders.clone();
        world.impulse_joints = w.impulse_joints.clone();
        world.multibody_joints = w.multibody_joints.clone();
        world.soft_bodies = w.soft_bodies.clone();
        Physics { world }
    }

    /// Advances the world by one tick.
    pub fn step(&mut self, table: &SurfaceTable) {
        let hooks = SurfaceHooks { table };
        self.world.step_with_events(&hooks, &());
    }

    /// The deep hash's digest of the world: what evolves (the bodies, the colliders of moving
    /// bodies, the broad and narrow phase, the islands, the joints) as postcard bytes streamed
    /// into xxh3. The static colliders are fixed for the race and left out, as are the
    /// constant parameters: on the circuit the track's trimeshes are 162 kB of the world's
    /// 186, which made this digest cost some 178 us.
    pub fn digest(&self) -> u64 {
        let w = &self.world;
        let mut h = StreamHasher::new();
        h.value(&w.bodies);
        h.value(&w.broad_phase);
        h.value(&w.narrow_phase);
        h.value(&w.islands);
        h.value(&w.impulse_joints);
        h.value(&w.multibody_joints);
        for (handle, collider) in w.colliders.iter() {
            let moving = collider
                .parent()
                .and_then(|body| w.bodies.get(body))
                .is_some_and(|body| !body.is_fixed());
            if moving {
                h.value(&(handle, collider));
            }
        }
        h.finish()
    }

    /// The surface of a collider.
    pub fn surface_of(&self, collider: rapier3d::prelude::ColliderHandle) -> SurfaceId {
        self.world
            .colliders
            .get(collider)
            .map(|c| collider_tag::surface(c.user_data))
            .unwrap_or(0)
    }
}
