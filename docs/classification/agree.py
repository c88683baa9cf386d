#!/usr/bin/env python3
"""Compares the default-schedule classes of refs.sh with its long references and prints
refs.md: per configuration the agreement count, the cells where either side is undetermined,
every disagreement with both sides' evidence, and the flip rate over 2100-2290 rad/s.

    python3 docs/classification/agree.py WORKDIR NAME [NAME ...]
"""
import csv
import sys
from collections import Counter


def load(path):
    with open(path, newline="") as f:
        return {float(r["omega_rad_s"]): r for r in csv.DictReader(f) if r["ic"] == "0"}


def evidence(r):
    return (f"{r['motion']} ({r['decided_by']}; λ1 {float(r['lyapunov_1_s']):.2f} ± "
            f"{float(r['lyapunov_std_err_1_s']):.2f} 1/s over {r['lyapunov_revs']} rev, "
            f"K {float(r['zero_one_k']):.2f}, roughness {r['psi_roughness'] or '-'})")


def flips(d, lo=2100, hi=2290):
    ws = [w for w in sorted(d) if lo <= w <= hi]
    return sum(d[a]["motion"] != d[b]["motion"] for a, b in zip(ws, ws[1:])), len(ws) - 1


work, names = sys.argv[1], sys.argv[2:]
print("# Default-schedule classes against long references\n")
print("Made by `bash docs/classification/refs.sh` (the table and lists below are its output).\n")
print("| configuration | speeds | both determined | agree | disagree | short undetermined | "
      "long undetermined | flips 2100-2290 short | flips long |")
print("|---|---|---|---|---|---|---|---|---|")
details = []
for n in names:
    s, l = load(f"{work}/{n}-short/summary.csv"), load(f"{work}/{n}-long/summary.csv")
    c = Counter()
    dis = []
    for w in sorted(s):
        a, b = s[w]["motion"], l[w]["motion"]
        if b == "undetermined":
            c["long undetermined"] += 1
        elif a == "undetermined":
            c["short undetermined"] += 1
        elif a == b:
            c["agree"] += 1
        else:
            c["disagree"] += 1
            dis.append(w)
    both = c["agree"] + c["disagree"]
    fs, fl = flips(s), flips(l)
    print(f"| {n} | {len(s)} | {both} | {c['agree']} | {c['disagree']} | "
          f"{c['short undetermined']} | {c['long undetermined']} | {fs[0]}/{fs[1]} | {fl[0]}/{fl[1]} |")
    details.append((n, dis, s, l))
for n, dis, s, l in details:
    print(f"\n## {n}: the disagreements\n")
    for w in dis:
        print(f"- {w:g} rad/s: default {evidence(s[w])}; long {evidence(l[w])}")
    und = Counter(r["decided_by"] for r in l.values() if r["motion"] == "undetermined")
    print(f"\nLong references undetermined, by reason: "
          + ", ".join(f"{k} {v}" for k, v in und.most_common()))
