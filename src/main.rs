//! The `lockrace` binary: parse the command line, run the app, map the result to an exit code.

use std::io::Write;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;

use lockrace::cli::{BenchCommand, Cli, Command};
use lockrace::peer::{headless, lan};
use lockrace::sim::hash::hex;
use lockrace::tools::bench;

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
    let Some(command) = cli.command.or_else(default_command) else {
        return play(lockrace::cli::PlayArgs::default());
    };
    match command {
        Command::Play(args) => play(args),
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
        Command::Host(args) => {
            if !args.headless {
                eprintln!("note: no renderer yet; running headless");
            }
            let link = match &args.shm {
                Some(run) => lan::Link::Shm {
                    run: run.clone(),
                    endpoint: lan::SHM_HOST_ENDPOINT,
                },
                None => lan::Link::Udp(std::net::SocketAddr::new(args.bind, args.port)),
            };
            check_nick(&args.nick)?;
            let code = match args.code.as_deref() {
                None => None,
                Some("") => Some(lockrace::net::secure::generate_code()),
                Some(c) => Some(check_code(c)?),
            };
            let config = lan::HostConfig {
                code,
                away: args.away.policy(),
                grace_seconds: args.grace,
                timeout_ms: args.timeout_ms,
                discovery_port: (!args.no_discovery && args.shm.is_none()).then_some(args.discovery_port),
                nick: args.nick.clone(),
                link,
                track: args.track.clone(),
                laps: args.laps,
                bots: args.bots,
                expect_players: args.expect_players,
                hash_every: args.hash_every,
                input_delay: args.input_delay,
                car: args.car.clone(),
                bot: args.bot,
                inject_desync: args.inject_desync,
                max_seconds: args.max_seconds,
                race_type: args.race_type(),
                record: args.record.clone(),
            };
            let summary = lan::run_host(&config, &mut |line| eprintln!("host: {line}"))?;
            print_summary(&summary, args.json)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Join(args) => {
            if !args.headless {
                eprintln!("note: no renderer yet; running headless");
            }
            check_nick(&args.nick)?;
            let (host, link) = match (&args.shm, args.shm_endpoint, args.host) {
                (Some(run), Some(endpoint), _) => (
                    lan::Link::shm_host(),
                    Some(lan::Link::Shm {
                        run: run.clone(),
                        endpoint,
                    }),
                ),
                (None, _, Some(host)) => (host, None),
                _ => anyhow::bail!("give the host's ADDR:PORT, or --shm RUN_ID with --shm-endpoint N"),
            };
            let config = lan::JoinConfig {
                host,
                link,
                nick: args.nick.clone(),
                car: args.car.clone(),
                spectate: args.spectate,
                bot: args.bot,
                inject_desync: args.inject_desync,
                max_seconds: args.max_seconds,
                record: args.record.clone(),
                forensics_dir: args.forensics_dir.clone(),
                code: args.code.as_deref().map(check_code).transpose()?,
                ticket: args.ticket.clone(),
                migrate: !args.no_migrate,
                timeout_ms: args.timeout_ms,
            };
            let summary = lan::run_join(&config, &mut |line| eprintln!("{}: {line}", config.nick))?;
            print_summary(&summary, args.json)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Lan(args) => {
            if !(args.timeout.is_finite() && (0.1..=60.0).contains(&args.timeout)) {
                anyhow::bail!("--timeout must be between 0.1 and 60 seconds");
            }
            let target = std::net::SocketAddr::new(args.broadcast, args.port);
            let games = lockrace::peer::discovery::scan(target, std::time::Duration::from_secs_f64(args.timeout))
                .with_context(|| format!("discovery query to {target}"))?;
            if args.json {
                println!("{}", serde_json::to_string(&games)?);
            } else if games.is_empty() {
                println!("no games found (asked {target} for {} s)", args.timeout);
            } else {
                println!(
                    "{:<22} {:<16} {:<10} {:>7}  {:<8} code",
                    "address", "host", "track", "players", "state"
                );
                for g in &games {
                    println!(
                        "{:<22} {:<16} {:<10} {:>3}/{:<3}  {:<8} {}",
                        g.addr.to_string(),
                        g.info.nick,
                        g.info.track,
                        g.info.players,
                        g.info.slots,
                        format!("{:?}", g.info.state).to_lowercase(),
                        if g.info.code_required { "yes" } else { "no" }
                    );
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Render(args) => render(args),
        Command::Demo(args) => {
            let exe = std::env::current_exe()?;
            let peers = lan::run_demo(
                &exe,
                args.peers,
                &args.track,
                args.laps,
                args.record.as_ref(),
                lan::DemoTransport::Udp,
                &mut |line| eprintln!("demo: {line}"),
            )?;
            report_processes(&peers, false)
        }
        Command::Local(args) => {
            let exe = std::env::current_exe()?;
            let peers = lan::run_demo(
                &exe,
                args.peers,
                &args.track,
                args.laps,
                None,
                lan::DemoTransport::Shm,
                &mut |line| eprintln!("local: {line}"),
            )?;
            report_processes(&peers, args.json)
        }
        Command::Replay(cmd) => {
            use lockrace::cli::ReplayCommand;
            use lockrace::record::replay;
            let read = |file: &std::path::Path| -> Result<Vec<u8>> {
                let meta = std::fs::metadata(file).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
                if meta.len() > replay::MAX_BODY as u64 + 22 {
                    anyhow::bail!("{}: {} bytes is larger than any replay", file.display(), meta.len());
                }
                std::fs::read(file).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))
            };
            match cmd {
                ReplayCommand::Info { file } => {
                    let bytes = read(&file)?;
                    let (h, hashes) = replay::info(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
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
                        h.ticks as f32 / 60.0,
                        h.hash_every
                    );
                    for (slot, (car, bot)) in h.setup.cars.iter().enumerate() {
                        println!("  slot {slot}: {car} ({})", if *bot { "bot" } else { "player" });
                    }
                    Ok(ExitCode::SUCCESS)
                }
                ReplayCommand::Verify { file, json } => {
                    let bytes = read(&file)?;
                    let assets = lockrace::assets::Assets::embedded()?;
                    let report =
                        replay::verify(&bytes, &assets).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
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
            }
        }
        Command::Synctest(args) => {
            let assets = lockrace::assets::Assets::embedded()?;
            let config = lockrace::tools::synctest::SyncTestConfig {
                track: args.track.clone(),
                cars: args.cars,
                ticks: args.ticks,
                rollback: args.rollback,
            };
            let grid = assets.track(&config.track)?.grid.len();
            if config.cars as usize > grid {
                anyhow::bail!("{} cars do not fit: the track's grid has {grid} slots", config.cars);
            }
            let report = lockrace::tools::synctest::run(&config, &assets).map_err(anyhow::Error::msg)?;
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
        Command::Bench(BenchCommand::Render {
            size,
            cars,
            frames,
            json,
        }) => bench_render(size, cars, frames, json),
        Command::Bench(BenchCommand::Transport { round_trips, json }) => {
            let rows = bench::bench_transport(round_trips)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!("transport      bytes  round trips  median us  p99 us  mean us");
                for r in rows {
                    println!(
                        "{:<13}  {:>5}  {:>11}  {:>9.2}  {:>6.2}  {:>7.2}",
                        r.transport, r.bytes, r.round_trips, r.median_us, r.p99_us, r.mean_us
                    );
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(BenchCommand::Replay { json }) => {
            let r = bench::bench_replay()?;
            if json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                println!(
                    "replay verify: {} ticks ({:.0} s of race, 8 cars, 3 laps) in {:.3} s: {:.0}x real time ({} bytes)",
                    r.ticks,
                    r.ticks as f64 / 60.0,
                    r.seconds,
                    r.times_real_time,
                    r.bytes
                );
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(BenchCommand::Tradeoff(args)) => {
            use lockrace::tools::tradeoff;
            if let Some(bad) = args.players.iter().find(|p| !(2..=16).contains(*p)) {
                anyhow::bail!("--players values must be between 2 and 16, got {bad}");
            }
            let mut config = tradeoff::TradeoffConfig {
                players: args.players.clone(),
                condition_players: args.condition_players,
                seconds: args.seconds,
                seed: args.seed,
                link_kbps: args.link_kbps,
                ..tradeoff::TradeoffConfig::default()
            };
            if args.latency.is_some() || args.jitter.is_some() || args.loss.is_some() {
                config.conditions = vec![tradeoff::Condition {
                    name: "custom".into(),
                    latency_ms: args.latency.unwrap_or(0),
                    jitter_ms: args.jitter.unwrap_or(0),
                    loss_pct: args.loss.unwrap_or(0.0),
                }];
            }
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
                let plots =
                    tradeoff::write_plots(&report, dir).map_err(|e| anyhow::anyhow!("cannot draw the plots: {e}"))?;
                eprintln!("wrote {}", tables.display());
                for p in plots {
                    eprintln!("wrote {}", p.display());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(BenchCommand::Net(args)) => {
            if let Some(bad) = args.players.iter().find(|p| !(1..=16).contains(*p)) {
                anyhow::bail!("--players values must be between 1 and 16, got {bad}");
            }
            let rows = bench::bench_net(&args.players, args.seconds, args.code.as_deref())?;
            if args.json {
                println!("{}", serde_json::to_string_pretty(&rows)?);
            } else {
                println!(
                    "players  peer up B/s  peer down B/s  host up B/s  host down B/s  peer pkt/s  host pkt/s  agree"
                );
                for r in rows {
                    println!(
                        "{:>7}  {:>11.0}  {:>13.0}  {:>11.0}  {:>13.0}  {:>10.1}  {:>10.1}  {}",
                        r.players,
                        r.peer_up_bps,
                        r.peer_down_bps,
                        r.host_up_bps,
                        r.host_down_bps,
                        r.peer_packets_per_s,
                        r.host_packets_per_s,
                        r.agree
                    );
                }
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

#[cfg(feature = "render")]
fn shot(
    track: &str,
    cars: u8,
    tick: u32,
    camera: lockrace::cli::CameraArg,
    size: (u32, u32),
) -> lockrace::render::offscreen::Shot {
    use lockrace::render::camera::CameraMode;
    lockrace::render::offscreen::Shot {
        track: track.into(),
        cars,
        tick,
        camera: match camera {
            lockrace::cli::CameraArg::Chase => CameraMode::Chase,
            lockrace::cli::CameraArg::Overview => CameraMode::Overview,
        },
        width: size.0,
        height: size.1,
    }
}

#[cfg(feature = "render")]
fn render(args: lockrace::cli::RenderArgs) -> Result<ExitCode> {
    use lockrace::render::offscreen;
    let assets = lockrace::assets::Assets::embedded()?;
    let shot = shot(&args.track, args.cars, args.tick, args.camera, args.size);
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
fn bench_render(size: (u32, u32), cars: u8, frames: u32, json: bool) -> Result<ExitCode> {
    let assets = lockrace::assets::Assets::embedded()?;
    let shot = shot("circuit", cars, 300, lockrace::cli::CameraArg::Chase, size);
    let b = lockrace::render::offscreen::bench_render(&assets, &shot, frames)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&b)?);
    } else {
        println!(
            "{}x{}, {} cars, {} frames on {}: mean {:.2} ms, p95 {:.2} ms, {:.1} fps",
            b.width, b.height, b.cars, b.frames, b.adapter, b.mean_ms, b.p95_ms, b.fps
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "render"))]
fn bench_render(_: (u32, u32), _: u8, _: u32, _: bool) -> Result<ExitCode> {
    anyhow::bail!("this build has no renderer: build with `--features render` (wgpu)")
}

#[cfg(not(feature = "render"))]
fn render(_: lockrace::cli::RenderArgs) -> Result<ExitCode> {
    anyhow::bail!("this build has no renderer: build with `--features render` (wgpu)")
}

#[cfg(feature = "render")]
fn play(args: lockrace::cli::PlayArgs) -> Result<ExitCode> {
    use lockrace::cli::ShotArg;
    use lockrace::client::window::{PlayOptions, ShotWhen};
    let options = PlayOptions {
        local_bots: args.local,
        lobby: args.lobby,
        track: args.track,
        laps: args.laps,
        autopilot: args.autopilot,
        size: args.size,
        settings_path: args.settings,
        screenshot: args.screenshot,
        screenshot_after_s: args.screenshot_after,
        screenshot_on: Some(match args.screenshot_on {
            ShotArg::Menu => ShotWhen::Menu,
            ShotArg::Lobby => ShotWhen::Lobby,
            ShotArg::Race => ShotWhen::Race,
            ShotArg::Results => ShotWhen::Results,
        }),
        exit_after_s: args.exit_after,
    };
    let report = lockrace::client::window::play(options)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(not(feature = "render"))]
fn play(_: lockrace::cli::PlayArgs) -> Result<ExitCode> {
    anyhow::bail!(
        "this build has no game window: build with `--features game` (or `render`), e.g. \
         `cargo run --release --features game`; the headless commands work without it: \
         `lockrace demo`, `lockrace sim`"
    )
}

/// What `lockrace` alone does: `None` opens the window; without a display (or built without
/// the window) it says so and runs the headless LAN demo instead.
fn default_command() -> Option<Command> {
    let display = std::env::var_os("DISPLAY").is_some() || std::env::var_os("WAYLAND_DISPLAY").is_some();
    if cfg!(feature = "render") && display {
        return None;
    }
    if cfg!(feature = "render") {
        eprintln!("lockrace: no display (DISPLAY is not set): running the headless LAN demo instead (`lockrace demo`; `lockrace play` opens the window)");
    } else {
        eprintln!("lockrace: built without the game window (`--features render`): running the headless LAN demo (`lockrace demo`)");
    }
    match Cli::try_parse_from(["lockrace", "demo"]) {
        Ok(cli) => cli.command,
        Err(_) => None,
    }
}

/// A `--nick` of 1 to 16 printable ASCII characters without spaces, or a clear error.
fn check_nick(nick: &str) -> Result<()> {
    if nick.is_empty() || nick.len() > 16 || !nick.chars().all(|c| c.is_ascii_graphic()) {
        anyhow::bail!("--nick must be 1 to 16 printable ASCII characters without spaces");
    }
    Ok(())
}

/// A join code from the command line, normalized, or a clear error.
fn check_code(code: &str) -> Result<String> {
    let normalized = lockrace::net::secure::normalize_code(code)
        .filter(|c| c.len() >= 4 && c.chars().all(|ch| ch.is_ascii_alphanumeric()))
        .with_context(|| {
            format!("join code {code:?}: use 4 to 64 letters or digits (dashes and spaces are ignored)")
        })?;
    Ok(normalized)
}

fn print_summary(summary: &lan::LanSummary, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string(summary)?);
    } else {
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
    }
    Ok(())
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

/// Prints the processes' summaries (a table, or one JSON object) and whether their final hashes
/// agree; exit code 1 when they do not.
fn report_processes(peers: &[lan::DemoPeer], json: bool) -> Result<ExitCode> {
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
        let secs = (s["final_tick"].as_f64().unwrap_or(0.0) / 60.0).max(1.0 / 60.0);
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
