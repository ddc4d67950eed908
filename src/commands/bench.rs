//! `lockrace bench ...`: the benchmarks, each printing its figures as a table or JSON (the
//! trade-off also writes its report: tables and plots).
//! May import: lockrace::{cli, tools::{bench, bench_rollback, bench_snapshot, tradeoff}, sim::time, record::player}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::{Context, Result};

use lockrace::cli::{BenchCommand, BenchNetArgs, BenchSimArgs, BenchTradeoffArgs};
use lockrace::tools::{bench, bench_rollback, bench_snapshot, tradeoff};

pub fn run(cmd: BenchCommand) -> Result<ExitCode> {
    match cmd {
        BenchCommand::Render {
            size,
            cars,
            frames,
            json,
            look,
        } => super::render::bench(size, cars, frames, json, look),
        BenchCommand::Audio { seconds, runs, json } => super::audio::bench(seconds, runs, json),
        BenchCommand::Transport { round_trips, json } => transport(round_trips, json),
        BenchCommand::Replay { json } => replay(json),
        BenchCommand::Seek { runs, json } => seek(runs, json),
        BenchCommand::Rollback {
            cars,
            resteps,
            runs,
            samples,
            json,
        } => rollback(&cars, resteps, runs, samples, json),
        BenchCommand::Snapshot {
            cars,
            ticks,
            samples,
            json,
        } => snapshot(&cars, ticks, samples, json),
        BenchCommand::Tradeoff(args) => tradeoff(&args),
        BenchCommand::Net(args) => net(&args),
        BenchCommand::Sim(args) => sim(&args),
    }
}

