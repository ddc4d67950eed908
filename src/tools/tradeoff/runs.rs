//! The two measured runs: a lockstep race of `Node`s and a client/server race of the baseline's
//! host and clients, on one in-memory network each, with the same recorded drivers; and the
//! probes that measure them (wall-clock CPU time, drawn-versus-true positions).
//! May import: sim, net, transport, baseline, assets, peer::node, harness::local, tools::bench, std::time.

use std::collections::VecDeque;
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;

use super::{ClientServerFigures, Common, Condition, Latency, LockstepFigures, TradeoffConfig};
use crate::assets::Assets;
use crate::baseline::client::CsClient;
use crate::baseline::host::CsHost;
use crate::baseline::tick_ms;
use crate::baseline::wire::{CAR_LEN, CONTROL_LEN, PROP_LEN};
use crate::harness::local::memory_nodes;
use crate::net::session::{SessionConfig, SessionStats};
use crate::peer::node::InputSource;
use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::race_control::StartRules;
use crate::sim::setup::SetupDesc;
use crate::sim::{Driver, Sim};
use crate::tools::bench::{BenchError, REFERENCE_TRACK};
use crate::transport::memory::MemoryNet;
use crate::transport::Transport;

/// Drivers recorded once: the sim's bot drives every player's car and its controls are kept,
/// so both models replay the same hands on the wheel.
pub(super) fn recorded_drivers(
    assets: &Assets,
    players: u8,
    ticks: u32,
) -> Result<Arc<Vec<Vec<PlayerInput>>>, BenchError> {
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..players).map(|i| (names[i as usize % 2], Driver::Human)).collect();
    let setup = assets.setup(REFERENCE_TRACK, &slots, 3)?;
    let mut sim = Sim::new(&setup)?;
    let mut bots = vec![crate::sim::bot::BotState::default(); players as usize];
    let mut out = Vec::with_capacity(ticks as usize);
    for _ in 0..ticks {
        let inputs: Vec<PlayerInput> = (0..players).map(|s| sim.drive_bot(s, &mut bots[s as usize])).collect();
        let frame = FrameInputs { inputs, retire: 0 };
        sim.step(&frame);
        out.push(frame.inputs);
    }
    Ok(Arc::new(out))
}

fn setup_desc(players: u8) -> SetupDesc {
    let names = ["coupe", "hatch"];
    SetupDesc {
        track: REFERENCE_TRACK.into(),
        laps: 3,
        cars: (0..players)
            .map(|i| (names[i as usize % 2].to_string(), false))
            .collect(),
        start: StartRules::NONE,
    }
}

fn mean_distance(a: impl Iterator<Item = Vec3>, b: impl Iterator<Item = Vec3>) -> f64 {
    let (sum, n) = a
        .zip(b)
        .fold((0.0, 0u32), |(s, n), (p, q)| (s + p.distance(q) as f64, n + 1));
    if n == 0 {
        0.0
    } else {
        sum / n as f64
    }
}

fn percentile(values: &mut [f64], q: f64) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}

pub(super) struct LockstepRun {
    pub(super) figures: LockstepFigures,
    pub(super) detected_after: Option<u32>,
}

