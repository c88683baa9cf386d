#!/usr/bin/env bash
# Reproduces every headline figure of README.md and docs/ and writes them to one table,
# docs/FIGURES.md (one row per figure, IDs F1, F2, …, the machine in the header). The docs quote
# the figures by ID: "(docs/FIGURES.md, F12)"; benches/check_figures.py checks those quotes.
#
#   bash benches/figures.sh                  # the real table: about 15–25 min on 2 cores
#   FIGURES_QUICK=1 bash benches/figures.sh  # tiny shapes, a minute or two: checks the script
#                                            # end to end; its header says so (never commit it)
#
# Environment: SHARED (default: ../shared beside the repository) holds bench/rk4_scalar.c and
# bench/jax_peer/; FIGURES_OUT (default docs/FIGURES.md) is where the table goes.
#
# It needs gcc, python3 (with venv and pip: JAX, pandas and pyarrow go into
# target/figures-venv), /usr/bin/time (Debian package `time`) and a Vulkan driver (Mesa's lavapipe
# where there is no GPU); as root with apt-get it installs the last two when missing. Every
# output folder lives under target/figures/. A figure that cannot be measured here gets a row
# saying "not measured: why", never a value.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)

QUICK=${FIGURES_QUICK:-}
[ "$QUICK" = 0 ] && QUICK=
SHARED_GIVEN=${SHARED:-}
SHARED=${SHARED:-$(git rev-parse --show-toplevel 2>/dev/null || pwd)/../shared}
SHARED=$(cd "$SHARED" 2>/dev/null && pwd || echo "$SHARED")
OUTFILE=${FIGURES_OUT:-docs/FIGURES.md}
FIG=target/figures
VENV=target/figures-venv
LOGS=$FIG/logs
T_START=$(date +%s)

rm -rf "$FIG"
mkdir -p "$FIG/bin" "$LOGS" "$FIG/times"
: > "$FIG/rows.tsv"
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}" # Mesa probes window systems otherwise

say() { echo "figures.sh [$(( $(date +%s) - T_START )) s]: $*" >&2; }

# row ID WHAT VALUE HOW: one row of the table (no tabs in the fields; a '|' is escaped as '\|').
row() {
    local f
    for f in "$@"; do
        case $f in *$'\t'*) say "row $1: a field holds a tab: $f"; exit 1 ;; esac
    done
    printf '%s\t%s\t%s\t%s\n' "$1" "$2" "$3" "$4" >> "$FIG/rows.tsv"
    say "$1: $3"
}

# ---------------------------------------------------------------- tools and build
need_apt() {
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        say "installing $* with apt-get"
        DEBIAN_FRONTEND=noninteractive apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" > "$LOGS/apt.log" 2>&1
    else
        say "missing $* (and no root apt-get to install it)"
        return 1
    fi
}
[ -x /usr/bin/time ] || need_apt time
have_vulkan_driver() {
    { compgen -G '/usr/share/vulkan/icd.d/*.json' || compgen -G '/etc/vulkan/icd.d/*.json'; } >/dev/null &&
        ldconfig -p 2>/dev/null | grep 'libvulkan\.so\.1' > /dev/null
}
have_vulkan_driver || need_apt mesa-vulkan-drivers libvulkan1 || true
command -v gcc >/dev/null || need_apt gcc

say "cargo build --release --locked"
cargo build --release --locked 2> "$LOGS/build.log" || { tail -n 30 "$LOGS/build.log" >&2; exit 1; }
# A private copy, so that a rebuild while this runs cannot swap the binary under it.
cp target/release/gpusweep "$FIG/bin/gpusweep"
GS=$ROOT/$FIG/bin/gpusweep

# ---------------------------------------------------------------- shapes
if [ -n "$QUICK" ]; then
    MAIN_SPEEDS=1700:2500:20 MAIN_RUNS=2
    C_SPEEDS=1700:2500:8 C_ROUNDS=2
    PEER_SPEEDS=1700:2500:40 PEER_NTR=10 PEER_NREC=5 PEER_ROUNDS=1
    BENCH_ENV=(GPUSWEEP_BENCH_SIZES=1024 GPUSWEEP_BENCH_STEPS=1e6)
    READS=3
