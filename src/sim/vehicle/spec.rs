//! A car's parameters as read from `assets/cars/*.ron` (seed section 4): chassis boxes with
//! masses, wheels with their attributes, engine torque curve, gearbox, brakes, aero, rolling
//! resistance, righting force, tyre curve. Pure data plus validation.
//! May import: serde, sim::validate.

use serde::{Deserialize, Serialize};

use crate::sim::validate::{finite_vec, in_range, len_between, name, SpecError};

/// Most wheels a car may have.
pub const MAX_WHEELS: usize = 8;
/// Most chassis boxes a car may have.
pub const MAX_CHASSIS_BOXES: usize = 16;

/// A whole car.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CarSpec {
    /// Short name (`[a-z0-9_-]`), also the file stem.
    pub name: String,
    /// Name shown to players.
    #[serde(default)]
    pub display_name: String,
    /// Boxes rigidly combined into the chassis body.
    pub chassis: Vec<ChassisBox>,
    /// Values for every wheel field a wheel leaves unset.
    pub wheel_defaults: WheelDefaults,
    /// The wheels.
    pub wheels: Vec<WheelSpec>,
    /// Engine.
    pub engine: EngineSpec,
    /// Gearbox and final drive.
    pub gearbox: GearboxSpec,
    /// Foot brake and handbrake.
    pub brakes: BrakeSpec,
    /// Aerodynamic drag coefficient `Cd` in `F = -Cd * v * |v|` (N s^2/m^2).
    pub drag: f32,
    /// Rolling resistance coefficient `Crr` in `T = r * Crr * omega * r` (N s/m).
    pub rolling_resistance: f32,
    /// Righting force as a multiple of the car's weight.
    #[serde(default = "default_righting")]
    pub righting_force: f32,
    /// Steering: largest wheel angle and how fast the wheel follows the player's target.
    pub steering: SteeringSpec,
    /// How fast throttle and brake follow the player's targets (fraction of full travel per s).
    #[serde(default = "default_pedal_rate")]
    pub pedal_rate: f32,
    /// Tyre force curves.
    #[serde(default)]
    pub tyre: TyreSpec,
    /// Surface name of the tyres, looked up against the ground in the contact table.
    #[serde(default = "default_tyre_surface")]
    pub tyre_surface: String,
    /// Surface name of the body, for body contacts.
    #[serde(default = "default_body_surface")]
    pub body_surface: String,
    /// Viscous coupling between the driven wheels (N m s): torque `k * (mean - omega)` moves
    /// each driven wheel toward their mean spin. 0 is the seed's open differential.
    #[serde(default)]
    pub differential_lock: f32,
    /// Anti-roll bars, each linking two wheels of one axle.
    #[serde(default)]
    pub anti_roll_bars: Vec<AntiRollBar>,
    /// How the engine sounds: read by the audio layer only, never simulated. Never serialized,
    /// so neither a setup's nor the asset set's fingerprint depends on it (peers whose car files
    /// differ only in sound race together, and the golden replays keep their fingerprints).
    #[serde(default, skip_serializing)]
    pub sound: EngineSound,
}

/// The engine's voice (the audio layer synthesizes it; no sample files).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineSound {
    /// Cylinders, 1..=16: the firing frequency is cylinders x rpm / 120 (four-stroke).
    pub cylinders: u8,
    /// The character of the exhaust note.
    pub timbre: Timbre,
}

impl Default for EngineSound {
    fn default() -> EngineSound {
        EngineSound {
            cylinders: 4,
            timbre: Timbre::Inline,
        }
    }
}

/// Timbre presets: how the firing pulses' harmonics are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Timbre {
    /// Even firing, smooth and bright (an inline four or six).
    Inline,
    /// Uneven firing: a deep burble of half orders (a cross-plane V8).
    V,
    /// A throaty, hollow note with strong odd harmonics (a flat four).
    Boxer,
    /// A raspy single or twin (a kart): many high harmonics.
    Single,
}

fn default_righting() -> f32 {
    1.5
}
fn default_pedal_rate() -> f32 {
    6.0
}
fn default_tyre_surface() -> String {
    "tyre".into()
}
fn default_body_surface() -> String {
    "metal".into()
}

/// One box of the chassis. Positions are in the car frame: x right, y up, z forward.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChassisBox {
    /// Full extents (m).
    pub size: [f32; 3],
    /// Centre (m).
    pub position: [f32; 3],
    /// Rotation as yaw, pitch, roll in degrees.
    #[serde(default)]
    pub rotation: [f32; 3],
    /// Mass (kg); a box without one gets a negligible mass, as in the seed.
    #[serde(default)]
    pub mass: Option<f32>,
}

