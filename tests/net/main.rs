//! Integration tests, one binary: Lockstep sessions in one process: seeded faulty in-memory networks, security against an attacker on the wire, the transports' conformance, and real UDP on loopback, the host's restart.
//! Grouped so CI links one test binary per area instead of one per file.
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

mod alloc_meter;
#[path = "../common/mod.rs"]
mod common;
mod lan_security;
mod lockstep;
mod restart;
mod transport_conformance;
mod udp;
mod wire_caps;

/// Measures what decoding allocates (`wire_caps`); otherwise the system allocator.
#[global_allocator]
static ALLOCATOR: alloc_meter::Meter = alloc_meter::Meter;
