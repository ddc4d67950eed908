//! A headless lockstep host over UDP, on the public API: it waits for PLAYERS players (itself
//! included), races them for a lap of the arena with every car driven by the built-in bot,
//! and prints the final tick and state hash, which every joiner's must equal.
//!
//!     cargo run --release --example host -- [BIND:PORT] [PLAYERS]
//!     cargo run --release --example join -- 127.0.0.1:7777        (in PLAYERS - 1 other terminals)
// clippy.toml's list is the sim's rules; a game around the sim may read the clock.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use lockrace::peer::lan::{run_host, HostConfig, Link};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let bind = args.next().unwrap_or_else(|| "0.0.0.0:7777".into()).parse()?;
    let players: u8 = args.next().map_or(Ok(2), |a| a.parse())?;

    let mut config = HostConfig::new(Link::Udp(bind));
    config.plan.track = "arena".into();
    config.plan.laps = Some(1);
    config.plan.players = players;
    config.plan.autopilot = true; // this peer's own car drives itself
    config.max_seconds = 300;

    // Progress lines (joins, the start, resyncs) as they happen; the summary at the end.
    let summary = run_host(&config, &mut |line| eprintln!("host: {line}"))?;
    let result = summary.result;
    println!("final tick {} hash {}", result.final_tick, result.final_hash);
    for s in &result.standings {
        println!("  {}. slot {} ({} laps)", s.position, s.slot, s.laps);
    }
    Ok(())
}
