//! Arbitrary text into the track-file reader and the road generator: a clean error, or a track
//! that validates and generates the same twice. The committed corpus starts from the shipped
//! tracks. The check lives in `lockrace::harness::fuzz_checks`, shared with the stable corpus
//! test.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| lockrace::harness::fuzz_checks::check_track_file(data));
