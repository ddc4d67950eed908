//! Race rules (seed section 6): checkpoints in sequential or random order, the finish, laps,
//! live standings and time gaps, results; and the race types over several races (single race,
//! tournament with points, knock-out that eliminates the last car).
//! May import: glam, serde, sim::{track, time}.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::sim::time::Tick;
use crate::sim::track::{CheckpointOrder, TrackSpec};

/// Something that happened in a tick.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RaceEvent {
    /// A car passed a checkpoint.
    Checkpoint {
        /// Player slot.
        slot: u8,
        /// Checkpoint index.
        index: u8,
    },
    /// A car completed a lap.
    Lap {
        /// Player slot.
        slot: u8,
        /// Laps completed so far.
        lap: u8,
    },
    /// A car finished the race.
    Finished {
        /// Player slot.
        slot: u8,
        /// Finishing position, 1 = winner.
        position: u8,
    },
    /// A car left the race (its player disconnected); it counts as not finishing.
    Retired {
        /// Player slot.
        slot: u8,
    },
    /// A car's driver went before GO: it is held back for the setup's penalty.
    JumpStart {
        /// Player slot.
        slot: u8,
    },
    /// A car was put back at the last gate it passed (and is held for the respawn's cost).
    Respawned {
        /// Player slot.
        slot: u8,
    },
    /// Every car has finished or retired.
    RaceOver,
}

/// One car's race progress.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CarRace {
    /// Laps completed.
    pub laps: u8,
    /// Checkpoints passed in the current lap (bit i = checkpoint i).
    pub passed: u64,
    /// Whether the car has finished.
    pub finished: bool,
    /// Tick of the finish (meaningful when `finished`).
    pub finish_tick: u32,
    /// Whether the car left the race before finishing.
    pub retired: bool,
    /// Tick at which each progress value was reached (index = progress - 1), for gaps.
    pub progress_ticks: Vec<u32>,
}

impl CarRace {
    /// The seed's standing value: `laps * (checkpoints + 1) + passed` (higher is better).
    pub fn progress(&self, checkpoints: u32) -> u32 {
        self.laps as u32 * (checkpoints + 1) + self.passed.count_ones()
    }
}

/// The race state of all cars.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RaceState {
    /// Laps to race.
    pub laps: u8,
    /// Number of checkpoints on the track.
    pub checkpoints: u8,
    /// Checkpoint order.
    pub order: CheckpointOrder,
    /// Per car, in slot order.
    pub cars: Vec<CarRace>,
    /// Slots in order of arrival.
    pub finish_order: Vec<u8>,
    /// Whether every car has finished.
    pub over: bool,
}

/// One row of the live standings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Standing {
    /// Position, 1 = leading.
    pub position: u8,
    /// Player slot.
    pub slot: u8,
    /// Laps completed.
    pub laps: u8,
    /// Progress value (see [`CarRace::progress`]).
    pub progress: u32,
    /// Whether the car has finished.
    pub finished: bool,
    /// Finish tick, when finished.
    pub finish_tick: Option<u32>,
    /// Whether the car left the race.
    pub retired: bool,
    /// Ticks behind the car ahead at the last checkpoint both passed (sequential tracks only).
    pub gap_ticks: Option<u32>,
}

