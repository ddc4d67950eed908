//! Rollback's predicted sim (issue 42): a forked sim steps on bit for bit as the sim it was
//! forked from, and the sync test: a peer predicting ahead of the confirmed sim (its own
//! inputs real, the others' predicted) never changes the confirmed race, lands on the confirmed
//! state wherever its predictions were right, and rolls back where they were wrong.

use std::collections::BTreeMap;

use lockrace::assets::Assets;
use lockrace::internals::peer::predict::Predictor;
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_AUTO};
use lockrace::sim::time::Tick;
use lockrace::sim::{Driver, Sim};

fn race(track: &str, cars: usize) -> Sim {
    let assets = Assets::embedded().unwrap();
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..cars).map(|i| (names[i % 2], Driver::Human)).collect();
    Sim::new(&assets.setup(track, &slots, 3).unwrap()).unwrap()
}

/// A driver's input at `tick`, changing every `every` ticks (a weave with the throttle down).
fn driving(tick: u32, every: u32, salt: u32) -> PlayerInput {
    let phase = (tick / every + salt) % 4;
    PlayerInput {
        steer: [0, 60, 0, -60][phase as usize],
        throttle: 200 + (phase as u8) * 10,
        brake: 0,
        buttons: BUTTON_AUTO,
    }
}

fn frame(tick: u32, cars: usize, other_every: u32) -> FrameInputs {
    FrameInputs {
        inputs: (0..cars)
            .map(|slot| driving(tick, if slot == 0 { 30 } else { other_every }, slot as u32))
            .collect(),
        retire: 0,
    }
}

#[test]
fn a_forked_sim_steps_on_bit_for_bit_from_any_tick() {
    for (track, cars) in [("arena", 4), ("circuit", 8)] {
        for fork_at in [0u32, 37, 120, 301] {
            let mut original = race(track, cars);
            while original.tick().0 < fork_at {
                let t = original.tick().0;
                original.step(&frame(t, cars, 7));
            }
            // The fork beside the very sim it was forked from, which steps on as it was.
            let mut fork = original.fork();
            for _ in 0..150 {
                let t = original.tick().0;
                original.step(&frame(t, cars, 7));
                fork.step(&frame(t, cars, 7));
                assert_eq!(
                    fork.state_hash(),
                    original.state_hash(),
                    "{track}: forked at {fork_at}, apart at tick {}",
                    t + 1
                );
            }
        }
    }
}

/// A resync replaces the confirmed state (here with another race's state 4 ticks further on):
/// the prediction made from the old one is void even where its frames match the new ones.
#[test]
fn a_resynced_confirmed_sim_voids_the_prediction() {
    let cars = 4;
    let mut confirmed = race("arena", cars);
    let mut diverged = race("arena", cars);
    let mut predictor = Predictor::new(12);
    let own = |t: Tick| Some(driving(t.0, 30, 0));
    for now in 1..=100u32 {
        while confirmed.tick().0 + 4 < now {
            let t = confirmed.tick();
            let f = frame(t.0, cars, u32::MAX);
            confirmed.step(&f);
            predictor.confirmed(t, &f);
        }
        predictor.view(&confirmed, Some(0), &own, Tick(now));
    }
    // Another history up to tick 100 (other inputs), loaded as the host's snapshot.
    while diverged.tick().0 < 100 {
        let t = diverged.tick().0;
        diverged.step(&frame(t, cars, 5));
    }
    confirmed = diverged.fork();
    // The race goes on from there, the view 4 ticks ahead as before.
    for now in 101..=140u32 {
        while confirmed.tick().0 + 4 < now {
            let t = confirmed.tick();
            let f = frame(t.0, cars, u32::MAX);
            confirmed.step(&f);
            predictor.confirmed(t, &f);
        }
        predictor.view(&confirmed, Some(0), &own, Tick(now));
    }
    land_on_confirmed(
        &mut confirmed,
        &mut predictor,
        u32::MAX,
        Tick(140),
        "the view kept the state from before the resync",
    );
}

