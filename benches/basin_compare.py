#!/usr/bin/env python3
"""Compares an early-stopped basin with the full-length basin of the same grid.

Usage: basin_compare.py EARLY_DIR FULL_DIR SVG_OUT [LABEL]

Reads basin.csv and basin.json of both runs (gpusweep basin, with and without --full-length) and
prints one JSON line: the grid, the label agreement, how many differing points lie on the basin
boundary (a differently labelled 8-neighbour in the full-length labels), both uncertainty
exponents with their standard errors, and the early-stop record. Writes SVG_OUT: the full-length
basin, each attractor in its own grey, every point whose label differs marked in red (standard
library only, so that it runs wherever the benchmark does).
"""

import csv
import json
import os
import sys
import tempfile


def labels(d):
    with open(os.path.join(d, "basin.csv")) as f:
        rows = list(csv.DictReader(f))
    nx = max(int(r["i"]) for r in rows) + 1
    ny = max(int(r["j"]) for r in rows) + 1
    grid = [[0] * nx for _ in range(ny)]
    for r in rows:
        grid[int(r["j"])][int(r["i"])] = int(r["attractor"])
    return grid, nx, ny


def on_boundary(g, i, j, nx, ny):
    here = g[j][i]
    return any(
        g[q][p] != here
        for p in range(max(0, i - 1), min(nx, i + 2))
        for q in range(max(0, j - 1), min(ny, j + 2))
    )


def svg(full, diff, nx, ny, title):
    cell = max(1, 512 // max(nx, ny))
    w, h = nx * cell, ny * cell
    greys = ["#d9d9d9", "#8c8c8c", "#bdbdbd", "#525252", "#f0f0f0", "#737373"]
    out = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h + 40}" '
        f'viewBox="0 0 {w} {h + 40}">',
        f'<text x="4" y="16" font-family="sans-serif" font-size="13">{title}</text>',
        f'<text x="4" y="34" font-family="sans-serif" font-size="11">grey: full-length '
        f"attractor; red: label differs ({len(diff)} points); y grows upwards</text>",
        f'<g transform="translate(0,40)">',
    ]
    for j in range(ny):
        y = (ny - 1 - j) * cell  # row j = 0 (the lowest y) at the bottom
        i = 0
        while i < nx:
            # One rectangle per run of equal labels along the row: the file grows with the
            # boundary, not with the grid.
            k = i
            while k < nx and full[j][k] == full[j][i]:
                k += 1
            c = greys[full[j][i] % len(greys)]
            out.append(
                f'<rect x="{i * cell}" y="{y}" width="{(k - i) * cell}" height="{cell}" fill="{c}"/>'
            )
            i = k
    for i, j in diff:
        y = (ny - 1 - j) * cell
        out.append(
            f'<rect x="{i * cell}" y="{y}" width="{max(cell, 2)}" height="{max(cell, 2)}" '
            f'fill="#e41a1c"/>'
        )
    out.append("</g></svg>")
    return "\n".join(out) + "\n"


def main():
    early_dir, full_dir, svg_out = sys.argv[1:4]
    title = sys.argv[4] if len(sys.argv) > 4 else "early stop vs full length"
    early, nx, ny = labels(early_dir)
    full, fx, fy = labels(full_dir)
    if (nx, ny) != (fx, fy):
        sys.exit(f"basin_compare.py: grids differ: {nx}x{ny} and {fx}x{fy}")
    diff = [(i, j) for j in range(ny) for i in range(nx) if early[j][i] != full[j][i]]
    boundary = sum(on_boundary(full, i, j, nx, ny) for i, j in diff)
    recs = {}
    for name, d in (("early", early_dir), ("full", full_dir)):
        with open(os.path.join(d, "basin.json")) as f:
            recs[name] = json.load(f)
    n = nx * ny
    a_e, s_e = recs["early"]["uncertainty_exponent"], recs["early"]["uncertainty_exponent_std_err"]
    a_f, s_f = recs["full"]["uncertainty_exponent"], recs["full"]["uncertainty_exponent_std_err"]
    within = None
    if a_e is not None and a_f is not None:
        err = max(s_e or 0.0, s_f or 0.0)
        within = abs(a_e - a_f) <= err or abs(a_e - a_f) < 1e-9
    print(
        json.dumps(
            {
                "grid": f"{nx}x{ny}",
                "points": n,
                "differ": len(diff),
                "agreement_pct": 100.0 * (n - len(diff)) / n,
                "differ_on_boundary": boundary,
                "boundary_points_full": sum(
                    on_boundary(full, i, j, nx, ny) for j in range(ny) for i in range(nx)
                ),
                "uncertainty_exponent_early": [a_e, s_e],
                "uncertainty_exponent_full": [a_f, s_f],
                "exponent_within_error": within,
                "early_stop": recs["early"]["early_stop"],
                "attractors_early": [(a["motion"], a["ics"]) for a in recs["early"]["attractors"]],
                "attractors_full": [(a["motion"], a["ics"]) for a in recs["full"]["attractors"]],
            }
        )
    )
    # Written under a temporary name and renamed, as the program writes its files.
    d = os.path.dirname(os.path.abspath(svg_out))
    with tempfile.NamedTemporaryFile("w", dir=d, delete=False, suffix=".tmp") as f:
        f.write(svg(full, diff, nx, ny, title))
    os.chmod(f.name, 0o644)  # a temporary file is private; the figure is not
    os.replace(f.name, svg_out)


if __name__ == "__main__":
    main()
