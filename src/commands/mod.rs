//! One file per subcommand: each runs what the validated configuration (`lockrace::cli`) asks
//! for and prints its text or JSON. The binary's edge: errors are `anyhow` here, typed below.
//! May import: lockrace::{cli, sim::time, assets}, anyhow, clap.

mod asset_check;
mod audio;
mod bench;
mod demo;
mod lan;
mod peer;
mod play;
mod render;
mod replay;
mod sim;
mod synctest;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::OnceLock;

use anyhow::Result;
use clap::Parser;

use lockrace::cli::{Cli, Command};

/// The command line's global `--assets DIR`, set once before any command runs.
static FOLDER: OnceLock<Option<PathBuf>> = OnceLock::new();

/// The folder of one's own cars and tracks given with `--assets`, if any.
fn folder() -> Option<&'static Path> {
    FOLDER.get().and_then(|f| f.as_deref())
}

/// The asset set every command uses: the embedded one, with `--assets DIR` beside it.
fn assets() -> Result<lockrace::assets::Assets> {
    Ok(lockrace::assets::Assets::with_folder(folder())?)
}

/// Runs one command with `--assets DIR`'s folder (if given); the exit code says how it ended
/// (1: a check failed, such as peers that disagree or a replay that diverges).
pub fn run(command: Option<Command>, assets: Option<PathBuf>) -> Result<ExitCode> {
    let _ = FOLDER.set(assets);
    let Some(command) = command.or_else(default_command) else {
        return play::run(lockrace::cli::PlayArgs {
            assets: folder().map(Path::to_path_buf),
            ..lockrace::cli::PlayArgs::default()
        });
    };
    match command {
        Command::Play(args) => play::run(lockrace::cli::PlayArgs {
            assets: folder().map(Path::to_path_buf),
            ..args
        }),
        Command::Sim(args) => sim::run(&args),
        Command::Host(args) => peer::host(&args),
        Command::Join(args) => peer::join(&args),
        Command::Lan(args) => lan::run(&args),
        Command::Render(args) => render::run(args),
        Command::RenderAudio(args) => audio::render(&args),
        Command::Demo(args) => demo::demo(&args),
        Command::Local(args) => demo::local(&args),
        Command::Replay(cmd) => replay::run(cmd),
        Command::Synctest(args) => synctest::run(&args),
        Command::Bench(cmd) => bench::run(cmd),
        Command::Track(cmd) => asset_check::track(cmd),
        Command::Car(cmd) => asset_check::car(cmd),
    }
}

/// What `lockrace` alone does: `None` opens the window; without a display (or built without
/// the window) it says so and runs the headless LAN demo instead.
fn default_command() -> Option<Command> {
    let display = std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    if cfg!(feature = "render") && display {
        return None;
    }
    if cfg!(feature = "render") {
        eprintln!("lockrace: no display (DISPLAY is not set): running the headless LAN demo instead (`lockrace demo`; `lockrace play` opens the window)");
    } else {
        eprintln!("lockrace: built without the game window (`--features render`): running the headless LAN demo (`lockrace demo`)");
    }
    match Cli::try_parse_from(["lockrace", "demo"]) {
        Ok(cli) => cli.command,
        Err(_) => None,
    }
}

/// Seconds of race time at `tick`.
fn seconds(tick: u32) -> f32 {
    tick as f32 / lockrace::sim::time::TICK_HZ as f32
}