else
    MAIN_SPEEDS=1700:2500:0.5 MAIN_RUNS=3
    C_SPEEDS=1700:2500:0.5 C_ROUNDS=3
    PEER_SPEEDS=1700:2500:0.5 PEER_NTR=100 PEER_NREC=50 PEER_ROUNDS=3
    BENCH_ENV=(GPUSWEEP_BENCH_STEPS=8e6)
    READS=5
fi

# measure LABEL CMD…: runs CMD under /usr/bin/time -v; appends "wall_s peak_rss_kB" to
# $FIG/times/LABEL (wall from the shell's nanosecond clock, peak RSS from time -v).
measure() {
    local label=$1; shift
    local log
    log=$LOGS/$label.$(date +%s%N)
    local t0 t1
    t0=$(date +%s%N)
    /usr/bin/time -v -o "$log.time" "$@" > "$log.out" 2>&1 || {
        say "$label failed: $*"; tail -n 20 "$log.out" >&2; exit 1
    }
    t1=$(date +%s%N)
    local rss
    rss=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$log.time")
    echo "$(( (t1 - t0) / 1000 )) $rss" | awk '{printf "%.6f %d\n", $1 / 1e6, $2}' >> "$FIG/times/$label"
}

# stats LABEL: "median min max rss_median n" of the wall times in $FIG/times/LABEL.
stats() {
    python3 - "$FIG/times/$1" <<'EOF'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1]) if l.strip()]
w = [float(r[0]) for r in rows]; m = [int(r[1]) for r in rows]
print(f"{statistics.median(w):.6f} {min(w):.6f} {max(w):.6f} {statistics.median(m) / 1024:.1f} {len(w)}")
EOF
}

# ---------------------------------------------------------------- F1–F6: accuracy against DOP853
say "accuracy against DOP853 (2060 and 2200 rad/s, 300 + 100 revolutions)"
ACC=$FIG/accuracy
HAVE_GPU=1
GPU_ADAPTER="none"
for w in 2060 2200; do
    "$GS" --speeds $w:$w:1 --transient-revs 300 --record-revs 100 --method adaptive --rtol 1e-11 \
        --atol 1e-16 --no-analysis --quiet --force --out "$ACC/dop853-$w" 2>> "$LOGS/accuracy.log"
    for p in f64 f32; do
        "$GS" --speeds $w:$w:1 --transient-revs 300 --record-revs 100 --method rk4 --precision $p \
            --backend cpu --no-analysis --quiet --force --out "$ACC/cpu-$p-$w" 2>> "$LOGS/accuracy.log"
        if [ $HAVE_GPU = 1 ] && ! "$GS" --speeds $w:$w:1 --transient-revs 300 --record-revs 100 \
            --method rk4 --precision $p --backend gpu --no-analysis --quiet --force \
            --out "$ACC/gpu-$p-$w" 2>> "$LOGS/accuracy.log"; then
            HAVE_GPU=0
            say "no GPU adapter (see $LOGS/accuracy.log): GPU rows are not measured"
        fi
    done
done
if [ $HAVE_GPU = 1 ]; then
    GPU_ADAPTER=$(python3 -c 'import json, sys; b = json.load(open(sys.argv[1]))["backend"]; print("%s, driver %s, device type %s" % (b["adapter"], b["driver"], b["device_type"]))' "$ACC/gpu-f32-2060/run.json")
fi
GPU_SHORT=none
[ $HAVE_GPU = 1 ] && GPU_SHORT=$(python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["backend"]["adapter"])' "$ACC/gpu-f32-2060/run.json")

# xp_diff A B: max |Δx_p| (m) between two poincare.csv, matched by (ω, ic, n).
xp_diff() {
    python3 - "$1/poincare.csv" "$2/poincare.csv" <<'EOF'
import csv, sys
def read(p):
    return {(r["omega_rad_s"], r["ic"], r["n"]): float(r["x_p_m"]) for r in csv.DictReader(open(p))}
a, b = read(sys.argv[1]), read(sys.argv[2])
assert a.keys() == b.keys() and a, f"{sys.argv[1]} and {sys.argv[2]} hold different samples"
print(f"{max(abs(a[k] - b[k]) for k in a):.6e}")
EOF
}
nm() { awk -v x="$1" 'BEGIN { printf "%.3f", x * 1e9 }'; }

