//! Time trial: one player laps alone against a ghost, the best lap of a replay (its own best on
//! this track with this car, kept in `ghosts/` beside the replays, or a friend's replay file).
//! The ghost is drawn see-through at the point of its lap the player's current lap has reached
//! (it starts each lap with the player); it is a picture, never simulated, never sent.
//! After each trial the best lap, if it beats the ghost's, becomes the new ghost (the whole
//! replay is kept: a ghost is always re-derived from a replay, so any replay can be one).
//! May import: record::{ghost, replay}, render::scene, sim::{view, time}, assets, client::replay_library.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use glam::{Quat, Vec3};

use crate::assets::Assets;
use crate::record::ghost::Ghost;
use crate::render::scene::{CarShape, Scene, SceneBuilder, GHOST_COLOR};
use crate::sim::view::RaceView;

/// A time trial under way.
pub struct TimeTrial {
    /// The track and the player's car: the ghost file's key.
    pub track: String,
    /// The player's car.
    pub car: String,
    /// The ghost raced, and its laps' cars' shapes (standing, flying).
    ghost: Option<(Arc<Ghost>, [CarShape; 2])>,
    /// Where one's own best laps are kept (none: not kept).
    dir: Option<PathBuf>,
}

/// The file of one's best lap on `track` with `car` in `dir`.
pub fn ghost_path(dir: &Path, track: &str, car: &str) -> PathBuf {
    let safe = |s: &str| -> String {
        s.chars()
            .filter(|c| c.is_ascii_alphanumeric() || *c == '-' || *c == '_')
            .take(32)
            .collect()
    };
    dir.join(format!("{}-{}.lrr", safe(track), safe(car)))
}

impl TimeTrial {
    /// A trial on `track` with `car`: against the best lap of `replay` when given (a file's
    /// bytes), else against one's own best kept in `dir`, else against nobody (the first run
    /// sets the ghost). A given replay of another track is refused, with both names.
    pub fn new(
        assets: &Assets,
        track: &str,
        car: &str,
        dir: Option<PathBuf>,
        replay: Option<&[u8]>,
    ) -> Result<TimeTrial, String> {
        let shape_of = |g: Ghost| -> Result<(Arc<Ghost>, [CarShape; 2]), String> {
            let shape = |lap: &crate::record::ghost::GhostLap| {
                assets
                    .cars
                    .get(&lap.car)
                    .map(CarShape::of)
                    .ok_or_else(|| format!("the ghost's car {} is not here", lap.car))
            };
            let (Some(first), Some(later)) = (g.for_lap(1), g.for_lap(2)) else {
                return Err("the ghost has no lap".into());
            };
            let shapes = [shape(first)?, shape(later)?];
            Ok((Arc::new(g), shapes))
        };
        let ghost = match (replay, &dir) {
            (Some(bytes), _) => {
                let g = Ghost::best_lap(bytes, assets).map_err(|e| format!("no ghost: {e}"))?;
                if g.track != track {
                    return Err(format!("that ghost drove {}, not {track}", g.track));
                }
                Some(shape_of(g)?)
            }
            // One's own best: a file that no longer reads (other assets, damaged) is raced
            // without, and the next best lap replaces it.
            (None, Some(d)) => crate::client::replay_library::read(&ghost_path(d, track, car))
                .ok()
                .and_then(|bytes| Ghost::best_lap(&bytes, assets).ok())
                .filter(|g| g.track == track)
                .and_then(|g| shape_of(g).ok()),
            (None, None) => None,
        };
        Ok(TimeTrial {
            track: track.into(),
            car: car.into(),
            ghost,
            dir,
        })
    }

    /// The ghost's lap time (ticks), if there is a ghost.
    pub fn ghost_lap(&self) -> Option<u32> {
        self.ghost.as_ref().and_then(|(g, _)| g.best()).map(|b| b.lap_ticks)
    }

