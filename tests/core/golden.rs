//! Determinism goldens.
//!
//! - `tests/golden/<track>.txt`: for each shipped track, the state hash every 60 ticks of the
//!   first 3600 ticks of an 8-car bot race (3 laps; the rally stage is raced once).
//! - `tests/golden/replays/<track>.lrr`: the same races run to the end of their 3 laps, as
//!   replays, re-simulated and checked hash by hash here; `lan-circuit.lrr`: a networked race
//!   (4 peers whose bots' inputs cross a faulty in-memory network, plus 4 sim bots, 3 laps on the
//!   circuit) as every peer recorded it; `arena-format1.lrr` and `arena-format2.lrr`: `arena.lrr`
//!   in replay formats 1 and 2 (no start rules; no keyframes), kept to show old files still verify
//!   (re-minted only with the others, from `arena.lrr` by `replay::downgrade`, when the
//!   simulation changes their hashes).
//!
//! The same files must hold in every profile (CI runs this test in the test profile and in
//! `--release`), and `scripts/determinism-matrix.sh` verifies the replays on i686, aarch64 and
//! wasm32.
//!
//! Regenerate all of them (only when a change to the simulation or the assets is intended, and
//! say why in the commit):
//!     LOCKRACE_BLESS=1 cargo test --release --test core golden:: -- --test-threads=1
//! (one thread: the old-format files are written from `arena.lrr`, whose test runs first),
//! then run it again without the variable in both profiles.

use crate::common;

use std::path::PathBuf;

use lockrace::assets::Assets;
use lockrace::harness::local::{Drivers, LocalRace};
use lockrace::internals::net::messages::SetupDesc;
use lockrace::internals::sim::hash::hex;
use lockrace::internals::transport::memory::Faults;
use lockrace::record::replay::{self, Recorder};
use lockrace::sim::input::FrameInputs;
use lockrace::sim::Sim;

const CARS: u8 = 8;
const TICKS: u32 = 3600;
const EVERY: u32 = 60;
/// A 3-lap race must end before this.
const RACE_LIMIT: u32 = 60 * 300;

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden")
}

fn blessing() -> bool {
    let bless = std::env::var_os("LOCKRACE_BLESS").is_some();
    // Blessing writes the goldens it then checks: in CI it would pass every one of them.
    assert!(
        !(bless && std::env::var_os("LOCKRACE_CI").is_some()),
        "LOCKRACE_BLESS is set in CI (LOCKRACE_CI): goldens are re-minted by hand, never there"
    );
    bless
}

/// Checks `bytes` against the committed replay `name`, or writes it when blessing.
fn check_replay(name: &str, bytes: &[u8], assets: &Assets) -> replay::VerifyReport {
    let path = golden_dir().join("replays").join(name);
    if blessing() {
        std::fs::write(&path, bytes).unwrap();
    }
    let committed = std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; mint it with LOCKRACE_BLESS=1 (see this file's docs)",
            path.display()
        )
    });
    assert!(
        committed == bytes,
        "{name}: this build records a different replay than the committed one"
    );
    let verified = replay::verify(&committed, assets).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert!(
        verified.divergence.is_none(),
        "{name} diverges: {:?}",
        verified.divergence
    );
    verified
}

fn check(track: &str) {
    let laps = if track == "rally" { 1 } else { 3 };
    let setup = common::bot_setup(track, CARS, laps);
    let assets = Assets::embedded().unwrap();
    let desc = SetupDesc {
        track: track.into(),
        laps: setup.laps,
        cars: setup.cars.iter().map(|c| (c.car.name.clone(), true)).collect(),
        start: lockrace::internals::net::messages::StartRules::NONE,
    };
    let mut recorder = Recorder::new(assets.race_fingerprint(&desc), desc, EVERY);
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(CARS);
    let mut stream = String::new();
    while !(sim.is_over() && sim.tick().0 >= TICKS) && sim.tick().0 < RACE_LIMIT {
        sim.step(&frame);
        recorder.record(&frame, &sim);
        if sim.tick().0.is_multiple_of(EVERY) && sim.tick().0 <= TICKS {
            stream.push_str(&format!("{} {}\n", sim.tick().0, hex(sim.state_hash())));
        }
    }
    assert!(sim.is_over(), "{track}: the golden race did not end");
    let verified = check_replay(&format!("{track}.lrr"), &recorder.finish(), &assets);
    assert_eq!(verified.hashes_checked, sim.tick().0 / EVERY);
    assert_eq!(
        verified.final_hash,
        hex(sim.state_hash()),
        "{track}: replay and race disagree"
    );

    let path = golden_dir().join(format!("{track}.txt"));
    if blessing() {
        std::fs::write(&path, &stream).unwrap();
        eprintln!("wrote {} and its replay", path.display());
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

#[test]
fn hillside_matches_golden() {
    check("hillside");
}

#[test]
fn oval_matches_golden() {
    check("oval");
}

#[test]
fn eight_matches_golden() {
    check("eight");
}

#[test]
fn rally_matches_golden() {
    check("rally");
}

#[test]
fn a_networked_race_replays_as_every_peer_recorded_it() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 4,
        bots: 4,
        track: "circuit".into(),
        laps: 3,
        end_tick: None,
        drivers: Drivers::Bots,
        seed: 2026,
        faults: Faults {
            latency_ms: 15,
            jitter_ms: 10,
            loss: 0.05,
            duplicate: 0.02,
            ..Faults::default()
        },
        time_limit_ms: 400_000,
        record: true,
        ..LocalRace::default()
    };
    let out = race.run(&assets);
    let host = out.peers[0].as_ref().unwrap();
    assert!(host.finished, "the networked golden race did not end: {host:?}");
    let recordings: Vec<&Vec<u8>> = out.recordings.iter().flatten().collect();
    assert_eq!(recordings.len(), 4);
    for (i, r) in recordings.iter().enumerate() {
        assert!(*r == recordings[0], "peer {i} recorded another race than the host");
    }
    let verified = check_replay("lan-circuit.lrr", recordings[0], &assets);
    assert_eq!(verified.final_hash, host.final_hash);
}