ACC_HOW="gpusweep --speeds W:W:1 --transient-revs 300 --record-revs 100 --method rk4 --precision P --backend B --no-analysis against the same with --method adaptive --rtol 1e-11 --atol 1e-16; max over samples n = 0..99 from rest, W = 2060 and 2200 rad/s; 256 steps/rev"
acc_row() { # ID WHAT PATH
    local a b
    a=$(xp_diff "$ACC/dop853-2060" "$ACC/$3-2060")
    b=$(xp_diff "$ACC/dop853-2200" "$ACC/$3-2200")
    row "$1" "$2" "$(nm "$a") nm (2060 rad/s), $(nm "$b") nm (2200 rad/s)" "$ACC_HOW"
}
acc_row F1 "max |Δx_p|, CPU RK4 f64 vs DOP853" cpu-f64
acc_row F2 "max |Δx_p|, CPU RK4 f32 vs DOP853" cpu-f32
if [ $HAVE_GPU = 1 ]; then
    acc_row F3 "max |Δx_p|, GPU RK4 f32 ($GPU_SHORT) vs DOP853" gpu-f32
    acc_row F4 "max |Δx_p|, GPU RK4 f64 ($GPU_SHORT) vs DOP853" gpu-f64
    a=$(xp_diff "$ACC/cpu-f64-2060" "$ACC/gpu-f64-2060")
    b=$(xp_diff "$ACC/cpu-f64-2200" "$ACC/gpu-f64-2200")
    row F5 "max |Δx_p|, GPU RK4 f64 ($GPU_SHORT) vs CPU RK4 f64" \
        "$(printf '%.1e' "$a") m (2060 rad/s), $(printf '%.1e' "$b") m (2200 rad/s)" \
        "the --precision f64 runs of F1 and F4, --backend gpu against --backend cpu"
else
    for id in F3 F4 F5; do row $id "GPU RK4 accuracy" "not measured: no Vulkan adapter" "$ACC_HOW"; done
fi

say "observed order of RK4 (2200 rad/s, 64–512 steps/rev)"
ORD=$FIG/order
"$GS" --speeds 2200:2200:1 --transient-revs 300 --record-revs 50 --method adaptive --rtol 1e-12 \
    --atol 1e-16 --no-analysis --quiet --force --out "$ORD/dop853" 2>> "$LOGS/order.log"
errs=()
for n in 64 128 256 512; do
    "$GS" --speeds 2200:2200:1 --transient-revs 300 --record-revs 50 --method rk4 --precision f64 \
        --backend cpu --steps-per-rev $n --no-analysis --quiet --force --out "$ORD/rk4-$n" 2>> "$LOGS/order.log"
    errs+=("$(xp_diff "$ORD/dop853" "$ORD/rk4-$n")")
done
row F6 "observed order of RK4 f64 on the model" "$(python3 - "${errs[@]}" <<'EOF'
import math, sys
e = [float(x) for x in sys.argv[1:]]
o = [math.log2(a / b) for a, b in zip(e, e[1:])]
print("errors " + ", ".join(f"{x * 1e9:.3g}" for x in e) + " nm at 64, 128, 256, 512 steps/rev; "
      "local orders " + ", ".join(f"{x:.2f}" for x in o) + f"; mean {sum(o) / len(o):.2f}")
EOF
)" "max |Δx_p| over samples n = 0..49 after 300 revolutions from rest at 2200 rad/s, --method rk4 --precision f64 --steps-per-rev N against --method adaptive --rtol 1e-12 --atol 1e-16"

