//! The headless race: builds a setup from the assets and the flags, steps the sim tick by tick
//! with bots or a scripted input file, reports hashes every K ticks, optionally round-trips the
//! state through a snapshot at chosen ticks, and returns the final standings.
//! May import: sim, assets, record::replay, peer::input_script, serde, thiserror, std::fs.

use std::path::PathBuf;

use serde::Serialize;
use thiserror::Error;

use crate::assets::{AssetError, Assets};
use crate::peer::input_script::{InputScript, ScriptError};
use crate::sim::hash::hex;
use crate::sim::input::FrameInputs;
use crate::sim::race_control::StartRules;
use crate::sim::snapshot::SnapshotError;
use crate::sim::{Driver, RaceSetup, SetupError, Sim};

/// Without `--ticks`, a race stops at the latest here even if not every car finished.
pub const DEFAULT_MAX_TICKS: u32 = 60 * 60 * 15;

/// What the `sim` command runs.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// Track name.
    pub track: String,
    /// Number of cars.
    pub cars: u8,
    /// Car names, cycled over the slots.
    pub car_names: Vec<String>,
    /// Every car driven by a bot, even if the script names it.
    pub all_bots: bool,
    /// Laps (track default when `None`).
    pub laps: Option<u8>,
    /// Exact number of ticks to run; `None` runs until every car finishes (or the cap).
    pub ticks: Option<u32>,
    /// Input script.
    pub inputs: Option<PathBuf>,
    /// Print (report) the state hash every this many ticks (0: never); a replay keeps its own
    /// interval (`record::replay::REPLAY_HASH_EVERY`).
    pub print_every: u32,
    /// Ticks at which to snapshot, drop and restore the sim.
    pub snapshot_at: Vec<u32>,
    /// A folder of one's own cars and tracks next to the embedded set (`Assets::with_folder`).
    pub assets_dir: Option<PathBuf>,
    /// Write a replay of the race here.
    pub record: Option<PathBuf>,
    /// How the race starts (none by default here; `lockrace sim` passes `--countdown`).
    pub start: StartRules,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            track: "circuit".into(),
            cars: 4,
            car_names: vec!["coupe".into(), "hatch".into()],
            all_bots: true,
            laps: None,
            ticks: None,
            inputs: None,
            print_every: 60,
            snapshot_at: Vec::new(),
            assets_dir: None,
            record: None,
            start: StartRules::NONE,
        }
    }
}

