#!/usr/bin/env python3
"""K of the 0-1 test and the share of power in the 20 strongest spectral lines of x_p, for the
one-speed folders weak_chaos.sh writes (docs/classification.md, "Weak chaos"). numpy only.

    python3 docs/classification/weak_chaos.py DIR [DIR ...]
"""
import csv
import sys

import numpy as np


def zero_one_k(phi, nc=100):
    # Gottwald & Melbourne's modified K, median over c, as src/analysis/indicators.rs does.
    phi = np.asarray(phi, float)
    n, mean = len(phi), float(np.mean(phi))
    ncut, ks = n // 10, []
    for i in range(nc):
        c = np.pi * (0.2 + 0.6 * (i + 0.5 * (5 ** 0.5 - 1)) / nc)
        j = np.arange(1, n + 1)
        p = np.concatenate([[0.0], np.cumsum(phi * np.cos(c * j))])
        q = np.concatenate([[0.0], np.cumsum(phi * np.sin(c * j))])
        m = np.arange(1, ncut + 1)
        d = np.array([np.mean((p[k:] - p[:-k]) ** 2 + (q[k:] - q[:-k]) ** 2) for k in m])
        d -= mean ** 2 * (1 - np.cos(m * c)) / (1 - np.cos(c))
        ks.append(np.corrcoef(m, d)[0, 1])
    return float(np.median(ks))


def line_share(x, top=20):
    power = np.abs(np.fft.rfft((x - np.mean(x)) * np.hanning(len(x)))) ** 2
    s = np.sort(power)[::-1]
    return float(s[:top].sum() / s.sum())


print("| speed (rad/s) | class | K (2000 samples) | power in the 20 strongest lines |")
print("|---|---|---|---|")
for d in sys.argv[1:]:
    x = np.array([float(r["x_p_m"]) for r in csv.DictReader(open(f"{d}/poincare.csv"))])
    s = next(csv.DictReader(open(f"{d}/summary.csv")))
    print(f"| {s['omega_rad_s']} | {s['motion']} | {zero_one_k(x):.2f} | {100 * line_share(x):.1f} % |")
