//! Arbitrary bytes into the replay reader: a clean error or a replay that verifies (matching or
//! naming its divergence). Inputs whose first byte is odd are sealed first (magic, version,
//! length and checksum around the rest), so the fuzzer reaches the body decoder; those that
//! claim more than 600 ticks are only parsed, to keep each run short.
//! The check lives in `lockrace::harness::fuzz_checks`, shared with the stable corpus test.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| lockrace::harness::fuzz_checks::check_replay(data));
