//! Ghosts for time trials: the best lap of a replay (one's own, or a friend's file), re-simulated
//! once and kept as the car's drawn frames tick by tick, so a time trial can show it beside the
//! player without simulating it (a ghost never touches the race: it is a picture).
//!
//! A lap is timed as the HUD and the results time it (`RaceState::lap_times`): the first from
//! GO, each next one from the end of the one before. A lap's frame `i` is its car `i` ticks
//! into that lap, so a viewer shows frame `tick - start of the player's current lap`.
//! May import: record::replay, sim, assets, thiserror.

use thiserror::Error;

use crate::assets::Assets;
use crate::record::replay::{parse, race_of, Frames, ReplayError};
use crate::sim::view::{CarFrame, RaceView};

/// Longest lap a ghost keeps (ticks; 3 minutes; the shipped tracks' laps take under one):
/// with [`MAX_GHOST_REPLAY_TICKS`], a bound on what a file can make us hold (16 cars' current
/// laps at most) and compute.
pub const MAX_GHOST_TICKS: u32 = 3 * 60 * 60;
/// Longest replay a ghost is taken from (ticks; 20 minutes): finding the best lap re-simulates
/// the whole race, a few seconds at most for 16 cars.
pub const MAX_GHOST_REPLAY_TICKS: u32 = 20 * 60 * 60;

/// Why a replay gives no ghost.
#[derive(Debug, Error)]
pub enum GhostError {
    /// The file is not a replay this build reads (or of other assets).
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// No car completed a lap (within [`MAX_GHOST_TICKS`]).
    #[error("no car completes a lap in this replay, so it has no ghost")]
    NoLap,
    /// Longer than [`MAX_GHOST_REPLAY_TICKS`].
    #[error("the replay is {minutes} minutes long; a ghost is taken from a race of at most 20")]
    TooLong {
        /// Its length (minutes).
        minutes: u32,
    },
}

/// One lap of a ghost, as drawn.
#[derive(Clone, Debug, PartialEq)]
pub struct GhostLap {
    /// The car's name (its shape for drawing).
    pub car: String,
    /// The slot that drove it in the replay.
    pub slot: u8,
    /// Which lap of the race it was (1 first).
    pub lap: u8,
    /// The lap time (ticks).
    pub lap_ticks: u32,
    /// The car at each tick of the lap: `frames[i]` is `i` ticks after the lap began, the last
    /// one at the line again (`lap_ticks + 1` frames).
    pub frames: Vec<CarFrame>,
}

impl GhostLap {
    /// The car `ticks` ticks into the lap (held at the line after its end).
    pub fn at(&self, ticks: u32) -> &CarFrame {
        let i = (ticks as usize).min(self.frames.len() - 1);
        &self.frames[i]
    }
}

/// The best laps of a replay: a first lap starts from the grid at GO and the others at speed
/// from the line, often somewhere else on the track, so a ghost keeps the best of each kind and
/// shows the standing one on the player's first lap and the flying one after.
#[derive(Clone, Debug, PartialEq)]
pub struct Ghost {
    /// The track it was driven on.
    pub track: String,
    /// The best first lap of any car.
    pub standing: Option<GhostLap>,
    /// The best later lap of any car.
    pub flying: Option<GhostLap>,
}

impl Ghost {
    /// The best laps of any car in the replay (the earlier one, then the lower slot, on a
    /// tie). One re-simulation; per car only the lap it is on is held besides the best two.
    pub fn best_lap(bytes: &[u8], assets: &Assets) -> Result<Ghost, GhostError> {
        let body = parse(bytes)?;
        if body.header.ticks > MAX_GHOST_REPLAY_TICKS {
            return Err(GhostError::TooLong {
                minutes: body.header.ticks.div_ceil(60 * 60),
            });
        }
        let (setup, mut sim) = race_of(&body, assets)?;
        let go = setup.start.go_tick();
        let slots = setup.cars.len();
        let mut current: Vec<Vec<CarFrame>> = vec![Vec::new(); slots];
        let mut lap_start = vec![go; slots];
        let mut laps_done = vec![0u8; slots];
        // A lap longer than a ghost may be is dropped whole (its frames are not kept).
        let mut too_long = vec![false; slots];
        let mut ghost = Ghost {
            track: setup.track.name.clone(),
            standing: None,
            flying: None,
        };
        let mut take = |sim: &crate::sim::Sim, current: &mut Vec<Vec<CarFrame>>| {
            let tick = sim.tick().0;
            if tick < go {
                return;
            }
            let view = RaceView::of(sim);
            for (slot, car) in view.cars.into_iter().enumerate() {
                let Some(race) = view.race.cars.get(slot) else { continue };
                if tick == go {
                    current[slot].clear();
                    lap_start[slot] = tick;
                }
                if current[slot].len() as u32 > MAX_GHOST_TICKS {
                    current[slot].clear();
                    too_long[slot] = true;
                }
                current[slot].push(car);
                if race.laps > laps_done[slot] {
                    laps_done[slot] = race.laps;
                    let lap_ticks = tick - lap_start[slot];
                    let at_line = current[slot].last().cloned();
                    let frames = std::mem::replace(&mut current[slot], at_line.into_iter().collect());
                    let whole = !std::mem::take(&mut too_long[slot]) && frames.len() as u32 == lap_ticks + 1;
                    let best = if race.laps == 1 {
                        &mut ghost.standing
                    } else {
                        &mut ghost.flying
                    };
                    if whole && best.as_ref().is_none_or(|b| lap_ticks < b.lap_ticks) {
                        *best = Some(GhostLap {
                            car: setup.cars[slot].car.name.clone(),
                            slot: slot as u8,
                            lap: race.laps,
                            lap_ticks,
                            frames,
                        });
                    }
                    lap_start[slot] = tick;
                }
            }
        };
        take(&sim, &mut current);
        for frame in Frames::of(&body) {
            sim.step(&frame);
            take(&sim, &mut current);
        }
        if ghost.standing.is_none() && ghost.flying.is_none() {
            return Err(GhostError::NoLap);
        }
        Ok(ghost)
    }

