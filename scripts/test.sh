#!/usr/bin/env bash
# The test command (README, and .ci/run after installing what CI needs).
# Runs every test in the test profile (with the wgpu renderer and the sound, features `render`
# and `audio`), then the
# determinism goldens, determinism suite and per-tick hash checks again in --release: the same
# golden files must hold in both profiles (a release-only wrong result once made every deep
# hash u64::MAX, see docs/determinism.md). The seeded lockstep scenarios run 240 seeds in that
# release pass and 24 in the debug one (240 took four minutes of CI's two cores in debug).
set -euo pipefail
cd "$(dirname "$0")/.."
# Tests that could not test (no Vulkan adapter, Xvfb, xdotool or network namespaces here) pass
# outside CI, and cargo hides their output: each writes its skip to this file
# (tests/common/skip.rs), and the run's end says how many, and why, loudly.
export LOCKRACE_SKIP_LOG
LOCKRACE_SKIP_LOG=$(mktemp)
report_skips() {
  local status=$?
  if [ -s "$LOCKRACE_SKIP_LOG" ]; then
    echo
    echo "!!!! scripts/test.sh: $(wc -l < "$LOCKRACE_SKIP_LOG") tests SKIPPED what they test (passed without testing):"
    sed 's/^[^:]*: //' "$LOCKRACE_SKIP_LOG" | sort | uniq -c | sed 's/^/!!!!   /'
    echo "!!!! install what they need (see .ci/run) for a full run; CI (LOCKRACE_CI=1) fails on them."
  else
    echo "scripts/test.sh: no test skipped"
  fi
  rm -f "$LOCKRACE_SKIP_LOG"
  exit "$status"
}
trap report_skips EXIT
# The examples as the programs they are (tests/process/examples.rs and tests/render.rs run
# them); `cargo test --examples` would build them as empty test harnesses instead.
cargo build --examples --features render,audio
# Every test target cargo finds (tests/NAME.rs, tests/NAME/main.rs) but the process tests, then
# those four at a time: they mostly wait on real-time races of child processes (35 % of one core
# over 163 s at the default two threads).
targets=()
for f in tests/*.rs tests/*/main.rs; do
  name="${f#tests/}"; name="${name%/main.rs}"; name="${name%.rs}"
  [ "$name" = process ] || targets+=(--test "$name")
done
cargo test --lib --bins "${targets[@]}" --features render,audio
cargo test --test process --features render,audio -- --test-threads=4
cargo test --doc --features render,audio
# A renamed module would make a filter match nothing and the pass test less without failing.
release_filters=(golden:: determinism:: tick_hash:: scenarios::)
for filter in "${release_filters[@]}"; do
  found=$(cargo test --release --test core -q -- "$filter" --list | grep -c ': test$' || true)
  if [ "$found" -eq 0 ]; then
    echo "scripts/test.sh: the release pass's filter $filter matches no test in tests/core" >&2
    exit 1
  fi
done
cargo test --release --test core -- "${release_filters[@]}"
