//! `lockrace host` and `lockrace join`: one headless lockstep peer over UDP or shared memory,
//! its progress on stderr, its summary (a line and the standings, or JSON) at the end.
//! May import: lockrace::{cli, peer::lan}, anyhow, serde_json.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::{HostArgs, JoinArgs};
use lockrace::peer::lan::{self, LanSummary};

pub fn host(args: &HostArgs) -> Result<ExitCode> {
    if !args.headless {
        eprintln!("note: `host` and `join` run headless; `lockrace play` races in a window (Host, Join)");
    }
    let mut config = args.to_config()?;
    config.assets = super::folder().map(Path::to_path_buf);
    let summary = lan::run_host(&config, &mut |line| eprintln!("host: {line}"))?;
    print_summary(&summary, args.json)?;
    Ok(ExitCode::SUCCESS)
}

pub fn join(args: &JoinArgs) -> Result<ExitCode> {
    if !args.headless {
        eprintln!("note: `host` and `join` run headless; `lockrace play` races in a window (Host, Join)");
    }
    let mut config = args.to_config()?;
    config.assets = super::folder().map(Path::to_path_buf);
    let summary = lan::run_join(&config, &mut |line| eprintln!("{}: {line}", config.nick))?;
    print_summary(&summary, args.json)?;
    Ok(ExitCode::SUCCESS)
}

fn print_summary(summary: &LanSummary, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(summary)?);
        return Ok(());
    }
    let r = &summary.result;
    println!(
        "{}: final tick {} hash {}  desyncs {} resyncs {}  sent {} B  received {} B  rejected {}",
        summary.role,
        r.final_tick,
        r.final_hash,
        r.stats.desyncs_detected,
        r.stats.resyncs,
        r.stats.bytes_sent,
        r.stats.bytes_received,
        r.stats.packets_rejected
    );
    for s in &r.standings {
        println!(
            "  {}. slot {} laps {} {}",
            s.position,
            s.slot,
            s.laps,
            if s.finished { "finished" } else { "" }
        );
    }
    Ok(())
}