# ---------------------------------------------------------------- F7–F11: the main sweep
say "main sweep --speeds $MAIN_SPEEDS, $MAIN_RUNS runs of each form, alternated"
MS=$FIG/main
for r in $(seq "$MAIN_RUNS"); do
    measure main-auto "$GS" --speeds $MAIN_SPEEDS --quiet --force --out "$MS/auto"
    measure main-auto-noan "$GS" --speeds $MAIN_SPEEDS --no-analysis --quiet --force --out "$MS/auto-noan"
    if [ $HAVE_GPU = 1 ]; then
        measure main-gpu "$GS" --speeds $MAIN_SPEEDS --backend gpu --quiet --force --out "$MS/gpu"
        measure main-gpu-noan "$GS" --speeds $MAIN_SPEEDS --backend gpu --no-analysis --quiet --force --out "$MS/gpu-noan"
    fi
done
# backend DIR: the backend a run used, from its run.json ("cpu: 2 threads, avx512f, f64").
backend() {
    python3 -c 'import json, sys; r = json.load(open(sys.argv[1])); b = r["backend"]
print("%s: %s, %s" % (b["kind"], b["adapter"] if b["kind"] == "gpu" else "%s threads, %s" % (b["threads"], b["simd"]), r["precision"]))' "$1/run.json"
}
AUTO_BACKEND=$(backend "$MS/auto")
main_row() { # ID WHAT LABEL HOW
    read -r med lo hi rss n <<< "$(stats "$3")"
    row "$1" "$2" "$(printf '%.1f s wall (%.1f–%.1f s), %.0f MiB peak RSS' "$med" "$lo" "$hi" "$rss")" \
        "$4; median of $n runs alternated with F8–F11's other forms; wall from the shell clock, peak RSS from /usr/bin/time -v"
}
main_row F8 "main sweep, default analysis, --backend auto ($AUTO_BACKEND)" main-auto "gpusweep --speeds $MAIN_SPEEDS"
main_row F9 "main sweep, integration only, --backend auto ($AUTO_BACKEND)" main-auto-noan "gpusweep --speeds $MAIN_SPEEDS --no-analysis"
if [ $HAVE_GPU = 1 ]; then
    main_row F10 "main sweep, GPU f32 ($GPU_SHORT), default analysis" main-gpu "gpusweep --speeds $MAIN_SPEEDS --backend gpu"
    main_row F11 "main sweep, GPU f32 ($GPU_SHORT), integration only" main-gpu-noan "gpusweep --speeds $MAIN_SPEEDS --backend gpu --no-analysis"
    CPU_REF=$MS/auto
    if [ "${AUTO_BACKEND%%:*}" != cpu ]; then
        CPU_REF=$MS/cpu-ref
        "$GS" --speeds $MAIN_SPEEDS --backend cpu --no-analysis --quiet --force --out "$CPU_REF" 2>> "$LOGS/main.log"
    fi
    row F7 "main sweep, GPU f32 ($GPU_SHORT) vs CPU f64: per-speed max |Δx_p|" "$(python3 - "$CPU_REF/poincare.csv" "$MS/gpu/poincare.csv" <<'EOF'
import collections, csv, statistics, sys
def read(p):
    return {(float(r["omega_rad_s"]), r["ic"], r["n"]): float(r["x_p_m"]) for r in csv.DictReader(open(p))}
a, b = read(sys.argv[1]), read(sys.argv[2])
assert a.keys() == b.keys()
per = collections.defaultdict(float)
for k in a:
    per[k[0]] = max(per[k[0]], abs(a[k] - b[k]))
d = sorted(per.items())
med = statistics.median(v for _, v in d)
wmax, vmax = max(d, key=lambda x: x[1])
big = [w for w, v in d if v > 1e-9]
band = f", in {min(big):g}–{max(big):g} rad/s" if big else ""
print(f"median {med * 1e9:.2g} nm, max {vmax * 1e9:.2g} nm (at {wmax:g} rad/s) over {len(d)} speeds; "
      f"{len(big)} speeds above 1 nm{band}")