fn transport(round_trips: u32, json: bool) -> Result<ExitCode> {
    let rows = bench::bench_transport(round_trips)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("transport      bytes  round trips  median us  p99 us  mean us");
    for r in rows {
        println!(
            "{:<13}  {:>5}  {:>11}  {:>9.2}  {:>6.2}  {:>7.2}",
            r.transport, r.bytes, r.round_trips, r.median_us, r.p99_us, r.mean_us
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn replay(json: bool) -> Result<ExitCode> {
    let r = bench::bench_replay()?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        println!(
            "replay verify: {} ticks ({:.0} s of race, 8 cars, 3 laps) in {:.3} s: {:.0}x real time ({} bytes)",
            r.ticks,
            r.ticks as f64 / f64::from(lockrace::sim::time::TICK_HZ),
            r.seconds,
            r.times_real_time,
            r.bytes
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn snapshot(cars: &[u8], ticks: u32, samples: u32, json: bool) -> Result<ExitCode> {
    let rows = bench_snapshot::bench_snapshot(cars, ticks, samples)?;
    if json {
        println!("{}", serde_json::to_string(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "us: median / p95 over {} samples each",
        rows.first().map_or(0, |r| r.samples)
    );
    println!(
        "{:>4} {:>6} {:>8} {:>8} {:>13} {:>13} {:>13} {:>13} {:>13} {:>16}",
        "cars",
        "tick",
        "raw B",
        "lz4 B",
        "save",
        "compress",
        "decompress",
        "restore",
        "restore_like",
        "save+restore_like"
    );
    let cell = |s: bench_snapshot::Spread| format!("{:.0} / {:.0}", s.median_us, s.p95_us);
    for r in &rows {
        println!(
            "{:>4} {:>6} {:>8} {:>8} {:>13} {:>13} {:>13} {:>13} {:>13} {:>16.0}",
            r.cars,
            r.tick,
            r.raw_bytes,
            r.lz4_bytes,
            cell(r.save),
            cell(r.compress),
            cell(r.decompress),
            cell(r.restore),
            cell(r.restore_like),
            r.save.median_us + r.restore_like.median_us
        );
    }
    for r in &rows {
        let parts: Vec<String> = r
            .parts
            .iter()
            .map(|(name, raw, lz4)| match lz4 {
                0 => format!("{name} {raw}"),
                _ => format!("{name} {raw} ({lz4} lz4 alone)"),
            })
            .collect();
        println!("{} cars, bytes by part: {}", r.cars, parts.join(", "));
    }
    Ok(ExitCode::SUCCESS)
}

fn seek(runs: u32, json: bool) -> Result<ExitCode> {
    let r = bench::bench_seek(runs)?;
    if json {
        println!("{}", serde_json::to_string(&r)?);
    } else {
        let opens: Vec<String> = r.open_ms.iter().map(|ms| format!("{ms:.0}")).collect();
        println!(
            "replay seek: {} ticks ({:.0} s of race, 8 cars), {} bytes of which {} keyframes (every {} ticks); open {} ms per run",
            r.ticks,
            r.ticks as f64 / f64::from(lockrace::sim::time::TICK_HZ),
            r.bytes,
            r.keyframe_bytes,
            lockrace::internals::record::player::KEYFRAME_TICKS,
            opens.join(", ")
        );
        println!(
            "{} seeks into the last minute: median {:.1} ms, p95 {:.1} ms, max {:.1} ms",
            r.seeks, r.seek_median_ms, r.seek_p95_ms, r.seek_max_ms
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn tradeoff(args: &BenchTradeoffArgs) -> Result<ExitCode> {
    let config = args.to_config()?;
    let report = tradeoff::bench_tradeoff(&config, |what| eprintln!("measuring {what} ..."))?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", tradeoff::render_text(&report));
    }
    if let Some(dir) = &args.report {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let command: Vec<String> = std::env::args().skip(1).collect();
        let md = tradeoff::render_markdown(&report, &format!("lockrace {}", command.join(" ")));
        let tables = dir.join("tradeoff-tables.md");
        std::fs::write(&tables, md).with_context(|| format!("cannot write {}", tables.display()))?;
        let plots = tradeoff::write_plots(&report, dir).map_err(|e| anyhow::anyhow!("cannot draw the plots: {e}"))?;
        eprintln!("wrote {}", tables.display());
        for p in plots {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn net(args: &BenchNetArgs) -> Result<ExitCode> {
    let rows = bench::bench_net(args.players()?, &args.latency_ms, args.seconds, args.code.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        println!(
            "B/s: payload / on the wire (payload + {} bytes of IPv4+UDP header per datagram)",
            bench::IPV4_UDP_HEADER
        );
        println!("players  latency ms    peer up B/s  peer down B/s    host up B/s  host down B/s  peer pkt/s  host pkt/s  agree");
        for r in &rows {
            println!(
                "{:>7}  {:>10}  {:>6.0}/{:<6.0}  {:>6.0}/{:<7.0}  {:>6.0}/{:<6.0}  {:>6.0}/{:<7.0}  {:>10.1}  {:>10.1}  {}",
                r.players,
                r.latency_ms,
                r.peer_up_bps,
                r.peer_up_wire_bps,
                r.peer_down_bps,
                r.peer_down_wire_bps,
                r.host_up_bps,
                r.host_up_wire_bps,
                r.host_down_bps,
                r.host_down_wire_bps,
                r.peer_packets_per_s,
                r.host_packets_per_s,
                r.agree
            );
        }
    }
    // Figures from a race whose peers disagree measure a broken session: no figures at all.
    if let Some(r) = rows.iter().find(|r| !r.agree) {
        anyhow::bail!(
            "the peers of the {}-player race at {} ms disagreed (different hashes, an error or an unfinished peer): these figures are void",
            r.players,
            r.latency_ms
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn rollback(cars: &[u8], resteps: u32, runs: u32, samples: u32, json: bool) -> Result<ExitCode> {
    let rows = bench_rollback::bench_rollback(cars, resteps, runs, samples)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    if cfg!(debug_assertions) {
        eprintln!("note: this is a debug build; measure with `cargo run --release -- bench rollback`");
    }
    println!(
        "one rollback: the confirmed sim forked and re-stepped; medians over the runs of each run's median and p95"
    );
    println!("cars  runs  resteps  fork us (p95)    rollback us (p95)   rollback median range   step us");
    for r in rows {
        println!(
            "{:>4}  {:>4}  {:>7}  {:>7.1} ({:>6.1})  {:>8.1} ({:>7.1})   {:>8.1}-{:<8.1}     {:>7.1}",
            r.cars,
            r.runs,
            r.resteps,
            r.fork_us.0,
            r.fork_us.1,
            r.rollback_us.0,
            r.rollback_us.1,
            r.rollback_median_range_us.0,
            r.rollback_median_range_us.1,
            r.step_us
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn sim(args: &BenchSimArgs) -> Result<ExitCode> {
    let rows = bench::bench_sim(&args.cars, args.ticks, args.runs)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
        return Ok(ExitCode::SUCCESS);
    }
    if cfg!(debug_assertions) {
        eprintln!("note: this is a debug build; measure with `cargo run --release -- bench sim`");
    }
    for (car, torque, rpm) in bench::peak_torques()? {
        println!("{car}: peak torque {torque:.0} N m at {rpm:.0} rpm");
    }
    println!("us per tick (step only): medians over the runs, their range in brackets");
    println!(
        "cars  runs  mean us/tick  median us/tick (range)  p95 us/tick (range)  us/deep hash  us/tick hash (% of tick)  allocs/tick  us/snapshot+restore  snapshot bytes  realtime x"
    );
    for r in rows {
        println!(
            "{:>4}  {:>4}  {:>12.1}  {:>6.1} ({:>5.1}-{:<5.1})     {:>6.1} ({:>5.1}-{:<5.1})  {:>12.1}  {:>10.2} ({:>5.2} %)     {:>11}  {:>19.1}  {:>14}  {:>10.1}",
            r.cars,
            r.runs,
            r.us_per_tick,
            r.median_us,
            r.median_range_us.0,
            r.median_range_us.1,
            r.p95_us,
            r.p95_range_us.0,
            r.p95_range_us.1,
            r.us_per_hash,
            r.us_per_tick_hash,
            r.tick_hash_percent,
            r.allocations_per_tick.map_or("-".to_string(), |a| format!("{a:.1}")),
            r.us_per_snapshot_restore,
            r.snapshot_bytes,
            r.realtime_factor
        );
    }
    Ok(ExitCode::SUCCESS)
}
