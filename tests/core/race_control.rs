//! Race control (issue 21): the start countdown holds every car on the grid with the engine
//! free to rev, a jump start is held back for its penalty, and a respawn puts a car back at
//! the last gate it passed, facing along the track, never on another car, for its time cost.
//! All of it the same on every peer and in the replay.

use glam::Vec3;
use lockrace::assets::Assets;
use lockrace::harness::local::LocalRace;
use lockrace::internals::sim::bot::BotState;
use lockrace::internals::sim::race::RaceEvent;
use lockrace::internals::sim::race_control::{StartRules, RESPAWN_COST_TICKS, RESPAWN_HOLD_TICKS};
use lockrace::internals::sim::respawn::CLEARANCE;
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_AUTO, BUTTON_RESPAWN};
use lockrace::sim::{Driver, Sim};

fn race(track: &str, drivers: &[Driver], start: StartRules) -> Sim {
    let assets = Assets::embedded().unwrap();
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = drivers.iter().enumerate().map(|(i, d)| (names[i % 2], *d)).collect();
    let mut setup = assets.setup(track, &slots, 3).unwrap();
    setup.start = start;
    Sim::new(&setup).unwrap()
}

fn step(sim: &mut Sim, inputs: Vec<PlayerInput>) -> Vec<RaceEvent> {
    sim.step(&FrameInputs { inputs, retire: 0 }).events
}

