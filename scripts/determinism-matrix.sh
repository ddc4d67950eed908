#!/usr/bin/env bash
# Cross-architecture determinism matrix: builds the replay verifier for i686 (run natively),
# aarch64 (run under qemu-aarch64) and wasm32-wasip1 (run under node's WASI), and checks that
# every golden replay in tests/golden/replays/ verifies on each: the same inputs give the same
# hash stream on every architecture. Not part of CI (it installs cross toolchains); run it by
# hand on a Debian machine:  scripts/determinism-matrix.sh
# CI runs it for one foreign target (LOCKRACE_MATRIX_TARGETS=i686); LOCKRACE_FULL_MATRIX=1 runs all.
set -euo pipefail
targets="${LOCKRACE_MATRIX_TARGETS:-i686 aarch64 wasm32}"
[ "${LOCKRACE_FULL_MATRIX:-0}" = "1" ] && targets="i686 aarch64 wasm32"
want() { case " $targets " in *" $1 "*) return 0 ;; *) return 1 ;; esac; }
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
if [ ${#need_apt[@]} -gt 0 ]; then
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${need_apt[@]}"
fi
[ ${#rust_targets[@]} -gt 0 ] && rustup target add "${rust_targets[@]}"

export CARGO_TARGET_I686_UNKNOWN_LINUX_GNU_LINKER=i686-linux-gnu-gcc
export CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc

replays=(tests/golden/replays/*.lrr)
[ -e "${replays[0]}" ] || { echo "no golden replays in tests/golden/replays/" >&2; exit 1; }

mkdir -p target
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
check() {
  local label="$1"; shift
  for r in "${replays[@]}"; do
    if out=$("$@" replay verify --json "$r" 2>&1); then
      echo "ok   $label  $r  $(echo "$out" | tail -n 1)"
    else
      echo "FAIL $label  $r  $out"; fail=1
    fi
  done
}

cargo build --release --bin lockrace
# Cross targets verify replays only: they are built without the shared-memory transport
# (iceoryx2 does not target wasm32, and the matrix does not need it anywhere).
cross=(--no-default-features)
check x86_64 target/release/lockrace
if want i686; then
  cargo build --release --bin lockrace --target i686-unknown-linux-gnu "${cross[@]}"
  check i686 target/i686-unknown-linux-gnu/release/lockrace
fi
if want aarch64; then
  cargo build --release --bin lockrace --target aarch64-unknown-linux-gnu "${cross[@]}"
  check aarch64 qemu-aarch64 -L /usr/aarch64-linux-gnu target/aarch64-unknown-linux-gnu/release/lockrace
fi
if want wasm32; then
  cargo build --release --bin lockrace --target wasm32-wasip1 "${cross[@]}"
  check wasm32-wasip1 node --no-warnings target/wasi-run.mjs target/wasm32-wasip1/release/lockrace.wasm
fi

[ "$fail" -eq 0 ] && echo "determinism matrix: every replay verifies on x86_64 $targets" || { echo "determinism matrix: FAILED" >&2; exit 1; }
