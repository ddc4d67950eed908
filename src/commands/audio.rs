//! `lockrace render-audio` (a bot race's sound into a WAV) and `lockrace bench audio`; a build
//! without the `audio` feature says how to get one.
//! May import: lockrace::{cli, audio, tools::bench_audio, assets}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::RenderAudioArgs;

#[cfg(feature = "audio")]
pub fn render(args: &RenderAudioArgs) -> Result<ExitCode> {
    use lockrace::internals::audio::offline::{bot_race, bots_only, render_to_wav, OfflineOptions, RaceViews};
    let assets = super::assets()?;
    let sim = bot_race(&assets, &args.track, args.cars)?;
    let surfaces = sim.setup().surfaces.surfaces.clone();
    let options = OfflineOptions {
        seconds: args.seconds,
        follow: args.follow,
        volumes: lockrace::audio::Volumes::default(),
    };
    let views = RaceViews::new(sim, bots_only, args.from_tick);
    let windows = render_to_wav(views, &surfaces, &options, &args.out)?;
    eprintln!(
        "rendered {:.1} s of {} ({} cars, following car {}) from tick {} into {}",
        args.seconds,
        args.track,
        args.cars,
        args.follow,
        args.from_tick,
        args.out.display()
    );
    if args.json {
        println!(
            "{}",
            serde_json::json!({ "sample_rate": lockrace::audio::SAMPLE_RATE, "windows": windows })
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "audio")]
pub fn bench(seconds: u32, runs: u32, json: bool) -> Result<ExitCode> {
    let rows = lockrace::tools::bench_audio::bench_audio(seconds, runs)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("cars  ms of mixing per s of sound (median, p95)  block of a tick (us, median, p95)  one core (%)");
    for r in &rows {
        println!(
            "{:>4}  {:>10.2} {:>10.2}                       {:>9.0} {:>9.0}                  {:>6.2}",
            r.cars, r.ms_per_s_median, r.ms_per_s_p95, r.block_us.median_us, r.block_us.p95_us, r.core_share_pct
        );
    }
    println!("({} runs of {} s each; 48 kHz stereo)", rows[0].runs, rows[0].seconds);
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "audio"))]
fn no_audio() -> anyhow::Error {
    anyhow::anyhow!("this build has no sound: build with `--features audio` (on Linux it needs libasound2-dev)")
}

#[cfg(not(feature = "audio"))]
pub fn render(_: &RenderAudioArgs) -> Result<ExitCode> {
    Err(no_audio())
}

#[cfg(not(feature = "audio"))]
pub fn bench(_: u32, _: u32, _: bool) -> Result<ExitCode> {
    Err(no_audio())
}
