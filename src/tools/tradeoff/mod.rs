//! `lockrace bench tradeoff`: the thesis's client/server model ([`crate::baseline`]) beside
//! lockstep, on the same sim, track, drivers and seeded network conditions (in-memory
//! transport, virtual clock). Traffic, latency, stalls and visual error are exact functions of
//! the seed; CPU time per tick is measured with the wall clock (benchmarks only).
//! May import: sim, net, transport, baseline, assets, peer::node, tools::bench, serde, plotters, std::time.

mod report;
mod runs;

use serde::Serialize;

pub use report::{render_markdown, render_text, write_plots};

use super::bench::{BenchError, REFERENCE_TRACK};
use crate::assets::Assets;
use crate::transport::memory::Faults;
use crate::transport::MAX_DATAGRAM;
use runs::{recorded_drivers, run_client_server, run_lockstep};

/// One network condition, the same for both models.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Condition {
    /// Short name for tables.
    pub name: String,
    /// One-way latency (ms).
    pub latency_ms: u32,
    /// Extra random delay 0..=jitter (ms).
    pub jitter_ms: u32,
    /// Loss probability in percent.
    pub loss_pct: f64,
}

impl Condition {
    /// The standard sweep: a wired LAN (RTT under 5 ms), Wi-Fi, a lossy link, the internet.
    pub fn standard() -> Vec<Condition> {
        let c = |name: &str, latency_ms, jitter_ms, loss_pct| Condition {
            name: name.into(),
            latency_ms,
            jitter_ms,
            loss_pct,
        };
        vec![
            c("lan", 1, 1, 0.0),
            c("wifi", 3, 8, 1.0),
            c("lossy", 10, 20, 5.0),
            c("internet", 30, 5, 0.5),
        ]
    }

    fn faults(&self) -> Faults {
        Faults {
            latency_ms: self.latency_ms,
            jitter_ms: self.jitter_ms,
            loss: self.loss_pct / 100.0,
            ..Faults::default()
        }
    }
}

/// What to run.
#[derive(Clone, Debug)]
pub struct TradeoffConfig {
    /// Player counts (each a station driving one car), measured on the first condition.
    pub players: Vec<u8>,
    /// Conditions, measured at [`TradeoffConfig::condition_players`] players.
    pub conditions: Vec<Condition>,
    /// Players for the condition sweep.
    pub condition_players: u8,
    /// Race seconds per run.
    pub seconds: u32,
    /// Seed of the network faults.
    pub seed: u64,
    /// Client/server: per-client downlink limit (kbit/s), None for unlimited.
    pub link_kbps: Option<u32>,
}

impl Default for TradeoffConfig {
    fn default() -> Self {
        TradeoffConfig {
            players: vec![2, 4, 8, 16],
            conditions: Condition::standard(),
            condition_players: 8,
            seconds: 30,
            seed: 7,
            link_kbps: None,
        }
    }
}

/// Summary of latency samples (ms).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Latency {
    /// Samples.
    pub samples: usize,
    /// Mean.
    pub mean_ms: f64,
    /// Median.
    pub p50_ms: f64,
    /// 95th percentile.
    pub p95_ms: f64,
    /// Largest.
    pub max_ms: f64,
}

impl Latency {
    fn of(samples: &[u32]) -> Latency {
        if samples.is_empty() {
            return Latency::default();
        }
        let mut s = samples.to_vec();
        s.sort_unstable();
        let at = |q: f64| s[((s.len() - 1) as f64 * q).round() as usize] as f64;
        Latency {
            samples: s.len(),
            mean_ms: s.iter().map(|&v| v as f64).sum::<f64>() / s.len() as f64,
            p50_ms: at(0.5),
            p95_ms: at(0.95),
            max_ms: at(1.0),
        }
    }
}

