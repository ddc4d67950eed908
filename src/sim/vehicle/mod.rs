//! Cars: the per-car simulation state and the per-tick forces of the ray-cast wheel model
//! (suspension, drivetrain, wheel spin with brakes, tyre forces on the friction circle, aero
//! drag, rolling resistance, righting force). One rigid body per car; wheels are state kept
//! here, not bodies. The formulas are written out in `docs/vehicle.md`.
//!
//! Car frame: +z forward, +y up, +x left (right-handed). Positive steer turns right.
//! May import: rapier3d, glam, libm, serde, sim::{physics, surface, input, time, track, validate, respawn}.

pub mod drivetrain;
pub mod spec;
pub mod tyre;

use glam::{Quat, Vec3};
use rapier3d::parry::bounding_volume::Aabb;
use rapier3d::prelude::{ColliderBuilder, ColliderHandle, QueryFilter, Ray, RigidBodyBuilder, RigidBodyHandle};
use serde::{Deserialize, Serialize};

use crate::sim::input::{
    PlayerInput, BUTTON_ASSIST, BUTTON_AUTO, BUTTON_HANDBRAKE, BUTTON_RIGHTING, BUTTON_SHIFT_DOWN, BUTTON_SHIFT_UP,
};
use crate::sim::physics::{collider_tag, Physics, ACTIVE_HOOKS};
use crate::sim::surface::{SurfaceId, SurfaceTable};
use crate::sim::time::DT;
use crate::sim::track::{rotation_from_degrees, GridSlot};
use crate::sim::validate::SpecError;
use spec::{CarSpec, ResolvedWheel, MAX_WHEELS, NEGLIGIBLE_MASS};

/// Below this forward speed (m/s) the slip ratio's denominator is held, so slips stay finite.
const LONGITUDINAL_SPEED_FLOOR: f32 = 1.0;
/// Largest suspension compression rate the damper sees (m/s); a wheel landing is not a spike.
const MAX_COMPRESSION_RATE: f32 = 4.0;
/// The car's up axis must point below this height for the righting force to act.
const RIGHTING_UP_LIMIT: f32 = 0.5;
/// Most colliders near one car that its wheel rays are tested against.
const MAX_NEAR: usize = 32;

/// What is derived once from a car spec: resolved wheels, surface ids, constants.
#[derive(Clone, Debug, PartialEq)]
pub struct CarModel {
    /// The spec it came from.
    pub spec: CarSpec,
    /// Wheels with defaults applied.
    pub wheels: Vec<ResolvedWheel>,
    /// Tyre surface id.
    pub tyre_surface: SurfaceId,
    /// Body surface id.
    pub body_surface: SurfaceId,
    /// Largest steering angle (rad).
    pub max_steer: f32,
    /// Lateral peak slip angle (rad).
    pub peak_slip_angle: f32,
    /// Number of THRUST wheels.
    pub thrust_wheels: u8,
    /// Half the track width, where the righting force pushes (m).
    pub half_width: f32,
    /// [`CarModel::top_speed_estimate`], computed once (m/s).
    pub top_speed: f32,
}

impl CarModel {
    /// How high above the ground the chassis origin is put when the car is placed (spawn,
    /// respawn): its wheels hang at full travel and just miss the ground.
    pub fn drop_height(&self) -> f32 {
        let hang = self
            .spec
            .resolved_wheels()
            .iter()
            .map(|w| w.suspension_length + w.radius - w.position[1])
            .fold(0.0f32, f32::max);
        hang + 0.05
    }

