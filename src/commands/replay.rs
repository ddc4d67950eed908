//! `lockrace replay info` and `lockrace replay verify`: a replay file's header, or its
//! re-simulation checked against every recorded hash (exit 1 on a divergence).
//! May import: lockrace::{cli, record::replay, assets, sim::hash}, anyhow, serde_json.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{anyhow, bail, Result};

use lockrace::cli::ReplayCommand;
use lockrace::record::replay;
use lockrace::sim::hash::hex;

use super::seconds;

pub fn run(cmd: ReplayCommand) -> Result<ExitCode> {
    match cmd {
        ReplayCommand::Info { file } => info(&file),
        ReplayCommand::Verify { file, json } => verify(&file, json),
    }
}

/// The file's bytes, refused before reading when it is larger than any replay can be.
fn read(file: &Path) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(file).map_err(|e| anyhow!("{}: {e}", file.display()))?;
    if meta.len() > replay::MAX_BODY as u64 + 22 {
        bail!("{}: {} bytes is larger than any replay", file.display(), meta.len());
    }
    std::fs::read(file).map_err(|e| anyhow!("{}: {e}", file.display()))
}

fn info(file: &Path) -> Result<ExitCode> {
    let bytes = read(file)?;
    let (h, hashes) = replay::info(&bytes).map_err(|e| anyhow!("{}: {e}", file.display()))?;
    println!(
        "format {}  program {}  assets {}",
        replay::FORMAT_VERSION,
        h.program,
        hex(h.assets)
    );
    println!(
        "track {}  laps {}  ticks {} ({:.1} s)  hash every {}  hashes {hashes}",
        h.setup.track,
        h.setup.laps,
        h.ticks,
        seconds(h.ticks),
        h.hash_every
    );
    for (slot, (car, bot)) in h.setup.cars.iter().enumerate() {
        println!("  slot {slot}: {car} ({})", if *bot { "bot" } else { "player" });
    }
    Ok(ExitCode::SUCCESS)
}

fn verify(file: &Path, json: bool) -> Result<ExitCode> {
    let bytes = read(file)?;
    let assets = lockrace::assets::Assets::embedded()?;
    let report = replay::verify(&bytes, &assets).map_err(|e| anyhow!("{}: {e}", file.display()))?;
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else if let Some(d) = &report.divergence {
        println!(
            "replay DIVERGES at tick {}: recorded {}, re-simulated {}; first differing subsystem: {}",
            d.tick, d.expected, d.actual, d.subsystem
        );
    } else {
        println!(
            "replay verified: {} ticks, {} hashes match, final hash {}",
            report.ticks, report.hashes_checked, report.final_hash
        );
    }
    Ok(if report.divergence.is_none() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
