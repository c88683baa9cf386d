#!/usr/bin/env bash
# Side by side on this machine (issue 21's measurements), every run alternated A B A B:
#   bash benches/side_by_side.sh OLD_GPUSWEEP NEW_GPUSWEEP [OUT]
# 1. the main job (--speeds 1700:2500:0.5, default analysis, --backend cpu), twice each binary:
#    wall s and peak RSS (/usr/bin/time -v), and the new run's phase table (run.json);
# 2. the scalar C RK4 (../shared/bench/rk4_scalar.c, gcc -O3 -march=native, one thread) on
#    1601 speeds x 40 revolutions, twice, and the same for 700 revolutions scaled by 17.5 (its
#    time is linear in the revolutions): the main job's revolutions;
# 3. the JAX peer's bench_fixed.py (A_soa_2dev, f64 and f32, 1601 speeds, 100 + 50 revolutions,
#    ROUNDS=3) against each binary, where target/figures-venv has JAX (benches/figures.sh makes it).
# Prints one line per figure; OUT (default target/side-by-side) keeps the runs and logs.
set -euo pipefail
cd "$(dirname "$0")/.."
A=$(realpath "$1") B=$(realpath "$2") OUT=${3:-target/side-by-side}
SHARED=${SHARED:-../shared}
mkdir -p "$OUT"
main() { # BIN TAG
    rm -rf "$OUT/main-$2"
    /usr/bin/time -v "$1" --speeds 1700:2500:0.5 --backend cpu --quiet --out "$OUT/main-$2" 2> "$OUT/main-$2.time" > /dev/null
    echo "main job $2: $(grep -oP 'Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): \K.*' "$OUT/main-$2.time") wall, $(grep -oP 'Maximum resident set size \(kbytes\): \K.*' "$OUT/main-$2.time") kB peak"
}
for round in 1 2; do main "$A" "old-$round"; main "$B" "new-$round"; done
python3 - "$OUT/main-new-2/run.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
print("phases of the new run:", ", ".join(f"{p['phase']} {p['wall_s']:.2f} s wall / {p['cpu_s']:.2f} s CPU" for p in r["phases"] if p["wall_s"] > 0))
PY
if cmp -s "$OUT/main-old-2/summary.csv" "$OUT/main-new-2/summary.csv"; then echo "summary.csv: identical"; else echo "summary.csv: differs"; fi
gcc -O3 -march=native -o "$OUT/rk4_scalar" "$SHARED/bench/rk4_scalar.c" -lm
for round in 1 2; do
    t0=$(date +%s.%N); "$OUT/rk4_scalar" 1601 40 > /dev/null; t1=$(date +%s.%N)
    echo "scalar C, 1601 x 40 revolutions: $(echo "$t1 - $t0" | bc) s (x 17.5 = $(echo "($t1 - $t0) * 17.5" | bc) s for 700)"
done
VENV=target/figures-venv
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import jax, diffrax' 2>/dev/null; then
    for tag in old new; do
        bin=$A; [ $tag = new ] && bin=$B
        mkdir -p "$OUT/jax-$tag"; rm -f "$OUT/jax-$tag.jsonl"
        env VARIANTS=A_soa_2dev PRECS=f64,f32 ROUNDS=3 SPEEDS=1700:2500:0.5 NTR=100 NREC=50 \
            GPUSWEEP="$bin" PEER_WORK="$(realpath "$OUT/jax-$tag")" LOGFILE="$(realpath "$OUT")/jax-$tag.jsonl" \
            "$VENV/bin/python" "$SHARED/bench/jax_peer/bench_fixed.py" > "$OUT/jax-$tag.log" 2>&1
        "$VENV/bin/python" - "$OUT/jax-$tag.jsonl" "$tag" <<'PY'
import json, statistics, sys
ev = [json.loads(l) for l in open(sys.argv[1])]
for prec in ("f64", "f32"):
    p = [e for e in ev if e["event"] == "pair" and e["prec"] == prec]
    r = [e["ratio_peer_over_gs"] for e in p]
    print(f"JAX peer / gpusweep {sys.argv[2]}, {prec}: {statistics.median(r):.2f} ({min(r):.2f}-{max(r):.2f}; "
          f"peer {statistics.median(e['peer_s'] for e in p):.2f} s, gpusweep {statistics.median(e['gs_s'] for e in p):.2f} s)")
PY
    done
else
    echo "JAX peer: not measured (no JAX in $VENV)"
fi