    /// The speed (m/s) at which full throttle in the best gear no longer beats the aero drag:
    /// the car's top speed on the flat, ignoring rolling resistance (so a little above what it
    /// reaches). For dials and HUDs; the sim never reads it.
    pub fn top_speed_estimate(&self) -> f32 {
        let spec = &self.spec;
        let radius = self.wheels.iter().find(|w| w.thrust).map_or(0.3, |w| w.radius);
        let push = |v: f32| {
            (1..=drivetrain::top_gear(&spec.gearbox))
                .filter_map(|g| {
                    let ratio = drivetrain::gear_ratio(&spec.gearbox, g) * spec.gearbox.final_drive;
                    let rpm = v / radius * ratio * RAD_S_TO_RPM;
                    (rpm <= spec.engine.max_rpm)
                        .then(|| drivetrain::max_torque(&spec.engine, rpm) * ratio * spec.gearbox.efficiency / radius)
                })
                .fold(0.0f32, f32::max)
        };
        // Drive beats drag below the top speed and not above it: bisect (cheap enough to run
        // whenever a model is built, restores included).
        let (mut lo, mut hi) = (0.0f32, 150.0f32);
        for _ in 0..24 {
            let mid = 0.5 * (lo + hi);
            if push(mid) > spec.drag * mid * mid {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// Validates the spec against the surface table and derives the model.
    pub fn new(spec: &CarSpec, surfaces: &SurfaceTable) -> Result<CarModel, SpecError> {
        spec.validate()?;
        let surface = |field: &str, name: &str| {
            surfaces
                .id(name)
                .ok_or_else(|| SpecError::new(field, format!("unknown surface {name:?}")))
        };
        let wheels = spec.resolved_wheels();
        let half_width = wheels.iter().map(|w| w.position[0].abs()).fold(0.3f32, f32::max);
        let mut model = CarModel {
            tyre_surface: surface("tyre_surface", &spec.tyre_surface)?,
            body_surface: surface("body_surface", &spec.body_surface)?,
            max_steer: spec.steering.max_angle_deg.to_radians(),
            peak_slip_angle: spec.tyre.peak_slip_angle_deg.to_radians(),
            thrust_wheels: wheels.iter().filter(|w| w.thrust).count() as u8,
            half_width,
            wheels,
            spec: spec.clone(),
            top_speed: 0.0,
        };
        model.top_speed = model.top_speed_estimate();
        Ok(model)
    }
}

/// One wheel's state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WheelState {
    /// Spin (rad/s), positive rolling forward.
    pub omega: f32,
    /// Spin angle for drawing (rad, 0..2 pi).
    pub spin_angle: f32,
    /// Steering angle (rad, positive turns the wheel left).
    pub steer_angle: f32,
    /// Suspension compression (m).
    pub compression: f32,
    /// Normal load on the tyre (N); 0 in the air.
    pub load: f32,
    /// Whether the wheel touches something.
    pub contact: bool,
    /// Surface under the wheel (meaningful with `contact`).
    pub surface: SurfaceId,
}

/// One car's simulation state (serialized and hashed with the physics state).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CarState {
    /// The chassis body.
    pub body: RigidBodyHandle,
    /// Steering position, -1 (left) ..= 1 (right), converging toward the player's target.
    pub steer: f32,
    /// Throttle position 0..=1.
    pub throttle: f32,
    /// Foot brake position 0..=1.
    pub brake: f32,
    /// Handbrake 0 or 1.
    pub handbrake: f32,
    /// Gear: -1 reverse, 0 neutral, 1.. forward.
    pub gear: i8,
    /// Clutch opening 0 (closed) ..= 1 (open), open during a gear change.
    pub clutch: f32,
    /// Engine speed (rpm).
    pub engine_rpm: f32,
    /// Buttons of the previous tick, so shifts act on the press.
    pub prev_buttons: u8,
    /// The wheels, in spec order.
    pub wheels: Vec<WheelState>,
}

/// A wheel's ground contact found by its suspension ray.
#[derive(Copy, Clone)]
struct Contact {
    point: Vec3,
    normal: Vec3,
    compression: f32,
    surface: SurfaceId,
    /// The dynamic body under the wheel, which takes the reaction.
    ground_body: Option<RigidBodyHandle>,
}

/// An impulse to apply after all wheels are computed.
#[derive(Copy, Clone)]
struct Push {
    body: RigidBodyHandle,
    impulse: Vec3,
    point: Vec3,
}

/// The chassis as this tick's forces start from (read once, before any impulse).
struct Chassis {
    pose: rapier3d::math::Pose,
    up: Vec3,
    linvel: Vec3,
    angvel: Vec3,
    com: Vec3,
    mass: f32,
}

impl Chassis {
    fn of(b: &rapier3d::dynamics::RigidBody) -> Chassis {
        let (pose, linvel, angvel, com, mass) = (*b.position(), b.linvel(), b.angvel(), b.center_of_mass(), b.mass());
        let rot: Quat = pose.rotation;
        Chassis {
            pose,
            up: rot * Vec3::Y,
            linvel,
            angvel,
            com,
            mass,
        }
    }

