#!/usr/bin/env bash
# Weak chaos under strong lines (docs/classification.md): configs/paper-like.toml at three speeds
# the long references left lyapunov-vs-0-1 and at three chaotic ones, 2000 samples each; K and
# the line share from weak_chaos.py, and the leading exponents from the variational equations
# (orbit --lyapunov-spectrum 2, 3200 revolutions). Run from the repository root (about 3 min on
# 2 cores):  bash docs/classification/weak_chaos.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ -z "${GPUSWEEP:-}" ]; then cargo build --release --locked -q; fi
G=${GPUSWEEP:-target/release/gpusweep}
W=target/classification-weak-chaos
mkdir -p $W
PY=${PYTHON:-python3}
dirs=()
for w in 1977.5 2233.5 2268 2110 2135.5 2179; do
    $G --config configs/paper-like.toml --speeds $w:$w:1 --record-revs 2000 --lyapunov-revs 3200 \
        --lyapunov-max-revs 3200 --backend cpu --quiet --force --out $W/sweep-$w
    dirs+=($W/sweep-$w)
done
$PY docs/classification/weak_chaos.py "${dirs[@]}"
echo
echo "| speed (rad/s) | λ1 two-trajectory (1/s) | leading exponents, variational (1/s) |"
echo "|---|---|---|"
for w in 1977.5 2233.5 2268; do
    $G orbit --config configs/paper-like.toml --speed $w --lyapunov-spectrum 2 --lyapunov-revs 3200 \
        --lyapunov-max-revs 3200 --quiet --out $W/orbit-$w > /dev/null
    python3 -c "import json; j = json.load(open('$W/orbit-$w/orbit.json')); print(f\"| $w | {j['lyapunov_1_s']:.2f} ± {j['lyapunov_std_err_1_s']:.2f} | {', '.join(f'{v:.2f}' for v in j['lyapunov_spectrum_1_s'])} |\")"
done
