#!/usr/bin/env bash
# Regenerates the screenshots in docs/screenshots/ (offscreen, any wgpu adapter; software
# Vulkan works: apt-get install mesa-vulkan-drivers).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --features render
bin=target/release/lockrace
$bin render --track circuit --cars 8 --tick 600 --camera chase --size 1280x720 --out docs/screenshots/circuit-chase.png
$bin render --track arena --cars 4 --tick 200 --camera overview --size 1280x720 --out docs/screenshots/arena-overview.png