    /// The chassis's velocity at a world point.
    fn velocity_at(&self, p: Vec3) -> Vec3 {
        self.linvel + self.angvel.cross(p - self.com)
    }
}

/// What the wheels of this tick work from: the suspension's contacts and loads, the
/// drivetrain's torque, and whether the driving assists are on.
struct WheelStep<'a> {
    contacts: &'a [Option<Contact>; MAX_WHEELS],
    loads: &'a [f32; MAX_WHEELS],
    torque: drivetrain::DriveTorque,
    assist: bool,
}

/// Automatic gearbox: shift up at this fraction of the rev range.
const AUTO_UP: f32 = 0.9;
/// Shift down below this fraction of the rev range with the throttle closed, and this much
/// higher with it wide open.
const AUTO_DOWN: f32 = 0.3;
const AUTO_KICKDOWN: f32 = 0.35;
/// A downshift must leave the engine below this fraction of the upshift speed.
const AUTO_NO_HUNT: f32 = 0.92;
/// Slower than this over the ground (m/s): the car stands.
const AUTO_STANDSTILL_SPEED: f32 = 0.5;
/// Stability assist: the steering lock falls with speed as `1 / (1 + (v / ASSIST_LOCK_SPEED)^2)`
/// (half lock at this speed, m/s), never below `ASSIST_MIN_LOCK` of the full lock ...
const ASSIST_LOCK_SPEED: f32 = 16.0;
const ASSIST_MIN_LOCK: f32 = 0.25;
/// ... the wheel returns to centre this many times faster than it turns in ...
const ASSIST_RETURN: f32 = 2.0;
/// ... a driven wheel spinning faster than this slip ratio loses drive in proportion, down to
/// `ASSIST_TC_KEEP` of it at twice the ratio (traction control) ...
const ASSIST_TC_SLIP: f32 = 0.25;
const ASSIST_TC_KEEP: f32 = 0.3;
/// ... and a braked wheel locking beyond this slip ratio `ASSIST_ABS_KEEP` of its foot brake.
const ASSIST_ABS_SLIP: f32 = 0.25;
const ASSIST_ABS_KEEP: f32 = 0.4;
/// rad/s to rpm.
const RAD_S_TO_RPM: f32 = 60.0 / (2.0 * core::f32::consts::PI);

/// Moves `value` toward `target` by at most `step`.
fn approach(value: f32, target: f32, step: f32) -> f32 {
    if value < target {
        (value + step).min(target)
    } else {
        (value - step).max(target)
    }
}

/// Moves `omega` toward zero by at most `step` (>= 0), never past it: a brake stops a wheel
/// but never reverses it.
fn toward_zero(omega: f32, step: f32) -> f32 {
    if omega > 0.0 {
        (omega - step).max(0.0)
    } else {
        (omega + step).min(0.0)
    }
}

impl CarState {
    /// Creates the chassis body on a grid slot and returns the car's initial state.
    pub fn spawn(model: &CarModel, slot: u8, grid: &GridSlot, physics: &mut Physics) -> CarState {
        let spec = &model.spec;
        let pose = rapier3d::math::Pose::from_parts(
            Vec3::from(grid.position) + Vec3::Y * model.drop_height(),
            rotation_from_degrees([grid.yaw_deg, 0.0, 0.0]),
        );
        let body = physics
            .world
            .insert_body(RigidBodyBuilder::dynamic().pose(pose).angular_damping(0.2));
        for b in &spec.chassis {
            let local = rapier3d::math::Pose::from_parts(Vec3::from(b.position), rotation_from_degrees(b.rotation));
            physics.world.insert_collider(
                ColliderBuilder::cuboid(b.size[0] * 0.5, b.size[1] * 0.5, b.size[2] * 0.5)
                    .position(local)
                    .mass(b.mass.unwrap_or(NEGLIGIBLE_MASS))
                    .user_data(collider_tag::car(model.body_surface, slot))
                    .active_hooks(ACTIVE_HOOKS),
                Some(body),
            );
        }
        CarState {
            body,
            steer: 0.0,
            throttle: 0.0,
            brake: 0.0,
            handbrake: 0.0,
            gear: 1,
            clutch: 0.0,
            engine_rpm: spec.engine.min_rpm,
            prev_buttons: 0,
            wheels: vec![WheelState::default(); model.wheels.len()],
        }
    }