impl RaceState {
    /// Whether a decoded race state (a snapshot's) fits the race it claims to be: the track's
    /// checkpoints and order, the laps, `cars` cars, checkpoint bits and ticks in range, a
    /// finish order of distinct finished cars. A state that does not would give laps every tick
    /// (`checkpoints = 0` at the finish gate) or index past the track's gates.
    #[doc(hidden)]
    pub fn check(&self, track: &TrackSpec, cars: usize, laps: u8, tick: u32) -> Result<(), String> {
        if self.checkpoints as usize != track.checkpoints.len() || self.order != track.checkpoint_order {
            return Err(format!(
                "the race state has {} checkpoints ({:?}), the track {} ({:?})",
                self.checkpoints,
                self.order,
                track.checkpoints.len(),
                track.checkpoint_order
            ));
        }
        if self.laps != laps || self.cars.len() != cars {
            return Err(format!(
                "the race state is {} laps for {} cars, the setup {laps} laps for {cars}",
                self.laps,
                self.cars.len()
            ));
        }
        let gates = self.checkpoints as u32;
        let all_gates = if gates >= 64 { u64::MAX } else { (1u64 << gates) - 1 };
        let most_progress = (laps as u32 + 1) * (gates + 1);
        for (slot, c) in self.cars.iter().enumerate() {
            let ticks_ok =
                c.progress_ticks.len() as u32 <= most_progress && c.progress_ticks.iter().all(|t| *t <= tick);
            if c.laps > laps || c.passed & !all_gates != 0 || !ticks_ok || (c.finished && c.finish_tick > tick) {
                return Err(format!("car {slot}'s race progress does not fit the race"));
            }
        }
        let mut seen = 0u64;
        for &slot in &self.finish_order {
            let fits = self.cars.get(slot as usize).is_some_and(|c| c.finished || c.retired);
            if !fits || seen & (1 << (slot % 64)) != 0 {
                return Err(format!("the finish order names car {slot} wrongly"));
            }
            seen |= 1 << (slot % 64);
        }
        Ok(())
    }

    /// A race on `track` for `cars` cars over `laps` laps.
    #[doc(hidden)]
    pub fn new(track: &TrackSpec, cars: u8, laps: u8) -> RaceState {
        RaceState {
            laps,
            checkpoints: track.checkpoints.len() as u8,
            order: track.checkpoint_order,
            cars: (0..cars)
                .map(|_| CarRace {
                    laps: 0,
                    passed: 0,
                    finished: false,
                    finish_tick: 0,
                    retired: false,
                    progress_ticks: Vec::new(),
                })
                .collect(),
            finish_order: Vec::new(),
            over: false,
        }
    }

    fn all_passed(&self) -> u64 {
        if self.checkpoints >= 64 {
            u64::MAX
        } else {
            (1u64 << self.checkpoints) - 1
        }
    }

    /// Advances every car's progress from its position at `tick`; returns what happened.
    #[doc(hidden)]
    pub fn update(&mut self, track: &TrackSpec, tick: Tick, positions: &[Vec3], events: &mut Vec<RaceEvent>) {
        let all = self.all_passed();
        let n = self.checkpoints as u32;
        for (slot, (car, pos)) in self.cars.iter_mut().zip(positions).enumerate() {
            if car.finished || car.retired {
                continue;
            }
            let before = car.progress(n);
            match self.order {
                CheckpointOrder::Sequential => {
                    let next = car.passed.count_ones() as usize;
                    if next < track.checkpoints.len() && track.checkpoints[next].contains(*pos) {
                        car.passed |= 1 << next;
                        events.push(RaceEvent::Checkpoint {
                            slot: slot as u8,
                            index: next as u8,
                        });
                    }
                }
                CheckpointOrder::Random => {
                    for (i, gate) in track.checkpoints.iter().enumerate() {
                        if car.passed & (1 << i) == 0 && gate.contains(*pos) {
                            car.passed |= 1 << i;
                            events.push(RaceEvent::Checkpoint {
                                slot: slot as u8,
                                index: i as u8,
                            });
                        }
                    }
                }
            }
            if car.passed == all && track.finish.contains(*pos) {
                car.passed = 0;
                car.laps += 1;
                events.push(RaceEvent::Lap {
                    slot: slot as u8,
                    lap: car.laps,
                });
                if car.laps >= self.laps {
                    car.finished = true;
                    car.finish_tick = tick.0;
                    self.finish_order.push(slot as u8);
                    events.push(RaceEvent::Finished {
                        slot: slot as u8,
                        position: self.finish_order.len() as u8,
                    });
                }
            }
            let after = car.progress(n);
            for _ in before..after {
                car.progress_ticks.push(tick.0);
            }
        }
        if !self.over && self.cars.iter().all(|c| c.finished || c.retired) {
            self.over = true;
            events.push(RaceEvent::RaceOver);
        }
    }

