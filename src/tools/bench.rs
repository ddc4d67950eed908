//! `lockrace bench sim`: microseconds per tick and the real-time factor for bot races of
//! 1, 4, 8 and 16 cars on the reference circuit. Reads the wall clock (benchmarks only).
//! May import: sim, assets, tools::alloc_count, net::messages, transport, peer::node, record::{replay, player}, harness::local, serde, std::time.

use std::time::Instant;

use serde::Serialize;

use crate::assets::{AssetError, Assets};
use crate::sim::input::FrameInputs;
use crate::sim::time::DT;
use crate::sim::{Driver, SetupError, Sim};
use crate::tools::alloc_count;

/// The reference circuit.
pub const REFERENCE_TRACK: &str = "circuit";

/// One row of the benchmark: per-tick step times over several runs. Each run's median and
/// 95th percentile are taken over its ticks; the row quotes the median of those over the runs
/// and their range, never a best window.
#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    /// Cars in the race.
    pub cars: u8,
    /// Ticks measured per run.
    pub ticks: u32,
    /// Runs (each a fresh race, warmed up).
    pub runs: u32,
    /// Mean microseconds per tick (step only), median over the runs.
    pub us_per_tick: f64,
    /// Median microseconds per tick, median over the runs.
    pub median_us: f64,
    /// Lowest and highest run median.
    pub median_range_us: (f64, f64),
    /// 95th percentile microseconds per tick, median over the runs.
    pub p95_us: f64,
    /// Lowest and highest run p95.
    pub p95_range_us: (f64, f64),
    /// Mean microseconds to compute the deep state hash (the hash interval's).
    pub us_per_hash: f64,
    /// Allocations (and reallocations) per step, mean over the measured ticks of the runs;
    /// `None` where the counting allocator is not installed (the `lockrace` binary installs it).
    pub allocations_per_tick: Option<f64>,
    /// Mean microseconds to compute the per-tick hash ([`Sim::tick_hash`]).
    pub us_per_tick_hash: f64,
    /// The per-tick hash's cost as a share of the median tick (percent).
    pub tick_hash_percent: f64,
    /// Microseconds for a snapshot and a restore like the race (`Sim::restore_like`) together
    /// (one sample of the last run; `bench snapshot` gives medians).
    pub us_per_snapshot_restore: f64,
    /// Snapshot size (bytes).
    pub snapshot_bytes: usize,
    /// Simulated seconds per wall second (from the median mean).
    pub realtime_factor: f64,
}

/// One run of one car count.
struct RunFigures {
    /// Mean, median and p95 us per tick.
    tick_us: [f64; 3],
    hash_us: f64,
    tick_hash_us: f64,
    allocations_per_tick: f64,
    snapshot_restore_us: f64,
    snapshot_bytes: usize,
}

fn sim_run(setup: &crate::sim::RaceSetup, cars: u8, ticks: u32) -> Result<RunFigures, BenchError> {
    let mut sim = Sim::new(setup)?;
    let frame = FrameInputs::neutral(cars);
    for _ in 0..120 {
        sim.step(&frame);
    }
    let mut samples = Vec::with_capacity(ticks as usize);
    let allocations_before = alloc_count::allocations();
    for _ in 0..ticks {
        let start = Instant::now();
        sim.step(&frame);
        samples.push(start.elapsed().as_secs_f64() * 1e6);
    }
    let allocations = alloc_count::allocations() - allocations_before;
    let hashes = 50;
    let start = Instant::now();
    let mut sink = 0u64;
    for _ in 0..hashes {
        sink ^= sim.state_hash();
    }
    let us_per_hash = start.elapsed().as_secs_f64() * 1e6 / hashes as f64;
    let tick_hashes = 2000;
    let start = Instant::now();
    for _ in 0..tick_hashes {
        sink ^= std::hint::black_box(&sim).tick_hash();
    }
    let us_per_tick_hash = start.elapsed().as_secs_f64() * 1e6 / tick_hashes as f64;
    std::hint::black_box(sink);
    let start = Instant::now();
    let bytes = sim.snapshot();
    let restored = sim
        .restore_like(&bytes)
        .map_err(|e| BenchError::Snapshot(e.to_string()))?;
    let us_snap = start.elapsed().as_secs_f64() * 1e6;
    std::hint::black_box(restored.tick());
    let mean = samples.iter().sum::<f64>() / samples.len() as f64;
    samples.sort_by(f64::total_cmp);
    let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
    Ok(RunFigures {
        tick_us: [mean, at(0.5), at(0.95)],
        hash_us: us_per_hash,
        tick_hash_us: us_per_tick_hash,
        allocations_per_tick: allocations as f64 / ticks.max(1) as f64,
        snapshot_restore_us: us_snap,
        snapshot_bytes: bytes.len(),
    })
}

