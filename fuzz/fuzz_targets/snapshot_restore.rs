//! Arbitrary bytes into snapshot restore: a clean error or a state that hashes and steps.
//! Inputs whose first byte is odd are sealed first (the rest wrapped in a header with the right
//! magic, version, fingerprint, length and checksum), so the fuzzer also reaches the state
//! decoder and its validation instead of stopping at the checksum.
//! The check lives in `lockrace::harness::fuzz_checks`, shared with the stable corpus test.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| lockrace::harness::fuzz_checks::check_snapshot(data));
