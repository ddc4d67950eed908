#!/usr/bin/env bash
# Runs every cargo-fuzz target for a short while (default 20 s each), growing fuzz/corpus/.
# Needs nightly and cargo-fuzz (`cargo install cargo-fuzz`). Usage:
#   scripts/fuzz.sh [SECONDS] [TARGET...]
# LOCKRACE_FUZZ_DEV=1 runs the targets built by `cargo +nightly fuzz build --dev` (fuzz/Cargo.toml's
# dev profile: quicker to build, slower to run; what CI's short runs use) instead of the release
# build cargo-fuzz makes by default.
# A crash fails the script once every target has run; libFuzzer writes the input under
# fuzz/artifacts/TARGET/ (see docs/fuzzing.md for turning it into a regression test).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-20}"; shift || true
targets=("$@")
# lockstep_scenario first: its corpus is whole races, the slowest to replay before fuzzing.
[ ${#targets[@]} -gt 0 ] || targets=(lockstep_scenario packet_decode secure_channel snapshot_restore replay_parse track_file car_model)
mode=()
[ "${LOCKRACE_FUZZ_DEV:-0}" = "1" ] && mode=(--dev)
# LOCKRACE_FUZZ_JOBS=N runs N targets at once (each libFuzzer process is one thread; CI uses 2).
jobs="${LOCKRACE_FUZZ_JOBS:-1}"
# LOCKRACE_FUZZ_SMOKE="TARGET..." runs those targets once, on libFuzzer's empty input from an
# empty corpus, instead of for SECONDS: CI's lockstep_scenario in the dev build, where its whole
# races run about 15 times slower than in release (a 4-byte input of 2 s in release passed the
# 30 s timeout there); the stable test suite replays its committed corpus on every run anyway.
smoke=" ${LOCKRACE_FUZZ_SMOKE:-} "
# Bounded memory: any single allocation over 128 MB or a process over 1.5 GB is a failure.
fuzz_one() {
  local t="$1" log="$2" corpus="fuzz/corpus/$1" budget=(-max_total_time="$seconds")
  if [[ "$smoke" == *" $t "* ]]; then
    corpus="$(mktemp -d)"
    budget=(-runs=1)
    echo "== fuzz $t once, from an empty corpus (smoke)" >"$log"
  else
    echo "== fuzz $t for ${seconds}s" >"$log"
  fi
  local status=0
  cargo +nightly fuzz run "${mode[@]}" "$t" "$corpus" -- \
    "${budget[@]}" -rss_limit_mb=1536 -malloc_limit_mb=128 -timeout=30 >>"$log" 2>&1 || status=$?
  [ "$corpus" = "fuzz/corpus/$t" ] || rm -rf "$corpus"
  return "$status"
}
# Prints what target $1 (log $2, exit status $3) did; a failure shows libFuzzer's last lines.
report() {
  if [ "$3" -eq 0 ]; then
    grep -E "^==" "$2"
    grep -E "^#[0-9]+[[:space:]]+DONE|^Done " "$2" || true
  else
    tail -n 40 "$2" >&2
    echo "fuzz target $1 failed; the input is under fuzz/artifacts/$1/" >&2
    failed+=("$1")
  fi
  rm -f "$2"
}
failed=()
running=() # "target log pid", oldest first
# Reports and forgets every target that has finished.
reap() {
  local left=() name file pid status
  for entry in "${running[@]}"; do
    read -r name file pid <<<"$entry"
    if kill -0 "$pid" 2>/dev/null; then
      left+=("$entry")
    else
      status=0; wait "$pid" || status=$?
      report "$name" "$file" "$status"
    fi
  done
  running=("${left[@]}")
}
for t in "${targets[@]}"; do
  while [ ${#running[@]} -ge "$jobs" ]; do
    sleep 1
    reap
  done
  log="$(mktemp)"
  fuzz_one "$t" "$log" &
  running+=("$t $log $!")
done
while [ ${#running[@]} -gt 0 ]; do
  sleep 1
  reap
done
if [ ${#failed[@]} -gt 0 ]; then
  echo "fuzzing: ${failed[*]} failed" >&2
  exit 1
fi
echo "fuzzing: every target ran ${seconds}s without a failure"
