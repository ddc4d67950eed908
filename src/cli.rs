//! Command-line definitions (clap) only: flags and their validation, turned into config structs.
//! May import: clap, app (config types).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::app::headless::SimConfig;

/// lockrace: a deterministic lockstep peer-to-peer racing engine.
#[derive(Debug, Parser)]
#[command(name = "lockrace", version, about, long_about = None)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a headless race and print hashes and standings.
    Sim(SimArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
}

/// `lockrace sim` flags.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Track name (see assets/tracks).
    #[arg(long, default_value = "circuit")]
    pub track: String,
    /// Number of cars (1 up to the track's grid size).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=64))]
    pub cars: u8,
    /// Car names, comma separated, cycled over the slots.
    #[arg(long = "car", value_delimiter = ',', default_value = "coupe,hatch")]
    pub car_names: Vec<String>,
    /// Drive every car with a bot, even those the input script names.
    #[arg(long)]
    pub bots: bool,
    /// Laps (default: the track's).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub laps: Option<u8>,
    /// Run exactly this many ticks (default: until every car finishes, at most 15 minutes).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=10_000_000))]
    pub ticks: Option<u32>,
    /// JSON Lines input script: {"tick":..,"player":..,"steer":..,"throttle":..,...}.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Print the state hash every K ticks (0: never).
    #[arg(long, default_value_t = 60)]
    pub hash_every: u32,
    /// At this tick serialize the whole state, drop the sim and restore it (repeatable).
    #[arg(long)]
    pub snapshot_at: Vec<u32>,
    /// Print JSON Lines instead of a readable progress and table.
    #[arg(long)]
    pub json: bool,
    /// Read assets from this directory instead of the embedded copy.
    #[arg(long)]
    pub assets: Option<PathBuf>,
}

/// `lockrace bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Microseconds per tick and real-time factor for 1, 4, 8 and 16 cars (build with --release).
    Sim(BenchSimArgs),
}

/// `lockrace bench sim` flags.
#[derive(Debug, Args)]
pub struct BenchSimArgs {
    /// Car counts to measure, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1,4,8,16")]
    pub cars: Vec<u8>,
    /// Ticks measured per car count.
    #[arg(long, default_value_t = 1800, value_parser = clap::value_parser!(u32).range(60..=1_000_000))]
    pub ticks: u32,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl SimArgs {
    /// The run configuration these flags describe.
    pub fn to_config(&self) -> SimConfig {
        SimConfig {
            track: self.track.clone(),
            cars: self.cars,
            car_names: self.car_names.clone(),
            all_bots: self.bots,
            laps: self.laps,
            ticks: self.ticks,
            inputs: self.inputs.clone(),
            hash_every: self.hash_every,
            snapshot_at: self.snapshot_at.clone(),
            assets_dir: self.assets.clone(),
        }
    }
}