fn flat(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

const REV: PlayerInput = PlayerInput {
    steer: 0,
    throttle: 255,
    brake: 255,
    buttons: BUTTON_AUTO,
};
const GO: PlayerInput = PlayerInput {
    steer: 0,
    throttle: 255,
    brake: 0,
    buttons: BUTTON_AUTO,
};

#[test]
fn no_car_moves_before_go_and_the_engine_revs_on_the_grid() {
    let rules = StartRules::STANDING;
    let mut sim = race("circuit", &[Driver::Human, Driver::Bot], rules);
    let grid: Vec<Vec3> = (0..2).map(|s| flat(sim.car_view(s).unwrap().position)).collect();
    let mut top_rpm = 0.0f32;
    for _ in 0..rules.go_tick() {
        // Revving on the brake is no jump start.
        assert!(step(&mut sim, vec![REV]).is_empty());
        top_rpm = top_rpm.max(sim.car_view(0).unwrap().rpm);
    }
    for (slot, at) in grid.iter().enumerate() {
        let now = flat(sim.car_view(slot as u8).unwrap().position);
        assert!(
            now.distance(*at) < 0.02,
            "car {slot} moved {} m before GO",
            now.distance(*at)
        );
    }
    assert!(top_rpm > 5000.0, "the held engine did not rev: {top_rpm} rpm");
    assert!(sim.control().iter().all(|c| !c.jump_start));
    // From GO both go.
    for _ in 0..120 {
        step(&mut sim, vec![GO]);
    }
    for (slot, at) in grid.iter().enumerate() {
        let gone = flat(sim.car_view(slot as u8).unwrap().position).distance(*at);
        assert!(gone > 5.0, "car {slot} only moved {gone} m in the 2 s after GO");
    }
}

#[test]
fn a_jump_start_is_held_back_for_the_penalty() {
    let rules = StartRules::STANDING;
    let mut sim = race("circuit", &[Driver::Human, Driver::Human], rules);
    let grid = flat(sim.car_view(0).unwrap().position);
    let mut jumped = Vec::new();
    for t in 0..rules.go_tick() {
        // Slot 0 goes for it a second early; slot 1 waits.
        let early = if t >= rules.go_tick() - 60 { GO } else { REV };
        for e in step(&mut sim, vec![early, REV]) {
            jumped.push((t, e));
        }
    }
    assert_eq!(
        jumped,
        vec![(rules.go_tick() - 60, RaceEvent::JumpStart { slot: 0 })],
        "one jump start, for the car that went early"
    );
    let held_until = rules.go_tick() + u32::from(rules.jump_start_penalty_ticks);
    assert_eq!(sim.control()[0].held_until, held_until);
    assert_eq!(
        sim.control()[0].penalty_ticks,
        u32::from(rules.jump_start_penalty_ticks)
    );
    assert!(!sim.control()[1].jump_start);
    // Both floor it at GO: the fair starter leaves, the jumper stays until its penalty is over.
    while sim.tick().0 < held_until {
        step(&mut sim, vec![GO, GO]);
    }
    let moved = flat(sim.car_view(0).unwrap().position).distance(grid);
    assert!(moved < 0.05, "the jump-starter moved {moved} m while held");
    assert!(flat(sim.car_view(1).unwrap().position).distance(grid) > 10.0);
    for _ in 0..60 {
        step(&mut sim, vec![GO, GO]);
    }
    assert!(flat(sim.car_view(0).unwrap().position).distance(grid) > 1.0);
}

/// Drives slot 0 with its bot until it has passed `gates` checkpoints (bounded).
fn bot_through(sim: &mut Sim, gates: u32, others: usize) {
    let mut bot = BotState::default();
    for _ in 0..60 * 120 {
        if sim.race().cars[0].passed.count_ones() >= gates {
            return;
        }
        let input = sim.drive_bot(0, &mut bot);
        let mut inputs = vec![input];
        inputs.extend(std::iter::repeat_n(PlayerInput::default(), others));
        step(sim, inputs);
    }
    panic!("the bot never passed {gates} gates");
}

#[test]
fn a_respawn_puts_the_car_at_the_last_gate_facing_the_track_and_costs_its_time() {
    let mut sim = race("circuit", &[Driver::Human], StartRules::NONE);
    bot_through(&mut sim, 2, 0);
    // Off into the grass: hard left for 3 s.
    for _ in 0..180 {
        step(
            &mut sim,
            vec![PlayerInput {
                steer: -127,
                throttle: 255,
                ..GO
            }],
        );
    }
    let progress = sim.race().cars[0].clone();
    // The last gate it passed (the spline circuit's gates are wide: the excursion may have
    // taken it through the next one too).
    let last = (63 - progress.passed.leading_zeros()) as usize;
    assert!(last >= 1, "it passed the two gates the bot drove it through");
    let gates = &sim.setup().track.checkpoints;
    let gate = Vec3::from(gates[last].position);
    let next = Vec3::from(gates.get(last + 1).unwrap_or(&sim.setup().track.finish).position);
    let mut events = Vec::new();
    let press = PlayerInput {
        buttons: BUTTON_AUTO | BUTTON_RESPAWN,
        ..PlayerInput::default()
    };
    for _ in 0..RESPAWN_HOLD_TICKS - 1 {
        events.extend(step(&mut sim, vec![press]));
    }
    assert!(events.is_empty(), "respawned before the hold was complete");
    let respawned_at = sim.tick().0;
    assert_eq!(step(&mut sim, vec![press]), vec![RaceEvent::Respawned { slot: 0 }]);
    let view = sim.car_view(0).unwrap();
    assert!(
        flat(view.position).distance(flat(gate)) < 0.5,
        "respawned at {:?}, the last gate is at {gate:?}",
        view.position
    );
    // Facing along the racing line there: toward the next gate more than away from it.
    let forward = flat(view.rotation * Vec3::Z).normalize();
    assert!(forward.dot(flat(next - gate).normalize()) > 0.5, "faces {forward:?}");
    // Held for the cost (button released or not), then free; the race progress is unchanged:
    // a respawn never moves a car on.
    let control = sim.control()[0];
    assert_eq!(control.respawns, 1);
    assert_eq!(control.penalty_ticks, u32::from(RESPAWN_COST_TICKS));
    assert_eq!(control.held_until, respawned_at + u32::from(RESPAWN_COST_TICKS));
    while sim.tick().0 < control.held_until {
        step(&mut sim, vec![GO]);
    }
    let still = flat(sim.car_view(0).unwrap().position).distance(flat(view.position));
    assert!(still < 0.1, "moved {still} m while held after the respawn");
    assert_eq!(sim.race().cars[0].passed, progress.passed);
    assert_eq!(sim.race().cars[0].laps, progress.laps);
    for _ in 0..120 {
        step(&mut sim, vec![GO]);
    }
    assert!(
        sim.car_view(0).unwrap().speed > 5.0,
        "it does not drive on after the hold"
    );
}

#[test]
fn a_respawn_before_the_first_gate_goes_back_to_the_grid_spot() {
    let mut sim = race(
        "circuit",
        &[Driver::Human, Driver::Human, Driver::Human],
        StartRules::NONE,
    );
    let grid0 = Vec3::from(sim.setup().track.grid[0].position);
    // Slot 0 drives off its grid spot and asks to go back; slots 1 and 2 sit on theirs.
    for _ in 0..90 {
        step(&mut sim, vec![GO, PlayerInput::default(), PlayerInput::default()]);
    }
    let press = PlayerInput {
        buttons: BUTTON_RESPAWN,
        ..PlayerInput::default()
    };
    let mut events = Vec::new();
    for _ in 0..RESPAWN_HOLD_TICKS {
        events.extend(step(
            &mut sim,
            vec![press, PlayerInput::default(), PlayerInput::default()],
        ));
    }
    assert_eq!(events, vec![RaceEvent::Respawned { slot: 0 }]);
    let at = flat(sim.car_view(0).unwrap().position);
    assert!(
        at.distance(flat(grid0)) < 0.5,
        "not back on its grid spot: {at:?} vs {grid0:?}"
    );
    let forward = sim.car_view(0).unwrap().rotation * Vec3::Z;
    assert!(forward.z > 0.99, "not facing the grid's way: {forward:?}");
    for other in 1..3u8 {
        let d = at.distance(flat(sim.car_view(other).unwrap().position));
        assert!(d >= CLEARANCE - 0.2, "respawned {d} m from car {other}");
    }
}

#[test]
fn two_cars_respawning_at_one_gate_in_one_tick_get_separate_spots() {
    let mut sim = race("circuit", &[Driver::Human, Driver::Human], StartRules::NONE);
    // Both cars through the first gate, each with its own bot.
    let mut bots = [BotState::default(), BotState::default()];
    for _ in 0..60 * 60 {
        if sim.race().cars.iter().all(|c| c.passed.count_ones() >= 1) {
            break;
        }
        let inputs = (0..2).map(|s| sim.drive_bot(s as u8, &mut bots[s])).collect();
        step(&mut sim, inputs);
    }
    assert!(sim.race().cars.iter().all(|c| c.passed.count_ones() >= 1));
    let press = PlayerInput {
        buttons: BUTTON_RESPAWN,
        ..PlayerInput::default()
    };
    let mut events = Vec::new();
    for _ in 0..RESPAWN_HOLD_TICKS {
        events.extend(step(&mut sim, vec![press, press]));
    }
    assert_eq!(
        events,
        vec![RaceEvent::Respawned { slot: 0 }, RaceEvent::Respawned { slot: 1 }]
    );
    let (a, b) = (sim.car_view(0).unwrap().position, sim.car_view(1).unwrap().position);
    assert!(flat(a).distance(flat(b)) >= CLEARANCE, "{a:?} and {b:?}");
    // Both on the ground by the gate, upright, and they stay apart (no overlap pushes them).
    for _ in 0..30 {
        step(&mut sim, vec![PlayerInput::default(), PlayerInput::default()]);
    }
    for s in 0..2u8 {
        let v = sim.car_view(s).unwrap();
        assert!((v.rotation * Vec3::Y).y > 0.95, "car {s} is not upright");
        assert!(
            v.velocity.length() < 0.5,
            "car {s} moves at {} m/s",
            v.velocity.length()
        );
    }
}

/// A race with the countdown (whose pattern drivers go early: jump starts) over a lossy network
/// ends on one hash on every peer, and its replay verifies; without the countdown it is another
/// race.
#[test]
fn the_start_procedure_agrees_on_every_peer_and_in_the_replay() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 3,
        end_tick: Some(600),
        seed: 7,
        automatic: true,
        record: true,
        start: StartRules::STANDING,
        faults: crate::common::lossy(),
        ..LocalRace::default()
    };
    let out = race.run(&assets);
    let host_hash = crate::common::all_agree_at(&out, 600);
    let replay = out.recordings[0].as_ref().unwrap();
    let (header, _) = lockrace::record::replay::info(replay).unwrap();
    assert_eq!(header.setup.start, StartRules::STANDING);
    let verified = lockrace::record::replay::verify(replay, &assets).unwrap();
    assert!(verified.divergence.is_none());
    assert_eq!(verified.final_hash, host_hash);
    let without = LocalRace {
        start: StartRules::NONE,
        record: false,
        ..race
    }
    .run(&assets);
    assert_ne!(without.peers[0].as_ref().unwrap().final_hash, host_hash);
}

