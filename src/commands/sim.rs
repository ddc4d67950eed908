//! `lockrace sim`: a headless race in this process, its hashes as it goes, then the standings.
//! May import: lockrace::{cli, peer::headless, sim::hash}, anyhow, serde.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Result;

use lockrace::cli::SimArgs;
use lockrace::internals::peer::headless::{self, SimReport};
use lockrace::internals::sim::hash::hex;

use super::seconds;

pub fn run(args: &SimArgs) -> Result<ExitCode> {
    let mut config = args.to_config();
    config.assets_dir = super::folder().map(std::path::Path::to_path_buf);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let json = args.json;
    let report = headless::run_sim(&config, |tick, hash| {
        // A closed stdout (e.g. piped into `head`) must not panic the race.
        let _ = if json {
            writeln!(out, "{{\"tick\":{tick},\"hash\":\"{}\"}}", hex(hash))
        } else {
            writeln!(out, "tick {tick:>6}  {:>7.1} s  hash {}", seconds(tick), hex(hash))
        };
    })?;
    if json {
        writeln!(out, "{}", serde_json::to_string(&FinalLine::from(&report))?)?;
    } else {
        print_table(&mut out, &report)?;
    }
    Ok(ExitCode::SUCCESS)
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

impl<'a> From<&'a SimReport> for FinalLine<'a> {
    fn from(r: &'a SimReport) -> Self {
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

fn print_table(out: &mut impl Write, r: &SimReport) -> Result<()> {
    writeln!(out)?;
    writeln!(
        out,
        "{} — {} lap(s), {} at tick {} ({:.1} s)",
        r.track,
        r.laps,
        if r.finished { "every car finished" } else { "stopped" },
        r.final_tick,
        seconds(r.final_tick)
    )?;
    writeln!(out, "pos  slot  car      driver  laps  finish      gap")?;
    for s in &r.standings {
        let finish = s.finish_tick.map_or("-".to_string(), |t| {
            format!("{:.2} s", seconds(t.saturating_sub(r.go_tick)))
        });
        let gap = s.gap_ticks.map_or("-".to_string(), |t| format!("+{:.2} s", seconds(t)));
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
