#!/usr/bin/env bash
# The test command (README, and .ci/run after installing what CI needs).
# Runs every test in the test profile (with the wgpu renderer and the sound, features `render`
# and `audio`), then the
# determinism goldens, determinism suite and per-tick hash checks again in --release: the same
# golden files must hold in both profiles (a release-only wrong result once made every deep
# hash u64::MAX, see docs/determinism.md).
set -euo pipefail
cd "$(dirname "$0")/.."
# The examples as the programs they are (tests/process/examples.rs and tests/render.rs run
# them); `cargo test --examples` would build them as empty test harnesses instead.
cargo build --examples --features render,audio
cargo test --lib --bins --tests --features render,audio
cargo test --doc --features render,audio
cargo test --release --test core -- golden:: determinism:: tick_hash::
