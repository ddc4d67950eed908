//! Determinism goldens: for each track, an 8-car bot race of 3600 ticks whose state hash every
//! 60 ticks must equal `tests/golden/<track>.txt`. The same files must hold in every profile
//! (CI runs this test in the test profile and in `--release`).
//!
//! Regenerate (only when a change to the simulation is intended, and say why in the commit):
//!     LOCKRACE_BLESS=1 cargo test --release --test golden
//! then run it again without the variable in both profiles.

mod common;

use std::path::PathBuf;

use lockrace::sim::hash::hex;
use lockrace::sim::Sim;

const CARS: u8 = 8;
const TICKS: u32 = 3600;
const EVERY: u32 = 60;

fn golden_path(track: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{track}.txt"))
}

fn check(track: &str) {
    let setup = common::bot_setup(track, CARS, 3);
    let mut sim = Sim::new(&setup).unwrap();
    let stream: String = common::hash_stream(&mut sim, TICKS, EVERY)
        .into_iter()
        .map(|(t, h)| format!("{t} {}\n", hex(h)))
        .collect();
    let path = golden_path(track);
    if std::env::var_os("LOCKRACE_BLESS").is_some() {
        std::fs::write(&path, &stream).unwrap();
        eprintln!("wrote {}", path.display());
        return;
    }
    let golden = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; mint it with LOCKRACE_BLESS=1 (see this file's docs)",
            path.display()
        )
    });
    assert_eq!(stream.lines().count(), (TICKS / EVERY) as usize);
    for (line, (got, want)) in stream.lines().zip(golden.lines()).enumerate() {
        assert_eq!(
            got,
            want,
            "{track}: hash stream diverges from the golden at line {}",
            line + 1
        );
    }
    assert_eq!(
        stream.lines().count(),
        golden.lines().count(),
        "{track}: golden length differs"
    );
}

#[test]
fn circuit_matches_golden() {
    check("circuit");
}

#[test]
fn arena_matches_golden() {
    check("arena");
}
