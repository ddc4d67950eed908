//! A headless lockstep joiner over UDP, on the public API: joins the host at HOST:PORT, lets
//! the built-in bot drive its car, and prints the final tick and state hash (the host's, if
//! the race was deterministic; a desync on the way is detected and repaired by a resync).
//!
//!     cargo run --release --example join -- HOST:PORT [NICK]
// clippy.toml's list is the sim's rules; a game around the sim may read the clock.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use lockrace::peer::lan::{run_join, JoinConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let host = args.next().ok_or("usage: join HOST:PORT [NICK]")?.parse()?;
    let nick = args.next().unwrap_or_else(|| "player".into());

    let mut config = JoinConfig::new(host);
    config.nick = nick.clone();
    config.bot = true;
    config.max_seconds = 300;

    let summary = run_join(&config, &mut |line| eprintln!("{nick}: {line}"))?;
    let result = summary.result;
    let stats = &result.stats;
    println!("final tick {} hash {}", result.final_tick, result.final_hash);
    println!(
        "  desyncs {} resyncs {}, {} B sent, {} B received",
        stats.desyncs_detected, stats.resyncs, stats.bytes_sent, stats.bytes_received
    );
    Ok(())
}
