//! A spectator over UDP, on the public API: joins the host at HOST:PORT without a car, at any
//! time (a race under way arrives as a snapshot), follows the race to its end and prints the
//! standings and the final state hash, the same as the racers'.
//!
//!     cargo run --release --example spectate -- HOST:PORT
// clippy.toml's list is the sim's rules; a game around the sim may read the clock.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use lockrace::peer::lan::{run_join, JoinConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let host = std::env::args().nth(1).ok_or("usage: spectate HOST:PORT")?.parse()?;
    let mut config = JoinConfig::new(host);
    config.nick = "watcher".into();
    config.spectate = true;
    config.migrate = false; // a spectator never becomes the host
    config.max_seconds = 600;

    let result = run_join(&config, &mut |line| eprintln!("spectator: {line}"))?.result;
    println!("watched: final tick {} hash {}", result.final_tick, result.final_hash);
    for s in &result.standings {
        let done = if s.finished { "finished" } else { "" };
        println!("  {}. slot {} {} laps {done}", s.position, s.slot, s.laps);
    }
    Ok(())
}