    /// The gear the automatic gearbox wants now, from the car's speed over the ground (so a
    /// spinning wheel does not shift it up early, nor a locked one down) and this tick's
    /// pedals: up near the top of the rev range under throttle; down when the revs sag
    /// (earlier the more throttle: kick-down) and the lower gear would still be well below the
    /// upshift point (no hunting); into first from neutral or reverse when "throttle" is held at
    /// a standstill, into reverse when only the brake is. Never while a shift is under way.
    fn auto_gear(&self, model: &CarModel, input: &PlayerInput, ground_speed: f32) -> i8 {
        let spec = &model.spec;
        if self.clutch > 0.0 {
            return self.gear;
        }
        let (min, max) = (spec.engine.min_rpm, spec.engine.max_rpm);
        let range = max - min;
        let up_rpm = min + AUTO_UP * range;
        let (throttle, brake) = (input.throttle_target(), input.brake_target());
        let top = drivetrain::top_gear(&spec.gearbox);
        let standstill = libm::fabsf(ground_speed) < AUTO_STANDSTILL_SPEED;
        // The engine speed each gear would have at this ground speed.
        let radius = model.wheels.iter().find(|w| w.thrust).map_or(0.3, |w| w.radius);
        let wheel_omega = ground_speed.max(0.0) / radius;
        let rpm_in =
            |g: i8| wheel_omega * drivetrain::gear_ratio(&spec.gearbox, g) * spec.gearbox.final_drive * RAD_S_TO_RPM;
        match self.gear {
            g if g < 1 => {
                if standstill && throttle > 0.3 && brake < 0.05 {
                    1
                } else if g == 0 && standstill && brake > 0.5 && throttle < 0.05 {
                    -1
                } else {
                    g
                }
            }
            _ if standstill && brake > 0.5 && throttle < 0.05 => -1,
            g if g < top && throttle > 0.2 && rpm_in(g) >= up_rpm => g + 1,
            g if g > 1 => {
                let down_rpm = min + (AUTO_DOWN + AUTO_KICKDOWN * throttle) * range;
                if rpm_in(g) < down_rpm && rpm_in(g - 1) < AUTO_NO_HUNT * up_rpm {
                    g - 1
                } else {
                    g
                }
            }
            g => g,
        }
    }

    /// Puts the car back on the ground at `pose` (a respawn): upright, at rest, wheels still,
    /// in first gear with the drive open.
    pub fn respawn(&mut self, model: &CarModel, pose: crate::sim::respawn::Pose, physics: &mut Physics) {
        if let Some(body) = physics.world.bodies.get_mut(self.body) {
            body.set_position(
                rapier3d::math::Pose::from_parts(pose.ground + Vec3::Y * model.drop_height(), pose.rotation),
                true,
            );
            body.set_linvel(Vec3::ZERO, true);
            body.set_angvel(Vec3::ZERO, true);
        }
        self.steer = 0.0;
        self.gear = 1;
        self.clutch = 1.0;
        self.engine_rpm = model.spec.engine.min_rpm;
        for w in &mut self.wheels {
            *w = WheelState::default();
        }
    }

    /// Speed along the car's forward axis (m/s), for HUDs and bots.
    pub fn forward_speed(&self, physics: &Physics) -> f32 {
        let body = &physics.world.bodies[self.body];
        body.linvel().dot(*body.rotation() * Vec3::Z)
    }