    /// Adds the ghost to `scene` where it is in its lap when `slot`'s current lap is as far on
    /// as in `view` (`frac`: 0..1 of the way to the next tick, for smooth motion); nothing
    /// once the player has finished.
    ///
    /// The ghost is drawn with `builder`'s shape for its car (the race's model of it) when the
    /// race has that car, else with its car's chassis boxes.
    pub fn draw(&self, view: &RaceView, slot: u8, frac: f32, builder: &SceneBuilder, scene: &mut Scene) {
        let Some((ghost, shapes)) = &self.ghost else { return };
        let Some(race) = view.race.cars.get(slot as usize) else {
            return;
        };
        if race.finished {
            return;
        }
        let go = view.start.go_tick();
        let lap_start = go + view.race.lap_times(slot, go).laps.iter().sum::<u32>();
        let into = view.tick.saturating_sub(lap_start);
        let Some(lap) = ghost.for_lap(race.laps.saturating_add(1)) else {
            return;
        };
        let (a, b) = (lap.at(into), lap.at(into + 1));
        let pose = (
            a.position.lerp(b.position, frac),
            Quat::slerp(a.rotation, b.rotation, frac),
        );
        // Not drawn over the player's own car at the line (the two start every lap together).
        let own = view.cars.get(slot as usize).map_or(Vec3::ZERO, |c| c.position);
        if into == 0 && own.distance(pose.0) < 2.0 {
            return;
        }
        let shape = builder
            .shape_of(&lap.car)
            .unwrap_or(&shapes[usize::from(race.laps > 0)]);
        shape.draw(a, pose, GHOST_COLOR, &mut scene.ghosts);
    }

    /// After the trial: keeps `replay` as the new ghost when its best lap (`best`, ticks) beats
    /// the ghost's, or there was none. Returns what to tell the player.
    pub fn finish(&mut self, best: Option<u32>, replay: &[u8]) -> Option<String> {
        let best = best?;
        let time = |t: u32| format!("{:.3} s", crate::sim::time::Tick(t).seconds());
        let beaten = self.ghost_lap().is_none_or(|g| best < g);
        let dir = self.dir.as_ref()?;
        if !beaten {
            return self
                .ghost_lap()
                .map(|g| format!("best lap {} (ghost {})", time(best), time(g)));
        }
        let path = ghost_path(dir, &self.track, &self.car);
        let written = std::fs::create_dir_all(dir).and_then(|()| std::fs::write(&path, replay));
        Some(match written {
            Ok(()) => format!("new best lap {}: it is your ghost now", time(best)),
            Err(e) => format!(
                "new best lap {}, but {} could not be written: {e}",
                time(best),
                path.display()
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ghost_files_are_named_by_track_and_car_and_stay_in_their_folder() {
        let dir = Path::new("/data/ghosts");
        assert_eq!(ghost_path(dir, "circuit", "coupe"), dir.join("circuit-coupe.lrr"));
        assert_eq!(ghost_path(dir, "../x", "a/b"), dir.join("x-ab.lrr"));
    }

    #[test]
    fn a_trial_without_a_ghost_keeps_its_first_lap_and_a_file_that_is_no_replay_is_no_ghost() {
        let assets = Assets::embedded().unwrap();
        let dir = std::env::temp_dir().join(format!("lockrace-ghosts-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut trial = TimeTrial::new(&assets, "arena", "coupe", Some(dir.clone()), None).unwrap();
        assert_eq!(trial.ghost_lap(), None);
        assert_eq!(trial.finish(None, b"x"), None, "no lap: nothing kept");
        let said = trial.finish(Some(1200), b"replay").unwrap();
        assert!(said.contains("new best lap 20.000 s"), "{said}");
        assert_eq!(std::fs::read(ghost_path(&dir, "arena", "coupe")).unwrap(), b"replay");
        // What is kept must be a replay to race against: this one is not, and says so.
        let e = TimeTrial::new(&assets, "arena", "coupe", Some(dir.clone()), Some(b"replay"))
            .err()
            .unwrap();
        assert!(e.starts_with("no ghost"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