    /// Takes a car out of the race (a disconnected player). Returns whether it was still racing.
    #[doc(hidden)]
    pub fn retire(&mut self, slot: u8, events: &mut Vec<RaceEvent>) -> bool {
        match self.cars.get_mut(slot as usize) {
            Some(car) if !car.finished && !car.retired => {
                car.retired = true;
                events.push(RaceEvent::Retired { slot });
                true
            }
            _ => false,
        }
    }

    /// Live standings: finished cars by arrival, then racing cars by progress and by who got
    /// there first, then retired cars.
    pub fn standings(&self) -> Vec<Standing> {
        let n = self.checkpoints as u32;
        let reached = |c: &CarRace| c.progress_ticks.last().copied().unwrap_or(0);
        let mut order: Vec<u8> = (0..self.cars.len() as u8).collect();
        order.sort_by(|&a, &b| {
            let (ca, cb) = (&self.cars[a as usize], &self.cars[b as usize]);
            let arrival = |s: u8| self.finish_order.iter().position(|&f| f == s).unwrap_or(usize::MAX);
            arrival(a)
                .cmp(&arrival(b))
                .then(ca.retired.cmp(&cb.retired))
                .then(cb.progress(n).cmp(&ca.progress(n)))
                .then(reached(ca).cmp(&reached(cb)))
                .then(a.cmp(&b))
        });
        let mut rows: Vec<Standing> = Vec::with_capacity(order.len());
        for (i, &slot) in order.iter().enumerate() {
            let car = &self.cars[slot as usize];
            let progress = car.progress(n);
            let gap_ticks = if i == 0 || progress == 0 || self.order != CheckpointOrder::Sequential {
                None
            } else {
                let ahead = &self.cars[order[i - 1] as usize];
                let idx = progress as usize - 1;
                match (ahead.progress_ticks.get(idx), car.progress_ticks.get(idx)) {
                    (Some(a), Some(b)) => Some(b.saturating_sub(*a)),
                    _ => None,
                }
            };
            rows.push(Standing {
                position: i as u8 + 1,
                slot,
                laps: car.laps,
                progress,
                finished: car.finished,
                finish_tick: car.finished.then_some(car.finish_tick),
                retired: car.retired,
                gap_ticks,
            });
        }
        rows
    }
}

/// One row of the standings tower: a [`Standing`] with the intervals a TV graphic shows.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TowerRow {
    /// Position, 1 = leading.
    pub position: u8,
    /// Player slot.
    pub slot: u8,
    /// Ticks behind the car ahead at the last gate both passed (sequential tracks; the same as
    /// [`Standing::gap_ticks`]).
    pub interval_ticks: Option<u32>,
    /// Ticks behind the leader at the last gate this car passed (sequential tracks).
    pub leader_ticks: Option<u32>,
    /// Whole laps behind the leader.
    pub laps_down: u8,
    /// Gates (checkpoints and finish crossings) behind the leader: what random-order tracks
    /// show instead of times.
    pub gates_behind: u32,
    /// Whether the car has finished.
    pub finished: bool,
    /// Whether the car left the race.
    pub retired: bool,
}

/// A car's lap times and its split against its best lap.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LapTimes {
    /// Every completed lap's time (ticks), in order.
    pub laps: Vec<u32>,
    /// The best of them.
    pub best: Option<u32>,
    /// At the last gate passed in the current lap: (tick it was passed, this lap's time to it
    /// minus the best lap's time to the same gate; negative is faster). `None` before the first
    /// gate of a lap or without a best lap yet.
    pub split: Option<(u32, i64)>,
}