/// Each embedded car's engine: its peak torque (N m) and the rpm of the peak, sampled every
/// 10 rpm along the curve (the curve's control points are not its peak).
pub fn peak_torques() -> Result<Vec<(String, f32, f32)>, BenchError> {
    let assets = Assets::embedded()?;
    let mut out = Vec::new();
    for name in ["coupe", "hatch"] {
        let engine = &assets.car(name)?.engine;
        let steps = ((engine.max_rpm - engine.min_rpm) / 10.0) as u32;
        let (rpm, torque) = (0..=steps)
            .map(|i| engine.min_rpm + i as f32 * 10.0)
            .map(|rpm| (rpm, crate::sim::vehicle::drivetrain::max_torque(engine, rpm)))
            .fold((0.0, f32::MIN), |best, x| if x.1 > best.1 { x } else { best });
        out.push((name.to_string(), torque, rpm));
    }
    Ok(out)
}

/// The median of `values` (not empty) and their range.
fn median_and_range(mut values: Vec<f64>) -> (f64, (f64, f64)) {
    values.sort_by(f64::total_cmp);
    (values[values.len() / 2], (values[0], values[values.len() - 1]))
}

/// Runs the benchmark for each car count: `runs` fresh races, each a warm-up and then `ticks`
/// measured ticks.
pub fn bench_sim(car_counts: &[u8], ticks: u32, runs: u32) -> Result<Vec<BenchRow>, BenchError> {
    let assets = Assets::embedded()?;
    let names = ["coupe", "hatch"];
    let mut rows = Vec::new();
    for &cars in car_counts {
        let slots: Vec<(&str, Driver)> = (0..cars).map(|i| (names[i as usize % 2], Driver::Bot)).collect();
        let grid = assets.track(REFERENCE_TRACK)?.grid.len();
        if cars as usize > grid {
            continue;
        }
        let setup = assets.setup(REFERENCE_TRACK, &slots, 3)?;
        let mut per_run = Vec::new();
        for _ in 0..runs.max(1) {
            per_run.push(sim_run(&setup, cars, ticks)?);
        }
        let pick = |k: usize| per_run.iter().map(|r| r.tick_us[k]).collect::<Vec<f64>>();
        let (us_per_tick, _) = median_and_range(pick(0));
        let (median_us, median_range_us) = median_and_range(pick(1));
        let (p95_us, p95_range_us) = median_and_range(pick(2));
        let (us_per_hash, _) = median_and_range(per_run.iter().map(|r| r.hash_us).collect());
        let (us_per_tick_hash, _) = median_and_range(per_run.iter().map(|r| r.tick_hash_us).collect());
        let last = per_run.last().expect("at least one run");
        let counted = alloc_count::installed();
        let allocations = per_run.iter().map(|r| r.allocations_per_tick).sum::<f64>() / per_run.len() as f64;
        rows.push(BenchRow {
            cars,
            ticks,
            runs: per_run.len() as u32,
            us_per_tick,
            median_us,
            median_range_us,
            p95_us,
            p95_range_us,
            us_per_hash,
            us_per_tick_hash,
            tick_hash_percent: 100.0 * us_per_tick_hash / median_us,
            allocations_per_tick: counted.then_some(allocations),
            us_per_snapshot_restore: last.snapshot_restore_us,
            snapshot_bytes: last.snapshot_bytes,
            realtime_factor: (DT as f64 * 1e6) / us_per_tick,
        });
    }
    Ok(rows)
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// Assets.
    #[error(transparent)]
    Assets(#[from] AssetError),
    /// Setup.
    #[error("race setup: {0}")]
    Setup(SetupError),
    /// Snapshot.
    #[error("snapshot: {0}")]
    Snapshot(String),
    /// A benchmark's own consistency check failed (or its parameters make no sense).
    #[error("benchmark check failed: {0}")]
    Sanity(String),
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<SetupError> for BenchError {
    fn from(e: SetupError) -> Self {
        BenchError::Setup(e)
    }
}

/// Bytes of IPv4 and UDP headers around each datagram: what a datagram costs on the wire
/// beside its payload (Ethernet framing not counted).
pub const IPV4_UDP_HEADER: u64 = 28;

/// One row of `bench net`: payload and on-the-wire bytes (payload plus
/// [`IPV4_UDP_HEADER`] per datagram).
#[derive(Clone, Debug, Serialize)]
pub struct NetRow {
    /// Players (each a peer, the host included).
    pub players: u8,
    /// One-way latency of every link (ms).
    pub latency_ms: u32,
    /// Race seconds measured.
    pub seconds: f64,
    /// Mean over joiners: payload bytes sent per second.
    pub peer_up_bps: f64,
    /// Mean over joiners: payload bytes received per second.
    pub peer_down_bps: f64,
    /// Host: payload bytes sent per second.
    pub host_up_bps: f64,
    /// Host: payload bytes received per second.
    pub host_down_bps: f64,
    /// Mean over joiners: bytes sent per second on the wire.
    pub peer_up_wire_bps: f64,
    /// Mean over joiners: bytes received per second on the wire.
    pub peer_down_wire_bps: f64,
    /// Host: bytes sent per second on the wire.
    pub host_up_wire_bps: f64,
    /// Host: bytes received per second on the wire.
    pub host_down_wire_bps: f64,
    /// Mean over joiners: datagrams sent per second.
    pub peer_packets_per_s: f64,
    /// Host: datagrams sent per second.
    pub host_packets_per_s: f64,
    /// Whether every peer ended on the same hash without an error.
    pub agree: bool,
}

/// Lockstep traffic for bot races of each player count at each one-way link latency on the
/// in-memory transport (no loss, virtual clock, so the figures are exact and repeatable); with
/// `join_code` every datagram goes through the authenticated channels (their overhead is in the
/// figures).
pub fn bench_net(
    players: &[u8],
    latencies_ms: &[u32],
    seconds: u32,
    join_code: Option<&str>,
) -> Result<Vec<NetRow>, BenchError> {
    use crate::harness::local::{Drivers, LocalRace};
    use crate::peer::node::PeerResult;
    let assets = Assets::embedded()?;
    let mut rows = Vec::new();
    for &n in players {
        for &latency_ms in latencies_ms {
            let ticks = seconds * 60;
            let race = LocalRace {
                peers: n,
                track: REFERENCE_TRACK.into(),
                laps: 3,
                end_tick: Some(ticks),
                drivers: Drivers::Bots,
                time_limit_ms: (seconds as u64 + 60) * 1000,
                join_code: join_code.map(str::to_string),
                faults: crate::transport::memory::Faults {
                    latency_ms,
                    ..Default::default()
                },
                ..LocalRace::default()
            };
            let out = race.run(&assets);
            let live: Vec<&PeerResult> = out.peers.iter().flatten().collect();
            let Some(host) = live.first() else {
                return Err(BenchError::Sanity(format!("{n} players: no peer left")));
            };
            let agree = live.len() == n as usize
                && live
                    .iter()
                    .all(|p| p.final_hash == host.final_hash && p.final_tick == ticks && p.error.is_none());
            let secs = crate::sim::time::ticks_to_seconds(ticks);
            let joiners = &live[1..];
            let mean = |f: &dyn Fn(&PeerResult) -> u64| {
                if joiners.is_empty() {
                    0.0
                } else {
                    joiners.iter().map(|p| f(p) as f64).sum::<f64>() / joiners.len() as f64 / secs
                }
            };
            let up_wire = |p: &PeerResult| p.stats.bytes_sent + IPV4_UDP_HEADER * p.stats.packets_sent;
            let down_wire = |p: &PeerResult| p.stats.bytes_received + IPV4_UDP_HEADER * p.stats.packets_received;
            rows.push(NetRow {
                players: n,
                latency_ms,
                seconds: secs,
                peer_up_bps: mean(&|p| p.stats.bytes_sent),
                peer_down_bps: mean(&|p| p.stats.bytes_received),
                host_up_bps: host.stats.bytes_sent as f64 / secs,
                host_down_bps: host.stats.bytes_received as f64 / secs,
                peer_up_wire_bps: mean(&up_wire),
                peer_down_wire_bps: mean(&down_wire),
                host_up_wire_bps: up_wire(host) as f64 / secs,
                host_down_wire_bps: down_wire(host) as f64 / secs,
                peer_packets_per_s: mean(&|p| p.stats.packets_sent),
                host_packets_per_s: host.stats.packets_sent as f64 / secs,
                agree,
            });
        }
    }
    Ok(rows)
}

/// `bench replay`: how fast a replay verifies.
#[derive(Clone, Debug, Serialize)]
pub struct ReplayBench {
    /// Ticks of the race (8 cars, 3 laps on the reference circuit).
    pub ticks: u32,
    /// Wall seconds of the verification.
    pub seconds: f64,
    /// Race seconds verified per wall second.
    pub times_real_time: f64,
    /// Replay size in bytes.
    pub bytes: usize,
}

/// The replay of an 8-car bot race on the reference circuit over `laps` laps, cut at
/// `max_ticks`.
fn record_bot_race(assets: &Assets, laps: u8, max_ticks: u32) -> Result<Vec<u8>, BenchError> {
    use crate::record::replay::{Recorder, REPLAY_HASH_EVERY};
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..8).map(|i| (names[i % 2], Driver::Bot)).collect();
    let setup = assets.setup(REFERENCE_TRACK, &slots, laps)?;
    let desc = crate::sim::setup::SetupDesc {
        track: REFERENCE_TRACK.into(),
        laps,
        cars: setup.cars.iter().map(|c| (c.car.name.clone(), true)).collect(),
        start: crate::net::messages::StartRules::NONE,
    };
    let mut sim = Sim::new(&setup)?;
    let mut recorder = Recorder::new(assets.race_fingerprint(&desc), desc, REPLAY_HASH_EVERY);
    let frame = FrameInputs::neutral(8);
    while !sim.is_over() && sim.tick().0 < max_ticks {
        sim.step(&frame);
        recorder.record(&frame, &sim);
    }
    Ok(recorder.finish())
}

/// `bench seek`: opening a replay for watching and seeking in it.
#[derive(Clone, Debug, Serialize)]
pub struct SeekBench {
    /// Ticks of the replay (five minutes of 8 cars).
    pub ticks: u32,
    /// Its file size (bytes) and how many of them are keyframes.
    pub bytes: usize,
    /// Bytes of its keyframes (lz4-compressed snapshots, one every 10 s).
    pub keyframe_bytes: usize,
    /// Wall milliseconds to open it (its keyframes decompressed and each restored once), per run.
    pub open_ms: Vec<f64>,
    /// Seeks timed (to seeded ticks in the last minute), over all runs.
    pub seeks: usize,
    /// Median, 95th percentile and largest seek (ms).
    pub seek_median_ms: f64,
    /// 95th percentile.
    pub seek_p95_ms: f64,
    /// Largest.
    pub seek_max_ms: f64,
}

/// Records five minutes of an 8-car bot race, then per run opens a [`crate::record::player::Player`]
/// on it and seeks to 20 seeded ticks of the last minute.
pub fn bench_seek(runs: u32) -> Result<SeekBench, BenchError> {
    use crate::record::player::Player;
    let assets = Assets::embedded()?;
    let bytes = record_bot_race(&assets, 100, 5 * 60 * 60)?;
    let mut open_ms = Vec::new();
    let mut seeks = Vec::new();
    let mut ticks = 0;
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..runs.max(1) {
        let start = Instant::now();
        let player = Player::open(&bytes, &assets).map_err(|e| BenchError::Snapshot(e.to_string()))?;
        open_ms.push(start.elapsed().as_secs_f64() * 1000.0);
        ticks = player.ticks();
        let last_minute = ticks.saturating_sub(60 * 60);
        for _ in 0..20 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let tick = last_minute + (state % u64::from((ticks - last_minute).max(1))) as u32;
            let start = Instant::now();
            let sim = player.seek(tick).map_err(|e| BenchError::Snapshot(e.to_string()))?;
            seeks.push(start.elapsed().as_secs_f64() * 1000.0);
            if sim.tick().0 != tick {
                return Err(BenchError::Snapshot(format!(
                    "seek to {tick} landed on {}",
                    sim.tick().0
                )));
            }
        }
    }
    seeks.sort_by(f64::total_cmp);
    let pick = |q: f64| seeks[((seeks.len() - 1) as f64 * q).round() as usize];
    let keyframe_bytes = crate::record::replay::parse(&bytes)
        .map_err(|e| BenchError::Snapshot(e.to_string()))?
        .keyframes
        .iter()
        .map(Vec::len)
        .sum();
    Ok(SeekBench {
        bytes: bytes.len(),
        keyframe_bytes,
        ticks,
        open_ms,
        seeks: seeks.len(),
        seek_median_ms: pick(0.5),
        seek_p95_ms: pick(0.95),
        seek_max_ms: seeks[seeks.len() - 1],
    })
}