/// A car out before the start (a knock-out's eliminated car, a player gone from the grid)
/// leaves the world: not drawn, not in the way (a ray down onto its grid spot finds the
/// ground), never moved again; so does a car retired mid-race (it once stayed, braked, where it
/// stopped: an obstacle the bots lost half a minute on).
#[test]
fn a_car_out_before_the_start_or_retired_mid_race_leaves_the_world() {
    let mut sim = race("circuit", &[Driver::Human, Driver::Human], StartRules::STANDING);
    let spot = sim.car_view(0).unwrap().position;
    let events = sim
        .step(&FrameInputs {
            inputs: vec![REV, REV],
            retire: 0b01,
        })
        .events;
    assert_eq!(events, vec![RaceEvent::Retired { slot: 0 }]);
    let out = sim.car_view(0).unwrap();
    assert!(!out.present);
    assert!(sim.car_view(1).unwrap().present);
    let view = lockrace::sim::view::RaceView::of(&sim);
    assert!(!view.cars[0].present && view.cars[1].present);
    // Its chassis no longer stands on its grid spot for rays (or wheels, or other cars).
    let ray = rapier3d::prelude::Ray::new(spot + Vec3::Y * 5.0, -Vec3::Y);
    let hit = sim
        .physics()
        .world
        .cast_ray(&ray, 20.0, true, rapier3d::prelude::QueryFilter::default())
        .map(|(_, toi)| toi);
    let ground = 5.0 + spot.y;
    assert!(
        hit.is_some_and(|t| t > ground - 0.3),
        "something still stands there: hit at {hit:?}, ground at {ground}"
    );
    for _ in 0..600 {
        step(&mut sim, vec![GO, GO]);
    }
    assert_eq!(
        sim.car_view(0).unwrap().position,
        out.position,
        "a car out of the world moved"
    );
    // A snapshot keeps it out, and the restored race goes on identically.
    let mut restored = Sim::restore(sim.setup(), &sim.snapshot()).unwrap();
    assert!(!restored.car_view(0).unwrap().present);
    for _ in 0..60 {
        step(&mut sim, vec![GO, GO]);
        step(&mut restored, vec![GO, GO]);
    }
    assert_eq!(sim.state_hash(), restored.state_hash());
    // Retired mid-race: out of the world too, where it was is free, the other car races on.
    let mut racing = race("circuit", &[Driver::Human, Driver::Human], StartRules::NONE);
    for _ in 0..120 {
        step(&mut racing, vec![GO, GO]);
    }
    let events = racing
        .step(&FrameInputs {
            inputs: vec![GO, GO],
            retire: 0b10,
        })
        .events;
    assert!(events.contains(&RaceEvent::Retired { slot: 1 }));
    let gone = racing.car_view(1).unwrap();
    assert!(!gone.present, "a car retired mid-race stayed in the world");
    let ray = rapier3d::prelude::Ray::new(gone.position + Vec3::Y * 5.0, -Vec3::Y);
    let hit = racing
        .physics()
        .world
        .cast_ray(&ray, 20.0, true, rapier3d::prelude::QueryFilter::default())
        .map(|(_, toi)| toi);
    assert!(
        hit.is_none_or(|t| t > 5.0 - 0.3),
        "the retired car still stands where it was: hit at {hit:?}"
    );
    let before = racing.car_view(0).unwrap().position;
    for _ in 0..60 {
        step(&mut racing, vec![GO, GO]);
    }
    assert!(racing.car_view(0).unwrap().position.distance(before) > 1.0);
}

