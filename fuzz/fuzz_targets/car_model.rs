//! Arbitrary bytes into the glTF car-model reader (`render::model::load`): a clean error that
//! names the file, or a model within its caps. The committed corpus starts from a one-triangle
//! model, one with an embedded data URI and the shipped wheel. The check lives in
//! `lockrace::harness::fuzz_checks`, shared with the stable corpus test.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| lockrace::harness::fuzz_checks::check_car_model(data));