/// Records an 8-car, 3-lap bot race on the reference circuit, then times `replay::verify`.
pub fn bench_replay() -> Result<ReplayBench, BenchError> {
    use crate::record::replay::verify;
    let assets = Assets::embedded()?;
    let bytes = record_bot_race(&assets, 3, 60 * 600)?;
    let start = Instant::now();
    let report = verify(&bytes, &assets).map_err(|e| BenchError::Snapshot(e.to_string()))?;
    let seconds = start.elapsed().as_secs_f64();
    if report.divergence.is_some() {
        return Err(BenchError::Snapshot("the replay diverged".into()));
    }
    Ok(ReplayBench {
        ticks: report.ticks,
        seconds,
        times_real_time: report.ticks as f64 * DT as f64 / seconds,
        bytes: bytes.len(),
    })
}

/// Round trips of one transport (`bench transport`).
#[derive(Clone, Debug, Serialize)]
pub struct TransportRow {
    /// "udp-loopback" or "shm".
    pub transport: &'static str,
    /// Round trips measured.
    pub round_trips: u32,
    /// Bytes per datagram (a typical frames packet).
    pub bytes: usize,
    /// Median round trip (microseconds).
    pub median_us: f64,
    /// 99th percentile (microseconds).
    pub p99_us: f64,
    /// Mean (microseconds).
    pub mean_us: f64,
}