/// Wheel values used where a wheel sets none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelDefaults {
    /// Radius (m).
    pub radius: f32,
    /// Width (m), for drawing and kerb contact.
    pub width: f32,
    /// Mass (kg); with the radius it gives the spin inertia of a cylinder.
    pub mass: f32,
    /// Suspension spring rate (N/m).
    pub spring: f32,
    /// Suspension damping (N s/m).
    pub damp: f32,
    /// Suspension length from the mount point to the wheel centre at full extension (m).
    pub suspension_length: f32,
    /// Share of the foot brake torque this wheel takes.
    pub brakes: f32,
}

/// One wheel and its seed attributes (STEER/STRAIGHT, REVERSED, THRUST).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WheelSpec {
    /// Suspension mount point in the car frame (m).
    pub position: [f32; 3],
    /// STEER (true) or STRAIGHT (false).
    #[serde(default)]
    pub steer: bool,
    /// REVERSED: steers the other way (rear-wheel steering).
    #[serde(default)]
    pub reversed: bool,
    /// THRUST: driven by the engine.
    #[serde(default)]
    pub thrust: bool,
    /// Whether the handbrake acts on this wheel.
    #[serde(default)]
    pub handbrake: bool,
    /// Overrides of the defaults.
    #[serde(default)]
    pub radius: Option<f32>,
    /// Override of the default width.
    #[serde(default)]
    pub width: Option<f32>,
    /// Override of the default mass.
    #[serde(default)]
    pub mass: Option<f32>,
    /// Override of the default spring rate.
    #[serde(default)]
    pub spring: Option<f32>,
    /// Override of the default damping.
    #[serde(default)]
    pub damp: Option<f32>,
    /// Override of the default suspension length.
    #[serde(default)]
    pub suspension_length: Option<f32>,
    /// Override of the default brake share.
    #[serde(default)]
    pub brakes: Option<f32>,
}

/// Engine: working rpm range and full-throttle torque curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EngineSpec {
    /// Lowest working rpm (idle; rpm is clamped here, acting as an automatic clutch).
    pub min_rpm: f32,
    /// Highest rpm (rev limit).
    pub max_rpm: f32,
    /// 4-point Bezier curve: x = rpm normalised to 0..1 over the range, y = torque (N m).
    pub torque_curve: [[f32; 2]; 4],
    /// Engine braking as a fraction of the drive torque (the seed's `breaking_power`).
    pub breaking_power: f32,
}

/// Gearbox: forward ratios, reverse ratio, final drive, efficiency.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GearboxSpec {
    /// Forward gear ratios, first gear first.
    pub forward: Vec<f32>,
    /// Reverse gear ratio (positive number; the sim applies the sign).
    pub reverse: f32,
    /// Differential (final drive) ratio.
    pub final_drive: f32,
    /// Transmission efficiency, 0..=1.
    pub efficiency: f32,
    /// How long the clutch stays open during a gear change (s).
    #[serde(default = "default_shift_time")]
    pub shift_time: f32,
}

fn default_shift_time() -> f32 {
    0.15
}

/// Brakes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BrakeSpec {
    /// Foot brake torque at full pedal, shared over the wheels by their `brakes` share (N m).
    pub max_brake_torque: f32,
    /// Handbrake torque per handbrake wheel at full pull (N m).
    pub max_handbrake_torque: f32,
}

/// Steering.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SteeringSpec {
    /// Largest steering angle of a STEER wheel (degrees).
    pub max_angle_deg: f32,
    /// How fast the steering follows the target (fraction of full lock per second).
    pub rate: f32,
}

/// Tyre force curves: piecewise linear, rising to a peak and settling on a slide value.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TyreSpec {
    /// Slip ratio of peak longitudinal force.
    pub peak_slip_ratio: f32,
    /// Slip angle of peak lateral force (degrees).
    pub peak_slip_angle_deg: f32,
    /// Force factor at the peak (times mu * load).
    pub peak: f32,
    /// Force factor when sliding far past the peak.
    pub slide: f32,
    /// Slip at which the force has fallen to `slide`, as a multiple of the peak slip.
    pub falloff: f32,
    /// Scales the lateral curve against the longitudinal one.
    pub lateral_grip: f32,
}

impl Default for TyreSpec {
    fn default() -> Self {
        TyreSpec {
            peak_slip_ratio: 0.08,
            peak_slip_angle_deg: 6.0,
            peak: 1.2,
            slide: 1.0,
            falloff: 4.0,
            lateral_grip: 1.0,
        }
    }
}

/// An anti-roll bar between two wheels of one axle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AntiRollBar {
    /// Index of the left wheel.
    pub left: u8,
    /// Index of the right wheel.
    pub right: u8,
    /// Stiffness (N/m of compression difference).
    pub stiffness: f32,
}

