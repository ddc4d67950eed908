//! `lockrace replay info`, `verify` and `hash`: a replay file's header, its re-simulation
//! checked against every recorded hash (exit 1 on a divergence), or the state hash at a tick.
//! May import: lockrace::{cli, record::replay, assets, sim::hash}, anyhow, serde_json.

use std::path::Path;
use std::process::ExitCode;

use anyhow::{anyhow, bail, Result};

use lockrace::cli::ReplayCommand;
use lockrace::internals::sim::hash::hex;
use lockrace::record::replay;

use super::seconds;

pub fn run(cmd: ReplayCommand) -> Result<ExitCode> {
    match cmd {
        ReplayCommand::Info { file } => info(&file),
        ReplayCommand::Verify { file, json } => verify(&file, json),
        ReplayCommand::Hash { file, tick, json } => hash(&file, tick, json),
    }
}

fn hash(file: &Path, tick: u32, json: bool) -> Result<ExitCode> {
    let bytes = read(file)?;
    let assets = super::assets()?;
    let sim = replay::sim_at(&bytes, &assets, tick).map_err(|e| anyhow!("{}: {e}", file.display()))?;
    let hash = hex(sim.state_hash());
    if json {
        println!("{}", serde_json::json!({ "tick": tick, "hash": hash }));
    } else {
        println!("tick {tick} hash {hash}");
    }
    Ok(ExitCode::SUCCESS)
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
    // `info` read the header, so the file has at least its 14 bytes.
    println!(
        "format {}  program {}  assets {}",
        u16::from_le_bytes([bytes[8], bytes[9]]),
        h.program,
        hex(h.assets)
    );
    if h.setup.start.countdown_ticks > 0 {
        println!(
            "start: {} ticks of countdown, jump start held {} ticks",
            h.setup.start.countdown_ticks, h.setup.start.jump_start_penalty_ticks
        );
    }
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
    let assets = super::assets()?;
    let report = replay::verify(&bytes, &assets).map_err(|e| anyhow!("{}: {e}", file.display()))?;
    if json {
        println!("{}", serde_json::to_string(&report)?);
    } else if let Some(d) = &report.divergence {
        println!(
            "replay DIVERGES at tick {}: recorded {}, re-simulated {}; first differing subsystem: {}",
            d.tick, d.expected, d.actual, d.subsystem
        );
    } else {
        let (h, k) = (report.hashes_checked, report.keyframes_checked);
        let checked = match (report.final_tick_checked, report.unchecked_ticks) {
            (true, _) => format!("{h} hashes, {k} keyframes and the last tick's hash match"),
            (false, 0) => format!("{h} hashes and {k} keyframes match"),
            (false, n) => format!(
                "{h} hashes and {k} keyframes match; the last {n} ticks are covered by no hash (a file of an older format)"
            ),
        };
        println!(
            "replay verified: {} ticks; {checked}; final hash {}",
            report.ticks, report.final_hash
        );
    }
    Ok(if report.divergence.is_none() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
