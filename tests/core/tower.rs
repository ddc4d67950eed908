//! The standings tower and lap times (issue 18) read `sim::race`'s own state: on both kinds of
//! track the tower's order and intervals are the standings', the gap to the leader is never less
//! than the interval to the car ahead, and a finished car's lap times add up to its race time.

use lockrace::sim::input::FrameInputs;
use lockrace::sim::race_control::StartRules;
use lockrace::sim::track::CheckpointOrder;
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
                assert_eq!(
                    (row.position, row.slot, row.interval_ticks),
                    (s.position, s.slot, s.gap_ticks)
                );
                assert_eq!(row.gates_behind, standings[0].progress - s.progress, "{track} at {t}");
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
