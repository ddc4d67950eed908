//! The `lockrace` binary: parse the command line, run the app, map the result to an exit code.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;

use lockrace::app::{bench, headless};
use lockrace::cli::{BenchCommand, Cli, Command};
use lockrace::sim::hash::hex;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("lockrace: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Sim(args) => {
            let config = args.to_config();
            let stdout = std::io::stdout();
            let mut out = stdout.lock();
            let json = args.json;
            let report = headless::run_sim(&config, |tick, hash| {
                // A closed stdout (e.g. piped into `head`) must not panic the race.
                let _ = if json {
                    writeln!(out, "{{\"tick\":{tick},\"hash\":\"{}\"}}", hex(hash))
                } else {
                    writeln!(out, "tick {tick:>6}  {:>7.1} s  hash {}", tick as f32 / 60.0, hex(hash))
                };
            })?;
            if json {
                writeln!(out, "{}", serde_json::to_string(&FinalLine::from(&report))?)?;
            } else {
                print_table(&mut out, &report)?;
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(BenchCommand::Sim(args)) => {
            let rows = bench::bench_sim(&args.cars, args.ticks)?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                if cfg!(debug_assertions) {
                    eprintln!("note: this is a debug build; measure with `cargo run --release -- bench sim`");
                }
                println!(
                    "cars  mean us/tick  median us/tick  best-1s us/tick  us/hash  us/snapshot+restore  snapshot bytes  realtime x"
                );
                for r in rows {
                    println!(
                        "{:>4}  {:>12.1}  {:>14.1}  {:>15.1}  {:>7.1}  {:>19.1}  {:>14}  {:>10.1}",
                        r.cars,
                        r.us_per_tick,
                        r.median_us,
                        r.best_window_us,
                        r.us_per_hash,
                        r.us_per_snapshot_restore,
                        r.snapshot_bytes,
                        r.realtime_factor
                    );
                }
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The final JSON line of `sim --json`.
#[derive(serde::Serialize)]
struct FinalLine<'a> {
    final_tick: u32,
    final_hash: &'a str,
    finished: bool,
    standings: Vec<FinalStanding<'a>>,
}

#[derive(serde::Serialize)]
struct FinalStanding<'a> {
    slot: u8,
    car: &'a str,
    laps: u8,
    finished: bool,
    finish_tick: Option<u32>,
}

impl<'a> From<&'a headless::SimReport> for FinalLine<'a> {
    fn from(r: &'a headless::SimReport) -> Self {
        FinalLine {
            final_tick: r.final_tick,
            final_hash: &r.final_hash,
            finished: r.finished,
            standings: r
                .standings
                .iter()
                .map(|s| FinalStanding {
                    slot: s.slot,
                    car: &s.car,
                    laps: s.laps,
                    finished: s.finished,
                    finish_tick: s.finish_tick,
                })
                .collect(),
        }
    }
}

fn print_table(out: &mut impl Write, r: &headless::SimReport) -> Result<()> {
    writeln!(out)?;
    writeln!(
        out,
        "{} — {} lap(s), {} at tick {} ({:.1} s)",
        r.track,
        r.laps,
        if r.finished { "every car finished" } else { "stopped" },
        r.final_tick,
        r.final_tick as f32 / 60.0
    )?;
    writeln!(out, "pos  slot  car      driver  laps  finish      gap")?;
    for s in &r.standings {
        let finish = s
            .finish_tick
            .map_or("-".to_string(), |t| format!("{:.2} s", t as f32 / 60.0));
        let gap = s
            .gap_ticks
            .map_or("-".to_string(), |t| format!("+{:.2} s", t as f32 / 60.0));
        writeln!(
            out,
            "{:>3}  {:>4}  {:<7}  {:<6}  {:>4}  {:<10}  {}",
            s.position,
            s.slot,
            s.car,
            if s.bot { "bot" } else { "human" },
            s.laps,
            finish,
            gap
        )?;
    }
    writeln!(out, "final hash {}  (assets {})", r.final_hash, r.assets)?;
    Ok(())
}
