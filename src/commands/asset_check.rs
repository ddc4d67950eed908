//! `lockrace track check`, `lockrace car check` and `lockrace car model`: the report of one's
//! own file, or its error (exit 2).
//! May import: lockrace::{cli, tools::asset_check, render::model}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::{CarCommand, TrackCommand};
use lockrace::tools::asset_check::{self, BotLaps};

fn laps_line(bot: &BotLaps) -> String {
    let best = bot
        .best_lap_s
        .map_or("no lap completed".to_string(), |s| format!("best lap {s:.2} s"));
    format!(
        "bot in {}: {}/{} laps, {best}, top speed {:.0} km/h",
        bot.car,
        bot.completed,
        bot.laps,
        bot.top_speed * 3.6
    )
}

fn refuse(error: impl std::fmt::Display) -> Result<ExitCode> {
    eprintln!("lockrace: {error}");
    Ok(ExitCode::from(2))
}

pub fn track(cmd: TrackCommand) -> Result<ExitCode> {
    let TrackCommand::Check { file, car, laps, json } = cmd;
    let report = match asset_check::check_track(&file, super::folder(), &car, laps) {
        Ok(r) => r,
        Err(e) => return refuse(e),
    };
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let kind = if report.point_to_point { "stage" } else { "loop" };
        println!("{}: ok, a {kind}", report.name);
        if let Some(length) = report.length_m {
            println!(
                "  road: {length:.0} m, {} bends with kerbs, tightest {:.0} m radius, highest {:.1} m",
                report.corners.unwrap_or(0),
                report.tightest_radius_m.unwrap_or(0.0),
                report.highest_m.unwrap_or(0.0)
            );
            let points: Vec<String> = report
                .point_distances_m
                .iter()
                .enumerate()
                .map(|(i, d)| format!("{i}: {d:.0} m"))
                .collect();
            println!("  points along the road: {}", points.join(", "));
        }
        println!(
            "  {} gates, {} grid slots, {} triangles, {} scenery items, {} barrier boxes (rails and tyre walls)",
            report.gates, report.grid, report.triangles, report.scenery, report.barriers
        );
        println!("  {}", laps_line(&report.bot));
    }
    Ok(ExitCode::SUCCESS)
}

/// `car model FILE`: the model as the renderer reads it.
#[cfg(feature = "render")]
fn model(file: &std::path::Path, json: bool) -> Result<ExitCode> {
    use lockrace::internals::render::model::load;
    let model = match load::read(file) {
        Ok(m) => m,
        Err(e) => return refuse(e),
    };
    let size = model.bounds.1 - model.bounds.0;
    let parts: Vec<serde_json::Value> = model
        .parts
        .iter()
        .map(|p| serde_json::json!({"role": format!("{:?}", p.role), "triangles": p.mesh.indices.len() / 3}))
        .collect();
    if json {
        let report = serde_json::json!({
            "file": file.display().to_string(),
            "triangles": model.triangles(),
            "size_m": [size.x, size.y, size.z],
            "parts": parts,
        });
        println!("{report}");
    } else {
        println!(
            "{}: ok, {} triangles, {:.2} m wide, {:.2} m high, {:.2} m long",
            file.display(),
            model.triangles(),
            size.x,
            size.y,
            size.z
        );
        for p in &model.parts {
            println!("  {:?}: {} triangles", p.role, p.mesh.indices.len() / 3);
        }
    }
    Ok(ExitCode::SUCCESS)
}

pub fn car(cmd: CarCommand) -> Result<ExitCode> {
    let (file, track, laps, json) =
        match cmd {
            CarCommand::Check {
                file,
                track,
                laps,
                json,
            } => (file, track, laps, json),
            #[cfg(feature = "render")]
            CarCommand::Model { file, json } => return model(&file, json),
            #[cfg(not(feature = "render"))]
            CarCommand::Model { .. } => return refuse(
                "reading car models needs the `render` feature: cargo run --release --features game -- car model FILE",
            ),
        };
    let report = match asset_check::check_car(&file, super::folder(), &track, laps) {
        Ok(r) => r,
        Err(e) => return refuse(e),
    };
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "{}: ok, {:.0} kg, {} driven wheels",
            report.name, report.mass_kg, report.driven_wheels
        );
        println!("  on {}: {}", report.track, laps_line(&report.bot));
    }
    Ok(ExitCode::SUCCESS)
}
