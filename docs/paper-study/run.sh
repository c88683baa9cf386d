#!/usr/bin/env bash
# Every map and run behind docs/paper-study/README.md, in order. Run from the repository root:
#   bash docs/paper-study/run.sh [STEP...]
# with no STEP for all of them. Each step writes docs/paper-study/<name>/ (map.csv, the map
# plots, run.json with the exact command and config, index.html). CPU, f64 RK4, 256 steps/rev.
set -euo pipefail
cd "$(dirname "$0")/../.."
# GPUSWEEP=path runs a given binary (the study's own runs used a copy, so that builds in the tree
# could go on meanwhile); otherwise the tree's release build.
if [ -z "${GPUSWEEP:-}" ]; then
    cargo build --release --locked -q
fi
G=${GPUSWEEP:-target/release/gpusweep}
D=docs/paper-study
# Map schedule: 400 transient + 200 recorded revolutions, λ1 from 200 revolutions, doubled while
# its verdict is open up to 1600. Speeds 1700-2500 rad/s every 10 rad/s.
S=(--transient-revs 400 --record-revs 200 --lyapunov-revs 200 --lyapunov-max-revs 1600 --backend cpu --quiet)
SPEEDS=1700:2500:10

STEPS="${*:-}"

run() {
    local name=$1; shift
    if [ -z "${STEPS}" ] || [[ " ${STEPS} " == *" ${name} "* ]]; then
        echo "== ${name}: $*" >&2
        /usr/bin/time -f "${name}: %e s wall, %M KiB peak" "$@"
    fi
}

# 1. Clearance, the main control named by the literature: 2-50 um.
run gamma   $G map --speeds $SPEEDS --param gamma=2e-6..50e-6:25 "${S[@]}" --out $D/gamma
# 1b. Finer around the best clearance of map 1 (8-14 um every 0.5 um).
run gamma-fine $G map --speeds $SPEEDS --param gamma=8e-6..14e-6:13 "${S[@]}" --out $D/gamma-fine
# 2. Unbalance 0.005-0.1 mm (log), at the preset clearance and at 10 um.
run e       $G map --speeds $SPEEDS --param e=5e-6..1e-4:14:log "${S[@]}" --out $D/e
run e-g10   $G map --speeds $SPEEDS --param e=5e-6..1e-4:14:log --config $D/configs/gamma10.toml "${S[@]}" --out $D/e-g10
# 3. Damping: bearing and disk damping, 0.1-4 times the preset (log), at 10 um.
run c_b-g10 $G map --speeds $SPEEDS --param c_b=105..4200:11:log --config $D/configs/gamma10.toml "${S[@]}" --out $D/c_b-g10
run c_p-g10 $G map --speeds $SPEEDS --param c_p=210..8400:11:log --config $D/configs/gamma10.toml "${S[@]}" --out $D/c_p-g10
# 4. Shaft stiffness 0.25-4 times the preset (log), at 10 um.
run k-g10   $G map --speeds $SPEEDS --param k=6.25e6..1e8:11:log --config $D/configs/gamma10.toml "${S[@]}" --out $D/k-g10
# 5. Diagnostics from a public implementation of Chen's model: cage ratio 0.186 (R_i = 14.623 mm
#    with R_o = 63.9 mm gives R_i/(R_i+R_o) = 0.18623 = (1 - 40.1/63.9)/2; only the ratio enters
#    the model) against 0.386, at the preset, at 10 um, and at gamma = 40 um with e = 0.05 mm.
run cage        $G map --speeds $SPEEDS --param R_i=14.623e-3,40.1e-3 "${S[@]}" --out $D/cage
run cage-g10    $G map --speeds $SPEEDS --param R_i=14.623e-3,40.1e-3 --config $D/configs/gamma10.toml "${S[@]}" --out $D/cage-g10
run cage-g40e05 $G map --speeds $SPEEDS --param R_i=14.623e-3,40.1e-3 --config $D/configs/gamma40-e005.toml "${S[@]}" --out $D/cage-g40e05