/// Runs the view to `target`, then confirms frames (the others changing every `other_every`
/// ticks) until the confirmed sim reaches it, which must then be the confirmed state.
fn land_on_confirmed(confirmed: &mut Sim, predictor: &mut Predictor, other_every: u32, target: Tick, why: &str) {
    let cars = confirmed.cars().len();
    let own = |t: Tick| Some(driving(t.0, 30, 0));
    let ahead = predictor.view(confirmed, Some(0), &own, target).tick();
    while confirmed.tick() < ahead {
        let t = confirmed.tick();
        let f = frame(t.0, cars, other_every);
        confirmed.step(&f);
        predictor.confirmed(t, &f);
    }
    let view = predictor.view(confirmed, Some(0), &own, ahead);
    assert_eq!(view.tick(), confirmed.tick());
    assert_eq!(view.state_hash(), confirmed.state_hash(), "{why}");
}

/// One peer's view of a race confirmed `lag` ticks behind it: returns the predictor's stats
/// and how many predicted ticks were checked against the confirmed state.
fn sync_test(other_every: u32, lag: u32) -> (lockrace::internals::peer::predict::PredictStats, u32) {
    let cars = 4;
    let mut confirmed = race("arena", cars);
    let mut reference = race("arena", cars);
    let mut predictor = Predictor::new(12);
    // The predicted state of each tick, as first predicted since the last rollback.
    let mut predicted: BTreeMap<u32, u64> = BTreeMap::new();
    let mut checked = 0;
    let own = |t: Tick| Some(driving(t.0, 30, 0));
    for now in 1..=400u32 {
        // The host's frames reach this peer `lag` ticks late.
        while confirmed.tick().0 + lag < now {
            let t = confirmed.tick();
            let f = frame(t.0, cars, other_every);
            confirmed.step(&f);
            reference.step(&f);
            let right = predictor.stats().confirmed_as_predicted;
            predictor.confirmed(t, &f);
            if predictor.stats().confirmed_as_predicted == right {
                // Predicted wrong (or not at all): the states predicted past it are void.
                predicted.clear();
            }
            assert_eq!(
                confirmed.state_hash(),
                reference.state_hash(),
                "the confirmed sim changed at {t:?}"
            );
            if let Some(h) = predicted.get(&confirmed.tick().0) {
                assert_eq!(
                    *h,
                    confirmed.state_hash(),
                    "a prediction confirmed right was not the confirmed state at {}",
                    confirmed.tick().0
                );
                checked += 1;
            }
        }
        let view = predictor.view(&confirmed, Some(0), &own, Tick(now));
        assert!(view.tick() >= confirmed.tick() && view.tick().0 <= confirmed.tick().0 + 12);
        predicted.entry(view.tick().0).or_insert(view.state_hash());
    }
    // Once the confirmed sim catches up with the view, the view is the confirmed state.
    land_on_confirmed(
        &mut confirmed,
        &mut predictor,
        other_every,
        Tick(400),
        "the view did not land on the confirmed state",
    );
    (predictor.stats(), checked)
}

#[test]
fn sync_test_predictions_that_hold_are_the_confirmed_state() {
    // The others never change their inputs: every prediction is right but those made before
    // the first confirmed frame came (the others predicted neutral): one rollback, once.
    let (stats, checked) = sync_test(u32::MAX, 4);
    assert_eq!(stats.rollbacks, 1, "{stats:?}");
    assert!(checked > 300, "only {checked} predicted states compared");
    assert!(stats.confirmed_as_predicted > 300, "{stats:?}");
}

#[test]
fn sync_test_wrong_predictions_roll_back_onto_the_confirmed_state() {
    // The others change their inputs every 7 ticks: predicted wrong on purpose, often.
    let (stats, _) = sync_test(7, 4);
    assert!(stats.rollbacks >= 40, "{stats:?}");
    assert!(stats.resimulated_ticks > stats.rollbacks, "{stats:?}");
}
