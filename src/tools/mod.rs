//! Developer tools: benchmarks (`lockrace bench`), the lockstep/client-server trade-off, the
//! sync test, and the checks of one's own track and car files.
//! May import: harness, peer, record, net, transport, baseline, sim, assets, audio, render::camera.

pub mod alloc_count;
pub mod asset_check;
pub mod bench;
#[cfg(feature = "audio")]
pub mod bench_audio;
pub mod bench_rollback;
pub mod bench_snapshot;
pub mod synctest;
pub mod tradeoff;
