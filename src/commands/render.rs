//! `lockrace render` (one offscreen picture into a PNG) and `lockrace bench render`; a build
//! without the `render` feature says how to get one.
//! May import: lockrace::{cli, render, assets}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::{LookArgs, RenderArgs};

#[cfg(feature = "render")]
use lockrace::internals::render::offscreen;
#[cfg(feature = "render")]
use lockrace::{cli::CameraArg, render::camera::CameraMode};

#[cfg(feature = "render")]
fn shot(track: &str, cars: u8, tick: u32, camera: CameraArg, size: (u32, u32), look: LookArgs) -> offscreen::Shot {
    offscreen::Shot {
        track: track.into(),
        cars,
        tick,
        camera: match camera {
            CameraArg::Chase => CameraMode::Chase,
            CameraArg::Overview => CameraMode::Overview,
            CameraArg::Closeup => CameraMode::CloseUp,
        },
        width: size.0,
        height: size.1,
        look: look_choice(look),
        models: None,
    }
}

/// The renderer's look from the command line's flags.
#[cfg(feature = "render")]
pub fn look_choice(args: LookArgs) -> lockrace::internals::render::look::LookChoice {
    use lockrace::cli::LookArg;
    use lockrace::internals::render::look::Look;
    lockrace::internals::render::look::LookChoice {
        look: args.look.map(|l| match l {
            LookArg::Full => Look::FULL,
            LookArg::Fast => Look::FAST,
        }),
        samples: args.msaa,
        shadows: args.shadows,
        detail: args.detail,
        render_scale: args.render_scale,
    }
}

/// The car models of `--assets DIR` over the shipped ones (`None` without a folder).
#[cfg(feature = "render")]
pub fn models() -> Result<Option<std::sync::Arc<lockrace::internals::render::model::Models>>> {
    Ok(match super::folder() {
        Some(dir) => Some(std::sync::Arc::new(lockrace::internals::render::model::load::with_dir(
            dir,
        )?)),
        None => None,
    })
}

#[cfg(feature = "render")]
pub fn run(args: RenderArgs) -> Result<ExitCode> {
    let assets = super::assets()?;
    let mut shot = shot(&args.track, args.cars, args.tick, args.camera, args.size, args.look);
    shot.models = models()?;
    let (image, scene, camera, adapter) = offscreen::render_shot(&assets, &shot)?;
    image.write_png(&args.out)?;
    eprintln!(
        "rendered {} at tick {} on {adapter} into {}",
        args.track,
        args.tick,
        args.out.display()
    );
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&offscreen::check_image(&image, &scene, &camera))?
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(feature = "render")]
pub fn bench(size: (u32, u32), cars: u8, frames: u32, json: bool, look: LookArgs) -> Result<ExitCode> {
    let assets = super::assets()?;
    let shot = shot("circuit", cars, 300, CameraArg::Chase, size, look);
    let b = offscreen::bench_render(&assets, &shot, frames)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        println!(
            "{}x{}, {} cars, {} frames on {} ({} samples a pixel, shadows {}, detail {}, scene at {} %): mean {:.2} ms, p50 {:.2} ms, p95 {:.2} ms, p99 {:.2} ms, {:.1} fps; {:.0} instances a frame, {:.0} of them culled",
            b.width,
            b.height,
            b.cars,
            b.frames,
            b.adapter,
            b.look.samples,
            if b.look.shadows { "on" } else { "off" },
            if b.look.detail { "on" } else { "off" },
            b.render_scale,
            b.mean_ms,
            b.p50_ms,
            b.p95_ms,
            b.p99_ms,
            b.fps,
            b.instances,
            b.culled
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "render"))]
fn no_renderer() -> anyhow::Error {
    anyhow::anyhow!("this build has no renderer: build with `--features render` (wgpu)")
}

#[cfg(not(feature = "render"))]
pub fn run(_: RenderArgs) -> Result<ExitCode> {
    Err(no_renderer())
}

#[cfg(not(feature = "render"))]
pub fn bench(_: (u32, u32), _: u8, _: u32, _: bool, _: LookArgs) -> Result<ExitCode> {
    Err(no_renderer())
}