    /// Moves the controls toward the player's targets and handles gear changes. A `held` car
    /// (race control) keeps its gear unless the driver shifts by hand, and its drive is open.
    fn apply_controls(&mut self, model: &CarModel, input: PlayerInput, ground_speed: f32, held: bool) {
        let spec = &model.spec;
        let auto = input.pressed(BUTTON_AUTO);
        // In reverse the automatic gearbox swaps the pedals (hold "brake" to back up), as
        // racing games do for keyboards and pads.
        let (throttle, brake) = if auto && self.gear < 0 {
            (input.brake_target(), input.throttle_target())
        } else {
            (input.throttle_target(), input.brake_target())
        };
        let (target, rate) = if input.pressed(BUTTON_ASSIST) {
            // Less lock at speed, a quicker return to centre: full-lock keys hold the road.
            let v = libm::fabsf(ground_speed) / ASSIST_LOCK_SPEED;
            let lock = (1.0 / (1.0 + v * v)).max(ASSIST_MIN_LOCK);
            let target = input.steer_target() * lock;
            let returning = libm::fabsf(target) < libm::fabsf(self.steer) || target * self.steer < 0.0;
            (target, spec.steering.rate * if returning { ASSIST_RETURN } else { 1.0 })
        } else {
            (input.steer_target(), spec.steering.rate)
        };
        self.steer = approach(self.steer, target, rate * DT);
        self.throttle = approach(self.throttle, throttle, spec.pedal_rate * DT);
        self.brake = approach(self.brake, brake, spec.pedal_rate * DT);
        self.handbrake = if input.pressed(BUTTON_HANDBRAKE) { 1.0 } else { 0.0 };
        let pressed_now = input.buttons & !self.prev_buttons;
        let top = drivetrain::top_gear(&spec.gearbox);
        let target = if auto && !held {
            self.auto_gear(model, &input, ground_speed)
        } else {
            self.gear
        };
        if target != self.gear {
            self.gear = target;
            self.clutch = 1.0;
        } else if !auto && pressed_now & BUTTON_SHIFT_UP != 0 && self.gear < top {
            self.gear += 1;
            self.clutch = 1.0;
        } else if !auto && pressed_now & BUTTON_SHIFT_DOWN != 0 && self.gear > -1 {
            self.gear -= 1;
            self.clutch = 1.0;
        } else if spec.gearbox.shift_time > 0.0 {
            self.clutch = (self.clutch - DT / spec.gearbox.shift_time).max(0.0);
        } else {
            self.clutch = 0.0;
        }
        if held {
            self.clutch = 1.0;
        }
        self.prev_buttons = input.buttons;
        for (w, state) in model.wheels.iter().zip(self.wheels.iter_mut()) {
            state.steer_angle = if w.steer {
                let angle = -self.steer * model.max_steer;
                if w.reversed {
                    -angle
                } else {
                    angle
                }
            } else {
                0.0
            };
        }
    }

    /// Computes this tick's wheel, tyre and body forces and applies them as impulses to the
    /// chassis (and the reactions to any dynamic body under a wheel). Call before the physics step.
    /// A `held` car (race control: the grid, a penalty, a respawn) has its drive open, so its
    /// engine revs freely with the throttle.
    pub fn update(
        &mut self,
        model: &CarModel,
        input: PlayerInput,
        held: bool,
        physics: &mut Physics,
        surfaces: &SurfaceTable,
    ) {
        let ground_speed = self.forward_speed(physics);
        let revving_from = held.then_some(self.engine_rpm);
        self.apply_controls(model, input, ground_speed, held);
        let spec = &model.spec;
        let chassis = Chassis::of(&physics.world.bodies[self.body]);
        let contacts = self.suspension_contacts(model, physics, &chassis);
        let loads = self.suspension_loads(model, &contacts);

        // 3. Drivetrain.
        let torque = drivetrain::drive_torque(
            &spec.engine,
            &spec.gearbox,
            self.gear,
            self.engine_rpm,
            self.throttle,
            self.clutch,
        );
        let step = WheelStep {
            contacts: &contacts,
            loads: &loads,
            torque,
            assist: input.pressed(BUTTON_ASSIST),
        };
        let pushes = self.wheel_forces(model, &chassis, &step, physics, surfaces);
        self.couple_and_rev(model, revving_from);
        self.apply_forces(model, input, &chassis, &step, &pushes, physics);
    }

