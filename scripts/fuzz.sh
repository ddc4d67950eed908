#!/usr/bin/env bash
# Runs every cargo-fuzz target for a short while (default 20 s each), growing fuzz/corpus/.
# Needs nightly and cargo-fuzz (`cargo install cargo-fuzz`). Usage:
#   scripts/fuzz.sh [SECONDS] [TARGET...]
# A crash stops the script; libFuzzer writes the input under fuzz/artifacts/TARGET/ (see
# docs/fuzzing.md for turning it into a regression test).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-20}"; shift || true
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(packet_decode secure_channel snapshot_restore replay_parse lockstep_scenario track_file car_model)
# Bounded memory: any single allocation over 128 MB or a process over 1.5 GB is a failure.
for t in "${targets[@]}"; do
  echo "== fuzz $t for ${seconds}s"
  log="$(mktemp)"
  if ! cargo +nightly fuzz run "$t" "fuzz/corpus/$t" -- \
    -max_total_time="$seconds" -rss_limit_mb=1536 -malloc_limit_mb=128 -timeout=30 >"$log" 2>&1; then
    tail -n 40 "$log" >&2
    echo "fuzz target $t failed; the input is under fuzz/artifacts/$t/" >&2
    exit 1
  fi
  grep -E "^#[0-9]+[[:space:]]+DONE|^Done " "$log" || true
  rm -f "$log"
done
echo "fuzzing: every target ran ${seconds}s without a failure"