EOF
)" "poincare.csv of F10's run (gpusweep --speeds $MAIN_SPEEDS --backend gpu) against the CPU f64 sweep's (F8's where auto picks the CPU), samples matched by (ω, ic, n)"
else
    for id in F7 F10 F11; do row $id "main sweep on the GPU" "not measured: no Vulkan adapter" "gpusweep --speeds $MAIN_SPEEDS --backend gpu"; done
fi

# ---------------------------------------------------------------- F12–F14: the scalar C anchor
C_SRC=$SHARED/bench/rk4_scalar.c
read -r C_LO C_HI C_STEP <<< "$(echo "$C_SPEEDS" | tr ':' ' ')"
C_N=$(python3 -c "import sys; lo, hi, st = map(float, sys.argv[1:]); print(round((hi - lo) / st) + 1)" "$C_LO" "$C_HI" "$C_STEP")
C_HOW="$C_N speeds × 40 revolutions × 256 steps: ./rk4 $C_N 40 against gpusweep --speeds $C_SPEEDS --transient-revs 39 --record-revs 2 --no-analysis (40 revolutions integrated); rounds of C, gpusweep CPU, C, gpusweep GPU, $C_ROUNDS rounds; medians of wall times"
if [ -f "$C_SRC" ]; then
    say "scalar C RK4 ($C_SRC) against gpusweep, $C_N speeds × 40 revolutions, $C_ROUNDS rounds"
    gcc -O3 -march=native -o "$FIG/bin/rk4_scalar" "$C_SRC" -lm
    for r in $(seq "$C_ROUNDS"); do
        measure c "$FIG/bin/rk4_scalar" "$C_N" 40
        measure c-gs-cpu "$GS" --speeds $C_SPEEDS --transient-revs 39 --record-revs 2 --backend cpu --no-analysis --quiet --force --out "$FIG/c-anchor/cpu"
        if [ $HAVE_GPU = 1 ]; then
            measure c "$FIG/bin/rk4_scalar" "$C_N" 40
            measure c-gs-gpu "$GS" --speeds $C_SPEEDS --transient-revs 39 --record-revs 2 --backend gpu --no-analysis --quiet --force --out "$FIG/c-anchor/gpu"
        fi
    done
    read -r c_med c_lo c_hi _ c_n <<< "$(stats c)"
    row F12 "scalar C RK4 (rk4_scalar.c, gcc -O3 -march=native, f64, 1 thread)" \
        "$(printf '%.2f s wall (%.2f–%.2f s), %.2f M steps/s' "$c_med" "$c_lo" "$c_hi" "$(awk -v n="$C_N" -v t="$c_med" 'BEGIN { print n * 40 * 256 / t / 1e6 }')")" \
        "$C_HOW; median of $c_n C runs"
    ratio_row() { # ID WHAT LABEL
        read -r g_med g_lo g_hi _ g_n <<< "$(stats "$3")"
        row "$1" "$2" "$(printf '%.1f× (gpusweep %.2f s, %.2f–%.2f s; C %.2f s)' "$(awk -v c="$c_med" -v g="$g_med" 'BEGIN { print c / g }')" "$g_med" "$g_lo" "$g_hi" "$c_med")" \
            "C time / gpusweep time, medians; $C_HOW"
    }
    ratio_row F13 "gpusweep CPU (f64, SIMD, $(nproc) threads) against the scalar C RK4" c-gs-cpu
    if [ $HAVE_GPU = 1 ]; then
        ratio_row F14 "gpusweep GPU f32 ($GPU_SHORT) against the scalar C RK4" c-gs-gpu
    else
        row F14 "gpusweep GPU against the scalar C RK4" "not measured: no Vulkan adapter" "$C_HOW"
    fi
else
    for id in F12 F13 F14; do row $id "scalar C RK4 anchor" "not measured: no $C_SRC (set SHARED=…)" "$C_HOW"; done
fi

# ---------------------------------------------------------------- the venv (JAX, pandas, pyarrow)
VENV_OK=
VENV_WHY=
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import jax, diffrax, equinox, numpy, pandas, pyarrow' 2>/dev/null; then
    VENV_OK=1
elif { [ -x "$VENV/bin/python" ] || python3 -m venv "$VENV" > "$LOGS/venv.log" 2>&1; } &&
    "$VENV/bin/pip" install -q "jax[cpu]" numpy diffrax equinox pandas pyarrow >> "$LOGS/venv.log" 2>&1; then
    VENV_OK=1
else
    VENV_WHY="pip install into $VENV failed: $(tail -n 1 "$LOGS/venv.log" | tr -d '|\t' | cut -c1-120)"
    say "$VENV_WHY"
fi
# The peer needs diffrax (jmodel.py imports it); pandas only needs pandas and pyarrow.
PANDAS_OK=
if [ -x "$VENV/bin/python" ] && "$VENV/bin/python" -c 'import pandas, pyarrow' 2>/dev/null; then PANDAS_OK=1; fi

# ---------------------------------------------------------------- F15–F16: the JAX peer
PEER=$SHARED/bench/jax_peer
PEER_HOW="Peer A, structure of arrays on 2 host devices (A_soa_2dev, the best JAX form), $PEER/bench_fixed.py: SPEEDS=$PEER_SPEEDS, 256 steps/rev, $PEER_NTR + $PEER_NREC revolutions, ROUNDS=$PEER_ROUNDS, each peer run paired with gpusweep --backend cpu --method rk4 --no-analysis of the same shape and precision; compile time excluded; median of the paired ratios"
if [ ! -f "$PEER/bench_fixed.py" ]; then
    for id in F15 F16; do row $id "JAX peer" "not measured: no $PEER/bench_fixed.py (set SHARED=…)" "$PEER_HOW"; done
elif [ -z "$VENV_OK" ]; then
    for id in F15 F16; do row $id "JAX peer" "not measured: $VENV_WHY" "$PEER_HOW"; done
else
    say "JAX peer (A_soa_2dev), $PEER_SPEEDS, $PEER_NTR + $PEER_NREC revolutions, $PEER_ROUNDS rounds"
    mkdir -p "$FIG/jax"
    rm -f "$FIG/jax/bench_fixed.jsonl"
    if env VARIANTS=A_soa_2dev PRECS=f64,f32 ROUNDS=$PEER_ROUNDS SPEEDS=$PEER_SPEEDS NTR=$PEER_NTR NREC=$PEER_NREC \
        GPUSWEEP="$GS" PEER_WORK="$ROOT/$FIG/jax" LOGFILE="$ROOT/$FIG/jax/bench_fixed.jsonl" \
        "$VENV/bin/python" "$PEER/bench_fixed.py" > "$LOGS/jax.log" 2>&1; then
        for pair in F15:f64 F16:f32; do
            id=${pair%%:*} prec=${pair#*:}
            row "$id" "JAX peer A (structure of arrays, 2 host devices) against gpusweep CPU, $prec" \
                "$("$VENV/bin/python" - "$FIG/jax/bench_fixed.jsonl" "$prec" <<'EOF'
import json, statistics, sys
ev = [json.loads(l) for l in open(sys.argv[1])]
start = next(e for e in ev if e["event"] == "start")
p = [e for e in ev if e["event"] == "pair" and e["prec"] == sys.argv[2]]
c = next(e for e in ev if e["event"] == "compile" and e["prec"] == sys.argv[2])
r = [e["ratio_peer_over_gs"] for e in p]
print(f"{statistics.median(r):.2f}× peer time / gpusweep time ({min(r):.2f}–{max(r):.2f}; peer "
      f"{statistics.median(e['peer_s'] for e in p):.2f} s, gpusweep {statistics.median(e['gs_s'] for e in p):.2f} s; "
      f"compile {c['compile_s']:.1f} s; jax {start['jax']})")
EOF
)" "$PEER_HOW"
        done
    else
        why="bench_fixed.py failed: $(tail -n 1 "$LOGS/jax.log" | tr -d '|\t' | cut -c1-120)"
        say "$why"
        for id in F15 F16; do row $id "JAX peer" "not measured: $why" "$PEER_HOW"; done
    fi
fi

# ---------------------------------------------------------------- F17–F18: Parquet against CSV
say "Parquet against CSV (--speeds $MAIN_SPEEDS)"
"$GS" --speeds $MAIN_SPEEDS --no-analysis --format parquet --quiet --force --out "$MS/auto-parquet" 2>> "$LOGS/parquet.log"
csv_b=$(stat -c %s "$MS/auto-noan/poincare.csv")
pq_b=$(stat -c %s "$MS/auto-parquet/poincare.parquet")
rows_n=$(($(wc -l < "$MS/auto-noan/poincare.csv") - 1))
row F17 "poincare.parquet against poincare.csv, main sweep (${AUTO_BACKEND##*, })" \
    "$(awk -v c="$csv_b" -v p="$pq_b" -v n="$rows_n" 'BEGIN { printf "%.1f MB against %.1f MB: %.0f %% of the size (%d sample rows)", p / 1e6, c / 1e6, 100 * p / c, n }')" \
    "gpusweep --speeds $MAIN_SPEEDS --no-analysis with --format parquet (Snappy) and with --format csv (F9's run); MB = 10^6 bytes"
PQ_HOW="pandas.read_csv and pandas.read_parquet of F17's files, one untimed read of each first, then $READS timed reads of each, alternated; medians"
if [ -n "$PANDAS_OK" ]; then
    row F18 "pandas read time, poincare.csv against poincare.parquet (main sweep)" "$("$VENV/bin/python" - "$MS/auto-noan/poincare.csv" "$MS/auto-parquet/poincare.parquet" "$READS" <<'EOF'
import statistics, sys, time
import pandas as pd, pyarrow
c, p, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
a, b = pd.read_csv(c), pd.read_parquet(p)
assert a.shape == b.shape, (a.shape, b.shape)
tc, tp = [], []
for _ in range(n):
    t = time.perf_counter(); pd.read_csv(c); tc.append(time.perf_counter() - t)
    t = time.perf_counter(); pd.read_parquet(p); tp.append(time.perf_counter() - t)
mc, mp = statistics.median(tc), statistics.median(tp)
print(f"read_csv {mc:.3f} s, read_parquet {mp:.3f} s: Parquet {mc / mp:.1f}× faster "
      f"(pandas {pd.__version__}, pyarrow {pyarrow.__version__})")
EOF
)" "$PQ_HOW"
else
    row F18 "pandas read time, CSV against Parquet" "not measured: ${VENV_WHY:-pandas or pyarrow missing in $VENV}" "$PQ_HOW"
