//! Replays the committed fuzz corpus (`fuzz/corpus/<target>/`) on stable through the same checks
//! the nightly fuzz targets run (`lockrace::harness::fuzz_checks`, `harness::scenario`), so every
//! interesting input found so far is re-checked on every CI run.

use std::path::PathBuf;

use lockrace::assets::Assets;
use lockrace::harness::fuzz_checks::{
    check_packet, check_replay, check_secure_channel, check_snapshot, check_track_file,
};
use lockrace::harness::scenario::Scenario;

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fuzz/corpus")
        .join(target);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    assert!(!files.is_empty(), "{} is empty", dir.display());
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

fn replay_all(target: &str, check: fn(&[u8])) {
    for (path, bytes) in corpus(target) {
        let outcome = std::panic::catch_unwind(|| check(&bytes));
        assert!(outcome.is_ok(), "{target}: {} breaks the check", path.display());
    }
}

#[test]
fn packet_decode_corpus() {
    replay_all("packet_decode", check_packet);
}

#[test]
fn snapshot_restore_corpus() {
    replay_all("snapshot_restore", check_snapshot);
}

#[test]
fn replay_parse_corpus() {
    replay_all("replay_parse", check_replay);
}

#[test]
fn track_file_corpus() {
    replay_all("track_file", check_track_file);
}

#[cfg(feature = "models")]
#[test]
fn car_model_corpus() {
    replay_all("car_model", lockrace::harness::fuzz_checks::check_car_model);
}

#[test]
fn secure_channel_corpus() {
    replay_all("secure_channel", check_secure_channel);
}

#[test]
fn lockstep_scenario_corpus() {
    let assets = Assets::embedded().unwrap();
    for (path, bytes) in corpus("lockstep_scenario") {
        let s = Scenario::from_bytes(&bytes);
        if let Err(e) = s.check(&assets) {
            panic!("{}: {e}\nscenario: {s}", path.display());
        }
    }
}
