#!/usr/bin/env bash
# Cross-architecture determinism matrix: builds the replay verifier for x86_64 (native), i686
# (run natively), aarch64 (run under qemu-aarch64) and wasm32-wasip1 (run under node's WASI),
# checks that every golden replay in tests/golden/replays/ verifies on each, and that each replay
# ends on one final hash on every target. Then a build check of the library for
# wasm32-unknown-unknown (`--no-default-features`), so a browser build stays possible.
# Installs what it needs (Debian packages, rustup targets). `.ci/run` runs all of it.
#   scripts/determinism-matrix.sh                         every target (the default)
#   LOCKRACE_MATRIX_TARGETS="i686 wasm32" scripts/...     a subset (x86_64 always runs)
# Any build or verification failure on any target fails the script.
set -euo pipefail
targets="${LOCKRACE_MATRIX_TARGETS:-i686 aarch64 wasm32 wasm32-unknown}"
[ "${LOCKRACE_FULL_MATRIX:-0}" = "1" ] && targets="i686 aarch64 wasm32 wasm32-unknown"
want() { case " $targets " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }
# A name that matches no target would run x86_64 alone and report success.
for t in $targets; do
  case "$t" in
    i686 | aarch64 | wasm32 | wasm32-unknown) ;;
    *) echo "determinism-matrix: unknown target '$t' (known: i686 aarch64 wasm32 wasm32-unknown)" >&2; exit 2 ;;
  esac
done
cd "$(dirname "$0")/.."

need_apt=()
rust_targets=()
if want aarch64; then
  command -v aarch64-linux-gnu-gcc >/dev/null || need_apt+=(gcc-aarch64-linux-gnu libc6-dev-arm64-cross)
  command -v qemu-aarch64 >/dev/null || need_apt+=(qemu-user)
  rust_targets+=(aarch64-unknown-linux-gnu)
fi
if want i686; then
  command -v i686-linux-gnu-gcc >/dev/null || need_apt+=(gcc-i686-linux-gnu libc6-dev-i386-cross)
  [ -e /lib/ld-linux.so.2 ] && [ -e /usr/lib32/libgcc_s.so.1 ] || need_apt+=(libc6-i386 lib32gcc-s1)
  rust_targets+=(i686-unknown-linux-gnu)
fi
if want wasm32; then
  command -v node >/dev/null || need_apt+=(nodejs)
  rust_targets+=(wasm32-wasip1)
