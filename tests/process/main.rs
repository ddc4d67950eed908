//! Integration tests, one binary: Real processes of the binary and of the examples: the command line's error paths, LAN races over loopback UDP (admission of joiners included), a killed host or peer, shared-memory races, and LAN discovery between network namespaces.
//! Grouped so CI links one test binary per area instead of one per file.
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

mod asset_check;
mod cli_errors;
mod discovery;
mod examples;
mod lan_admission;
mod lan_processes;
mod lan_resilience;
mod local_processes;
mod replay_cli;
#[path = "../common/skip.rs"]
mod skip;
mod support;
