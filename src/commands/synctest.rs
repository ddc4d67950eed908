//! `lockrace synctest`: rollback and re-simulation at every tick against a second sim (exit 1
//! on a mismatch, naming the check, tick and fields).
//! May import: lockrace::{cli, tools::synctest, assets}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::{bail, Result};

use lockrace::cli::SyncTestArgs;

pub fn run(args: &SyncTestArgs) -> Result<ExitCode> {
    let assets = super::assets()?;
    let config = args.to_config();
    let grid = assets.track(&config.track)?.grid.len();
    if config.cars as usize > grid {
        bail!("{} cars do not fit: the track's grid has {grid} slots", config.cars);
    }
    let report = lockrace::tools::synctest::run(&config, &assets)?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        match &report.mismatch {
            None => println!(
                "synctest passed: {} ticks, {} rollbacks of {} ticks, final hash {}",
                report.ticks, report.rollbacks, config.rollback, report.final_hash
            ),
            Some(m) => print!("synctest FAILED ({} check) at {}", m.check, m.report.summary()),
        }
    }
    Ok(if report.mismatch.is_none() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