    /// Phase 1: Suspension rays. One broad-phase query per car gathers the colliders near its
    /// wheels; each wheel's ray is then tested against those few (much cheaper than a BVH
    /// descent per ray). Candidates come in the broad phase's deterministic order and ties
    /// go to the lower collider index.
    fn suspension_contacts(
        &self,
        model: &CarModel,
        physics: &Physics,
        chassis: &Chassis,
    ) -> [Option<Contact>; MAX_WHEELS] {
        let (pose, up) = (&chassis.pose, chassis.up);
        let mut contacts: [Option<Contact>; MAX_WHEELS] = [None; MAX_WHEELS];
        let mut mins = Vec3::splat(f32::INFINITY);
        let mut maxs = Vec3::splat(f32::NEG_INFINITY);
        for w in &model.wheels {
            let mount = pose.transform_point(Vec3::from(w.position));
            let end = mount - up * (w.suspension_length + w.radius);
            mins = mins.min(mount).min(end);
            maxs = maxs.max(mount).max(end);
        }
        let region = Aabb::new(mins - Vec3::splat(0.05), maxs + Vec3::splat(0.05));
        let filter = QueryFilter::default().exclude_rigid_body(self.body).exclude_sensors();
        let query = physics.world.query_pipeline_with_filter(filter);
        let mut near: [Option<ColliderHandle>; MAX_NEAR] = [None; MAX_NEAR];
        for (slot, (handle, _)) in near.iter_mut().zip(query.intersect_aabb_conservative(region)) {
            *slot = Some(handle);
        }
        for (i, w) in model.wheels.iter().enumerate() {
            let mount = pose.transform_point(Vec3::from(w.position));
            let reach = w.suspension_length + w.radius;
            let ray = Ray::new(mount, -up);
            let mut best: Option<(f32, u32, ColliderHandle, Vec3)> = None;
            for handle in near.iter().flatten() {
                let collider = &physics.world.colliders[*handle];
                if let Some(hit) = collider
                    .shape()
                    .cast_ray_and_get_normal(collider.position(), &ray, reach, true)
                {
                    let key = (hit.time_of_impact, handle.into_raw_parts().0);
                    if best.is_none_or(|(t, idx, _, _)| key < (t, idx)) {
                        best = Some((key.0, key.1, *handle, hit.normal));
                    }
                }
            }
            if let Some((toi, _, handle, hit_normal)) = best {
                let collider = &physics.world.colliders[handle];
                let ground_body = collider
                    .parent()
                    .filter(|h| physics.world.bodies.get(*h).is_some_and(|b| b.is_dynamic()));
                let normal = if hit_normal.dot(up) < 0.0 {
                    -hit_normal
                } else {
                    hit_normal
                };
                contacts[i] = Some(Contact {
                    point: mount - up * toi,
                    normal: if normal.length_squared() > 0.5 { normal } else { up },
                    compression: (reach - toi).clamp(0.0, w.suspension_length),
                    surface: collider_tag::surface(collider.user_data),
                    ground_body,
                });
            }
        }
        contacts
    }

    /// Phase 2: Suspension loads, with anti-roll bars.
    fn suspension_loads(&mut self, model: &CarModel, contacts: &[Option<Contact>; MAX_WHEELS]) -> [f32; MAX_WHEELS] {
        let mut loads = [0.0f32; MAX_WHEELS];
        for (i, w) in model.wheels.iter().enumerate() {
            let state = &mut self.wheels[i];
            let compression = contacts[i].map_or(0.0, |c| c.compression);
            let rate = ((compression - state.compression) / DT).clamp(-MAX_COMPRESSION_RATE, MAX_COMPRESSION_RATE);
            state.compression = compression;
            if contacts[i].is_some() {
                loads[i] = (w.spring * compression + w.damp * rate).max(0.0);
            }
        }
        for bar in &model.spec.anti_roll_bars {
            let (l, r) = (bar.left as usize, bar.right as usize);
            let f = bar.stiffness * (self.wheels[l].compression - self.wheels[r].compression);
            if contacts[l].is_some() {
                loads[l] = (loads[l] + f).max(0.0);
            }
            if contacts[r].is_some() {
                loads[r] = (loads[r] - f).max(0.0);
            }
        }
        loads
    }

