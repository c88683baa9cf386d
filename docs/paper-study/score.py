#!/usr/bin/env python3
"""Scores each row of gpusweep regime maps (map.csv over speed x one parameter) against the
paper's five claims about its speed sweep, and prints one Markdown table per map.

    python3 docs/paper-study/score.py docs/paper-study/gamma/map.csv [more map.csv ...]

A sweep's summary.csv is scored too, as one row.

Each claim is scored twice. "strict" reads gpusweep's classes as they are. "as plotted" reads
them as a Poincare map drawn over ~100 um shows them, the way the paper's figures were read: a
single closed curve smaller than POINT_UM looks like a point (period-1), and a torus of k
separate small curves looks like k points (period-k). The model forces at two incommensurate
frequencies (unbalance at w, varying compliance at N_b w_c = 3.08 w), so an exact period-k
response does not exist in it; the strict reading can only find period-k where the
varying-compliance ripple is below the classifier's tolerance.

The claims (paper, section 3, read going down in speed) and how each is tested on a map row:

  C1  period-1 at the high end            the top speed (2500 rad/s) is period-1, and so are
                                          at least 3 of the 5 highest speeds
  C2  going down: quasi-periodic, then    below the highest period-1 speed of 2070-2500 rad/s
      chaos (2070-2500 rad/s)             there is a quasi-periodic cell, and below that a
                                          chaotic one, all above 2060 rad/s
  C3  reverse Hopf to period-2 at 2060,   a period-2 cell within 2050-2070 rad/s whose
      smaller amplitude                   Poincare-set extent is below the median over
                                          2080-2300 rad/s
  C4  closed curves, large amplitudes,    at least half of 1740-1930 rad/s quasi-periodic, with
      1736-1938 rad/s                     a median Poincare-set extent larger than over
                                          2100-2500 rad/s
  C5  period-7 character near 1770        a 7-piece torus or period-7 within 1750-1790 rad/s

Only the standard library is used, so it runs wherever python3 does.
"""
import csv
import statistics
import sys


def load(path):
    """Rows and parameter columns of a map.csv, or of a sweep's summary.csv (one row of cells,
    the initial condition 0; its extent from x_p_min_m and x_p_max_m)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if "x_p_min_m" in rows[0]:
        rows = [r for r in rows if r["ic"] == "0"]
        for r in rows:
            r["x_p_extent_m"] = str(float(r["x_p_max_m"] or "nan") - float(r["x_p_min_m"] or "nan"))
        return rows, []
    param_cols = [c for c in rows[0].keys() if c not in ("omega_rad_s",) and c not in MAP_COLS]
    return rows, param_cols


MAP_COLS = {"motion", "period", "pieces", "lyapunov_1_s", "lyapunov_std_err_1_s", "x_p_extent_m",
            "peak_force_N", "peak_ball_load_N", "contact_loss", "attractors"}


def cells_by_row(rows, param_cols):
    out = {}
    for r in rows:
        key = tuple(r[c] for c in param_cols)
        out.setdefault(key, []).append(r)
    for v in out.values():
        v.sort(key=lambda r: float(r["omega_rad_s"]))
    return out


def speed(r):
    return float(r["omega_rad_s"])


# A closed curve smaller than this (x_p extent, um) is drawn as a point.
POINT_UM = 1.0


def extent_um(r):
    return float(r["x_p_extent_m"]) * 1e6


def is_p(r, k, plotted):
    if r["motion"] == f"period-{k}":
        return True
    if not plotted or r["motion"] != "quasi-periodic":
        return False
    return r["pieces"] == str(k) and (k > 1 or extent_um(r) < POINT_UM)


def median_extent(rs):
    return statistics.median(extent_um(r) for r in rs) if rs else 0.0


def within(cells, lo, hi):
    return [r for r in cells if lo - 1e-9 <= speed(r) <= hi + 1e-9]


def score(cells, plotted):
    top = within(cells, 2500, 2500)
    high5 = sorted(cells, key=speed)[-5:]
    c1 = bool(top) and is_p(top[0], 1, plotted) and sum(is_p(r, 1, plotted) for r in high5) >= 3

    band = within(cells, 2070, 2500)
    p1 = [speed(r) for r in band if is_p(r, 1, plotted)]
    c2 = False
    if p1:
        qp = [speed(r) for r in band if r["motion"] == "quasi-periodic" and not is_p(r, 1, plotted) and speed(r) < max(p1)]
        if qp:
            c2 = any(r["motion"] == "chaotic" and speed(r) < max(qp) for r in band)

    ref = median_extent(within(cells, 2080, 2300))
    c3 = any(is_p(r, 2, plotted) and extent_um(r) < ref for r in within(cells, 2050, 2070))

    low = within(cells, 1740, 1930)
    c4 = bool(low) and sum(r["motion"] == "quasi-periodic" for r in low) >= len(low) / 2 and median_extent(low) > median_extent(within(cells, 2100, 2500))

    c5 = any((r["motion"] == "quasi-periodic" and r["pieces"] == "7") or is_p(r, 7, False) for r in within(cells, 1750, 1790))
    return [c1, c2, c3, c4, c5]


def summary(cells):
    counts = {}
    for r in cells:
        m = r["motion"]
        if m == "quasi-periodic" and r["pieces"] not in ("", "0", "1"):
            m = f"QP-{r['pieces']}"
        counts[m] = counts.get(m, 0) + 1
    return ", ".join(f"{k} {v}" for k, v in sorted(counts.items(), key=lambda kv: -kv[1]))


def main(paths):
    for path in paths:
        rows, params = load(path)
        print(f"\n### {path}\n")
        print(f"| {', '.join(params)} | strict C1-C5 | strict | as plotted C1-C5 | as plotted | cells by class |")
        print("|---|---|---|---|---|---|")
        for key, cells in sorted(cells_by_row(rows, params).items(), key=lambda kv: [float(v) for v in kv[0]]):
            marks = []
            for plotted in (False, True):
                s = score(cells, plotted)
                marks += ["".join("✓" if x else "·" for x in s), f"{sum(s)}/5"]
            print(f"| {', '.join(f'{float(v):.4g}' for v in key) or 'sweep'} | {' | '.join(marks)} | {summary(cells)} |")


if __name__ == "__main__":
    main(sys.argv[1:])
