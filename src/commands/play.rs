//! `lockrace play` (and `lockrace` alone where there is a display): the game window; a build
//! without the window says how to get one and which commands work without it.
//! May import: lockrace::{cli, client::window}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::PlayArgs;

#[cfg(feature = "render")]
pub fn run(args: PlayArgs) -> Result<ExitCode> {
    use lockrace::cli::ShotArg;
    use lockrace::internals::client::window::{PlayOptions, ShotWhen};
    let options = PlayOptions {
        local_bots: args.local,
        races: args.races,
        lobby: args.lobby,
        track: args.track,
        laps: args.laps,
        countdown: Some(args.countdown),
        autopilot: args.autopilot,
        size: args.size,
        settings_path: args.settings,
        assets: args.assets,
        screenshot: args.screenshot,
        screenshot_after_s: args.screenshot_after,
        screenshot_on: Some(match args.screenshot_on {
            ShotArg::Menu => ShotWhen::Menu,
            ShotArg::Lobby => ShotWhen::Lobby,
            ShotArg::Race => ShotWhen::Race,
            ShotArg::Results => ShotWhen::Results,
        }),
        exit_after_s: args.exit_after,
        telemetry: args.telemetry,
        replay: args.replay,
        time_trial: args.time_trial.then_some(args.ghost),
        look: super::render::look_choice(args.look),
    };
    let report = lockrace::internals::client::window::play(options)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "render"))]
pub fn run(_: PlayArgs) -> Result<ExitCode> {
    anyhow::bail!(
        "this build has no game window: build with `--features game` (or `render`), e.g. \
         `cargo run --release --features game`; the headless commands work without it: \
         `lockrace demo`, `lockrace sim`"
    )
}