/// Why a headless run failed.
#[derive(Debug, Error)]
pub enum RunError {
    /// Assets.
    #[error(transparent)]
    Assets(#[from] AssetError),
    /// Setup.
    #[error("race setup: {0}")]
    Setup(SetupError),
    /// Input script.
    #[error(transparent)]
    Script(#[from] ScriptError),
    /// Opening the input script.
    #[error("{path}: cannot open the input script: {error}")]
    ScriptFile {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
    /// A snapshot round trip failed.
    #[error("snapshot at tick {tick}: {error}")]
    Snapshot {
        /// The tick.
        tick: u32,
        /// The error.
        error: SnapshotError,
    },
    /// Bad flag combination.
    #[error("{0}")]
    Config(String),
    /// Writing the replay.
    #[error("{path}: cannot write the replay: {error}")]
    Record {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<SetupError> for RunError {
    fn from(e: SetupError) -> Self {
        RunError::Setup(e)
    }
}

/// A final standings row.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StandingRow {
    /// Position, 1 = winner/leader.
    pub position: u8,
    /// Player slot.
    pub slot: u8,
    /// Car name.
    pub car: String,
    /// Bot or human.
    pub bot: bool,
    /// Laps completed.
    pub laps: u8,
    /// Finished.
    pub finished: bool,
    /// Finish tick.
    pub finish_tick: Option<u32>,
    /// Ticks behind the car ahead (sequential tracks).
    pub gap_ticks: Option<u32>,
}

/// The result of a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimReport {
    /// Last tick simulated.
    pub final_tick: u32,
    /// Hash at that tick, 16 hex digits.
    pub final_hash: String,
    /// Whether every car finished.
    pub finished: bool,
    /// Final standings.
    pub standings: Vec<StandingRow>,
    /// Asset fingerprint, 16 hex digits.
    pub assets: String,
    /// Track name.
    pub track: String,
    /// Laps raced.
    pub laps: u8,
    /// The tick of GO (0 without a countdown): race times count from it.
    pub go_tick: u32,
}

/// Builds the race setup the config describes, and the input script if any.
pub fn build_setup(config: &SimConfig) -> Result<(Assets, RaceSetup, Option<InputScript>), RunError> {
    let assets = Assets::with_folder(config.assets_dir.as_deref())?;
    if config.car_names.is_empty() {
        return Err(RunError::Config("at least one car name is needed".into()));
    }
    let script = match &config.inputs {
        Some(path) => {
            let file = std::fs::File::open(path).map_err(|source| RunError::ScriptFile {
                path: path.clone(),
                error: source,
            })?;
            Some(InputScript::parse(std::io::BufReader::new(file), config.cars)?)
        }
        None => None,
    };
    let humans = match (&script, config.all_bots) {
        (Some(s), false) => s.players(),
        _ => Vec::new(),
    };
    let slots: Vec<(&str, Driver)> = (0..config.cars)
        .map(|slot| {
            let name = config.car_names[slot as usize % config.car_names.len()].as_str();
            let driver = if humans.contains(&slot) {
                Driver::Human
            } else {
                Driver::Bot
            };
            (name, driver)
        })
        .collect();
    let laps = match config.laps {
        Some(l) => l,
        None => assets.track(&config.track)?.default_laps,
    };
    let mut setup = assets.setup(&config.track, &slots, laps)?;
    setup.start = config.start;
    Ok((assets, setup, script))
}

/// Runs the race; `on_hash(tick, hash)` is called every `print_every` ticks.
pub fn run_sim(config: &SimConfig, mut on_hash: impl FnMut(u32, u64)) -> Result<SimReport, RunError> {
    let (assets, setup, mut script) = build_setup(config)?;
    let mut sim = Sim::new(&setup)?;
    let limit = config.ticks.unwrap_or(DEFAULT_MAX_TICKS);
    let neutral = FrameInputs::neutral(config.cars);
    let mut recorder = config.record.as_ref().map(|_| {
        let desc = crate::sim::setup::SetupDesc {
            track: setup.track.name.clone(),
            laps: setup.laps,
            cars: setup
                .cars
                .iter()
                .map(|c| (c.car.name.clone(), c.driver == Driver::Bot))
                .collect(),
            start: setup.start,
        };
        let every = crate::record::replay::REPLAY_HASH_EVERY;
        crate::record::replay::Recorder::new(assets.race_fingerprint(&desc), desc, every)
    });
    while sim.tick().0 < limit {
        if config.ticks.is_none() && sim.is_over() {
            break;
        }
        let frame = match script.as_mut() {
            Some(s) => s.frame_at(sim.tick().0),
            None => neutral.clone(),
        };
        let tick = sim.step(&frame).tick.0;
        if let Some(r) = recorder.as_mut() {
            r.record(&frame, &sim);
        }
        if config.snapshot_at.contains(&tick) {
            let bytes = sim.snapshot();
            drop(sim);
            sim = Sim::restore(&setup, &bytes).map_err(|error| RunError::Snapshot { tick, error })?;
        }
        if config.print_every > 0 && tick % config.print_every == 0 {
            on_hash(tick, sim.state_hash());
        }
    }
    if let (Some(r), Some(path)) = (recorder, &config.record) {
        std::fs::write(path, r.finish()).map_err(|source| RunError::Record {
            path: path.clone(),
            error: source,
        })?;
    }
    Ok(report(&sim, &setup, &assets))
}

fn report(sim: &Sim, setup: &RaceSetup, assets: &Assets) -> SimReport {
    let standings = sim
        .standings()
        .into_iter()
        .map(|s| StandingRow {
            position: s.position,
            slot: s.slot,
            car: setup.cars[s.slot as usize].car.name.clone(),
            bot: setup.cars[s.slot as usize].driver == Driver::Bot,
            laps: s.laps,
            finished: s.finished,
            finish_tick: s.finish_tick,
            gap_ticks: s.gap_ticks,
        })
        .collect();
    SimReport {
        final_tick: sim.tick().0,
        final_hash: hex(sim.state_hash()),
        finished: sim.is_over(),
        standings,
        assets: hex(assets.fingerprint()),
        track: setup.track.name.clone(),
        laps: setup.laps,
        go_tick: setup.start.go_tick(),
    }
}