/// Start rules from outside (a host's setup, a replay's header) are bounded: a countdown or
/// penalty past 10 s is refused with the field named, not simulated.
#[test]
fn start_rules_past_their_bounds_are_refused_by_the_sim() {
    let assets = Assets::embedded().unwrap();
    for start in [
        StartRules {
            countdown_ticks: u16::MAX,
            ..StartRules::STANDING
        },
        StartRules {
            jump_start_penalty_ticks: 601,
            ..StartRules::STANDING
        },
    ] {
        let mut setup = assets.setup("arena", &[("coupe", Driver::Human)], 1).unwrap();
        setup.start = start;
        let err = Sim::new(&setup).err().expect("refused");
        assert!(err.to_string().contains("start."), "{err}");
    }
}

/// Issue 45 review: a respawn press whose hold completed while every spot across the gate was
/// taken was spent, so a held button (a bot that gave up holds it until it is put back) never
/// respawned the car. Now the hold counts again, and the car goes once a spot is free.
#[test]
fn a_held_respawn_button_waits_for_a_free_spot() {
    let mut sim = race("circuit", &[Driver::Human; 4], StartRules::NONE);
    step(&mut sim, vec![PlayerInput::default(); 4]);
    let grid = &sim.setup().track.grid[3];
    let spot = Vec3::from(grid.position);
    let yaw = grid.yaw_deg.to_radians();
    let heading = Vec3::new(yaw.sin(), 0.0, yaw.cos());
    let left = Vec3::Y.cross(heading);
    // Three cars across car 3's grid spot cover every respawn offset; car 3 is 40 m ahead.
    for (slot, across) in [(0u8, 0.0f32), (1, 5.0), (2, -5.0)] {
        sim.launch_car(slot, spot + left * across, heading, 0.0).unwrap();
    }
    sim.launch_car(3, spot + heading * 40.0, heading, 0.0).unwrap();
    let press = PlayerInput {
        buttons: BUTTON_AUTO | BUTTON_RESPAWN,
        ..PlayerInput::default()
    };
    let still = PlayerInput {
        brake: 255,
        ..PlayerInput::default()
    };
    let mut events = Vec::new();
    for _ in 0..2 * RESPAWN_HOLD_TICKS {
        events.extend(step(&mut sim, vec![still, still, still, press]));
    }
    assert!(events.is_empty(), "respawned onto a taken spot: {events:?}");
    // Car 1 drives off; the button is still held.
    sim.launch_car(1, spot + heading * 80.0, heading, 0.0).unwrap();
    for _ in 0..2 * RESPAWN_HOLD_TICKS {
        events.extend(step(&mut sim, vec![still, still, still, press]));
    }
    assert!(
        events.contains(&RaceEvent::Respawned { slot: 3 }),
        "a held button never respawned the car once a spot was free: {events:?}"
    );
}

