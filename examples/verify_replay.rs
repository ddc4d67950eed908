//! Determinism in another project's CI: re-simulates a replay (`.lrr`, recorded by `lockrace
//! sim --record`, `host --record` or the game) against the embedded assets and checks every
//! recorded hash. Exit status 0: it verified; 1: it diverged (the first tick is printed);
//! 2: it could not be read.
//!
//!     cargo run --release --example verify_replay -- race.lrr
// clippy.toml's list is the sim's rules; a game around the sim may read the clock.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use std::process::ExitCode;

use lockrace::assets::Assets;
use lockrace::record::replay;

fn main() -> ExitCode {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: verify_replay FILE.lrr");
        return ExitCode::from(2);
    };
    let verified = Assets::embedded().map_err(|e| e.to_string()).and_then(|assets| {
        let bytes = std::fs::read(&path).map_err(|e| format!("{path}: {e}"))?;
        replay::verify(&bytes, &assets).map_err(|e| e.to_string())
    });
    match verified {
        Ok(report) => match report.divergence {
            None => {
                println!(
                    "{path}: {} ticks, {} hashes and {} keyframes agree; final hash {}",
                    report.ticks, report.hashes_checked, report.keyframes_checked, report.final_hash
                );
                ExitCode::SUCCESS
            }
            Some(d) => {
                println!("{path}: diverges at tick {} (expected {})", d.tick, d.expected);
                ExitCode::from(1)
            }
        },
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
    }
}
