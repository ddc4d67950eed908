//! `lockrace track check` and `lockrace car check`: a user's own track or car file read and
//! validated as the game would (errors name the file, the field and the problem), then raced
//! by a bot to report what the file makes: a track's length, bends and grid, a car's best lap
//! and top speed. The file is checked against the embedded set (and `--assets DIR` beside it)
//! without being added to it.
//! May import: assets, sim, serde.

use std::path::Path;

use serde::Serialize;

use crate::assets::{self, AssetError, Assets};
use crate::sim::input::FrameInputs;
use crate::sim::race::RaceEvent;
use crate::sim::time::TICK_HZ;
use crate::sim::track::TrackSpec;
use crate::sim::vehicle::spec::CarSpec;
use crate::sim::vehicle::CarModel;
use crate::sim::{CarEntry, Driver, RaceSetup, Sim};

/// A bot gets this long per lap before the check gives up on it (s).
const LAP_LIMIT_S: u32 = 300;

/// What a bot's laps showed.
#[derive(Clone, Debug, Serialize)]
pub struct BotLaps {
    /// The car driven.
    pub car: String,
    /// Laps asked for.
    pub laps: u8,
    /// Laps completed.
    pub completed: u8,
    /// Each completed lap's time (s).
    pub lap_s: Vec<f32>,
    /// The best of them (s).
    pub best_lap_s: Option<f32>,
    /// Highest speed reached (m/s).
    pub top_speed: f32,
}

/// What `track check` reports.
#[derive(Clone, Debug, Serialize)]
pub struct TrackReport {
    /// Track name.
    pub name: String,
    /// A loop or a stage.
    pub point_to_point: bool,
    /// Centre-line length (m), for a road.
    pub length_m: Option<f32>,
    /// Bends with kerbs, for a road.
    pub corners: Option<u32>,
    /// Tightest bend (m), for a road.
    pub tightest_radius_m: Option<f32>,
    /// Highest point of the road (m).
    pub highest_m: Option<f32>,
    /// Each control point's distance along the road (m).
    pub point_distances_m: Vec<f32>,
    /// Checkpoint gates.
    pub gates: usize,
    /// Grid slots.
    pub grid: usize,
    /// Triangles of its meshes.
    pub triangles: usize,
    /// Scenery items placed and generated (as drawn).
    pub scenery: usize,
    /// Barrier boxes of its rails and tyre walls (colliders).
    pub barriers: usize,
    /// The bot's laps.
    pub bot: BotLaps,
}

/// What `car check` reports.
#[derive(Clone, Debug, Serialize)]
pub struct CarReport {
    /// Car name.
    pub name: String,
    /// Mass (kg).
    pub mass_kg: f32,
    /// Driven wheels.
    pub driven_wheels: usize,
    /// The track raced.
    pub track: String,
    /// The bot's laps.
    pub bot: BotLaps,
}

/// Races one bot `laps` laps of `track` in `car`.
pub fn bot_laps(set: &Assets, track: &TrackSpec, car: &CarSpec, laps: u8) -> BotLaps {
    let laps = if track.point_to_point { 1 } else { laps };
    let setup = RaceSetup {
        track: track.clone(),
        surfaces: set.surfaces.clone(),
        cars: vec![CarEntry {
            car: car.clone(),
            driver: Driver::Bot,
        }],
        laps,
        start: crate::sim::race_control::StartRules::NONE,
    };
    let mut out = BotLaps {
        car: car.name.clone(),
        laps,
        completed: 0,
        lap_s: Vec::new(),
        best_lap_s: None,
        top_speed: 0.0,
    };
    let Ok(mut sim) = Sim::new(&setup) else {
        return out;
    };
    let frame = FrameInputs::neutral(1);
    let limit = u32::from(laps) * LAP_LIMIT_S * TICK_HZ;
    let mut lap_start = 0u32;
    while !sim.is_over() && sim.tick().0 < limit {
        let step = sim.step(&frame);
        if let Some(view) = sim.car_view(0) {
            out.top_speed = out.top_speed.max(view.speed);
        }
        for event in step.events {
            if let RaceEvent::Lap { lap, .. } = event {
                out.completed = lap;
                out.lap_s.push((step.tick.0 - lap_start) as f32 / TICK_HZ as f32);
                lap_start = step.tick.0;
            }
        }
    }
    out.best_lap_s = out.lap_s.iter().copied().reduce(f32::min);
    out
}

/// Reads, generates and validates a track file, then races `car` round it.
pub fn check_track(path: &Path, extra: Option<&Path>, car: &str, laps: u8) -> Result<TrackReport, AssetError> {
    let set = Assets::with_folder(extra)?;
    let table = set.surfaces.resolve().map_err(|error| AssetError::Invalid {
        path: "surfaces.ron".into(),
        error,
    })?;
    let (track, info) = assets::read_track(path, &assets::read_capped(path)?, &table)?;
    let car = set.car(car)?.clone();
    let triangles = track
        .objects
        .iter()
        .map(|o| match &o.shape {
            crate::sim::track::Shape::Mesh { parts, .. } => parts.iter().map(|p| p.triangles.len()).sum(),
            _ => 0,
        })
        .sum();
    Ok(TrackReport {
        name: track.name.clone(),
        point_to_point: track.point_to_point,
        length_m: info.as_ref().map(|i| i.length),
        corners: info.as_ref().map(|i| i.corners),
        tightest_radius_m: info.as_ref().map(|i| i.tightest_radius),
        highest_m: info.as_ref().map(|i| i.highest),
        point_distances_m: info.map(|i| i.point_distances).unwrap_or_default(),
        gates: track.checkpoints.len(),
        grid: track.grid.len(),
        triangles,
        scenery: track.scenery.len(),
        barriers: track.barriers.len(),
        bot: bot_laps(&set, &track, &car, laps),
    })
}

/// Reads and validates a car file, then races it round `track`.
pub fn check_car(path: &Path, extra: Option<&Path>, track: &str, laps: u8) -> Result<CarReport, AssetError> {
    let set = Assets::with_folder(extra)?;
    let table = set.surfaces.resolve().map_err(|error| AssetError::Invalid {
        path: "surfaces.ron".into(),
        error,
    })?;
    let car = assets::read_car(path, &assets::read_capped(path)?, &table)?;
    let model = CarModel::new(&car, &table).map_err(|error| AssetError::Invalid {
        path: path.into(),
        error,
    })?;
    let track = set.track(track)?.clone();
    Ok(CarReport {
        name: car.name.clone(),
        mass_kg: car.total_mass(),
        driven_wheels: model.wheels.iter().filter(|w| w.thrust).count(),
        track: track.name.clone(),
        bot: bot_laps(&set, &track, &car, laps),
    })
}