pub(super) fn run_lockstep(
    assets: &Assets,
    players: u8,
    condition: &Condition,
    ticks: u32,
    seed: u64,
    drivers: &Arc<Vec<Vec<PlayerInput>>>,
    desync: Option<(u8, u32)>,
) -> LockstepRun {
    let net = MemoryNet::new(seed, condition.faults());
    let config = SessionConfig {
        assets: assets.fingerprint(),
        session_id: (seed as u32) | 1,
        ..SessionConfig::default()
    };
    let source = InputSource::Recorded(drivers.clone());
    let inject = |i: u8| desync.filter(|(p, _)| *p == i).map(|(_, t)| t);
    let mut nodes: Vec<_> = memory_nodes(&net, &config, setup_desc(players), players, |_| source.clone())
        .into_iter()
        .zip(0u8..)
        .map(|(node, i)| {
            node.with_end_tick(Some(ticks))
                .with_latency_probe(i > 0)
                .with_injected_desync(inject(i))
        })
        .collect();
    let mut cpu = vec![0.0f64; nodes.len()];
    let mut start: Option<(u64, Vec<SessionStats>)> = None;
    let mut errors = Vec::new();
    let mut frame = 0u32;
    let limit = 60_000 + tick_ms(ticks) * 4;
    let mut now = 0u64;
    while now < limit {
        net.set_time(now);
        for (i, node) in nodes.iter_mut().enumerate() {
            let t = Instant::now();
            node.pump(now, assets);
            if start.is_some() {
                cpu[i] += t.elapsed().as_secs_f64();
            }
        }
        match start {
            None => {
                if nodes[0].session.connected_peers() + 1 == players as usize && nodes[0].session.all_ready() {
                    if let Some(mut host) = nodes[0].session.as_host() {
                        host.start(now);
                    }
                    start = Some((now, nodes.iter().map(|n| n.session.stats().clone()).collect()));
                }
            }
            Some((t0, _)) => {
                // Display frames at 60 Hz: every peer draws its own sim's current state.
                if now >= t0 + tick_ms(frame) {
                    frame += 1;
                    if let Some(host) = nodes[0].sim.as_ref().filter(|_| !nodes[0].done()) {
                        for node in &nodes[1..] {
                            let Some(sim) = node.sim.as_ref() else { continue };
                            let n = host.setup().cars.len() as u8;
                            errors.push(mean_distance(
                                (0..n).filter_map(|c| sim.car_view(c)).map(|v| v.position),
                                (0..n).filter_map(|c| host.car_view(c)).map(|v| v.position),
                            ));
                        }
                    }
                }
                if nodes.iter().all(|n| n.done() || n.error.is_some()) {
                    break;
                }
            }
        }
        now += 1;
    }
    let secs = crate::sim::time::ticks_to_seconds(ticks);
    let t0 = start.as_ref().map_or(0, |(t, _)| *t);
    let before = start.map(|(_, s)| s).unwrap_or_default();
    let delta = |i: usize, f: &dyn Fn(&SessionStats) -> u64| {
        let b = before.get(i).map_or(0, f);
        f(nodes[i].session.stats()).saturating_sub(b) as f64
    };
    let joiners = (1..nodes.len()).collect::<Vec<_>>();
    let mean_joiners = |f: &dyn Fn(usize) -> f64| {
        if joiners.is_empty() {
            0.0
        } else {
            joiners.iter().map(|&i| f(i)).sum::<f64>() / joiners.len() as f64
        }
    };
    // Input-to-screen: from sampling a control to the first display frame (the 60 Hz clock
    // above, as for client/server) at or after the sim step that applied it; stamping the step
    // itself would favour lockstep by up to a frame (16.7 ms).
    let shown_at = |applied: u64| {
        let mut k = (applied.saturating_sub(t0) * u64::from(crate::sim::time::TICK_HZ) / 1000) as u32;
        while t0 + tick_ms(k) < applied {
            k += 1;
        }
        t0 + tick_ms(k)
    };
    let latencies: Vec<u32> = nodes[1..]
        .iter()
        .flat_map(|n| n.input_latency_stamps().iter())
        .map(|&(at, applied)| shown_at(applied).saturating_sub(at) as u32)
        .collect();
    let host_hash = nodes[0].result().final_hash;
    let agree = nodes
        .iter()
        .all(|n| n.error.is_none() && n.result().final_hash == host_hash && n.done());
    let stats: Vec<&SessionStats> = nodes.iter().map(|n| n.session.stats()).collect();
    let detected_after = desync.and_then(|(p, t)| stats[p as usize].last_desync_tick.map(|d| d.saturating_sub(t)));
    let drawn_error_m = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
    let figures = LockstepFigures {
        common: Common {
            host_up_bps: delta(0, &|s| s.bytes_sent) / secs,
            host_down_bps: delta(0, &|s| s.bytes_received) / secs,
            peer_up_bps: mean_joiners(&|i| delta(i, &|s| s.bytes_sent)) / secs,
            peer_down_bps: mean_joiners(&|i| delta(i, &|s| s.bytes_received)) / secs,
            host_packets_per_s: delta(0, &|s| s.packets_sent) / secs,
            peer_packets_per_s: mean_joiners(&|i| delta(i, &|s| s.packets_sent)) / secs,
            input_latency: Latency::of(&latencies),
            host_cpu_us_per_tick: cpu[0] * 1e6 / ticks as f64,
            peer_cpu_us_per_tick: mean_joiners(&|i| cpu[i]) * 1e6 / ticks as f64,
            drawn_error_m,
            drawn_error_p95_m: percentile(&mut errors, 0.95),
            finished: nodes.iter().all(|n| n.done()),
        },
        stall_ticks: mean_joiners(&|i| stats[i].stall_ticks as f64),
        input_delay_ticks: mean_joiners(&|i| stats[i].input_delay_ticks as f64),
        late_inputs_pct: 100.0 * delta(0, &|s| s.inputs_late as u64) / ((players as f64 - 1.0) * ticks as f64).max(1.0),
        hashes_checked: stats.iter().map(|s| s.hashes_checked as u64).sum(),
        check_bps: (0..nodes.len()).map(|i| delta(i, &|s| s.check_bytes)).sum::<f64>() / secs,
        desyncs: stats.iter().map(|s| s.desyncs_detected as u64).sum(),
        resyncs: stats[0].resyncs as u64,
        resync_bytes: stats[0].resync_bytes,
        agree,
    };
    LockstepRun {
        figures,
        detected_after,
    }
}