fi

# ---------------------------------------------------------------- F19–F24: the throughput benchmark
say "cargo bench --bench throughput (${BENCH_ENV[*]})"
BENCH_HOW="env ${BENCH_ENV[*]} cargo bench --locked --bench throughput"
if env "${BENCH_ENV[@]}" cargo bench --locked --bench throughput > "$LOGS/throughput.log" 2> "$LOGS/throughput.err"; then
    bench() { # ID WHAT REGEX(…value…) HOW
        local v
        v=$(grep -E "$3" "$LOGS/throughput.log" | sed -E "s/.*$3.*/\\1/" | paste -sd/ | sed 's#/# / #g') || true
        if [ -n "$v" ]; then row "$1" "$2" "$v M instance-steps/s" "$4"; else
            row "$1" "$2" "not measured: no line matching '$3' in the benchmark's output" "$4"; fi
    }
    bench F19 "CPU RK4 f64 throughput, SIMD, all threads" 'cpu rk4 f64 +64 instances: +([0-9.]+) M' "$BENCH_HOW: 64 speeds over 1700–2500 rad/s, 200 revolutions, 256 steps/rev, best of 3"
    bench F20 "CPU RK4 f32 throughput, SIMD, all threads" 'cpu rk4 f32 +64 instances: +([0-9.]+) M' "$BENCH_HOW: as F19, f32"
    bench F21 "CPU RK4 f64 throughput, scalar, 1 thread" 'cpu rk4 f64 scalar, 1 thread: +([0-9.]+) M' "$BENCH_HOW: 8 speeds, 50 revolutions, best of 2"
    v=$(grep -E 'cpu dop853' "$LOGS/throughput.log" | sed -nE 's/.*: +([0-9.]+) M accepted steps\/s, ([0-9.]+) accepted.*/\1 M accepted steps\/s, \2 accepted steps\/rev/p') || true
    row F22 "CPU DOP853 throughput, rtol 1e-10, all threads" "${v:-not measured: no dop853 line in the output of the benchmark}" "$BENCH_HOW: 64 speeds, 50 revolutions, one run"
    if [ $HAVE_GPU = 1 ]; then
        bench F23 "GPU RK4 f32 throughput ($GPU_SHORT)" 'gpu rk4 F32 +[0-9]+ instances x [0-9]+ revs: +([0-9.]+) M' "$BENCH_HOW: ensembles of $(grep -Eo 'gpu rk4 F32 +[0-9]+' "$LOGS/throughput.log" | awk '{print $4}' | paste -sd/ | sed 's#/# / #g') instances, best of 2 after a warm-up"
        bench F24 "GPU RK4 f64 throughput ($GPU_SHORT)" 'gpu rk4 F64 +[0-9]+ instances x [0-9]+ revs: +([0-9.]+) M' "$BENCH_HOW: as F23, f64"
    else
        for id in F23 F24; do row $id "GPU RK4 throughput" "not measured: no Vulkan adapter" "$BENCH_HOW"; done
    fi
