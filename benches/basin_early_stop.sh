#!/usr/bin/env bash
# Early-stopped basins against full-length ones: the README's basin at 2400 rad/s on N × N grids
# (default 64 128), each size run at full length (--full-length) and with early stopping, one
# after the other on the same machine, the whole process timed by GNU time (-v: wall time and
# peak memory). For each size it writes, under OUT (default docs/basin-early-stop):
#   runs/full_N/, runs/early_N/   the two runs' files (basin.csv, basin.json, basin.svg, ...;
#                       not kept in git)
#   time_{full,early}_N.txt  GNU time's report
#   differ_N.svg        the full-length basin with the points whose label differs in red
#   compare_N.json      agreement, where the differing points lie, both uncertainty exponents
# and prints one table row per run. Usage: benches/basin_early_stop.sh [OUT] [N...]
# GPUSWEEP_BIN names a binary to time instead of building this checkout (a copy stays fixed while
# the tree is rebuilt during an hour-long 512² run).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/basin-early-stop}
shift || true
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(64 128)
[ -x /usr/bin/time ] || { echo "benches/basin_early_stop.sh: needs GNU time (/usr/bin/time)" >&2; exit 1; }
bin=${GPUSWEEP_BIN:-}
if [ -z "$bin" ]; then
    cargo build --release --locked >/dev/null
    bin=target/release/gpusweep
fi
mkdir -p "$out"
echo "| grid | mode | wall s | peak MB | points stopped | mean stop rev | agreement % | uncertainty exponent |"
echo "|---|---|---|---|---|---|---|---|"
for n in "${sizes[@]}"; do
    for mode in full early; do
        flag=()
        [ "$mode" = full ] && flag=(--full-length)
        /usr/bin/time -v -o "$out/time_${mode}_$n.txt" "$bin" basin --speed 2400 \
            --x "x_p=-80e-6..20e-6:$n" --y "y_p=-60e-6..40e-6:$n" --backend cpu \
            --out "$out/runs/${mode}_$n" --force --quiet "${flag[@]}"
    done
    python3 benches/basin_compare.py "$out/runs/early_$n" "$out/runs/full_$n" "$out/differ_$n.svg" \
        "${n}x$n at 2400 rad/s: early stop against full length" >"$out/compare_$n.json"
    python3 - "$out" "$n" <<'EOF'
import json, re, sys
out, n = sys.argv[1], sys.argv[2]
c = json.load(open(f"{out}/compare_{n}.json"))
def gnu(mode):
    t = open(f"{out}/time_{mode}_{n}.txt").read()
    w = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): (\S+)", t).group(1)
    s = sum(float(p) * 60**k for k, p in enumerate(reversed(w.split(":"))))
    kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
    return s, kb / 1024
for mode in ("full", "early"):
    s, mb = gnu(mode)
    a, e = c[f"uncertainty_exponent_{mode}"]
    exp = "n/a" if a is None else (f"{a:.3f} ± {e:.3f}" if e is not None else f"{a:.3f}")
    es = c["early_stop"] if mode == "early" else None
    stopped = f"{es['points_stopped']}" if es else "0"
    rev = f"{es['mean_stop_rev']:.0f}" if es and es["mean_stop_rev"] is not None else "–"
    agree = f"{c['agreement_pct']:.3f} ({c['differ']} differ, {c['differ_on_boundary']} on the boundary)" if es else "reference"
    print(f"| {c['grid']} | {mode} | {s:.1f} | {mb:.0f} | {stopped} | {rev} | {agree} | {exp} |")
EOF
done
