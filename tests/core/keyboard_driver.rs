//! The keyboard-driving window test's driver (tests/common/keyboard_driver.rs), checked
//! headless where it is quick and repeatable: it laps the circuit with the reaction lag a
//! loaded CI machine gives the window (telemetry a few frames old, keys through xdotool), and
//! it gets free when it starts nose against the side of the circuit's ramp, where CI once left
//! the window's car standing until the test gave up.

use glam::Vec2;
use lockrace::assets::Assets;
use lockrace::internals::sim::race_control::StartRules;
use lockrace::internals::sim::track::GridSlot;
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_ASSIST, BUTTON_AUTO, BUTTON_RIGHTING};
use lockrace::sim::view::RaceView;
use lockrace::sim::{Driver, RaceSetup, Sim};

use crate::common::keyboard_driver::{KeyboardDriver, Reading};

/// What the window's `--telemetry` line says about car 0.
fn reading(sim: &Sim) -> Reading {
    let view = RaceView::of(sim);
    let car = &view.cars[0];
    let forward = car.rotation * glam::Vec3::Z;
    let up = car.rotation * glam::Vec3::Y;
    Reading {
        tick: view.tick,
        x: car.position.x,
        z: car.position.z,
        fx: forward.x,
        fz: forward.z,
        uy: up.y,
        kmh: car.speed * 3.6,
        laps: view.race.cars[0].laps,
        finished: view.race.cars[0].finished,
        respawns: view.control[0].respawns,
        jump_start: view.control[0].jump_start,
    }
}

/// The window's default key bindings and settings (automatic gearbox, assist on).
fn input_of(keys: &[&str]) -> PlayerInput {
    let held = |k: &str| keys.contains(&k);
    let mut input = PlayerInput {
        steer: match (held("Left"), held("Right")) {
            (true, false) => -127,
            (false, true) => 127,
            _ => 0,
        },
        throttle: if held("Up") { 255 } else { 0 },
        brake: if held("Down") { 255 } else { 0 },
        buttons: BUTTON_AUTO | BUTTON_ASSIST,
    };
    input.set(BUTTON_RIGHTING, held("r"));
    input
}

fn circuit(grid: Option<GridSlot>) -> (RaceSetup, KeyboardDriver) {
    let assets = Assets::embedded().unwrap();
    let mut setup = assets.setup("circuit", &[("coupe", Driver::Human)], 1).unwrap();
    setup.start = StartRules::STANDING;
    if let Some(slot) = grid {
        setup.track.grid[0] = slot;
    }
    let line = setup.track.racing_line.iter().map(|p| Vec2::new(p[0], p[2])).collect();
    let go = u32::from(StartRules::STANDING.countdown_ticks);
    (setup, KeyboardDriver::new(line, go))
}

/// Drives `ticks` ticks; the driver sees the car as it was `lag` ticks ago and presses keys
/// every `every` ticks. Returns every reading.
fn drive(setup: &RaceSetup, driver: &mut KeyboardDriver, ticks: u32, lag: usize, every: u32) -> Vec<Reading> {
    let mut sim = Sim::new(setup).unwrap();
    let mut seen = vec![reading(&sim)];
    let mut keys = Vec::new();
    for t in 0..ticks {
        if t % every == 0 {
            let late = &seen[seen.len().saturating_sub(1 + lag)];
            keys = driver.keys(late);
        }
        sim.step(&FrameInputs {
            inputs: vec![input_of(&keys)],
            retire: 0,
        });
        seen.push(reading(&sim));
        if seen.last().unwrap().finished {
            break;
        }
    }
    seen
}

#[test]
fn the_window_tests_driver_laps_the_circuit_with_a_loaded_machines_reaction_lag() {
    // 0 to 400 ms late, keys every 33 to 67 ms: a window at 15 to 30 fps under CI load and
    // slower. The driver is a heuristic, and a race is chaotic: a lap at 400 ms of lag can be
    // lost to a missed gate or a car beached on a tyre wall by any change to the physics (a
    // sweep of lags 0 to 35 at these cadences laps in 64 of 108 runs, with or without the
    // canonical ticks). So: every run at the lags of a window at its usual rate (0 and 100 ms),
    // and at least 12 of the 15 runs over all five lags; never a respawn or a jump start.
    let mut lapped = Vec::new();
    for lag in [0, 6, 12, 18, 24] {
        for every in [2, 3, 4] {
            let (setup, mut driver) = circuit(None);
            let run = drive(&setup, &mut driver, 60 * 120, lag, every);
            let last = run.last().unwrap();
            let lap = last.finished && last.laps == 1;
            assert!(
                lap || lag > 6,
                "lag {lag} ticks, keys every {every}: no lap in 120 s: {last:?}"
            );
            assert_eq!(last.respawns, 0, "lag {lag}, every {every}");
            assert!(!last.jump_start, "lag {lag}, every {every}");
            if lap {
                lapped.push((lag, every));
            }
        }
    }
    assert!(
        lapped.len() >= 12,
        "only {} of 15 runs lapped: {lapped:?}",
        lapped.len()
    );
}

#[test]
fn the_window_tests_driver_backs_out_when_it_stands_nose_against_the_ramps_side() {
    // Where CI's window car stood for three minutes: on the grass east of the ramp, facing west
    // into its 0.5 m side, which a car cannot climb.
    let stuck = GridSlot {
        position: [-34.0, 0.0, -12.6],
        yaw_deg: -90.0,
    };
    let (setup, mut driver) = circuit(Some(stuck));
    let run = drive(&setup, &mut driver, 60 * 40, 6, 3);
    let ramp_side = Vec2::new(-37.0, -12.6);
    let free = run
        .iter()
        .find(|r| r.z < -40.0 && Vec2::new(r.x, r.z).distance(ramp_side) > 25.0);
    assert!(
        free.is_some(),
        "still by the ramp after 40 s: {:?}",
        run.last().unwrap()
    );
    // And it was stuck there at first: without backing up it would have stayed.
    let early = &run[60 * 5];
    assert!(Vec2::new(early.x, early.z).distance(ramp_side) < 6.0, "{early:?}");
}