    /// Phase 4: Wheels: spin, tyre forces; the impulses on the chassis (and on a dynamic body under
    /// a wheel) to apply once every wheel is done.
    fn wheel_forces(
        &mut self,
        model: &CarModel,
        chassis: &Chassis,
        step: &WheelStep<'_>,
        physics: &Physics,
        surfaces: &SurfaceTable,
    ) -> [Option<Push>; MAX_WHEELS * 2] {
        let spec = &model.spec;
        let rot = chassis.pose.rotation;
        let per_thrust = 1.0 / model.thrust_wheels.max(1) as f32;
        let mut pushes: [Option<Push>; MAX_WHEELS * 2] = [None; MAX_WHEELS * 2];
        let mass_share = chassis.mass / model.wheels.len() as f32;
        let tyre = &spec.tyre;
        for (i, w) in model.wheels.iter().enumerate() {
            let state = &mut self.wheels[i];
            let inv = DT / w.inertia;
            let mut drive = if w.thrust { step.torque.drive * per_thrust } else { 0.0 };
            let foot = spec.brakes.max_brake_torque * self.brake * w.brakes;
            let mut resist = foot + w.radius * spec.rolling_resistance * libm::fabsf(state.omega) * w.radius;
            if w.handbrake {
                resist += spec.brakes.max_handbrake_torque * self.handbrake;
            }
            if w.thrust {
                resist += step.torque.engine_braking * per_thrust;
            }
            state.load = step.loads[i];
            state.contact = step.contacts[i].is_some();
            let Some(c) = step.contacts[i] else {
                state.omega = toward_zero(state.omega + inv * drive, inv * resist);
                state.spin_angle = (state.spin_angle + state.omega * DT).rem_euclid(core::f32::consts::TAU);
                continue;
            };
            state.surface = c.surface;
            let ground = surfaces.contact(model.tyre_surface, c.surface);
            let mu = ground.friction;
            let load = step.loads[i];
            resist += w.radius * ground.rolling_drag * load;

            let yaw = state.steer_angle;
            let axis = rot * Vec3::new(libm::cosf(yaw), 0.0, -libm::sinf(yaw));
            let roll = axis.cross(c.normal).normalize_or_zero();
            let lat = c.normal.cross(roll);
            let ground_velocity = c
                .ground_body
                .map(|h| physics.world.bodies[h].velocity_at_point(c.point))
                .unwrap_or(Vec3::ZERO);
            let v = chassis.velocity_at(c.point) - ground_velocity;
            let (vx, vy) = (v.dot(roll), v.dot(lat));
            if step.assist {
                // Traction control and anti-lock brakes, from last tick's wheel spin against
                // the ground here: the wheel's slip ratio in the direction of travel.
                let slip = (state.omega * w.radius - vx) / libm::fabsf(vx).max(LONGITUDINAL_SPEED_FLOOR);
                let spin = slip * drive.signum();
                if drive != 0.0 && spin > ASSIST_TC_SLIP {
                    drive *= (1.0 - (spin - ASSIST_TC_SLIP) / ASSIST_TC_SLIP).max(ASSIST_TC_KEEP);
                }
                if foot > 0.0 && -slip * vx.signum() > ASSIST_ABS_SLIP {
                    resist -= foot * (1.0 - ASSIST_ABS_KEEP);
                }
            }

            // Longitudinal: implicit in the linear part of the curve, explicit when saturated.
            let den = libm::fabsf(vx).max(LONGITUDINAL_SPEED_FLOOR);
            let stiff = mu * load * tyre::stiffness(tyre, tyre.peak_slip_ratio);
            let a = 1.0 + inv * w.radius * w.radius * stiff / den;
            let free = (state.omega + inv * (drive + w.radius * stiff * vx / den)) / a;
            let implicit = toward_zero(free, inv * resist / a);
            let slip = (implicit * w.radius - vx) / den;
            let mut fx = mu * load * tyre::curve(tyre, tyre.peak_slip_ratio, slip);
            let mut omega = implicit;
            if libm::fabsf(slip) > tyre.peak_slip_ratio {
                let explicit = toward_zero(state.omega + inv * (drive - w.radius * fx), inv * resist);
                let explicit_slip = explicit * w.radius - vx;
                // Stepping past the no-slip point would be an overshoot: keep the implicit spin.
                if explicit_slip * slip > 0.0 {
                    omega = explicit;
                }
            }

            // Lateral: slip angle, capped so it never more than cancels the sideways velocity.
            let alpha = libm::atan2f(vy, libm::fabsf(vx));
            let mut fy = -mu * load * tyre.lateral_grip * tyre::curve(tyre, model.peak_slip_angle, alpha);
            let cap = mass_share * libm::fabsf(vy) / DT;
            fy = fy.clamp(-cap, cap);

            // Friction circle.
            let limit = mu * load * tyre.peak;
            let magnitude = (fx * fx + fy * fy).sqrt();
            if magnitude > limit && magnitude > 0.0 {
                let k = limit / magnitude;
                fx *= k;
                fy *= k;
            }
            state.omega = omega;
            state.spin_angle = (state.spin_angle + omega * DT).rem_euclid(core::f32::consts::TAU);

            let force = c.normal * load + roll * fx + lat * fy;
            let at = c.point + c.normal * w.radius;
            pushes[2 * i] = Some(Push {
                body: self.body,
                impulse: force * DT,
                point: at,
            });
            if let Some(g) = c.ground_body {
                pushes[2 * i + 1] = Some(Push {
                    body: g,
                    impulse: -force * DT,
                    point: c.point,
                });
            }
        }
        pushes
    }

