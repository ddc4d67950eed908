//! One file per subcommand: each runs what the validated configuration (`lockrace::cli`) asks
//! for and prints its text or JSON. The binary's edge: errors are `anyhow` here, typed below.
//! May import: lockrace::{cli, sim::time}, anyhow, clap.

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

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;

use lockrace::cli::{Cli, Command};

/// Runs one command; the exit code says how it ended (1: a check failed, such as peers that
/// disagree or a replay that diverges).
pub fn run(command: Option<Command>) -> Result<ExitCode> {
    let Some(command) = command.or_else(default_command) else {
        return play::run(lockrace::cli::PlayArgs::default());
    };
    match command {
        Command::Play(args) => play::run(args),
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
