//! Integration tests, one binary: Sim, determinism and static checks: golden hashes and replays, determinism across processes and snapshots, bots, the fuzz corpus, desync-fuzzing scenarios, the trade-off, and the layering rules.
//! Grouped so CI links one test binary per area instead of one per file.
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

#[path = "../net/alloc_meter.rs"]
mod alloc_meter;
mod assist;
mod bots;
mod canonical;
#[path = "../common/mod.rs"]
mod common;
mod determinism;
mod fuzz_corpus;
mod gearbox;
mod golden;
mod imports;
mod keyboard_driver;
mod layering;
mod race_control;
mod rollback;
mod scenarios;
mod tick_hash;
mod tower;
mod tracks;
mod tradeoff;
mod world_edge;

/// Every test thread's allocations pass through the meter (off unless a test asks).
#[global_allocator]
static METER: alloc_meter::Meter = alloc_meter::Meter;
