//! Determinism goldens: for each track, an 8-car bot race of 3600 ticks whose state hash every
//! 60 ticks must equal `tests/golden/<track>.txt`. The same files must hold in every profile
//! (CI runs this test in the test profile and in `--release`).
//!
//! The same races are also kept as replays in `tests/golden/replays/<track>.lrr`; they must
//! verify here, and `scripts/determinism-matrix.sh` verifies them on i686, aarch64 and wasm32.
//!
//! Regenerate both (only when a change to the simulation or the assets is intended, and say why
//! in the commit):
//!     LOCKRACE_BLESS=1 cargo test --release --test golden
//! then run it again without the variable in both profiles.

mod common;

use std::path::PathBuf;

use lockrace::app::replay::{self, Recorder};
use lockrace::assets::Assets;
use lockrace::net::messages::SetupDesc;
use lockrace::sim::hash::hex;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::Sim;

const CARS: u8 = 8;
const TICKS: u32 = 3600;
const EVERY: u32 = 60;

fn golden_path(track: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(format!("{track}.txt"))
}

fn replay_path(track: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden/replays")
        .join(format!("{track}.lrr"))
}

fn check(track: &str) {
    let setup = common::bot_setup(track, CARS, 3);
    let assets = Assets::embedded().unwrap();
    let desc = SetupDesc {
        track: track.into(),
        laps: setup.laps,
        cars: setup.cars.iter().map(|c| (c.car.name.clone(), true)).collect(),
    };
    let mut recorder = Recorder::new(assets.fingerprint(), desc, EVERY);
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(CARS);
    let mut stream = String::new();
    for _ in 0..TICKS {
        sim.step(&frame);
        recorder.record(&frame, &sim);
        if sim.tick().0 % EVERY == 0 {
            stream.push_str(&format!("{} {}\n", sim.tick().0, hex(sim.state_hash())));
        }
    }
    let path = golden_path(track);
    if std::env::var_os("LOCKRACE_BLESS").is_some() {
        std::fs::write(&path, &stream).unwrap();
        std::fs::write(replay_path(track), recorder.finish()).unwrap();
        eprintln!("wrote {} and its replay", path.display());
        return;
    }
    let committed = std::fs::read(replay_path(track)).unwrap();
    let verified = replay::verify(&committed, &assets).unwrap_or_else(|e| panic!("{track} replay: {e}"));
    assert!(
        verified.divergence.is_none(),
        "{track}: the golden replay diverges: {:?}",
        verified.divergence
    );
    assert_eq!(verified.hashes_checked, TICKS / EVERY);
    assert_eq!(
        verified.final_hash,
        hex(sim.state_hash()),
        "{track}: replay and golden disagree"
    );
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
