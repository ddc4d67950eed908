//! Engine and transmission (seed section 4): the Bezier torque curve, engine rpm from the
//! driven wheels, gear selection, clutch, drive torque and engine braking.
//! May import: sim::vehicle::spec, sim::time, libm.

use crate::sim::vehicle::spec::{EngineSpec, GearboxSpec};

/// rad/s to rpm.
const RAD_S_TO_RPM: f32 = 60.0 / (2.0 * core::f32::consts::PI);

/// Full-throttle torque (N m) at `rpm`, from the 4-point Bezier curve.
///
/// The curve is parametric (x(t), y(t)); x is solved for t by a fixed 20-step bisection, so the
/// result is the same on every machine.
pub fn max_torque(engine: &EngineSpec, rpm: f32) -> f32 {
    let span = engine.max_rpm - engine.min_rpm;
    let x = ((rpm - engine.min_rpm) / span).clamp(0.0, 1.0);
    let p = &engine.torque_curve;
    let bez = |t: f32, i: usize| {
        let u = 1.0 - t;
        u * u * u * p[0][i] + 3.0 * u * u * t * p[1][i] + 3.0 * u * t * t * p[2][i] + t * t * t * p[3][i]
    };
    let (mut lo, mut hi) = (0.0f32, 1.0f32);
    for _ in 0..20 {
        let mid = 0.5 * (lo + hi);
        if bez(mid, 0) < x {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    bez(0.5 * (lo + hi), 1).max(0.0)
}

/// Ratio of the engaged gear including the sign: negative in reverse, 0 in neutral.
/// Gears are -1 (reverse), 0 (neutral), 1..=N (forward).
pub fn gear_ratio(gearbox: &GearboxSpec, gear: i8) -> f32 {
    match gear {
        g if g < 0 => -gearbox.reverse,
        0 => 0.0,
        g => gearbox.forward[(g as usize - 1).min(gearbox.forward.len() - 1)],
    }
}

/// Highest forward gear.
pub fn top_gear(gearbox: &GearboxSpec) -> i8 {
    gearbox.forward.len() as i8
}

/// Engine rpm that the driven wheels' mean spin implies, clamped to the working range.
pub fn engine_rpm(engine: &EngineSpec, gearbox: &GearboxSpec, gear: i8, mean_omega: f32) -> f32 {
    let ratio = gear_ratio(gearbox, gear) * gearbox.final_drive;
    let free = libm::fabsf(mean_omega * ratio) * RAD_S_TO_RPM;
    free.clamp(engine.min_rpm, engine.max_rpm)
}

/// How fast a free engine (drive open) changes speed (rpm per second).
pub const FREE_REV_RATE: f32 = 9000.0;

/// The engine speed one tick on from `rpm` with the drive open: toward the speed the throttle
/// asks for (idle to the top of the range), at [`FREE_REV_RATE`].
pub fn free_rev(engine: &EngineSpec, rpm: f32, throttle: f32) -> f32 {
    let target = engine.min_rpm + throttle.clamp(0.0, 1.0) * (engine.max_rpm - engine.min_rpm);
    let step = FREE_REV_RATE * crate::sim::time::DT;
    let next = if rpm < target {
        (rpm + step).min(target)
    } else {
        (rpm - step).max(target)
    };
    next.clamp(engine.min_rpm, engine.max_rpm)
}

/// The torque the engine puts on the driven wheels in total (N m, in the wheel spin sense),
/// and separately the engine-braking torque magnitude that resists their spin.
pub struct DriveTorque {
    /// Drive torque to split over the driven wheels (signed: negative drives backward).
    pub drive: f32,
    /// Engine braking torque magnitude to split over the driven wheels.
    pub engine_braking: f32,
}

/// Drive or engine-braking torque for the current throttle, rpm, gear and clutch.
///
/// Throttle demands an rpm inside the working range; if it is above the current rpm the engine
/// drives: `T = maxTorque(rpm) * ratio * final * efficiency * (1 - clutch) * throttle`. Otherwise
/// it brakes with the same expression times `breaking_power`, against the wheels' rotation.
pub fn drive_torque(
    engine: &EngineSpec,
    gearbox: &GearboxSpec,
    gear: i8,
    rpm: f32,
    throttle: f32,
    clutch: f32,
) -> DriveTorque {
    let ratio = gear_ratio(gearbox, gear) * gearbox.final_drive;
    let base = max_torque(engine, rpm) * ratio * gearbox.efficiency * (1.0 - clutch);
    let demanded = engine.min_rpm + throttle * (engine.max_rpm - engine.min_rpm);
    if demanded > rpm && throttle > 0.0 {
        DriveTorque {
            drive: base * throttle,
            engine_braking: 0.0,
        }
    } else {
        DriveTorque {
            drive: 0.0,
            engine_braking: libm::fabsf(base) * engine.breaking_power,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn engine() -> EngineSpec {
        EngineSpec {
            min_rpm: 1000.0,
            max_rpm: 7000.0,
            torque_curve: [[0.0, 200.0], [0.33, 320.0], [0.66, 340.0], [1.0, 260.0]],
            breaking_power: 0.3,
        }
    }

    fn gearbox() -> GearboxSpec {
        GearboxSpec {
            forward: vec![3.5, 2.2, 1.5],
            reverse: 3.2,
            final_drive: 3.9,
            efficiency: 0.85,
            shift_time: 0.2,
        }
    }

    #[test]
    fn torque_curve_hits_its_end_points() {
        let e = engine();
        assert!((max_torque(&e, 1000.0) - 200.0).abs() < 0.01);
        assert!((max_torque(&e, 7000.0) - 260.0).abs() < 0.01);
        // Below and above the range the curve is clamped.
        assert!((max_torque(&e, 10.0) - 200.0).abs() < 0.01);
        let mid = max_torque(&e, 4000.0);
        assert!(mid > 300.0 && mid < 340.0, "mid-range torque {mid}");
    }

    #[test]
    fn rpm_is_clamped_to_the_working_range() {
        let (e, g) = (engine(), gearbox());
        assert_eq!(engine_rpm(&e, &g, 1, 0.0), 1000.0);
        assert_eq!(engine_rpm(&e, &g, 1, 1000.0), 7000.0);
        assert_eq!(engine_rpm(&e, &g, 0, 50.0), 1000.0);
    }

    #[test]
    fn reverse_drives_backward_and_neutral_not_at_all() {
        let (e, g) = (engine(), gearbox());
        assert!(drive_torque(&e, &g, -1, 2000.0, 1.0, 0.0).drive < 0.0);
        assert!(drive_torque(&e, &g, 1, 2000.0, 1.0, 0.0).drive > 0.0);
        assert_eq!(drive_torque(&e, &g, 0, 2000.0, 1.0, 0.0).drive, 0.0);
        assert_eq!(drive_torque(&e, &g, 1, 2000.0, 1.0, 1.0).drive, 0.0);
    }

    #[test]
    fn closing_the_throttle_brakes_with_the_engine() {
        let (e, g) = (engine(), gearbox());
        let t = drive_torque(&e, &g, 2, 5000.0, 0.0, 0.0);
        assert_eq!(t.drive, 0.0);
        assert!(t.engine_braking > 0.0);
    }
}
