//! Bots finish a 3-lap race on both tracks without getting stuck for long, and the race rules
//! record every car's finish in order.

use crate::common;

use lockrace::internals::sim::race::RaceEvent;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::Sim;

/// A 3-lap race must be over within this many ticks (the slowest bot recovering from a spin
/// and a missed gate included).
const LIMIT: u32 = 60 * 240;

fn finishes(track: &str) {
    let setup = common::bot_setup(track, 8, 3);
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(8);
    let mut finished_events = Vec::new();
    while !sim.is_over() && sim.tick().0 < LIMIT {
        for e in sim.step(&frame).events {
            if let RaceEvent::Finished { slot, position } = e {
                finished_events.push((slot, position));
            }
        }
    }
    let standings = sim.standings();
    assert!(
        sim.is_over(),
        "{track}: not every bot finished in {LIMIT} ticks: {standings:?}"
    );
    assert_eq!(finished_events.len(), 8);
    for (i, (slot, position)) in finished_events.iter().enumerate() {
        assert_eq!(*position as usize, i + 1);
        assert_eq!(standings[i].slot, *slot, "standings follow the order of arrival");
        assert_eq!(standings[i].laps, 3);
    }
    let ticks: Vec<u32> = standings.iter().map(|s| s.finish_tick.unwrap()).collect();
    assert!(ticks.windows(2).all(|w| w[0] <= w[1]), "finish ticks ascend: {ticks:?}");
    // Nobody can lap the circuit faster than physics allows: 3 laps take at least 30 s.
    assert!(
        ticks[0] > 60 * 30,
        "{track}: a winner at tick {} is too fast to be real",
        ticks[0]
    );
}

#[test]
fn bots_finish_three_laps_on_the_circuit() {
    finishes("circuit");
}

#[test]
fn bots_finish_three_laps_in_the_arena() {
    finishes("arena");
}
