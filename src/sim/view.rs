//! Read-only views of a race for renderers and HUDs: everything drawn or shown about one tick
//! (car and wheel poses, pedals, engine, props, race progress), copied out of the sim so a
//! renderer on another thread never touches the state. Building a view reads the sim and
//! changes nothing. What the sound needs (pedals, wheel slip, contact impulses) is read here
//! too, view-only: never hashed, never fed back.
//! May import: sim::*, glam, rapier3d.

use glam::{Quat, Vec3};

use crate::sim::physics::collider_tag;
use crate::sim::race::{RaceState, Standing};
use crate::sim::race_control::{CarControl, StartRules};
use crate::sim::respawn::Guide;
use crate::sim::surface::SurfaceId;
use crate::sim::vehicle::spec::EngineSound;
use crate::sim::Sim;

/// One wheel as drawn: where its centre is in the car's frame and how it is turned.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelView {
    /// Centre in the chassis frame (mount point lowered by the uncompressed suspension travel).
    pub center: Vec3,
    /// Radius (m).
    pub radius: f32,
    /// Width (m).
    pub width: f32,
    /// Steering angle (rad, positive turns the wheel left).
    pub steer_angle: f32,
    /// Spin angle (rad), advancing with the wheel's `omega`.
    pub spin_angle: f32,
    /// On the ground at this tick.
    pub contact: bool,
    /// The surface under the wheel (its last contact).
    pub surface: SurfaceId,
    /// How fast the tyre slides over the ground (m/s): the tread's speed against the ground's,
    /// along and across the wheel; 0 in the air. Tyre squeal reads it.
    pub slip: f32,
}

/// The contact impulses on a car's body during one tick (N s), by what it touched.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Impacts {
    /// Other cars.
    pub car: f32,
    /// Fixed terrain: walls, barriers, the ground under a rolled car.
    pub wall: f32,
    /// Movable props.
    pub prop: f32,
}

/// One car at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct CarFrame {
    /// Chassis position.
    pub position: Vec3,
    /// Chassis orientation.
    pub rotation: Quat,
    /// Velocity (m/s).
    pub velocity: Vec3,
    /// Forward speed (m/s).
    pub speed: f32,
    /// Engine speed (rpm).
    pub rpm: f32,
    /// Highest engine speed (rpm), the tachometer's redline.
    pub max_rpm: f32,
    /// The car's top speed on the flat (m/s, an estimate), the speedometer's range.
    pub top_speed: f32,
    /// Gear: -1 reverse, 0 neutral, 1.. forward.
    pub gear: i8,
    /// Foot brake 0..=1 (brake lights).
    pub brake: f32,
    /// Throttle 0..=1 (the engine's load, for its sound).
    pub throttle: f32,
    /// Lowest engine speed (rpm, idle).
    pub min_rpm: f32,
    /// The engine's voice (from the car file).
    #[doc(hidden)]
    pub sound: EngineSound,
    /// Contact impulses on the body this tick.
    pub impacts: Impacts,
    /// In the world (false: taken out before the start; not drawn).
    pub present: bool,
    /// Wheels in spec order.
    pub wheels: Vec<WheelView>,
}

/// The whole race at one tick.
#[derive(Clone, Debug, PartialEq)]
pub struct RaceView {
    /// The tick.
    pub tick: u32,
    /// Cars in slot order.
    pub cars: Vec<CarFrame>,
    /// Movable props (position, orientation) in body creation order, as `Sim::prop_poses`.
    pub props: Vec<(Vec3, Quat)>,
    /// Laps, checkpoints passed, finishes.
    #[doc(hidden)]
    pub race: RaceState,
    /// Live standings.
    pub standings: Vec<Standing>,
    /// How the race starts (the start lights).
    pub start: StartRules,
    /// Race control per car, in slot order (held, jump start, respawns).
    #[doc(hidden)]
    pub control: Vec<CarControl>,
    /// Where each car should go (HUD hints), in slot order.
    pub guides: Vec<Guide>,
}

impl RaceView {
    /// The view of `sim`'s current tick.
    pub fn of(sim: &Sim) -> RaceView {
        let cars = (0..sim.cars().len())
            .filter_map(|slot| {
                let view = sim.car_view(slot as u8)?;
                let state = &sim.cars()[slot];
                let model = &sim.models()[slot];
                let body = sim.physics().world.bodies.get(state.body)?;
                let wheels = model
                    .wheels
                    .iter()
                    .zip(&state.wheels)
                    .map(|(spec, wheel)| {
                        let center = Vec3::from(spec.position) - Vec3::Y * (spec.suspension_length - wheel.compression);
                        let slip = if wheel.contact {
                            // The contact patch: under the centre by the radius.
                            let patch = body.position() * (center - Vec3::Y * spec.radius);
                            let v = body.velocity_at_point(patch);
                            let (sin, cos) = (libm::sinf(wheel.steer_angle), libm::cosf(wheel.steer_angle));
                            let roll = view.rotation * Vec3::new(sin, 0.0, cos);
                            let across = view.rotation * Vec3::new(cos, 0.0, -sin);
                            let along = wheel.omega * spec.radius - v.dot(roll);
                            libm::hypotf(along, v.dot(across))
                        } else {
                            0.0
                        };
                        WheelView {
                            center,
                            radius: spec.radius,
                            width: spec.width,
                            steer_angle: wheel.steer_angle,
                            spin_angle: wheel.spin_angle,
                            contact: wheel.contact,
                            surface: wheel.surface,
                            slip,
                        }
                    })
                    .collect();
                Some(CarFrame {
                    position: view.position,
                    rotation: view.rotation,
                    velocity: view.velocity,
                    speed: view.speed,
                    rpm: view.rpm,
                    max_rpm: model.spec.engine.max_rpm,
                    top_speed: model.top_speed,
                    gear: view.gear,
                    brake: state.brake,
                    throttle: state.throttle,
                    min_rpm: model.spec.engine.min_rpm,
                    sound: model.spec.sound,
                    impacts: impacts_on(sim, body),
                    present: view.present,
                    wheels,
                })
            })
            .collect();
        RaceView {
            tick: sim.tick().0,
            cars,
            props: sim.prop_poses(),
            race: sim.race().clone(),
            standings: sim.standings(),
            start: sim.setup().start,
            control: sim.control().to_vec(),
            guides: (0..sim.cars().len() as u8).filter_map(|s| sim.guide(s)).collect(),
        }
    }

    /// Car poses (position, orientation) in slot order.
    pub fn poses(&self) -> Vec<(Vec3, Quat)> {
        self.cars.iter().map(|c| (c.position, c.rotation)).collect()
    }
}

/// The impulses the last step's contacts put on `body`'s colliders, by what they touched
/// (summed in the narrow phase's order: view-only, so the order of a float sum is harmless).
fn impacts_on(sim: &Sim, body: &rapier3d::prelude::RigidBody) -> Impacts {
    let world = &sim.physics().world;
    let mut impacts = Impacts::default();
    for &own in body.colliders() {
        for pair in world.contact_pairs_with(own) {
            let other = if pair.collider1 == own {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(collider) = world.colliders.get(other) else {
                continue;
            };
            let impulse = pair.total_impulse_magnitude();
            if collider_tag::car_slot(collider.user_data).is_some() {
                impacts.car += impulse;
            } else if collider
                .parent()
                .and_then(|h| world.bodies.get(h))
                .is_some_and(|b| b.is_dynamic())
            {
                impacts.prop += impulse;
            } else {
                impacts.wall += impulse;
            }
        }
    }
    impacts
}
