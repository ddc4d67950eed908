//! `lockrace demo` (processes over loopback UDP) and `lockrace local` (processes over shared
//! memory): a host and joiners as child processes of this binary; prints each one's summary and
//! whether their final hashes agree (exit 1 when they do not).
//! May import: lockrace::{cli, peer::lan, sim::time}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::{DemoArgs, LocalArgs};
use lockrace::peer::lan::{self, DemoPeer, DemoTransport};

pub fn demo(args: &DemoArgs) -> Result<ExitCode> {
    let peers = run(
        args.peers,
        &args.track,
        args.laps,
        args.record.as_ref(),
        DemoTransport::Udp,
    )?;
    report_processes(&peers, false)
}

pub fn local(args: &LocalArgs) -> Result<ExitCode> {
    let peers = run(args.peers, &args.track, args.laps, None, DemoTransport::Shm)?;
    report_processes(&peers, args.json)
}

/// The host and joiners as child processes of this binary, their progress on stderr.
fn run(
    peers: u8,
    track: &str,
    laps: u8,
    record: Option<&std::path::PathBuf>,
    transport: DemoTransport,
) -> Result<Vec<DemoPeer>> {
    let exe = std::env::current_exe()?;
    let label = if transport == DemoTransport::Udp {
        "demo"
    } else {
        "local"
    };
    let progress = &mut |line: &str| eprintln!("{label}: {line}");
    let files = lan::DemoFiles {
        record,
        assets: super::folder(),
    };
    Ok(lan::run_demo(&exe, peers, track, laps, files, transport, progress)?)
}

/// Prints the processes' summaries (a table, or one JSON object) and whether their final hashes
/// agree; exit code 1 when they do not.
fn report_processes(peers: &[DemoPeer], json: bool) -> Result<ExitCode> {
    let hashes: Vec<String> = peers
        .iter()
        .map(|p| p.summary["final_hash"].as_str().unwrap_or("?").to_string())
        .collect();
    let agree = !hashes.is_empty() && hashes.iter().all(|h| *h == hashes[0]);
    if json {
        let all: Vec<&serde_json::Value> = peers.iter().map(|p| &p.summary).collect();
        println!(
            "{}",
            serde_json::to_string(&serde_json::json!({ "agree": agree, "processes": all }))?
        );
        return Ok(if agree { ExitCode::SUCCESS } else { ExitCode::from(1) });
    }
    println!("peer  role  final tick  final hash        desyncs  resyncs  sent B/s  recv B/s");
    for (i, p) in peers.iter().enumerate() {
        let s = &p.summary;
        let ticks = s["final_tick"].as_f64().unwrap_or(0.0);
        let secs = (ticks / f64::from(lockrace::sim::time::TICK_HZ)).max(1.0 / f64::from(lockrace::sim::time::TICK_HZ));
        println!(
            "{i:>4}  {:<4}  {:>10}  {}  {:>7}  {:>7}  {:>8.0}  {:>8.0}",
            s["role"].as_str().unwrap_or("?"),
            s["final_tick"].as_u64().unwrap_or(0),
            s["final_hash"].as_str().unwrap_or("?"),
            s["desyncs_detected"].as_u64().unwrap_or(0),
            s["resyncs"].as_u64().unwrap_or(0),
            s["bytes_sent"].as_f64().unwrap_or(0.0) / secs,
            s["bytes_received"].as_f64().unwrap_or(0.0) / secs,
        );
    }
    if let Some(s) = peers.first().map(|p| &p.summary) {
        println!("\nstandings (host):");
        for row in s["standings"].as_array().into_iter().flatten() {
            println!(
                "  {}. slot {}  laps {}  finish tick {}",
                row["position"], row["slot"], row["laps"], row["finish_tick"]
            );
        }
    }
    if agree {
        println!("\nall {} peers agree: final hash {}", hashes.len(), hashes[0]);
        Ok(ExitCode::SUCCESS)
    } else {
        println!("\nPEERS DISAGREE on the final hash");
        Ok(ExitCode::from(1))
    }
}