impl RaceState {
    /// The standings tower: [`RaceState::standings`]' order with the interval to the car ahead,
    /// the gap to the leader (or laps and gates behind it).
    pub fn tower(&self) -> Vec<TowerRow> {
        let per_lap = self.checkpoints as u32 + 1;
        let standings = self.standings();
        let Some(leader) = standings.first().map(|s| &self.cars[s.slot as usize]) else {
            return Vec::new();
        };
        let lead = leader.progress(self.checkpoints as u32);
        standings
            .iter()
            .map(|s| {
                let car = &self.cars[s.slot as usize];
                let behind = lead.saturating_sub(s.progress);
                let leader_ticks = match (self.order, s.progress.checked_sub(1)) {
                    (CheckpointOrder::Sequential, Some(idx)) if s.position > 1 => {
                        match (
                            leader.progress_ticks.get(idx as usize),
                            car.progress_ticks.get(idx as usize),
                        ) {
                            (Some(l), Some(c)) => Some(c.saturating_sub(*l)),
                            _ => None,
                        }
                    }
                    _ => None,
                };
                TowerRow {
                    position: s.position,
                    slot: s.slot,
                    interval_ticks: s.gap_ticks,
                    leader_ticks,
                    laps_down: (behind / per_lap).min(u8::MAX as u32) as u8,
                    gates_behind: behind,
                    finished: s.finished,
                    retired: s.retired,
                }
            })
            .collect()
    }

    /// The lap times of the car in `slot`, its first lap timed from `start_tick` (GO).
    pub fn lap_times(&self, slot: u8, start_tick: u32) -> LapTimes {
        let Some(car) = self.cars.get(slot as usize) else {
            return LapTimes::default();
        };
        let per_lap = self.checkpoints as usize + 1;
        // Progress value p is reached at progress_ticks[p - 1]; lap L ends at p = L * per_lap.
        let lap_end = |lap: usize| car.progress_ticks.get(lap * per_lap - 1).copied();
        let lap_start = |lap: usize| if lap == 1 { Some(start_tick) } else { lap_end(lap - 1) };
        let laps: Vec<u32> = (1..=car.laps as usize)
            .filter_map(|l| Some(lap_end(l)?.saturating_sub(lap_start(l)?)))
            .collect();
        let best_lap = laps
            .iter()
            .enumerate()
            .min_by_key(|(i, t)| (**t, *i))
            .map(|(i, _)| i + 1);
        let gates = car.passed.count_ones() as usize;
        let current = car.laps as usize + 1;
        let split = match best_lap {
            Some(b) if gates > 0 && !car.finished => {
                let at = |lap: usize| car.progress_ticks.get((lap - 1) * per_lap + gates - 1).copied();
                match (at(current), lap_start(current), at(b), lap_start(b)) {
                    (Some(now), Some(from), Some(then), Some(best_from)) => Some((
                        now,
                        i64::from(now.saturating_sub(from)) - i64::from(then.saturating_sub(best_from)),
                    )),
                    _ => None,
                }
            }
            _ => None,
        };
        LapTimes {
            best: best_lap.map(|b| laps[b - 1]),
            laps,
            split,
        }
    }
}

/// How several races make up an event.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RaceType {
    /// One race, order of arrival.
    Single,
    /// Races with points by finishing position, summed; ranked by points.
    Tournament {
        /// Number of races.
        races: u8,
    },
    /// After each race the last car is eliminated, until one is left.
    KnockOut,
}

/// Points by finishing position in a tournament.
pub const TOURNAMENT_POINTS: [u32; 8] = [10, 8, 6, 5, 4, 3, 2, 1];