/// Busy-polling ping-pong between two threads, each owning its endpoint: the time from sending
/// a session-sized datagram to receiving its echo. Wall clock; `round_trips` after a warm-up.
pub fn bench_transport(round_trips: u32) -> Result<Vec<TransportRow>, BenchError> {
    use crate::transport::udp::UdpTransport;
    use crate::transport::Transport;
    type Open = fn(u16) -> Result<Box<dyn Transport>, String>;
    fn udp(_: u16) -> Result<Box<dyn Transport>, String> {
        UdpTransport::bind(std::net::SocketAddr::from(([127, 0, 0, 1], 0)))
            .map(|t| Box::new(t) as Box<dyn Transport>)
            .map_err(|e| e.to_string())
    }
    #[cfg_attr(not(feature = "shm"), allow(unused_mut))]
    let mut kinds: Vec<(&'static str, Open)> = vec![("udp-loopback", udp)];
    #[cfg(feature = "shm")]
    {
        fn shm(n: u16) -> Result<Box<dyn Transport>, String> {
            let run = format!("bench-{}", std::process::id());
            crate::transport::shm::ShmTransport::open(&run, n)
                .map(|t| Box::new(t) as Box<dyn Transport>)
                .map_err(|e| e.to_string())
        }
        kinds.push(("shm", shm));
    }
    const BYTES: usize = 96;
    let warmup = 1000u32;
    let mut rows = Vec::new();
    for (name, open) in kinds {
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let total = warmup + round_trips;
        let echo = std::thread::spawn(move || -> Result<(), String> {
            let mut t = open(2)?;
            addr_tx.send(t.local_addr()).map_err(|e| e.to_string())?;
            let mut buf = [0u8; crate::transport::MAX_DATAGRAM];
            let mut echoed = 0;
            let deadline = Instant::now() + std::time::Duration::from_secs(60);
            while echoed < total && Instant::now() < deadline {
                if let Some((n, from)) = t.recv_from(&mut buf).map_err(|e| e.to_string())? {
                    t.send_to(from, &buf[..n]).map_err(|e| e.to_string())?;
                    echoed += 1;
                }
            }
            Ok(())
        });
        let peer = addr_rx
            .recv_timeout(std::time::Duration::from_secs(10))
            .map_err(|_| BenchError::Sanity(format!("{name}: the echo endpoint did not open")))?;
        let mut t = open(1).map_err(BenchError::Sanity)?;
        let mut buf = [0u8; crate::transport::MAX_DATAGRAM];
        let payload = [0x5au8; BYTES];
        let mut samples = Vec::with_capacity(round_trips as usize);
        for i in 0..total {
            let start = Instant::now();
            t.send_to(peer, &payload)
                .map_err(|e| BenchError::Sanity(e.to_string()))?;
            loop {
                match t.recv_from(&mut buf).map_err(|e| BenchError::Sanity(e.to_string()))? {
                    Some((n, _)) if n == BYTES => break,
                    _ if start.elapsed() > std::time::Duration::from_secs(2) => {
                        return Err(BenchError::Sanity(format!("{name}: round trip {i} lost")));
                    }
                    _ => std::hint::spin_loop(),
                }
            }
            if i >= warmup {
                samples.push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
        echo.join()
            .map_err(|_| BenchError::Sanity(format!("{name}: echo thread panicked")))?
            .map_err(BenchError::Sanity)?;
        let mean_us = samples.iter().sum::<f64>() / samples.len().max(1) as f64;
        samples.sort_by(f64::total_cmp);
        let at = |q: f64| {
            samples
                .get(((samples.len().max(1) - 1) as f64 * q) as usize)
                .copied()
                .unwrap_or(0.0)
        };
        rows.push(TransportRow {
            transport: name,
            round_trips,
            bytes: BYTES,
            median_us: at(0.5),
            p99_us: at(0.99),
            mean_us,
        });
    }
    Ok(rows)
}
