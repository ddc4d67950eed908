//! The fuzzer's bytes choose a whole lockstep race (`lockrace::harness::scenario`): peers, inputs,
//! loss, duplication, reordering, delay, a partition, desync injections. It runs on the
//! in-memory transport and must keep every promise: the race completes, every injected desync
//! is found at the first hash tick it can affect and repaired, and all peers end on one hash.
#![no_main]

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use lockrace::harness::scenario::Scenario;
use lockrace::assets::Assets;

fn assets() -> &'static Assets {
    static ASSETS: OnceLock<Assets> = OnceLock::new();
    ASSETS.get_or_init(|| Assets::embedded().expect("embedded assets"))
}

fuzz_target!(|data: &[u8]| {
    let scenario = Scenario::from_bytes(data);
    if let Err(failure) = scenario.check(assets()) {
        panic!("{failure}\nscenario: {scenario}");
    }
});