fi
want wasm32-unknown && rust_targets+=(wasm32-unknown-unknown)
if [ ${#need_apt[@]} -gt 0 ]; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}"
fi
[ ${#rust_targets[@]} -gt 0 ] && rustup target add "${rust_targets[@]}"

export CARGO_TARGET_I686_UNKNOWN_LINUX_GNU_LINKER=i686-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc

replays=(tests/golden/replays/*.lrr)
[ -e "${replays[0]}" ] || { echo "no golden replays in tests/golden/replays/" >&2; exit 1; }

mkdir -p target/matrix
cat > target/wasi-run.mjs <<'JS'
import { readFile } from 'node:fs/promises';
import { WASI } from 'node:wasi';
const [wasmPath, ...args] = process.argv.slice(2);
const wasi = new WASI({ version: 'preview1', args: ['lockrace', ...args], preopens: { '.': '.' }, returnOnExit: true });
const module = await WebAssembly.compile(await readFile(wasmPath));
const instance = await WebAssembly.instantiate(module, wasi.getImportObject());
process.exitCode = wasi.start(instance);
JS

fail=0
ran=(x86_64)
# One line per (target, replay) in target/matrix/hashes: "replay final_hash target".
: > target/matrix/hashes
# Each replay's verification is one thread: they run as many at once as the machine has cores
# (aarch64's nine under qemu took 228 s one after another on 2 cores).
parallel=$(nproc 2>/dev/null || echo 1)
check() {
  local label="$1"; shift
  local dir i=0 out hash
  dir=$(mktemp -d)
  for r in "${replays[@]}"; do
    ( "$@" replay verify --json "$r" >"$dir/$i.out" 2>&1; echo $? >"$dir/$i.rc" ) &
    i=$((i + 1))
    while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do sleep 0.2; done
  done
  wait
  i=0
  for r in "${replays[@]}"; do
    out=$(cat "$dir/$i.out")
    if [ "$(cat "$dir/$i.rc")" = 0 ] && hash=$(echo "$out" | tail -n 1 | sed -n 's/.*"final_hash":"\([0-9a-f]*\)".*/\1/p') && [ -n "$hash" ] && echo "$out" | tail -n 1 | grep -q '"divergence":null'; then
      echo "ok   $label  $r  final hash $hash"
      echo "$r $hash $label" >> target/matrix/hashes
    else
      echo "FAIL $label  $r  $out"; fail=1
    fi
    i=$((i + 1))
  done
  rm -rf "$dir"
}
# A build failure on a target is a matrix failure, not a reason to stop before the others.
build() {
  local label="$1"; shift
  if ! cargo build --release --bin lockrace "$@"; then
    echo "FAIL $label  the verifier does not build: cargo build --release --bin lockrace $*"; fail=1
    return 1
  fi
}

cargo build --release --bin lockrace
check x86_64 target/release/lockrace
# Cross targets verify replays only: they are built without the shared-memory transport
# (iceoryx2 does not target wasm32, and the matrix does not need it anywhere).
cross=(--no-default-features)
# Every cross target in one cargo invocation first: each build is mostly one long chain
# (nalgebra, parry, rapier, this crate), so together they keep both cores busy. If it fails, the
# per-target builds below (no-ops for what it built) say which target does not build.
triples=()
want i686 && triples+=(--target i686-unknown-linux-gnu)
want aarch64 && triples+=(--target aarch64-unknown-linux-gnu)
want wasm32 && triples+=(--target wasm32-wasip1)
if [ ${#triples[@]} -gt 0 ]; then
  cargo build --release --bin lockrace "${cross[@]}" "${triples[@]}" ||
    echo "the cross build failed; building each target alone to name the one that fails"
fi
if want i686; then
  ran+=(i686)
  build i686 --target i686-unknown-linux-gnu "${cross[@]}" && check i686 target/i686-unknown-linux-gnu/release/lockrace
fi
if want aarch64; then
  ran+=(aarch64)
  build aarch64 --target aarch64-unknown-linux-gnu "${cross[@]}" &&
    check aarch64 qemu-aarch64 -L /usr/aarch64-linux-gnu target/aarch64-unknown-linux-gnu/release/lockrace
fi
if want wasm32; then
  ran+=(wasm32-wasip1)
  build wasm32-wasip1 --target wasm32-wasip1 "${cross[@]}" &&
    check wasm32-wasip1 node --no-warnings target/wasi-run.mjs target/wasm32-wasip1/release/lockrace.wasm
fi
if want wasm32-unknown; then
  # A browser has no process or file system to run the verifier in: a build check of the
  # library (sim, assets, replays, protocol) keeps that port possible.
  if cargo check --lib --no-default-features --target wasm32-unknown-unknown; then
    echo "ok   wasm32-unknown-unknown  library builds (cargo check --lib --no-default-features)"
  else
    echo "FAIL wasm32-unknown-unknown  the library does not build"; fail=1
  fi
fi

# Every target that verified a replay must report the same final hash for it.
for r in "${replays[@]}"; do
  distinct=$(awk -v r="$r" '$1 == r { print $2 }' target/matrix/hashes | sort -u)
  count=$(echo "$distinct" | grep -c . || true)
  seen=$(awk -v r="$r" '$1 == r { print $3 }' target/matrix/hashes | tr '\n' ' ')
  if [ "$count" -eq 1 ]; then
    echo "one final hash for $r: $distinct  on ${seen% }"
  else
    echo "FAIL $r ends on $count different final hashes: $(awk -v r="$r" '$1 == r { print $3 "=" $2 }' target/matrix/hashes | tr '\n' ' ')"
    fail=1
  fi
done

if [ "$fail" -eq 0 ]; then
  echo "determinism matrix: every replay verifies on ${ran[*]}, one final hash each"
else
  echo "determinism matrix: FAILED" >&2
  exit 1
fi