    /// The best lap of either kind (the standing one on a tie); none only for a ghost built
    /// by hand without laps.
    pub fn best(&self) -> Option<&GhostLap> {
        match (&self.standing, &self.flying) {
            (Some(s), Some(f)) if f.lap_ticks < s.lap_ticks => Some(f),
            (Some(s), _) => Some(s),
            (None, f) => f.as_ref(),
        }
    }

    /// The lap shown on the player's lap `lap` (1 first): the standing one on the first, the
    /// flying one after (each standing in for the other where one is missing).
    pub fn for_lap(&self, lap: u8) -> Option<&GhostLap> {
        let (first, other) = if lap <= 1 {
            (&self.standing, &self.flying)
        } else {
            (&self.flying, &self.standing)
        };
        first.as_ref().or(other.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::replay::{sim_at, Recorder};
    use crate::sim::input::FrameInputs;
    use crate::sim::race_control::StartRules;
    use crate::sim::setup::SetupDesc;
    use crate::sim::Sim;

    #[test]
    fn the_ghost_is_the_best_lap_frame_by_frame() {
        let assets = Assets::embedded().unwrap();
        let desc = SetupDesc {
            track: "arena".into(),
            laps: 3,
            cars: vec![("hatch".into(), true), ("coupe".into(), true)],
            start: StartRules::STANDING,
        };
        let setup = assets.setup_of(&desc).unwrap();
        let mut sim = Sim::new(&setup).unwrap();
        let mut rec = Recorder::new(assets.race_fingerprint(&desc), desc, 60);
        let mut bots = vec![Default::default(); 2];
        while !sim.is_over() && sim.tick().0 < 60 * 60 * 5 {
            let frame = FrameInputs {
                inputs: (0..2).map(|s| sim.drive_bot(s, &mut bots[s as usize])).collect(),
                retire: 0,
            };
            sim.step(&frame);
            rec.record(&frame, &sim);
        }
        assert!(sim.is_over(), "the bots did not finish 3 laps");
        let bytes = rec.finish();
        let ghost = Ghost::best_lap(&bytes, &assets).unwrap();
        let go = setup.start.go_tick();
        for (lap, kind) in [(1u8, &ghost.standing), (2, &ghost.flying)] {
            let kind = kind.as_ref().expect("both kinds of lap");
            // The best of both cars' laps of this kind, as the race state times them.
            let best = (0..2u8)
                .filter_map(|s| {
                    let laps = sim.race().lap_times(s, go).laps;
                    let of_kind: Vec<u32> = if lap == 1 {
                        laps[..1].to_vec()
                    } else {
                        laps[1..].to_vec()
                    };
                    of_kind.into_iter().min().map(|b| (b, s))
                })
                .min()
                .unwrap();
            assert_eq!((kind.lap_ticks, kind.slot), best, "lap kind {lap}");
            assert_eq!(kind.car, setup.cars[kind.slot as usize].car.name);
            assert_eq!(kind.frames.len() as u32, kind.lap_ticks + 1);
            // Its first frame is the car where that lap began, its last where it ended.
            let times = sim.race().lap_times(kind.slot, go);
            let start = go + times.laps[..usize::from(kind.lap) - 1].iter().sum::<u32>();
            let at_start = RaceView::of(&sim_at(&bytes, &assets, start).unwrap());
            assert_eq!(kind.frames[0], at_start.cars[kind.slot as usize]);
            let at_end = RaceView::of(&sim_at(&bytes, &assets, start + kind.lap_ticks).unwrap());
            assert_eq!(*kind.at(u32::MAX), at_end.cars[kind.slot as usize]);
            assert!(kind.at(0).position.distance(kind.at(kind.lap_ticks / 2).position) > 10.0);
        }
        assert_eq!(ghost.for_lap(1), ghost.standing.as_ref());
        assert_eq!(ghost.for_lap(3), ghost.flying.as_ref());
        let fastest = ghost
            .standing
            .as_ref()
            .unwrap()
            .lap_ticks
            .min(ghost.flying.as_ref().unwrap().lap_ticks);
        assert_eq!(ghost.best().map(|b| b.lap_ticks), Some(fastest));
    }

    #[test]
    fn a_replay_without_a_lap_has_no_ghost() {
        let assets = Assets::embedded().unwrap();
        let desc = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false)],
            start: StartRules::NONE,
        };
        let setup = assets.setup_of(&desc).unwrap();
        let mut sim = Sim::new(&setup).unwrap();
        let mut rec = Recorder::new(assets.race_fingerprint(&desc), desc, 60);
        for _ in 0..300 {
            let frame = FrameInputs::neutral(1);
            sim.step(&frame);
            rec.record(&frame, &sim);
        }
        assert!(matches!(
            Ghost::best_lap(&rec.finish(), &assets),
            Err(GhostError::NoLap)
        ));
        assert!(matches!(
            Ghost::best_lap(b"LRREPLAY", &assets),
            Err(GhostError::Replay(_))
        ));
    }
}
