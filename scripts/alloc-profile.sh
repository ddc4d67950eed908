#!/usr/bin/env bash
# Where a race's allocations per tick come from (docs/performance.md, issue 19's "zero
# allocations per step"): heaptrack runs an 8-car bot race on the circuit for T and 2T ticks,
# and the difference per call stack, divided by T, is what a tick allocates; each stack is named
# by its deepest frame outside the standard library. Needs heaptrack (Debian: heaptrack).
#   scripts/alloc-profile.sh [TICKS]      (default 1800; opt-in, CI does not run it)
set -euo pipefail
cd "$(dirname "$0")/.."
ticks=${1:-1800}
command -v heaptrack >/dev/null || { echo "alloc-profile: needs heaptrack (apt-get install heaptrack)" >&2; exit 2; }
cargo build --release --quiet
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for t in "$ticks" $((2 * ticks)); do
  heaptrack -o "$work/ht$t" target/release/lockrace sim --track circuit --cars 8 --bots --ticks "$t" >/dev/null 2>&1
  heaptrack_print --flamegraph-cost-type allocations -F "$work/stacks$t.txt" "$work/ht$t.zst" >/dev/null 2>&1
done
python3 - "$work/stacks$ticks.txt" "$work/stacks$((2 * ticks)).txt" "$ticks" <<'EOF'
import collections, re, sys

def load(path):
    counts = collections.Counter()
    for line in open(path):
        stack, _, n = line.rstrip("\n").rpartition(" ")
        counts[stack] += int(n)
    return counts

# Frames of the standard library and its generic glue: the name is the first frame past them.
STD_FILES = {"alloc.rs", "raw_vec/mod.rs", "boxed.rs", "slice.rs", "spec_from_iter.rs",
             "spec_from_iter_nested.rs", "spec_extend.rs", "iterator.rs", "map.rs", "filter.rs",
             "flatten.rs", "fuse.rs", "copied.rs", "macros.rs", "function.rs", "option.rs",
             "unix.rs", "convert.rs", "sync.rs", "raw.rs", "clone.rs", "range.rs"}
STD_FUNCS = {"push", "push_mut", "extend", "reserve", "with_capacity", "with_capacity_in",
             "from_iter", "collect", "clone", "to_vec", "to_vec_in", "new", "grow", "allocate",
             "finish_grow", "do_reserve_and_handle", "try_allocate_in", "append_elements",
             "spec_extend", "insert", "partition", "fold", "call_mut", "call_once", "main",
             "extend_trusted", "extend_desugared", "push_unchecked", "push_once", "grow_one",
             "grow_amortized", "reserve_exact", "from_elem", "reserve_for_push", "extend_one"}

def name(stack):
    for frame in reversed(stack.split(";")):
        frame = re.sub(r"::h[0-9a-f]{16}", "", frame).strip()
        if not frame:
            continue
        m = re.match(r"(.*?)(<.*>)? \((.*)\)$", frame)
        func, file = (m.group(1), m.group(3)) if m else (frame, "")
        short = func.split("::")[-1].split("<")[0]
        if file in STD_FILES or short in STD_FUNCS or short.startswith(("alloc", "realloc", "__rust", "_R")):
            continue
        return f"{short} ({file})" if file else short
    return "?"

def origin(stack):
    """Who asked: rapier's step or body set, the sim's canonical rebuild, the sim, the harness."""
    if "step_with_events" in stack:
        return "rapier's step"
    if "(canonical.rs)" in stack:
        return "canonical rebuild (sim)"
    if "modification_tracking (rigid_body_set.rs)" in stack:
        # rapier takes its list of modified bodies each step: a body's first get_mut regrows it.
        return "rapier's body set (the sim's get_mut)"
    if "(headless.rs)" in stack and "finish_step" not in stack and "(sim/mod.rs)" not in stack:
        return "the race harness"
    return "the sim"

short, long, ticks = load(sys.argv[1]), load(sys.argv[2]), int(sys.argv[3])
per, by_origin = collections.Counter(), collections.Counter()
for stack in set(short) | set(long):
    extra = long[stack] - short[stack]
    if extra > 0:
        per[(origin(stack), name(stack))] += extra
        by_origin[origin(stack)] += extra
total = sum(per.values())
print(f"allocations per tick, 8 cars, circuit, bots: {total / ticks:.1f} ({ticks} ticks against {2 * ticks})")
print()
print("| per tick | asked by |")
print("|---:|---|")
for key, n in by_origin.most_common():
    print(f"| {n / ticks:.2f} | {key} |")
print()
print("| per tick | asked by | deepest frame outside std |")
print("|---:|---|---|")
for (who, key), n in per.most_common(24):
    print(f"| {n / ticks:.2f} | {who} | `{key}` |")
EOF
