//! The automatic gearbox (issue 21): an input bit, so every peer and every replay shifts alike;
//! up through the gears under full throttle, down when braking; reverse by holding the brake at
//! a standstill.

use lockrace::assets::Assets;
use lockrace::harness::local::LocalRace;
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_AUTO};
use lockrace::sim::{Driver, Sim};

fn one_car(track: &str) -> Sim {
    let assets = Assets::embedded().unwrap();
    let mut setup = assets.setup(track, &[("coupe", Driver::Human)], 1).unwrap();
    // Gearbox tests on open ground: flat out from the grid, the car reaches the first bend's
    // tyre wall before it has shown its gears.
    setup.track.barriers.clear();
    Sim::new(&setup).unwrap()
}

fn drive(sim: &mut Sim, input: PlayerInput, ticks: u32) -> Vec<(i8, f32)> {
    (0..ticks)
        .map(|_| {
            sim.step(&FrameInputs {
                inputs: vec![input],
                retire: 0,
            });
            let v = sim.car_view(0).unwrap();
            (v.gear, v.speed * 3.6)
        })
        .collect()
}

const FULL: PlayerInput = PlayerInput {
    steer: 0,
    throttle: 255,
    brake: 0,
    buttons: BUTTON_AUTO,
};

#[test]
fn an_automatic_car_shifts_up_under_full_throttle_and_down_when_braking() {
    let mut sim = one_car("circuit");
    let up = drive(&mut sim, FULL, 360);
    let gears: Vec<i8> = up.iter().map(|g| g.0).collect();
    let top_speed = up.iter().map(|g| g.1).fold(0.0f32, f32::max);
    // Manual, never shifting: stuck in first.
    let mut manual = one_car("circuit");
    let first = drive(&mut manual, PlayerInput { buttons: 0, ..FULL }, 360);
    let manual_top = first.iter().map(|g| g.1).fold(0.0f32, f32::max);
    // Gears only ever go up, one at a time, while the throttle is held.
    assert!(gears.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] + 1), "{gears:?}");
    assert!(*gears.last().unwrap() >= 3, "{gears:?}");
    assert!(
        top_speed > manual_top + 20.0,
        "auto {top_speed} km/h, first gear only {manual_top}"
    );
    // Full brake: it shifts down as it slows, and stops in a low gear.
    let down = drive(
        &mut sim,
        PlayerInput {
            throttle: 0,
            brake: 255,
            ..FULL
        },
        600,
    );
    // Full brake: it shifts down one gear at a time as it slows, into first before it stops;
    // still holding the brake at a standstill, it backs up in reverse (pedals swapped).
    let stopped = down
        .iter()
        .position(|g| g.0 < 1 || g.1.abs() < 1.0)
        .expect("it never stopped");
    assert!(down[stopped].1.abs() < 2.0, "reverse at {} km/h", down[stopped].1);
    let forward: Vec<i8> = down[..stopped].iter().map(|g| g.0).collect();
    assert!(
        forward.windows(2).all(|w| w[1] == w[0] || w[1] == w[0] - 1),
        "{forward:?}"
    );
    assert_eq!(forward.last(), Some(&1), "not in first when it stopped: {forward:?}");
    let (gear, speed) = *down.last().unwrap();
    assert_eq!(gear, -1);
    assert!(
        speed < -3.0,
        "holding the brake at a standstill did not back up: {speed} km/h"
    );
    // And "throttle" in reverse brakes, then first gear again at a standstill.
    let back = drive(&mut sim, FULL, 300);
    assert!(
        back.iter().any(|g| g.0 == 1) && back.last().unwrap().1 > 10.0,
        "{back:?}"
    );
}

/// The same race with automatic gearboxes ends on one hash on every peer, over a lossy network,
/// and the recorded replay verifies (the bit travels in every input).
#[test]
fn automatic_gearboxes_agree_on_every_peer_and_in_the_replay() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 3,
        end_tick: Some(600),
        seed: 21,
        automatic: true,
        record: true,
        faults: crate::common::lossy(),
        ..LocalRace::default()
    };
    let out = race.run(&assets);
    let host_hash = crate::common::all_agree_at(&out, 600);
    let replay = out.recordings[0].as_ref().unwrap();
    let verified = lockrace::record::replay::verify(replay, &assets).unwrap();
    assert_eq!(verified.final_hash, host_hash);
    // It did shift: the same race without the bit ends elsewhere.
    let manual = LocalRace {
        automatic: false,
        record: false,
        ..race
    }
    .run(&assets);
    assert_ne!(manual.peers[0].as_ref().unwrap().final_hash, host_hash);
}

/// On a straight long enough (a 4 km strip of asphalt in place of the circuit's terrain), full
/// throttle with the automatic gearbox climbs every gear it needs and settles at the car's top
/// speed, in a high gear, not held on a lower gear's rev limiter, and in the gear that pushes
/// hardest there.
#[test]
fn an_automatic_car_reaches_its_top_speed_on_a_long_straight() {
    use lockrace::internals::sim::vehicle::drivetrain;
    let assets = Assets::embedded().unwrap();
    for car in ["coupe", "hatch"] {
        let mut setup = assets.setup("circuit", &[(car, Driver::Human)], 1).unwrap();
        let mut strip = setup.track.objects[1].clone();
        strip.shape = lockrace::internals::sim::track::Shape::Box {
            size: [14.0, 0.2, 4000.0],
        };
        strip.position = [48.5, -0.09, 1980.0];
        strip.rotation = [0.0, 0.0, 0.0];
        setup.track.objects = vec![setup.track.objects[0].clone(), strip];
        // The straight only: the circuit's rails and tyre walls stand across it.
        setup.track.barriers.clear();
        let mut sim = Sim::new(&setup).unwrap();
        let speeds = drive(&mut sim, FULL, 60 * 50);
        let (gear, kmh) = *speeds.last().unwrap();
        let five_s_ago = speeds[speeds.len() - 300].1;
        assert!(
            (kmh - five_s_ago).abs() < 1.0,
            "{car}: still accelerating at {kmh} km/h ({five_s_ago} 5 s before)"
        );
        let spec = &sim.models()[0].spec;
        let rpm = sim.car_view(0).unwrap().rpm;
        assert!(
            rpm < spec.engine.max_rpm * 0.99 || gear == drivetrain::top_gear(&spec.gearbox),
            "{car}: held on the limiter in gear {gear} at {kmh} km/h"
        );
        assert!(gear >= 3, "{car}: top speed {kmh} km/h in gear {gear}");
        // And the next gear up would push less at this speed: the gearbox holds the fastest gear.
        if gear < drivetrain::top_gear(&spec.gearbox) {
            let (here, up) = (
                drivetrain::gear_ratio(&spec.gearbox, gear),
                drivetrain::gear_ratio(&spec.gearbox, gear + 1),
            );
            let push = |ratio: f32| drivetrain::max_torque(&spec.engine, rpm * ratio / here) * ratio;
            assert!(
                push(here) >= push(up),
                "{car}: gear {} would push {} N m at the wheels, gear {gear} {}",
                gear + 1,
                push(up),
                push(here)
            );
        }
        eprintln!("{car}: top speed {kmh:.1} km/h in gear {gear} at {rpm:.0} rpm");
    }
}