else
    for id in F19 F20 F21 F22 F23 F24; do
        row $id "throughput benchmark" "not measured: cargo bench failed ($LOGS/throughput.err)" "$BENCH_HOW"
    done
fi

# ---------------------------------------------------------------- the table
T_END=$(date +%s)
CMD="bash benches/figures.sh"
[ -n "${SHARED_GIVEN:-}" ] && CMD="SHARED=$SHARED_GIVEN $CMD"
[ -n "$QUICK" ] && CMD="FIGURES_QUICK=1 $CMD"
TMP=$(mktemp "$(dirname "$OUTFILE")/.FIGURES.md.XXXXXX")
{
    echo "# Headline figures"
    echo
    if [ -n "$QUICK" ]; then
        echo "**QUICK RUN (FIGURES_QUICK=1): tiny shapes that check the script, not figures. Do not commit"
        echo "this file; run \`bash benches/figures.sh\` for the real table.**"
        echo
    fi
    echo "Written by \`$CMD\` (do not edit by hand; the docs quote these rows by ID, and"
    echo "\`python3 benches/check_figures.py\` checks the quotes)."
    echo
    echo "- Date: $(date -u '+%Y-%m-%d %H:%M UTC'); the script ran $(( (T_END - T_START) / 60 )) min $(( (T_END - T_START) % 60 )) s."
    echo "- Commit: $(git rev-parse --short=12 HEAD 2>/dev/null || echo unknown)$(git diff --quiet HEAD -- src shaders Cargo.toml Cargo.lock build.rs 2>/dev/null || echo ' with uncommitted changes to the sources')."
    echo "- CPU: $(grep -m1 'model name' /proc/cpuinfo | sed 's/.*: //') (family $(grep -m1 'cpu family' /proc/cpuinfo | sed 's/.*: //'), model $(grep -m1 '^model\s*:' /proc/cpuinfo | sed 's/.*: //'), stepping $(grep -m1 stepping /proc/cpuinfo | sed 's/.*: //')), $(nproc) cores$(grep -qw avx512f /proc/cpuinfo && echo ', AVX-512F'); $(awk '/MemTotal/ {printf "%.0f GiB", $2 / 1048576}' /proc/meminfo) memory."
    echo "- Toolchain: $(rustc -V), release profile; $(gcc --version | head -1); $(python3 -V)."
    echo "- GPU adapter as gpusweep reports it: $GPU_ADAPTER."
    echo
    echo "| ID | figure | value | how it is measured |"
    echo "|---|---|---|---|"
    sort -t $'\t' -k1.2n "$FIG/rows.tsv" | awk -F '\t' '{ for (i = 1; i <= 4; i++) gsub(/\|/, "\\|", $i); printf "| %s | %s | %s | %s |\n", $1, $2, $3, $4 }'
} > "$TMP"
chmod 644 "$TMP"
mv "$TMP" "$OUTFILE"
say "wrote $OUTFILE in $(( T_END - T_START )) s"