/// Figures both models report.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Common {
    /// Host (the station that serves; in lockstep also a player): payload bytes sent per second.
    pub host_up_bps: f64,
    /// Host: payload bytes received per second.
    pub host_down_bps: f64,
    /// A typical other station (mean over them): bytes sent per second.
    pub peer_up_bps: f64,
    /// A typical other station: bytes received per second.
    pub peer_down_bps: f64,
    /// Host: datagrams sent per second (each costs 28 more bytes of IPv4 + UDP headers).
    pub host_packets_per_s: f64,
    /// Typical other station: datagrams sent per second.
    pub peer_packets_per_s: f64,
    /// Input-to-screen latency of the other stations' own controls.
    pub input_latency: Latency,
    /// Host: wall microseconds per tick (simulation, encoding, decoding).
    pub host_cpu_us_per_tick: f64,
    /// Typical other station: wall microseconds per tick (lockstep: simulation and protocol;
    /// client/server: decoding and interpolation).
    pub peer_cpu_us_per_tick: f64,
    /// Mean distance (m) between where a station draws each car and where the host has it at
    /// the same instant.
    pub drawn_error_m: f64,
    /// 95th percentile of that distance over frames (m).
    pub drawn_error_p95_m: f64,
    /// Whether the run reached its end.
    pub finished: bool,
}

/// Lockstep's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LockstepFigures {
    /// Shared figures.
    #[serde(flatten)]
    pub common: Common,
    /// Mean over peers: ticks a peer's clock wanted to advance but lacked the host's frame.
    pub stall_ticks: f64,
    /// Input delay the peers settled on (ticks, mean).
    pub input_delay_ticks: f64,
    /// Peer controls that reached the host after it assembled their frame (it held the previous
    /// control instead), in percent of all peer controls.
    pub late_inputs_pct: f64,
    /// Hash comparisons made by all peers together.
    pub hashes_checked: u64,
    /// Bytes spent on hashes and resync control by host and peers together, per second.
    pub check_bps: f64,
    /// Desyncs found.
    pub desyncs: u64,
    /// Snapshots sent to repair them.
    pub resyncs: u64,
    /// Snapshot bytes sent.
    pub resync_bytes: u64,
    /// Every peer ended on the host's hash.
    pub agree: bool,
}

/// The client/server model's figures.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ClientServerFigures {
    /// Shared figures.
    #[serde(flatten)]
    pub common: Common,
    /// Mean distance (m) between the drawn pose and the host's pose at the drawn (past) time:
    /// the error interpolation itself adds under loss and jitter.
    pub interpolation_error_m: f64,
    /// Share of frames drawn frozen on the newest sample (the stream ran dry), in percent.
    pub starved_pct: f64,
    /// Pose updates the host dropped as older than 200 ms.
    pub stale_dropped: u64,
}

/// One measured cell: both models at one player count and condition.
#[derive(Clone, Debug, Serialize)]
pub struct TradeoffRow {
    /// Players.
    pub players: u8,
    /// Network condition.
    pub condition: Condition,
    /// Race seconds measured.
    pub seconds: f64,
    /// Lockstep.
    pub lockstep: LockstepFigures,
    /// Client/server.
    pub client_server: ClientServerFigures,
}

/// Cost of repairing one injected desync (lockstep).
#[derive(Clone, Debug, Serialize)]
pub struct ResyncCost {
    /// Players.
    pub players: u8,
    /// Ticks from the corruption to the hash tick that revealed it.
    pub detected_after_ticks: u32,
    /// Snapshots sent.
    pub resyncs: u64,
    /// Bytes of snapshot chunks.
    pub bytes: u64,
    /// Every peer ended on the host's hash.
    pub agree: bool,
}

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct TradeoffReport {
    /// Scaling rows (first condition), then condition rows.
    pub rows: Vec<TradeoffRow>,
    /// What one desync costs.
    pub resync: Option<ResyncCost>,
}