/// A wheel with every default filled in and derived values computed.
#[derive(Clone, Debug, PartialEq)]
pub struct ResolvedWheel {
    /// Mount point in the car frame.
    pub position: [f32; 3],
    /// STEER.
    pub steer: bool,
    /// REVERSED.
    pub reversed: bool,
    /// THRUST.
    pub thrust: bool,
    /// Handbrake acts here.
    pub handbrake: bool,
    /// Radius (m).
    pub radius: f32,
    /// Width (m).
    pub width: f32,
    /// Spin inertia of a solid cylinder, `m r^2 / 2` (kg m^2).
    pub inertia: f32,
    /// Spring rate.
    pub spring: f32,
    /// Damping.
    pub damp: f32,
    /// Suspension length.
    pub suspension_length: f32,
    /// Brake share.
    pub brakes: f32,
}

impl CarSpec {
    /// Every wheel with the defaults applied.
    pub fn resolved_wheels(&self) -> Vec<ResolvedWheel> {
        let d = &self.wheel_defaults;
        self.wheels
            .iter()
            .map(|w| {
                let radius = w.radius.unwrap_or(d.radius);
                let mass = w.mass.unwrap_or(d.mass);
                ResolvedWheel {
                    position: w.position,
                    steer: w.steer,
                    reversed: w.reversed,
                    thrust: w.thrust,
                    handbrake: w.handbrake,
                    radius,
                    width: w.width.unwrap_or(d.width),
                    inertia: 0.5 * mass * radius * radius,
                    spring: w.spring.unwrap_or(d.spring),
                    damp: w.damp.unwrap_or(d.damp),
                    suspension_length: w.suspension_length.unwrap_or(d.suspension_length),
                    brakes: w.brakes.unwrap_or(d.brakes),
                }
            })
            .collect()
    }

    /// Total chassis mass (kg), with the negligible mass for boxes that set none.
    pub fn total_mass(&self) -> f32 {
        self.chassis.iter().map(|b| b.mass.unwrap_or(NEGLIGIBLE_MASS)).sum()
    }