/// The results of an event across races.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Championship {
    /// The race type.
    pub race_type: RaceType,
    /// Points per entrant (tournament), in entrant order.
    pub points: Vec<u32>,
    /// Entrants knocked out (knock-out).
    pub eliminated: Vec<bool>,
    /// Races run so far.
    pub races_run: u8,
    /// Per entrant, how many times it finished in each position (index 0: wins), for the
    /// countback that breaks a tie on points: the better best finish first, then the more of it.
    #[serde(default)]
    pub finishes: Vec<Vec<u8>>,
    /// Per entrant, the race (1 first) after which it was knocked out; 0 while it is still in.
    #[serde(default)]
    pub knocked_out_in: Vec<u8>,
}

impl Championship {
    /// A new event for `entrants` entrants.
    pub fn new(race_type: RaceType, entrants: u8) -> Championship {
        Championship {
            race_type,
            points: vec![0; entrants as usize],
            eliminated: vec![false; entrants as usize],
            races_run: 0,
            finishes: vec![vec![0; entrants as usize]; entrants as usize],
            knocked_out_in: vec![0; entrants as usize],
        }
    }

    /// Entrants still racing, in entrant order.
    pub fn active(&self) -> Vec<u8> {
        (0..self.eliminated.len() as u8)
            .filter(|&e| !self.eliminated[e as usize])
            .collect()
    }

    /// Records a race: `order` lists the entrants who raced, best first.
    /// Returns the entrant knocked out, if any.
    #[doc(hidden)]
    pub fn record(&mut self, order: &[u8]) -> Option<u8> {
        self.races_run = self.races_run.saturating_add(1);
        for (pos, &e) in order.iter().enumerate() {
            if let Some(count) = self.finishes.get_mut(e as usize).and_then(|f| f.get_mut(pos)) {
                *count = count.saturating_add(1);
            }
        }
        match self.race_type {
            RaceType::Single => None,
            RaceType::Tournament { .. } => {
                for (pos, &e) in order.iter().enumerate() {
                    if let Some(p) = self.points.get_mut(e as usize) {
                        *p += TOURNAMENT_POINTS.get(pos).copied().unwrap_or(0);
                    }
                }
                None
            }
            RaceType::KnockOut => {
                let last = *order.last()?;
                if order.len() > 1 {
                    if let Some(flag) = self.eliminated.get_mut(last as usize) {
                        *flag = true;
                    }
                    if let Some(race) = self.knocked_out_in.get_mut(last as usize) {
                        *race = self.races_run;
                    }
                    Some(last)
                } else {
                    None
                }
            }
        }
    }

    /// Whether another race follows.
    pub fn next_race_allowed(&self) -> bool {
        match self.race_type {
            RaceType::Single => self.races_run == 0,
            RaceType::Tournament { races } => self.races_run < races,
            RaceType::KnockOut => self.active().len() > 1,
        }
    }

