//! Attacks on an established authenticated channel (`lockrace::internals::net::secure`): the bytes choose
//! sealed payloads and what an attacker does with the datagrams (replay, reorder, flip a bit,
//! truncate, send from a stranger's address, reflect). The host must accept exactly the genuine
//! datagrams its replay window allows, never an altered one, and count every drop.
//! The check lives in `lockrace::harness::fuzz_checks`, shared with the stable corpus test.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| lockrace::harness::fuzz_checks::check_secure_channel(data));
