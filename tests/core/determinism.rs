//! Determinism: two simulations fed the same inputs agree bit for bit; separate processes print
//! identical hash streams; a snapshot taken at any tick (mid-collision and mid-air included,
//! whole or, at a canonical tick, compact) and restored leaves every later hash unchanged; restart equals a fresh race.

use crate::common;

use std::process::Command;

use lockrace::internals::sim::canonical::CANONICAL_TICKS;
use lockrace::internals::sim::physics::collider_tag;
use lockrace::internals::sim::snapshot::COMPACT_VERSION;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::Sim;

/// Ticks of a race at which some car is airborne (no wheel touching) and at which two cars are
/// in contact, found by running the race.
fn interesting_ticks(track: &str) -> (Option<u32>, Option<u32>) {
    let setup = common::bot_setup(track, 8, 3);
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(8);
    let (mut airborne, mut collision) = (None, None);
    while sim.tick().0 < 3000 && (airborne.is_none() || collision.is_none()) {
        let tick = sim.step(&frame).tick.0;
        if airborne.is_none() && tick > 120 && sim.cars().iter().any(|c| c.wheels.iter().all(|w| !w.contact)) {
            airborne = Some(tick);
        }
        if collision.is_none() {
            let world = &sim.physics().world;
            let cars_touching = world.narrow_phase.contact_pairs().any(|p| {
                let slot = |h| world.colliders.get(h).and_then(|c| collider_tag::car_slot(c.user_data));
                p.has_any_active_contact() && slot(p.collider1).is_some() && slot(p.collider2).is_some()
            });
            if cars_touching {
                collision = Some(tick);
            }
        }
    }
    (airborne, collision)
}

#[test]
fn two_simulations_agree_every_tick() {
    for track in common::TRACKS {
        let setup = common::bot_setup(track, 8, 3);
        let mut a = Sim::new(&setup).unwrap();
        let mut b = Sim::new(&setup).unwrap();
        let frame = FrameInputs::neutral(8);
        for _ in 0..900 {
            a.step(&frame);
            b.step(&frame);
            assert_eq!(a.hash_breakdown(), b.hash_breakdown(), "{track} at tick {}", a.tick());
        }
    }
}

#[test]
fn snapshot_restore_mid_air_and_mid_collision_changes_no_later_hash() {
    for track in common::TRACKS {
        let (airborne, collision) = interesting_ticks(track);
        let collision = collision.unwrap_or_else(|| panic!("{track}: no car-car contact in 3000 ticks"));
        // Any tick, and the canonical ticks at and after each of them (compact snapshots).
        let canonical = |t: u32| t.next_multiple_of(CANONICAL_TICKS);
        let mut ticks = vec![1, 61, collision, canonical(collision), CANONICAL_TICKS, 600];
        if let Some(t) = airborne {
            ticks.extend([t, canonical(t)]);
        } else {
            assert_eq!(track, "arena", "the circuit's ramp must put a car in the air");
        }
        ticks.dedup();
        let end = ticks.iter().max().unwrap() + 300;
        let setup = common::bot_setup(track, 8, 3);
        let mut reference = Sim::new(&setup).unwrap();
        let expected = common::hash_stream(&mut reference, end, 1);
        for &at in &ticks {
            let mut sim = Sim::new(&setup).unwrap();
            let before = common::hash_stream(&mut sim, at, 1);
            let bytes = sim.snapshot();
            let compact = u16::from_le_bytes([bytes[8], bytes[9]]) == COMPACT_VERSION;
            assert_eq!(
                compact,
                at.is_multiple_of(CANONICAL_TICKS),
                "{track}: the snapshot of tick {at}"
            );
            let hash_at = sim.state_hash();
            drop(sim);
            // Restored from the setup, and like another sim of it (one far on in the race,
            // whose own state must not leak into the restored one).
            let restored = Sim::restore(&setup, &bytes).unwrap();
            let like = reference.restore_like(&bytes).unwrap();
            for (how, mut restored) in [("restore", restored), ("restore_like", like)] {
                assert_eq!(
                    restored.state_hash(),
                    hash_at,
                    "{track}: {how} at {at} changed the state"
                );
                let after = common::hash_stream(&mut restored, end - at, 1);
                let got: Vec<_> = before.iter().copied().chain(after).collect();
                assert_eq!(got, expected, "{track}: {how} of tick {at} changed a later hash");
            }
        }
    }
}