    /// Phase 5: Limited-slip coupling, then the engine speed follows the driven wheels (or, drive
    /// open, the throttle: `revving_from`).
    fn couple_and_rev(&mut self, model: &CarModel, revving_from: Option<f32>) {
        let spec = &model.spec;
        let per_thrust = 1.0 / model.thrust_wheels.max(1) as f32;
        let mut sum = 0.0f32;
        for (w, state) in model.wheels.iter().zip(&self.wheels) {
            if w.thrust {
                sum += state.omega;
            }
        }
        if spec.differential_lock > 0.0 && model.thrust_wheels > 1 {
            let mean = sum * per_thrust;
            for (w, state) in model.wheels.iter().zip(self.wheels.iter_mut()) {
                if w.thrust {
                    // Explicit coupling step, bounded so it can only pull toward the mean.
                    let fraction = (spec.differential_lock * DT / w.inertia).min(0.45);
                    state.omega += fraction * (mean - state.omega);
                }
            }
        }
        self.engine_rpm = match revving_from {
            // Drive open: the engine follows the throttle, not the wheels.
            Some(rpm) => drivetrain::free_rev(&spec.engine, rpm, self.throttle),
            None => drivetrain::engine_rpm(&spec.engine, &spec.gearbox, self.gear, sum * per_thrust),
        };
    }

    /// Phase 6: Apply: tyre forces, aero drag, righting force.
    fn apply_forces(
        &self,
        model: &CarModel,
        input: PlayerInput,
        chassis: &Chassis,
        step: &WheelStep<'_>,
        pushes: &[Option<Push>; MAX_WHEELS * 2],
        physics: &mut Physics,
    ) {
        let spec = &model.spec;
        let (rot, up, com, mass, linvel) = (
            chassis.pose.rotation,
            chassis.up,
            chassis.com,
            chassis.mass,
            chassis.linvel,
        );
        for p in pushes.iter().flatten() {
            if let Some(b) = physics.world.bodies.get_mut(p.body) {
                b.apply_impulse_at_point(p.impulse, p.point, true);
            }
        }
        // Righting acts only on a car lying on something: pushing a car in the air would fly it.
        let righting = input.pressed(BUTTON_RIGHTING) && up.y < RIGHTING_UP_LIMIT && {
            let wheel_down = step.contacts.iter().any(|c| c.is_some());
            let ray = Ray::new(com, -Vec3::Y);
            let filter = QueryFilter::default().exclude_rigid_body(self.body).exclude_sensors();
            wheel_down
                || physics
                    .world
                    .cast_ray(&ray, model.half_width + 0.6, true, filter)
                    .is_some()
        };
        let gravity = physics.world.gravity.length();
        let body = &mut physics.world.bodies[self.body];
        let drag = -linvel * linvel.length() * spec.drag;
        body.apply_impulse(drag * DT, true);
        if righting {
            let left = rot * Vec3::X;
            let side = if left.y < 0.0 { left } else { -left };
            let point = com + side * model.half_width;
            body.apply_impulse_at_point(Vec3::Y * spec.righting_force * mass * gravity * DT, point, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brakes_stop_a_wheel_but_never_reverse_it() {
        assert_eq!(toward_zero(5.0, 10.0), 0.0);
        assert_eq!(toward_zero(-5.0, 10.0), 0.0);
        assert_eq!(toward_zero(5.0, 1.0), 4.0);
        assert_eq!(toward_zero(-5.0, 1.0), -4.0);
    }

    #[test]
    fn controls_converge_instead_of_jumping() {
        assert_eq!(approach(0.0, 1.0, 0.1), 0.1);
        assert_eq!(approach(0.95, 1.0, 0.1), 1.0);
        assert_eq!(approach(0.0, -1.0, 0.25), -0.25);
    }
}
