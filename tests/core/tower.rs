//! The standings tower and lap times (issue 18) read `sim::race`'s own state: on both kinds of
//! track the tower's order and intervals are the standings', the gap to the leader is never less
//! than the interval to the car ahead, and a finished car's lap times add up to its race time.

use lockrace::internals::sim::race_control::StartRules;
use lockrace::internals::sim::track::CheckpointOrder;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::Sim;

use crate::common;

#[test]
fn the_tower_follows_the_standings_on_both_kinds_of_track() {
    for track in common::TRACKS {
        let mut setup = common::bot_setup(track, 8, 3);
        setup.start = StartRules::STANDING;
        let mut sim = Sim::new(&setup).unwrap();
        let frame = FrameInputs::neutral(8);
        let sequential = setup.track.checkpoint_order == CheckpointOrder::Sequential;
        let mut checked = 0;
        for t in 1..=60 * 240 {
            sim.step(&frame);
            if t % 120 != 0 && !sim.is_over() {
                continue;
            }
            let race = sim.race();
            let (tower, standings) = (race.tower(), race.standings());
            assert_eq!(tower.len(), standings.len());
            for (row, s) in tower.iter().zip(&standings) {
                // (The rows' own figures are checked against a race built by hand below.)
                assert_eq!((row.position, row.slot), (s.position, s.slot), "{track} at {t}");
                if sequential {
                    if let (Some(i), Some(l)) = (row.interval_ticks, row.leader_ticks) {
                        assert!(l >= i, "{track} at {t}: leader gap {l} < interval {i}");
                    }
                } else {
                    assert_eq!((row.interval_ticks, row.leader_ticks), (None, None));
                }
            }
            checked += 1;
            if sim.is_over() {
                break;
            }
        }
        assert!(sim.is_over(), "{track}: the race did not end");
        assert!(checked > 10);
        // Lap times from GO add up to each finisher's race time.
        let go = setup.start.go_tick();
        for (slot, car) in sim.race().cars.iter().enumerate() {
            if !car.finished {
                continue;
            }
            let times = sim.race().lap_times(slot as u8, go);
            assert_eq!(times.laps.len(), 3, "{track} car {slot}");
            assert_eq!(
                times.laps.iter().sum::<u32>(),
                car.finish_tick - go,
                "{track} car {slot}"
            );
            assert_eq!(times.best, times.laps.iter().min().copied());
        }
    }
}

/// Issue 41, item 9: the test above compared the tower's rows with the standings fields the
/// tower copies, so it could not fail. Here a race is set by hand (two checkpoints, three
/// gates a lap) and every row is the one worked out on paper.
#[test]
fn the_tower_of_a_race_set_by_hand_reads_as_worked_out() {
    use lockrace::internals::sim::race::TowerRow;
    let setup = common::bot_setup("circuit", 4, 3);
    let mut race = Sim::new(&setup).unwrap().race().clone();
    race.checkpoints = 2;
    race.order = CheckpointOrder::Sequential;
    // (laps done, gates passed this lap as a mask, the tick each gate was reached)
    let cars: [(u8, u64, &[u32]); 4] = [
        (1, 0b01, &[100, 200, 300, 400]),
        (1, 0b11, &[90, 190, 290, 390, 480]),
        (0, 0b11, &[120, 230]),
        (1, 0b01, &[101, 205, 310, 420]),
    ];
    for (car, (laps, passed, ticks)) in race.cars.iter_mut().zip(cars) {
        car.laps = laps;
        car.passed = passed;
        car.progress_ticks = ticks.to_vec();
    }
    let row = |position, slot, interval, leader, laps_down, gates_behind| TowerRow {
        position,
        slot,
        interval_ticks: interval,
        leader_ticks: leader,
        laps_down,
        gates_behind,
        finished: false,
        retired: false,
    };
    assert_eq!(
        race.tower(),
        [
            // Five gates: the leader.
            row(1, 1, None, None, 0, 0),
            // Four gates, the fourth at 400: 10 behind slot 1's 390.
            row(2, 0, Some(10), Some(10), 0, 1),
            // Four gates, the fourth at 420: 20 behind slot 0, 30 behind the leader.
            row(3, 3, Some(20), Some(30), 0, 1),
            // Two gates, the second at 230: 25 behind slot 3's 205, 40 behind the leader's
            // 190; three gates behind it, a lap down.
            row(4, 2, Some(25), Some(40), 1, 3),
        ]
    );
}