#[test]
fn restore_refuses_another_setup_and_damaged_bytes() {
    let setup = common::bot_setup("circuit", 2, 3);
    let mut sim = Sim::new(&setup).unwrap();
    common::hash_stream(&mut sim, 30, 30);
    let bytes = sim.snapshot();
    let other = common::bot_setup("circuit", 3, 3);
    assert!(Sim::restore(&other, &bytes).is_err());
    let other_sim = Sim::new(&other).unwrap();
    assert!(other_sim.restore_like(&bytes).is_err(), "a snapshot of another setup");
    assert_eq!(other_sim.tick().0, 0, "a refused restore_like leaves its sim as it was");
    let mut damaged = bytes.clone();
    let mid = damaged.len() / 2;
    damaged[mid] ^= 0x40;
    assert!(Sim::restore(&setup, &damaged).is_err());
    assert!(sim.restore_like(&damaged).is_err());
    for len in [0, 10, 36, bytes.len() - 1] {
        assert!(
            Sim::restore(&setup, &bytes[..len]).is_err(),
            "truncated to {len} must fail"
        );
    }
}

#[test]
fn restart_equals_a_fresh_race() {
    let setup = common::bot_setup("arena", 4, 2);
    let mut fresh = Sim::new(&setup).unwrap();
    let mut used = Sim::new(&setup).unwrap();
    common::hash_stream(&mut used, 200, 200);
    used.restart();
    assert_eq!(used.tick().0, 0);
    assert_eq!(
        common::hash_stream(&mut used, 120, 10),
        common::hash_stream(&mut fresh, 120, 10)
    );
}

fn lockrace(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args(args)
        .output()
        .expect("lockrace runs")
}