/// The host's true car positions per tick, for the error at a past drawn time.
struct History {
    ticks: VecDeque<(u32, Vec<Vec3>)>,
}

impl History {
    fn at(&self, host_ms: f64) -> Option<Vec<Vec3>> {
        let tick = host_ms * f64::from(crate::sim::time::TICK_HZ) / 1000.0;
        let after = self.ticks.partition_point(|(t, _)| (*t as f64) < tick);
        let (a, b) = (self.ticks.get(after.checked_sub(1)?)?, self.ticks.get(after)?);
        let w = ((tick - a.0 as f64) / (b.0 - a.0) as f64) as f32;
        Some(a.1.iter().zip(&b.1).map(|(p, q)| p.lerp(*q, w)).collect())
    }
}

fn positions(sim: &Sim) -> Vec<Vec3> {
    let n = sim.setup().cars.len() as u8;
    (0..n).filter_map(|c| sim.car_view(c)).map(|v| v.position).collect()
}

pub(super) fn run_client_server(
    assets: &Assets,
    players: u8,
    condition: &Condition,
    ticks: u32,
    config: &TradeoffConfig,
    drivers: &Arc<Vec<Vec<PlayerInput>>>,
) -> Result<ClientServerFigures, BenchError> {
    let net = MemoryNet::new(config.seed, condition.faults());
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..players).map(|i| (names[i as usize % 2], Driver::Human)).collect();
    let setup = assets.setup(REFERENCE_TRACK, &slots, 3)?;
    let host_endpoint = net.endpoint(1);
    let host_addr = host_endpoint.local_addr();
    let endpoints: Vec<_> = (1..players).map(|i| net.endpoint(i + 1)).collect();
    let pairs: Vec<_> = endpoints
        .iter()
        .zip(1..players)
        .map(|(e, s)| (e.local_addr(), s))
        .collect();
    let mut host = CsHost::new(host_endpoint, &setup, 0, &pairs)?
        .with_end_tick(Some(ticks))
        .with_link_kbps(config.link_kbps);
    let mut clients: Vec<_> = endpoints
        .into_iter()
        .zip(1..players)
        .map(|(e, s)| CsClient::new(e, host_addr, s))
        .collect();
    let control = |slot: u8, seq: u32| {
        drivers
            .get(seq as usize)
            .and_then(|t| t.get(slot as usize))
            .copied()
            .unwrap_or_default()
    };
    let mut history = History {
        ticks: VecDeque::from([(0, positions(&host.sim))]),
    };
    let (mut cpu_host, mut cpu_clients) = (0.0f64, 0.0f64);
    let (mut drawn_errors, mut interp_errors) = (Vec::new(), Vec::new());
    let (mut frames, mut starved) = (0u64, 0u64);
    let mut frame = 0u32;
    // Run on past the end so the last controls reach the screen.
    let end_ms = tick_ms(ticks) + 500;
    for now in 0..=end_ms {
        net.set_time(now);
        let t = Instant::now();
        host.set_local_input(control(0, host.sim.tick().0));
        host.pump(now);
        cpu_host += t.elapsed().as_secs_f64();
        if history.ticks.back().is_some_and(|(t, _)| *t != host.sim.tick().0) {
            history.ticks.push_back((host.sim.tick().0, positions(&host.sim)));
            if history.ticks.len() > 120 {
                history.ticks.pop_front();
            }
        }
        let draw = now >= tick_ms(frame);
        if draw {
            frame += 1;
        }
        let truth = history.ticks.back().map(|(_, p)| p.clone()).unwrap_or_default();
        for c in &mut clients {
            let t = Instant::now();
            let own = c.slot();
            c.pump(now, |seq| control(own, seq));
            let drawn = if draw { c.draw(now) } else { None };
            cpu_clients += t.elapsed().as_secs_f64();
            let Some(drawn) = drawn.filter(|_| !host.done()) else {
                continue;
            };
            frames += 1;
            starved += drawn.starved as u64;
            drawn_errors.push(mean_distance(drawn.cars.iter().map(|c| c.0), truth.iter().copied()));
            if let Some(past) = history.at(drawn.host_time_ms) {
                interp_errors.push(mean_distance(drawn.cars.iter().map(|c| c.0), past.into_iter()));
            }
        }
    }
    let secs = crate::sim::time::ticks_to_seconds(ticks);
    let n = clients.len().max(1) as f64;
    let sum =
        |f: &dyn Fn(&crate::baseline::client::ClientStats) -> f64| clients.iter().map(|c| f(c.stats())).sum::<f64>();
    let latencies: Vec<u32> = clients
        .iter()
        .flat_map(|c| c.stats().input_latency_ms.iter().copied())
        .collect();
    let hs = host.stats();
    // The wire format is fixed-size: the byte counts must follow from the datagram counts.
    let state_len = 9 + players as u64 * CAR_LEN as u64 + host.sim.prop_poses().len() as u64 * PROP_LEN as u64;
    let mut problems = Vec::new();
    if hs.traffic.bytes_sent != hs.traffic.packets_sent * state_len {
        problems.push(format!(
            "client/server host sent {} bytes in {} states of {state_len} bytes",
            hs.traffic.bytes_sent, hs.traffic.packets_sent
        ));
    }
    let expected_states = (players as u64 - 1) * ticks as u64;
    if config.link_kbps.is_none() && hs.traffic.packets_sent + hs.stale_dropped != expected_states {
        problems.push(format!(
            "client/server host sent {} states and dropped {}, expected {expected_states} in all",
            hs.traffic.packets_sent, hs.stale_dropped
        ));
    }
    for c in &clients {
        let t = c.stats().traffic;
        if t.bytes_sent != t.packets_sent * CONTROL_LEN as u64 || t.packets_sent < ticks as u64 {
            problems.push(format!(
                "client {} sent {} bytes in {} controls over {ticks} ticks",
                c.slot(),
                t.bytes_sent,
                t.packets_sent
            ));
        }
    }
    if latencies.is_empty() && players > 1 {
        problems.push("client/server measured no input latency".into());
    }
    if !problems.is_empty() {
        return Err(BenchError::Sanity(problems.join("; ")));
    }
    Ok(ClientServerFigures {
        common: Common {
            host_up_bps: hs.traffic.bytes_sent as f64 / secs,
            host_down_bps: hs.traffic.bytes_received as f64 / secs,
            peer_up_bps: sum(&|s| s.traffic.bytes_sent as f64) / n / secs,
            peer_down_bps: sum(&|s| s.traffic.bytes_received as f64) / n / secs,
            host_packets_per_s: hs.traffic.packets_sent as f64 / secs,
            peer_packets_per_s: sum(&|s| s.traffic.packets_sent as f64) / n / secs,
            input_latency: Latency::of(&latencies),
            host_cpu_us_per_tick: cpu_host * 1e6 / ticks as f64,
            peer_cpu_us_per_tick: cpu_clients * 1e6 / n / ticks as f64,
            drawn_error_m: drawn_errors.iter().sum::<f64>() / drawn_errors.len().max(1) as f64,
            drawn_error_p95_m: percentile(&mut drawn_errors, 0.95),
            finished: host.done(),
        },
        interpolation_error_m: interp_errors.iter().sum::<f64>() / interp_errors.len().max(1) as f64,
        starved_pct: 100.0 * starved as f64 / frames.max(1) as f64,
        stale_dropped: hs.stale_dropped,
    })
}