    /// Checks every field; the error names the field and the problem.
    pub fn validate(&self) -> Result<(), SpecError> {
        name("name", &self.name)?;
        if self.display_name.chars().count() > 48 {
            return Err(SpecError::new("display_name", "must be at most 48 characters"));
        }
        len_between("chassis", self.chassis.len(), 1, MAX_CHASSIS_BOXES)?;
        for (i, b) in self.chassis.iter().enumerate() {
            let f = format!("chassis[{i}]");
            finite_vec(&format!("{f}.size"), b.size, 20.0)?;
            for (k, s) in b.size.iter().enumerate() {
                if *s < 0.01 {
                    return Err(SpecError::new(
                        format!("{f}.size[{k}]"),
                        format!("must be at least 0.01 m, got {s}"),
                    ));
                }
            }
            finite_vec(&format!("{f}.position"), b.position, 20.0)?;
            finite_vec(&format!("{f}.rotation"), b.rotation, 360.0)?;
            if let Some(m) = b.mass {
                in_range(&format!("{f}.mass"), m, 0.001, 50_000.0)?;
            }
        }
        in_range("total chassis mass", self.total_mass(), 50.0, 50_000.0)?;
        let d = &self.wheel_defaults;
        in_range("wheel_defaults.radius", d.radius, 0.05, 3.0)?;
        in_range("wheel_defaults.width", d.width, 0.02, 3.0)?;
        in_range("wheel_defaults.mass", d.mass, 0.1, 1000.0)?;
        in_range("wheel_defaults.spring", d.spring, 100.0, 1.0e7)?;
        in_range("wheel_defaults.damp", d.damp, 0.0, 1.0e6)?;
        in_range("wheel_defaults.suspension_length", d.suspension_length, 0.02, 3.0)?;
        in_range("wheel_defaults.brakes", d.brakes, 0.0, 1.0)?;
        len_between("wheels", self.wheels.len(), 3, MAX_WHEELS)?;
        for (i, w) in self.wheels.iter().enumerate() {
            let f = format!("wheels[{i}]");
            finite_vec(&format!("{f}.position"), w.position, 20.0)?;
            if w.reversed && !w.steer {
                return Err(SpecError::new(
                    format!("{f}.reversed"),
                    "only a STEER wheel can be REVERSED",
                ));
            }
            let checks = [
                ("radius", w.radius, 0.05, 3.0),
                ("width", w.width, 0.02, 3.0),
                ("mass", w.mass, 0.1, 1000.0),
                ("spring", w.spring, 100.0, 1.0e7),
                ("damp", w.damp, 0.0, 1.0e6),
                ("suspension_length", w.suspension_length, 0.02, 3.0),
                ("brakes", w.brakes, 0.0, 1.0),
            ];
            for (field, value, min, max) in checks {
                if let Some(v) = value {
                    in_range(&format!("{f}.{field}"), v, min, max)?;
                }
            }
        }
        if !self.wheels.iter().any(|w| w.thrust) {
            return Err(SpecError::new("wheels", "at least one wheel must be THRUST"));
        }
        if !self.wheels.iter().any(|w| w.steer) {
            return Err(SpecError::new("wheels", "at least one wheel must be STEER"));
        }
        if !(1..=16).contains(&self.sound.cylinders) {
            return Err(SpecError::new(
                "sound.cylinders",
                format!("must be 1 to 16, got {}", self.sound.cylinders),
            ));
        }
        let e = &self.engine;
        in_range("engine.min_rpm", e.min_rpm, 100.0, 30_000.0)?;
        in_range("engine.max_rpm", e.max_rpm, e.min_rpm + 100.0, 30_000.0)?;
        let mut last_x = -1.0;
        for (i, [x, y]) in e.torque_curve.iter().enumerate() {
            in_range(&format!("engine.torque_curve[{i}].x"), *x, 0.0, 1.0)?;
            in_range(&format!("engine.torque_curve[{i}].y"), *y, 0.0, 20_000.0)?;
            if *x < last_x {
                return Err(SpecError::new(
                    format!("engine.torque_curve[{i}].x"),
                    "control points must have non-decreasing x",
                ));
            }
            last_x = *x;
        }
        if e.torque_curve[0][0] != 0.0 || e.torque_curve[3][0] != 1.0 {
            return Err(SpecError::new(
                "engine.torque_curve",
                "the first point must have x = 0 and the last x = 1",
            ));
        }
        in_range("engine.breaking_power", e.breaking_power, 0.0, 2.0)?;
        let g = &self.gearbox;
        len_between("gearbox.forward", g.forward.len(), 1, 10)?;
        for (i, r) in g.forward.iter().enumerate() {
            in_range(&format!("gearbox.forward[{i}]"), *r, 0.1, 20.0)?;
        }
        in_range("gearbox.reverse", g.reverse, 0.1, 20.0)?;
        in_range("gearbox.final_drive", g.final_drive, 0.5, 20.0)?;
        in_range("gearbox.efficiency", g.efficiency, 0.1, 1.0)?;
        in_range("gearbox.shift_time", g.shift_time, 0.0, 2.0)?;
        in_range("brakes.max_brake_torque", self.brakes.max_brake_torque, 0.0, 100_000.0)?;
        in_range(
            "brakes.max_handbrake_torque",
            self.brakes.max_handbrake_torque,
            0.0,
            100_000.0,
        )?;
        in_range("drag", self.drag, 0.0, 50.0)?;
        in_range("rolling_resistance", self.rolling_resistance, 0.0, 1000.0)?;
        in_range("righting_force", self.righting_force, 0.0, 10.0)?;
        in_range("steering.max_angle_deg", self.steering.max_angle_deg, 1.0, 80.0)?;
        in_range("steering.rate", self.steering.rate, 0.1, 100.0)?;
        in_range("pedal_rate", self.pedal_rate, 0.1, 100.0)?;
        in_range("differential_lock", self.differential_lock, 0.0, 10_000.0)?;
        let t = &self.tyre;
        in_range("tyre.peak_slip_ratio", t.peak_slip_ratio, 0.01, 1.0)?;
        in_range("tyre.peak_slip_angle_deg", t.peak_slip_angle_deg, 0.5, 45.0)?;
        in_range("tyre.peak", t.peak, 0.1, 5.0)?;
        in_range("tyre.slide", t.slide, 0.05, t.peak)?;
        in_range("tyre.falloff", t.falloff, 1.1, 50.0)?;
        in_range("tyre.lateral_grip", t.lateral_grip, 0.1, 5.0)?;
        name("tyre_surface", &self.tyre_surface)?;
        name("body_surface", &self.body_surface)?;
        for (i, bar) in self.anti_roll_bars.iter().enumerate() {
            let f = format!("anti_roll_bars[{i}]");
            for (side, idx) in [("left", bar.left), ("right", bar.right)] {
                if idx as usize >= self.wheels.len() {
                    return Err(SpecError::new(
                        format!("{f}.{side}"),
                        format!("wheel {idx} does not exist (the car has {})", self.wheels.len()),
                    ));
                }
            }
            if bar.left == bar.right {
                return Err(SpecError::new(&f, "left and right must be different wheels"));
            }
            in_range(&format!("{f}.stiffness"), bar.stiffness, 0.0, 1.0e7)?;
        }
        Ok(())
    }
}

/// Mass of a chassis box that sets none (kg).
pub const NEGLIGIBLE_MASS: f32 = 0.01;