#[test]
fn separate_processes_print_identical_hash_streams() {
    let dir = std::env::temp_dir().join(format!("lockrace-det-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let inputs = dir.join("inputs.jsonl");
    std::fs::write(
        &inputs,
        "{\"tick\":0,\"player\":0,\"throttle\":255}\n{\"tick\":90,\"player\":0,\"shift_up\":true}\n{\"tick\":91,\"player\":0,\"shift_up\":false,\"steer\":-30}\n{\"tick\":200,\"player\":0,\"steer\":0,\"brake\":120,\"throttle\":0}\n",
    )
    .unwrap();
    let args = [
        "sim",
        "--track",
        "circuit",
        "--cars",
        "4",
        "--ticks",
        "600",
        "--hash-every",
        "30",
        "--json",
        "--inputs",
    ];
    let mut with_inputs: Vec<&str> = args.to_vec();
    with_inputs.push(inputs.to_str().unwrap());
    let a = lockrace(&with_inputs);
    let b = lockrace(&with_inputs);
    assert!(a.status.success(), "{}", String::from_utf8_lossy(&a.stderr));
    assert_eq!(a.stdout, b.stdout);
    let text = String::from_utf8(a.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 600 / 30 + 1);
    assert!(lines[0].starts_with("{\"tick\":30,\"hash\":\""));
    let last: serde_json::Value = serde_json::from_str(lines.last().unwrap()).unwrap();
    assert_eq!(last["final_tick"], 600);
    assert_eq!(last["standings"].as_array().unwrap().len(), 4);
    // The scripted human drives differently from a bot in the same slot.
    let mut bots = with_inputs.clone();
    bots.push("--bots");
    let c = lockrace(&bots);
    assert_ne!(String::from_utf8(c.stdout).unwrap(), text);
    // --snapshot-at in the CLI leaves the stream unchanged.
    let mut snap = with_inputs.clone();
    snap.extend(["--snapshot-at", "45", "--snapshot-at", "301"]);
    assert_eq!(String::from_utf8(lockrace(&snap).stdout).unwrap(), text);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_command_line_input_gets_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("lockrace-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let inputs = dir.join("bad.jsonl");
    std::fs::write(
        &inputs,
        "{\"tick\":0,\"player\":0}\n{\"tick\":3,\"player\":0,\"steer\":999}\n",
    )
    .unwrap();
    let out = lockrace(&[
        "sim",
        "--cars",
        "2",
        "--ticks",
        "10",
        "--inputs",
        inputs.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("line 2") && err.contains("steer"), "{err}");
    let out = lockrace(&["sim", "--track", "nowhere", "--ticks", "10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown track \"nowhere\""));
    let out = lockrace(&["sim", "--track", "arena", "--cars", "17", "--ticks", "10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("grid has 16 slots"));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_retired_car_leaves_the_world_and_the_race_ends_without_it() {
    let setup = common::bot_setup("arena", 2, 1);
    let mut sim = Sim::new(&setup).unwrap();
    let mut frame = FrameInputs::neutral(2);
    for _ in 0..120 {
        sim.step(&frame);
    }
    frame.retire = 0b10;
    let events = sim.step(&frame).events;
    assert!(events.contains(&lockrace::internals::sim::race::RaceEvent::Retired { slot: 1 }));
    frame.retire = 0;
    while !sim.is_over() && sim.tick().0 < 60 * 120 {
        sim.step(&frame);
    }
    assert!(sim.is_over(), "the race ends when the remaining car finishes");
    let standings = sim.standings();
    assert_eq!((standings[0].slot, standings[0].finished), (0, true));
    assert_eq!((standings[1].slot, standings[1].finished), (1, false));
    assert!(!sim.car_view(1).unwrap().present, "the retired car left the world");
}

#[test]
fn a_recorded_sim_replays_bit_for_bit_and_synctest_passes() {
    let dir = std::env::temp_dir().join(format!("lockrace-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("race.lrr");
    let file_arg = file.to_str().unwrap();
    let run = lockrace(&[
        "sim", "--track", "arena", "--cars", "3", "--ticks", "900", "--json", "--record", file_arg,
    ]);
    assert!(run.status.success());
    let last: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&run.stdout).lines().last().unwrap()).unwrap();
    let verify = lockrace(&["replay", "verify", "--json", file_arg]);
    assert!(verify.status.success(), "{}", String::from_utf8_lossy(&verify.stdout));
    let v: serde_json::Value = serde_json::from_slice(&verify.stdout).unwrap();
    assert_eq!(v["final_hash"], last["final_hash"]);
    assert_eq!(v["hashes_checked"], 15);
    let info = lockrace(&["replay", "info", file_arg]);
    assert!(String::from_utf8_lossy(&info.stdout).contains("track arena"));
    // A damaged file is refused with a clear error, not a panic.
    let mut bytes = std::fs::read(&file).unwrap();
    bytes.truncate(bytes.len() / 2);
    std::fs::write(&file, &bytes).unwrap();
    let bad = lockrace(&["replay", "verify", file_arg]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("truncated"));
    std::fs::remove_dir_all(&dir).ok();

    let sync = lockrace(&[
        "synctest",
        "--track",
        "circuit",
        "--cars",
        "4",
        "--ticks",
        "300",
        "--rollback",
        "10",
        "--json",
    ]);
    assert!(sync.status.success());
    let s: serde_json::Value = serde_json::from_slice(&sync.stdout).unwrap();
    assert!(s["mismatch"].is_null());
    assert_eq!(s["rollbacks"], 291);
}

#[test]
fn synctest_passes_on_both_tracks_with_rollback_1_7_and_60() {
    use lockrace::tools::synctest::{run, SyncTestConfig};
    let assets = lockrace::assets::Assets::embedded().unwrap();
    for track in common::TRACKS {
        for rollback in [1, 7, 60] {
            let config = SyncTestConfig {
                track: track.into(),
                cars: 4,
                ticks: 360,
                rollback,
            };
            let report = run(&config, &assets).unwrap();
            assert!(
                report.mismatch.is_none(),
                "{track} rollback {rollback}: {:?}",
                report.mismatch
            );
            assert_eq!(report.rollbacks, 360 - rollback + 1);
        }
    }
}

/// A renderer's view of a tick copies what it draws and changes nothing.
#[test]
fn a_view_follows_the_sim_and_leaves_it_unchanged() {
    let assets = lockrace::assets::Assets::embedded().unwrap();
    let setup = assets
        .setup(
            "arena",
            &[
                ("coupe", lockrace::sim::Driver::Human),
                ("hatch", lockrace::sim::Driver::Bot),
            ],
            1,
        )
        .unwrap();
    let mut sim = Sim::new(&setup).unwrap();
    let input = lockrace::sim::input::PlayerInput {
        steer: 127,
        throttle: 255,
        ..lockrace::sim::input::PlayerInput::default()
    };
    for _ in 0..90 {
        sim.step(&FrameInputs {
            inputs: vec![input, lockrace::sim::input::PlayerInput::default()],
            retire: 0,
        });
    }
    let before = sim.state_hash();
    let view = lockrace::sim::view::RaceView::of(&sim);
    assert_eq!(sim.state_hash(), before, "building a view must not change the state");
    assert_eq!(view.tick, 90);
    assert_eq!(view.cars.len(), 2);
    let car = &view.cars[0];
    assert!(car.max_rpm > car.rpm && car.rpm > 0.0, "{car:?}");
    assert_eq!(car.wheels.len(), sim.models()[0].wheels.len());
    assert!(
        car.wheels.iter().any(|w| w.steer_angle.abs() > 0.01),
        "full lock turns the steering wheels: {:?}",
        car.wheels
    );
    assert!(car.wheels.iter().any(|w| w.spin_angle != 0.0), "driven wheels spin");
    assert_eq!(view.poses()[1].0, sim.car_view(1).unwrap().position);
}

/// Issue 14, item 4: `Sim::restore` trusted a decoded race state; with `checkpoints = 0` a car
/// in the finish gate completed a lap every tick, and other fields indexed past the track.
/// Well-formed snapshots whose race does not fit the setup are now refused before any step.
#[test]
fn regression_restore_refuses_a_race_state_that_does_not_fit_the_setup() {
    use lockrace::internals::sim::race::RaceState;
    use lockrace::internals::sim::snapshot::SnapshotError;
    let setup = common::bot_setup("circuit", 2, 3);
    let mut sim = Sim::new(&setup).unwrap();
    common::hash_stream(&mut sim, 30, 30);
    let untouched = sim.snapshot_with_race(|_| {});
    assert!(
        Sim::restore(&setup, &untouched).is_ok(),
        "the aid itself must make a valid snapshot"
    );
    type Edit = fn(&mut RaceState);
    let cases: [(&str, Edit); 6] = [
        ("no checkpoints", |r| r.checkpoints = 0),
        ("more laps than the setup", |r| r.laps = 200),
        ("a car past the last lap", |r| r.cars[1].laps = 9),
        ("a checkpoint bit beyond the track's gates", |r| {
            r.cars[0].passed = 1 << 63
        }),
        ("an unfinished car in the finish order", |r| r.finish_order.push(1)),
        ("a progress tick in the future", |r| {
            r.cars[0].progress_ticks.push(u32::MAX)
        }),
    ];
    for (what, edit) in cases {
        let bytes = sim.snapshot_with_race(edit);
        assert!(
            matches!(Sim::restore(&setup, &bytes), Err(SnapshotError::Inconsistent(_))),
            "{what}: restored"
        );
    }
}