fn check_lockstep(f: &LockstepFigures, players: u8, ticks: u32, stats_ok: bool) -> Result<(), BenchError> {
    let mut problems = Vec::new();
    if !f.common.finished || !f.agree {
        problems.push("lockstep did not finish with equal hashes".to_string());
    }
    if players > 1 {
        let c = &f.common;
        if !(c.peer_up_bps > 0.0 && c.host_up_bps > 0.0 && c.peer_packets_per_s > 0.0) {
            problems.push("lockstep sent nothing".into());
        }
        // Every datagram holds at least its 7-byte header and at most the transport's limit.
        for (bytes, packets, who) in [
            (c.host_up_bps, c.host_packets_per_s, "host"),
            (c.peer_up_bps, c.peer_packets_per_s, "peer"),
        ] {
            if bytes < packets * 7.0 || bytes > packets * MAX_DATAGRAM as f64 {
                problems.push(format!("lockstep {who}: {bytes:.0} B/s in {packets:.1} datagrams/s"));
            }
        }
        if c.input_latency.samples == 0 {
            problems.push("lockstep measured no input latency".into());
        }
        let hashes_expected = (players as u64 - 1) * (ticks as u64 / 30) / 2;
        if stats_ok && f.hashes_checked < hashes_expected {
            problems.push(format!(
                "lockstep checked {} hashes, expected at least {hashes_expected}",
                f.hashes_checked
            ));
        }
    }
    if problems.is_empty() {
        Ok(())
    } else {
        Err(BenchError::Sanity(problems.join("; ")))
    }
}

/// Runs both models for every player count (on the first condition) and every condition (at
/// `condition_players`), plus one lockstep run with an injected desync to price a resync.
/// Every run checks its own figures (both finish, bytes agree with datagram counts).
pub fn bench_tradeoff(config: &TradeoffConfig, mut progress: impl FnMut(&str)) -> Result<TradeoffReport, BenchError> {
    let assets = Assets::embedded()?;
    let grid = assets.track(REFERENCE_TRACK)?.grid.len();
    let ticks = config.seconds * 60;
    let most = config
        .players
        .iter()
        .copied()
        .chain([config.condition_players])
        .max()
        .unwrap_or(2);
    if most as usize > grid || config.players.contains(&0) || config.condition_players < 2 {
        return Err(BenchError::Sanity(format!(
            "players must be 1..={grid} (condition sweep: 2..={grid})"
        )));
    }
    let Some(first) = config.conditions.first() else {
        return Err(BenchError::Sanity("no network condition given".into()));
    };
    // Extra ticks: client/server controls run a little past the end.
    let drivers = recorded_drivers(&assets, most, ticks + 120)?;
    let mut cells: Vec<(u8, &Condition)> = config.players.iter().map(|&p| (p, first)).collect();
    for c in &config.conditions[1..] {
        cells.push((config.condition_players, c));
    }
    if !config.players.contains(&config.condition_players) && config.conditions.len() > 1 {
        cells.push((config.condition_players, first));
    }
    let mut rows = Vec::new();
    for (players, condition) in cells {
        progress(&format!("{players} players, {}", condition.name));
        let lockstep = run_lockstep(&assets, players, condition, ticks, config.seed, &drivers, None).figures;
        check_lockstep(&lockstep, players, ticks, condition.loss_pct == 0.0)?;
        let client_server = run_client_server(&assets, players, condition, ticks, config, &drivers)?;
        rows.push(TradeoffRow {
            players,
            condition: condition.clone(),
            seconds: crate::sim::time::ticks_to_seconds(ticks),
            lockstep,
            client_server,
        });
    }
    progress("one injected desync");
    let players = config.condition_players;
    // Off the hash interval, so detection waits for the next hash tick as it usually would.
    let inject_at = (ticks / 2).max(45) / 30 * 30 + 7;
    let run = run_lockstep(
        &assets,
        players,
        first,
        ticks.max(120),
        config.seed,
        &drivers,
        Some((1, inject_at)),
    );
    let resync = Some(ResyncCost {
        players,
        detected_after_ticks: run.detected_after.unwrap_or(u32::MAX),
        resyncs: run.figures.resyncs,
        bytes: run.figures.resync_bytes,
        agree: run.figures.agree,
    });
    if run.detected_after.is_none() || !run.figures.agree || run.figures.resyncs == 0 {
        return Err(BenchError::Sanity(
            "the injected desync was not found and repaired".into(),
        ));
    }
    Ok(TradeoffReport { rows, resync })
}
