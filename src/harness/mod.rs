//! Test harnesses, not API: whole LAN races in one process on the in-memory transport with a
//! virtual clock and seeded faults, the attacker node, desync-fuzzing scenarios, and the checks
//! the fuzz targets and the corpus replay share. Used by tests, `fuzz/` and `tools`.
//! May import: peer, record, net, transport, baseline, sim, assets.

pub mod fuzz_checks;
pub mod local;
pub mod scenario;
