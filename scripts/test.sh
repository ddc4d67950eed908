#!/usr/bin/env bash
# The test command (README, and .ci/run after installing what CI needs).
# Runs every test in the test profile (with the wgpu renderer, feature `render`), then the
# determinism goldens and determinism suite again in --release: the same golden files must
# hold in both profiles.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --all-targets --features render
cargo test --doc --features render
cargo test --release --test core -- golden:: determinism::