#[test]
fn one_corrupted_input_fails_verification_at_the_first_hash_it_can_affect() {
    let assets = Assets::embedded().unwrap();
    let bytes = std::fs::read(golden_dir().join("replays/lan-circuit.lrr")).unwrap();
    let (header, _) = replay::info(&bytes).unwrap();
    assert!(
        !header.setup.cars[1].1,
        "slot 1 is a player whose inputs the replay carries"
    );
    for tick in [1000u32, 2345] {
        // Full opposite lock for one tick: the wheels turn at once, so the tyre forces change.
        let corrupted =
            replay::edit_input(&bytes, 1, tick, |i| i.steer = if i.steer > 0 { -127 } else { 127 }).unwrap();
        let report = replay::verify(&corrupted, &assets).unwrap();
        let d = report.divergence.expect("the corruption is noticed");
        // Frame `tick` steps the sim to `tick + 1`: the first hash that can see it is the
        // first hash tick at or after that.
        let first = (tick + 1).div_ceil(header.hash_every) * header.hash_every;
        assert_eq!(d.tick, first, "corrupted frame {tick}");
        assert_eq!(d.subsystem, "car 1", "the car whose input changed is named");
    }
}

#[test]
fn format_1_and_2_replays_still_verify_as_the_same_race_and_play() {
    // `arena-format1.lrr` is `arena.lrr` as format 1 wrote it (before the setup carried start
    // rules), `arena-format2.lrr` as format 2 wrote it (before keyframes): both must still read
    // as a race without a countdown, end on the same hash, and open for watching (keyframes
    // built by re-simulating) at the same state.
    let assets = Assets::embedded().unwrap();
    let new = std::fs::read(golden_dir().join("replays/arena.lrr")).unwrap();
    assert_eq!(u16::from_le_bytes([new[8], new[9]]), replay::FORMAT_VERSION);
    let new_report = replay::verify(&new, &assets).unwrap();
    assert!(new_report.keyframes_checked > 0, "{new_report:?}");
    let watched = lockrace::internals::record::player::Player::open(&new, &assets).unwrap();
    for (version, name) in [(1u16, "arena-format1.lrr"), (2, "arena-format2.lrr")] {
        let path = golden_dir().join("replays").join(name);
        if blessing() {
            // The same race in the old layout: a change to the simulation changes its hashes.
            std::fs::write(&path, replay::downgrade(&new, version).unwrap()).unwrap();
        }
        let old = std::fs::read(&path).unwrap();
        assert_eq!(u16::from_le_bytes([old[8], old[9]]), version, "{name}");
        let (header, _) = replay::info(&old).unwrap();
        assert_eq!(header.setup.start, lockrace::internals::net::messages::StartRules::NONE);
        let old_report = replay::verify(&old, &assets).unwrap();
        assert!(old_report.divergence.is_none(), "{name}: {:?}", old_report.divergence);
        assert_eq!(old_report.final_hash, new_report.final_hash, "{name}");
        assert_eq!(old_report.hashes_checked, new_report.hashes_checked, "{name}");
        assert_eq!(old_report.keyframes_checked, 0, "{name} has no keyframes");
        let player = lockrace::internals::record::player::Player::open(&old, &assets).unwrap();
        for tick in [0, 599, 600, 1801, player.ticks()] {
            assert_eq!(
                player.seek(tick).unwrap().state_hash(),
                watched.seek(tick).unwrap().state_hash(),
                "{name} at tick {tick}"
            );
        }
    }
}
