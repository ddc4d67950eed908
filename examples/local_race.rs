//! Runs a LAN race in one process on the in-memory transport and prints each peer's result.
//! Run: cargo run --release --example local_race -- [peers] [loss 0..1] [latency ms] [seed] [desync tick]
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use lockrace::assets::Assets;
use lockrace::harness::local::LocalRace;
use lockrace::transport::memory::Faults;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: f64| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(d);
    let race = LocalRace {
        peers: arg(1, 4.0) as u8,
        faults: Faults {
            loss: arg(2, 0.0),
            latency_ms: arg(3, 0.0) as u32,
            jitter_ms: 10,
            duplicate: 0.02,
            ..Faults::default()
        },
        seed: arg(4, 1.0) as u64,
        desyncs: if arg(5, 0.0) > 0.0 {
            vec![(1, arg(5, 0.0) as u32)]
        } else {
            vec![]
        },
        end_tick: if arg(6, 0.0) > 0.0 { None } else { Some(900) },
        drivers: if arg(6, 0.0) > 0.0 {
            lockrace::harness::local::Drivers::Bots
        } else {
            lockrace::harness::local::Drivers::Pattern
        },
        bots: 2,
        time_limit_ms: 200_000,
        ..LocalRace::default()
    };
    let out = race.run(&Assets::embedded()?);
    println!("elapsed {} ms", out.elapsed_ms);
    for (i, p) in out.peers.iter().enumerate() {
        println!("peer {i}: {}", serde_json::to_string(p)?);
        if let Some(p) = p {
            for s in &p.standings {
                println!(
                    "   slot {} laps {} progress {} finished {}",
                    s.slot, s.laps, s.progress, s.finished
                );
            }
        }
    }
    Ok(())
}
