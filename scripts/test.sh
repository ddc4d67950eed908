#!/usr/bin/env bash
# The test command (README, and .ci/run after installing what CI needs).
# Runs every test in the test profile, then the determinism goldens and determinism suite
# again in --release: the same golden files must hold in both profiles.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --all-targets
cargo test --doc
cargo test --release --test golden --test determinism
