//! Arbitrary bytes into the lockstep packet decoder (and the client/server baseline's): never a
//! panic, and a decoded packet re-encodes, within the size limit, to bytes that decode to the
//! same packet. Allocation is bounded by libFuzzer's `-malloc_limit_mb` (docs/fuzzing.md).
//! The check lives in `lockrace::harness::fuzz_checks`, shared with the stable corpus test.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| lockrace::harness::fuzz_checks::check_packet(data));