    /// Ranking, best first: by points (tournament); by survival (knock-out: the winner, then
    /// the one knocked out last, ...); ties broken by countback (the better best finish, then
    /// more finishes in it, then the next position), and last by entrant order.
    pub fn ranking(&self) -> Vec<u8> {
        let mut entrants: Vec<u8> = (0..self.points.len() as u8).collect();
        let survival = |e: u8| match self.knocked_out_in.get(e as usize).copied().unwrap_or(0) {
            0 if !self.eliminated[e as usize] => u16::MAX,
            race => u16::from(race),
        };
        let countback = |e: u8| self.finishes.get(e as usize).map_or(&[][..], Vec::as_slice);
        entrants.sort_by(|&a, &b| {
            self.points[b as usize]
                .cmp(&self.points[a as usize])
                .then(survival(b).cmp(&survival(a)))
                .then(countback(b).cmp(countback(a)))
                .then(a.cmp(&b))
        });
        entrants
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tournament_sums_points_and_ranks_by_them() {
        let mut c = Championship::new(RaceType::Tournament { races: 2 }, 3);
        assert!(c.next_race_allowed());
        c.record(&[2, 0, 1]);
        c.record(&[0, 2, 1]);
        assert!(!c.next_race_allowed());
        assert_eq!(c.points, vec![18, 12, 18]);
        // 0 and 2 tie on points and on countback (a win and a second each).
        assert_eq!(c.ranking(), vec![0, 2, 1]);
    }

    #[test]
    fn a_tie_on_points_goes_to_the_better_best_finish() {
        let mut c = Championship::new(RaceType::Tournament { races: 3 }, 4);
        c.record(&[2, 1, 0, 3]);
        c.record(&[1, 3, 0, 2]);
        c.record(&[1, 0, 3, 2]);
        // 2 (a win, two fourths) and 0 (two thirds, a second) both have 20 points.
        assert_eq!(c.points, vec![20, 28, 20, 19]);
        assert_eq!(c.ranking(), vec![1, 2, 0, 3]);
    }

    #[test]
    fn knock_out_eliminates_the_last_until_one_is_left() {
        let mut c = Championship::new(RaceType::KnockOut, 3);
        assert_eq!(c.record(&[2, 1, 0]), Some(0));
        assert_eq!(c.active(), vec![1, 2]);
        assert!(c.next_race_allowed());
        assert_eq!(c.record(&[1, 2]), Some(2));
        assert!(!c.next_race_allowed());
        // The winner, then the one knocked out last, then the first one out.
        assert_eq!(c.knocked_out_in, vec![1, 0, 2]);
        assert_eq!(c.ranking(), vec![1, 2, 0]);
    }

    /// A sequential race with 2 checkpoints (3 gates a lap) where each car reached its
    /// progress values at the given ticks.
    fn race_with(progress: &[&[u32]]) -> RaceState {
        RaceState {
            laps: 3,
            checkpoints: 2,
            order: CheckpointOrder::Sequential,
            cars: progress
                .iter()
                .map(|ticks| CarRace {
                    laps: (ticks.len() / 3) as u8,
                    passed: (1u64 << (ticks.len() % 3)) - 1,
                    finished: false,
                    finish_tick: 0,
                    retired: false,
                    progress_ticks: ticks.to_vec(),
                })
                .collect(),
            finish_order: Vec::new(),
            over: false,
        }
    }

    #[test]
    fn the_tower_gives_intervals_leader_gaps_and_laps_down() {
        let race = race_with(&[&[100, 200, 300, 400, 500], &[110, 215, 330, 430, 540], &[130, 240]]);
        let tower = race.tower();
        type Row = (u8, Option<u32>, Option<u32>, u8, u32);
        let rows: Vec<Row> = tower
            .iter()
            .map(|r| (r.slot, r.interval_ticks, r.leader_ticks, r.laps_down, r.gates_behind))
            .collect();
        assert_eq!(
            rows,
            vec![
                (0, None, None, 0, 0),
                (1, Some(40), Some(40), 0, 0),
                // Slot 2 is 3 gates (a lap) behind: timed at its own last gate against both.
                (2, Some(25), Some(40), 1, 3),
            ]
        );
        let standings: Vec<u8> = race.standings().iter().map(|s| s.slot).collect();
        assert_eq!(tower.iter().map(|r| r.slot).collect::<Vec<_>>(), standings);
    }

    #[test]
    fn lap_times_count_from_go_and_splits_compare_with_the_best_lap() {
        // Laps end at progress 3 and 6: ticks 300 and 560; GO at tick 60.
        let race = race_with(&[&[100, 200, 300, 390, 470, 560, 640]]);
        let t = race.lap_times(0, 60);
        assert_eq!(t.laps, vec![240, 260]);
        assert_eq!(t.best, Some(240));
        // Lap 3 passed its first gate at 640, 80 ticks in; the best lap (1) took 40 to it.
        assert_eq!(t.split, Some((640, 40)));
        assert_eq!(race.lap_times(9, 60), LapTimes::default());
    }

    #[test]
    fn single_race_allows_exactly_one() {
        let mut c = Championship::new(RaceType::Single, 2);
        assert!(c.next_race_allowed());
        c.record(&[1, 0]);
        assert!(!c.next_race_allowed());
    }
}