/// A car out of the world holds no respawn spot: two retired cars left where every spot across
/// a car's grid spot lies within the clearance of one of them (a vanished host's car and a gone
/// player's, say) once made every respawn there fail for good, the held button counting again
/// and again.
#[test]
fn a_car_out_of_the_world_holds_no_respawn_spot() {
    let mut sim = race(
        "circuit",
        &[Driver::Human, Driver::Human, Driver::Human],
        StartRules::NONE,
    );
    let idle = PlayerInput::default();
    for _ in 0..90 {
        step(&mut sim, vec![GO, idle, idle]);
    }
    sim.step(&FrameInputs {
        inputs: vec![GO, idle, idle],
        retire: 0b110,
    });
    // The two ghosts 4 m either side of slot 0's grid spot: every spot across it (0, +-3 and
    // +-5.5 m) is within 5 m of one of them.
    let grid = &sim.setup().track.grid[0];
    let yaw = grid.yaw_deg.to_radians();
    let left = Vec3::Y.cross(Vec3::new(yaw.sin(), 0.0, yaw.cos())).normalize();
    let spot = Vec3::from(grid.position);
    let bodies: Vec<_> = sim.cars()[1..3].iter().map(|c| c.body).collect();
    let edited = sim.snapshot_edited(|parts| {
        for (body, side) in bodies.iter().zip([4.0f32, -4.0]) {
            parts.physics.world.bodies[*body].set_translation(spot + left * side, false);
        }
    });
    let mut sim = Sim::restore(sim.setup(), &edited).unwrap();
    assert!(!sim.car_view(1).unwrap().present && !sim.car_view(2).unwrap().present);
    let press = PlayerInput {
        buttons: BUTTON_RESPAWN,
        ..PlayerInput::default()
    };
    let mut events = Vec::new();
    for _ in 0..RESPAWN_HOLD_TICKS {
        events.extend(step(&mut sim, vec![press, idle, idle]));
    }
    assert_eq!(events, vec![RaceEvent::Respawned { slot: 0 }], "no spot by the grid");
    let at = flat(sim.car_view(0).unwrap().position);
    assert!(
        at.distance(flat(spot)) < 0.5,
        "respawned at {at:?}, its grid spot is {spot:?}"
    );
}
