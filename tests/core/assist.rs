//! The stability assist (issue 21): an input bit like the automatic gearbox. Speed-sensitive
//! steering lock (full-lock keys at speed turn the car instead of sliding its front tyres),
//! traction control (less wheelspin) and anti-lock brakes (wheels that keep turning).

use glam::Vec3;
use lockrace::assets::Assets;
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_ASSIST, BUTTON_AUTO};
use lockrace::sim::{Driver, Sim};

fn one_car(car: &str) -> Sim {
    let assets = Assets::embedded().unwrap();
    let setup = assets.setup("arena", &[(car, Driver::Human)], 1).unwrap();
    Sim::new(&setup).unwrap()
}

fn buttons(assist: bool) -> u8 {
    BUTTON_AUTO | if assist { BUTTON_ASSIST } else { 0 }
}

fn step(sim: &mut Sim, input: PlayerInput) {
    sim.step(&FrameInputs {
        inputs: vec![input],
        retire: 0,
    });
}

/// Degrees the coupe turns in 1.5 s of full left lock from 70 km/h, and its speed after.
fn full_lock_at_70(assist: bool) -> (f32, f32) {
    let mut sim = one_car("coupe");
    let b = buttons(assist);
    for _ in 0..1200 {
        if sim.car_view(0).unwrap().speed * 3.6 >= 70.0 {
            break;
        }
        step(
            &mut sim,
            PlayerInput {
                throttle: 255,
                buttons: b,
                ..PlayerInput::default()
            },
        );
    }
    let mut heading = sim.car_view(0).unwrap().rotation * Vec3::Z;
    let mut turned = 0.0f32;
    for _ in 0..90 {
        step(
            &mut sim,
            PlayerInput {
                steer: -127,
                throttle: 255,
                buttons: b,
                ..PlayerInput::default()
            },
        );
        let now = sim.car_view(0).unwrap().rotation * Vec3::Z;
        turned += heading.angle_between(now).to_degrees();
        heading = now;
    }
    (turned, sim.car_view(0).unwrap().speed * 3.6)
}

#[test]
fn full_lock_keys_at_speed_turn_the_car_further_with_the_assist() {
    let (plain, _) = full_lock_at_70(false);
    let (assisted, speed) = full_lock_at_70(true);
    // Without it the keys ask for full lock, past the front tyres' peak slip: it ploughs on.
    assert!(
        assisted > plain * 1.3,
        "turned {assisted} degrees with the assist, {plain} without"
    );
    assert!(speed > 60.0, "the assisted car scrubbed down to {speed} km/h");
}

/// Mean wheelspin (m/s over the ground) in the first 2 s of a full-throttle start, and the
/// wheel-ticks locked in a full stop from 90 km/h with the distance it took.
fn launch_and_stop(car: &str, assist: bool) -> (f32, u32, f32) {
    let mut sim = one_car(car);
    let b = buttons(assist);
    let radius = sim.models()[0].wheels[0].radius;
    let mut spin = 0.0f32;
    for t in 0..600 {
        step(
            &mut sim,
            PlayerInput {
                throttle: 255,
                buttons: b,
                ..PlayerInput::default()
            },
        );
        let v = sim.car_view(0).unwrap().speed;
        if t < 120 {
            for w in &sim.cars()[0].wheels {
                spin += (w.omega * radius - v).max(0.0) / (120.0 * sim.cars()[0].wheels.len() as f32);
            }
        }
        if v * 3.6 > 90.0 {
            break;
        }
    }
    let from = sim.car_view(0).unwrap().position;
    let mut locked = 0;
    for _ in 0..600 {
        step(
            &mut sim,
            PlayerInput {
                brake: 255,
                buttons: b,
                ..PlayerInput::default()
            },
        );
        let v = sim.car_view(0).unwrap().speed;
        if v < 0.5 {
            break;
        }
        locked += sim.cars()[0]
            .wheels
            .iter()
            .filter(|w| w.omega.abs() < 0.5 && v > 3.0)
            .count() as u32;
    }
    (spin, locked, (sim.car_view(0).unwrap().position - from).length())
}

#[test]
fn traction_control_and_abs_cut_wheelspin_and_lockups_without_longer_stops() {
    for car in ["coupe", "hatch"] {
        let (spin, locked, stop) = launch_and_stop(car, false);
        let (spin_a, locked_a, stop_a) = launch_and_stop(car, true);
        assert!(
            spin_a < spin * 0.6,
            "{car}: wheelspin {spin_a} m/s with the assist, {spin} without"
        );
        assert!(
            locked_a * 2 < locked,
            "{car}: {locked_a} locked wheel-ticks with, {locked} without"
        );
        // Wheels that turn can steer; the stop is no longer for it.
        assert!(
            stop_a < stop * 1.05,
            "{car}: stopped in {stop_a} m with ABS, {stop} m without"
        );
    }
}
