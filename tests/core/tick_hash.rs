//! The cheap per-tick hash (`Sim::tick_hash`) against the deep one (`Sim::state_hash`): they
//! agree on whether two races are in the same state at every tick, so comparing the cheap one
//! every tick misses nothing the deep one would find, and finds it at the tick it happens.

use crate::common;

use lockrace::assets::Assets;
use lockrace::sim::input::{FrameInputs, PlayerInput};
use lockrace::sim::{Driver, Sim};

/// Runs `a` and `b` side by side from their current ticks for `ticks` ticks with `inputs` (the
/// same for both unless `b_differs` changes b's) and returns the first tick at which each hash
/// tells them apart; asserts that at every tick the two hashes give the same answer.
fn first_difference(
    a: &mut Sim,
    b: &mut Sim,
    ticks: u32,
    inputs: impl Fn(u32) -> FrameInputs,
    b_differs: impl Fn(u32, &mut FrameInputs),
    label: &str,
) -> Option<u32> {
    let mut first = None;
    for _ in 0..ticks {
        let tick = a.tick().0;
        let frame = inputs(tick);
        let mut frame_b = frame.clone();
        b_differs(tick, &mut frame_b);
        a.step(&frame);
        b.step(&frame_b);
        let deep_differs = a.state_hash() != b.state_hash();
        let cheap_differs = a.tick_hash() != b.tick_hash();
        assert_eq!(
            cheap_differs,
            deep_differs,
            "{label}: at tick {} the deep hash says {} but the tick hash says {}",
            a.tick().0,
            if deep_differs { "different" } else { "same" },
            if cheap_differs { "different" } else { "same" },
        );
        if deep_differs && first.is_none() {
            first = Some(a.tick().0);
        }
    }
    first
}

#[test]
fn equal_races_have_equal_tick_hashes_and_a_restore_keeps_it() {
    for track in common::TRACKS {
        let setup = common::bot_setup(track, 8, 3);
        let (mut a, mut b) = (Sim::new(&setup).unwrap(), Sim::new(&setup).unwrap());
        let found = first_difference(&mut a, &mut b, 400, |_| FrameInputs::neutral(8), |_, _| {}, track);
        assert_eq!(found, None, "{track}: equal races told apart");
        let restored = Sim::restore(&setup, &a.snapshot()).unwrap();
        assert_eq!(
            restored.tick_hash(),
            a.tick_hash(),
            "{track}: a restore changed the tick hash"
        );
        // Not a constant: the race moves on.
        let before = a.tick_hash();
        a.step(&FrameInputs::neutral(8));
        assert_ne!(
            a.tick_hash(),
            before,
            "{track}: the tick hash did not change over a tick"
        );
    }
}

#[test]
fn an_injected_desync_shows_in_the_tick_hash_at_its_tick() {
    for track in common::TRACKS {
        let setup = common::bot_setup(track, 8, 3);
        for at in [1u32, 90, 400, 777] {
            let (mut a, mut b) = (Sim::new(&setup).unwrap(), Sim::new(&setup).unwrap());
            let quiet = first_difference(&mut a, &mut b, at, |_| FrameInputs::neutral(8), |_, _| {}, track);
            assert_eq!(quiet, None);
            b.inject_desync();
            assert_ne!(
                a.tick_hash(),
                b.tick_hash(),
                "{track}: the desync injected at {at} is not seen at {at}"
            );
            assert_ne!(a.state_hash(), b.state_hash());
            let label = format!("{track}, desync at {at}");
            first_difference(&mut a, &mut b, 200, |_| FrameInputs::neutral(8), |_, _| {}, &label);
        }
    }
}

#[test]
fn one_different_input_is_found_by_both_hashes_at_the_same_tick() {
    // A human in slot 0 among bots; from a seeded tick on, b's driver differs by one step in
    // one field: steering, throttle, brake or the handbrake. (Held, not for one tick: the pedal
    // and steering rates can absorb a one-tick difference entirely, and then nothing differs.)
    let assets = Assets::embedded().unwrap();
    for track in common::TRACKS {
        let mut slots = vec![("coupe", Driver::Human)];
        slots.extend((1..8).map(|i| (if i % 2 == 0 { "coupe" } else { "hatch" }, Driver::Bot)));
        let setup = assets.setup(track, &slots, 3).unwrap();
        for trial in 0..10u32 {
            let at = 150 + trial * 97;
            let inputs = |tick: u32| {
                let mut frame = FrameInputs::neutral(8);
                frame.inputs[0] = PlayerInput::pattern(7, 0, tick);
                frame
            };
            let change = move |tick: u32, frame: &mut FrameInputs| {
                if tick < at {
                    return;
                }
                let input = &mut frame.inputs[0];
                match trial % 4 {
                    0 => input.steer = if input.steer < 127 { input.steer + 1 } else { 126 },
                    1 => input.throttle = if input.throttle == 0 { 1 } else { input.throttle - 1 },
                    2 => input.brake = if input.brake == 255 { 254 } else { input.brake + 1 },
                    _ => input.buttons ^= lockrace::sim::input::BUTTON_HANDBRAKE,
                }
            };
            let (mut a, mut b) = (Sim::new(&setup).unwrap(), Sim::new(&setup).unwrap());
            let label = format!("{track}, trial {trial}");
            let found = first_difference(&mut a, &mut b, at + 120, inputs, change, &label);
            assert!(
                found.is_some(),
                "{label}: a different input at {at} never changed the race"
            );
        }
    }
}

#[test]
fn the_per_tick_hash_allocates_nothing_and_the_deep_one_serializes_nothing() {
    let setup = common::bot_setup("circuit", 8, 3);
    let mut sim = Sim::new(&setup).unwrap();
    common::hash_stream(&mut sim, 300, 300);
    let (tick, peak, largest) = crate::alloc_meter::metered(|| sim.tick_hash());
    assert_eq!((peak, largest), (0, 0), "the per-tick hash allocated");
    // The deep hash streams the world into xxh3: it holds its per-part breakdown at most,
    // never a serialized world (30 kB at 8 cars).
    let (deep, peak, _) = crate::alloc_meter::metered(|| sim.state_hash());
    assert!(peak <= 1024, "the deep hash held {peak} bytes at once");
    // The meter sees allocations: a snapshot makes some.
    let (_, peak, _) = crate::alloc_meter::metered(|| sim.snapshot());
    assert!(peak > 1000, "{peak}");
    assert_ne!(tick, 0);
    assert_ne!(deep, 0);
}
