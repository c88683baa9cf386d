#!/usr/bin/env bash
# The classification against long references (docs/classification.md): for three
# configurations, the 161 speeds 1700:2500:5 rad/s from rest, classified with the default
# schedule (500 transient + 200 recorded revolutions, lambda1 from 200 revolutions doubled up
# to 3200 while open) and with a long one (1000 recorded, lambda1 from 3200 revolutions, so the
# psi-curve and 0-1 tests see 2000 samples of x_p). Then agree.py compares them and writes
# refs.md. Run from the repository root:  bash docs/classification/refs.sh   (about 4 min on 2
# cores). Only the summary.csv files are kept (under target/classification-refs).
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ -z "${GPUSWEEP:-}" ]; then cargo build --release --locked -q; fi
G=${GPUSWEEP:-target/release/gpusweep}
W=target/classification-refs
mkdir -p $W
printf '[bearing]\ngamma = 20e-6\n' > $W/gamma20.toml
for c in paper-like:configs/paper-like.toml g20:$W/gamma20.toml g40e05:docs/paper-study/configs/gamma40-e005.toml; do
    n=${c%%:*}; f=${c#*:}
    $G --config $f --speeds 1700:2500:5 --backend cpu --quiet --force --out $W/$n-short
    $G --config $f --speeds 1700:2500:5 --backend cpu --quiet --record-revs 1000 \
        --lyapunov-revs 3200 --lyapunov-max-revs 3200 --force --out $W/$n-long
    rm -f $W/$n-{short,long}/poincare.csv
done
python3 docs/classification/agree.py $W paper-like g20 g40e05 > docs/classification/refs.md
cat docs/classification/refs.md
