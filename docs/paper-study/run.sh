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
run gamma   $G map --speeds $SPEEDS --param gamma=2e-6..50e-6:25 "${S[@]}" --force --out $D/gamma
# 1b. Finer around the best clearance of map 1 (8-14 um every 0.5 um).
run gamma-fine $G map --speeds $SPEEDS --param gamma=8e-6..14e-6:13 "${S[@]}" --force --out $D/gamma-fine
# 2. Unbalance 0.005-0.1 mm (log), at the preset clearance and at 10 um.
run e       $G map --speeds $SPEEDS --param e=5e-6..1e-4:14:log "${S[@]}" --force --out $D/e
run e-g10   $G map --speeds $SPEEDS --param e=5e-6..1e-4:14:log --config $D/configs/gamma10.toml "${S[@]}" --force --out $D/e-g10
# 3. Damping: bearing and disk damping, 0.1-4 times the preset (log), at 10 um.
run c_b-g10 $G map --speeds $SPEEDS --param c_b=105..4200:11:log --config $D/configs/gamma10.toml "${S[@]}" --force --out $D/c_b-g10
run c_p-g10 $G map --speeds $SPEEDS --param c_p=210..8400:11:log --config $D/configs/gamma10.toml "${S[@]}" --force --out $D/c_p-g10
# 4. Shaft stiffness 0.25-4 times the preset (log), at 10 um.
run k-g10   $G map --speeds $SPEEDS --param k=6.25e6..1e8:11:log --config $D/configs/gamma10.toml "${S[@]}" --force --out $D/k-g10
# 5. Diagnostics from a public implementation of Chen's model: cage ratio 0.186 (R_i = 14.623 mm
#    with R_o = 63.9 mm gives R_i/(R_i+R_o) = 0.18623 = (1 - 40.1/63.9)/2; only the ratio enters
#    the model) against 0.386, at the preset, at 10 um, and at gamma = 40 um with e = 0.05 mm.
run cage        $G map --speeds $SPEEDS --param R_i=14.623e-3,40.1e-3 "${S[@]}" --force --out $D/cage
run cage-g10    $G map --speeds $SPEEDS --param R_i=14.623e-3,40.1e-3 --config $D/configs/gamma10.toml "${S[@]}" --force --out $D/cage-g10
run cage-g40e05 $G map --speeds $SPEEDS --param R_i=14.623e-3,40.1e-3 --config $D/configs/gamma40-e005.toml "${S[@]}" --force --out $D/cage-g40e05

# 6. The clearance-only candidate (configs/gamma10.toml: gamma = 10 um, the best row of the
#    clearance map) in full: the analysed sweep on the main grid with the default schedule (500 +
#    200 revolutions, lambda1 from 200 doubled up to 3200), single speeds, a 3 x 3 grid of initial
#    conditions, and the basin map at 2290 rad/s where that grid found two attractors.
Q=$D/configs/gamma10.toml
run g10-sweep  $G --config $Q --speeds 1700:2500:0.5 --backend cpu --quiet --force --out $D/gamma10/sweep
run g10-orbits bash -c "for w in 1770 2060 2105 2400; do $G orbit --config $Q --speed \$w --force --out $D/gamma10/orbit-\$w; done"
run g10-ics    $G --config $Q --speeds 1700:2500:10 --ics grid:x_p=-60e-6..60e-6:3,y_p=-60e-6..60e-6:3 --backend cpu --quiet --force --out $D/gamma10/multi-ic
run g10-basin  $G basin --config $Q --speed 2290 --x x_p=-100e-6..60e-6:128 --y y_p=-120e-6..40e-6:128 --backend cpu --quiet --force --out $D/gamma10/basin-2290
# 7. Accuracy of the study's integrator at 10 um where the motion is regular: RK4 at 256
#    steps/rev against DOP853 (rtol 1e-11, atol 1e-16), x_p over 100 samples after 300 revolutions.
accuracy() {
    for w in 1770 2060 2400; do
        for m in rk4 adaptive; do
            $G --config $Q --speeds $w:$w:1 --method $m --rtol 1e-11 --atol 1e-16 --transient-revs 300 --record-revs 100 --no-analysis --backend cpu --quiet --force --out /tmp/paper-accuracy-$m-$w
        done
        python3 - "$w" <<'PY'
import csv, sys
w = sys.argv[1]
col = lambda m: [float(r["x_p_m"]) for r in csv.DictReader(open(f"/tmp/paper-accuracy-{m}-{w}/poincare.csv"))]
a, b = col("rk4"), col("adaptive")
print(f"{w} rad/s: max |x_p(RK4 256/rev) - x_p(DOP853 rtol 1e-11)| over {len(a)} samples = {max(abs(x - y) for x, y in zip(a, b)) * 1e9:.3f} nm")
PY
    done
}
if [ -z "${STEPS}" ] || [[ " ${STEPS} " == *" accuracy "* ]]; then accuracy | tee $D/gamma10/accuracy.txt; fi
# 8. The shipped preset (configs/paper-like.toml: gamma = 10 um, c_b = 459.2 N s/m, the row that
#    scores 5/5 in its full sweep too) in full, the same way.
P=configs/paper-like.toml
run paper-sweep  $G --config $P --speeds 1700:2500:0.5 --backend cpu --quiet --force --out $D/paper-like/sweep
run paper-orbits bash -c "for w in 1770 1790 2060 2120; do $G orbit --config $P --speed \$w --force --out $D/paper-like/orbit-\$w; done"
run paper-ics    $G --config $P --speeds 1700:2500:10 --ics grid:x_p=-60e-6..60e-6:3,y_p=-60e-6..60e-6:3 --backend cpu --quiet --force --out $D/paper-like/multi-ic
# The 3 x 3 grid found two regular attractors at 1930-1970 rad/s (a point-like set beside a torus
# 11-27 um across, both with lambda1 < -12 1/s): the basin map at 1960 rad/s.
run paper-basin  $G basin --config $P --speed 1960 --x x_p=-100e-6..60e-6:128 --y y_p=-120e-6..40e-6:128 --backend cpu --quiet --force --out $D/paper-like/basin-1960
# 9. The scores of every map and of the two full sweeps (scores.md).
if [ -z "${STEPS}" ] || [[ " ${STEPS} " == *" scores "* ]]; then
    python3 $D/score.py $D/{gamma,gamma-fine,e,e-g10,c_b-g10,c_p-g10,k-g10,cage,cage-g10,cage-g40e05}/map.csv $D/gamma10/sweep/summary.csv $D/paper-like/sweep/summary.csv > $D/scores.md
fi
# 10. What is not committed (regenerated by the steps above): the sweeps' poincare.csv (43-95 MB)
#     and bifurcation.svg (1-10 MB; the PNG stays), and each orbit's dense orbit.csv,
#     contact_force.csv and spectrum.csv (1-9 MB) and its SVG plots (the PNGs and orbit.json stay).
if [ -z "${STEPS}" ] || [[ " ${STEPS} " == *" prune "* ]]; then
    rm -f $D/{gamma10,paper-like}/{sweep,multi-ic}/{poincare.csv,bifurcation.svg}
    rm -f $D/{gamma10,paper-like}/orbit-*/{orbit.csv,contact_force.csv,spectrum.csv,*.svg}
fi
