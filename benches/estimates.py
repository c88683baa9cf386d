#!/usr/bin/env python3
"""The printed estimate against what each command uses: peak memory, output and checkpoint.

Runs the release binary on shapes of every command (sweep, map, basin, orbit) and prints one
Markdown row per shape: the estimate line's memory, output and checkpoint beside the peak
resident set (`/usr/bin/time -f %M`), the bytes written under --out (the checkpoint excluded)
and the checkpoint's size when the run is about to remove it (the run is killed by strace at
its first unlink, which is the checkpoint's first part once the files are written; a second run of the same shape, so the figure is the
largest the checkpoint gets). The ratio column is estimate / measured.

    python3 benches/estimates.py [path/to/gpusweep] [--gpu]

--gpu adds the first sweep shapes on the Vulkan adapter (lavapipe in CI); ONLY=map (or sweep,
basin, orbit) runs one command's shapes. Needs strace and GNU time.
"""

import os
import re
import shutil
import subprocess
import sys
import tempfile

BIN = next((a for a in sys.argv[1:] if not a.startswith("--")), "target/release/gpusweep")
GPU = "--gpu" in sys.argv

SHAPES = [
    ("sweep", "101 speeds, defaults", ["--speeds", "2000:2100:1"]),
    ("sweep", "161 speeds 1700:2500:5, defaults", ["--speeds", "1700:2500:5"]),
    (
        "sweep",
        "201 speeds, 50 recorded",
        ["--speeds", "2000:2020:0.1", "--transient-revs", "50", "--record-revs", "50"],
    ),
    (
        "sweep",
        "41 speeds, no analysis, 2000 recorded",
        ["--speeds", "2000:2040:1", "--record-revs", "2000", "--no-analysis"],
    ),
    (
        "sweep",
        "51 speeds x 4 ICs",
        ["--speeds", "2000:2050:1", "--ics", "grid:x_p=-20e-6..20e-6:2,y_p=-20e-6..20e-6:2"],
    ),
    (
        "map",
        "11 speeds x 4 gamma",
        ["map", "--speeds", "2000:2100:10", "--param", "gamma=5e-6..8e-6:4"],
    ),
    (
        "map",
        "21 speeds x 8 gamma",
        ["map", "--speeds", "2000:2200:10", "--param", "gamma=4e-6..9e-6:8"],
    ),
    (
        "basin",
        "12 x 12",
        ["basin", "--speed", "2000", "--x", "x_p=-60e-6..60e-6:12", "--y", "y_p=-60e-6..60e-6:12"],
    ),
    (
        "basin",
        "24 x 16",
        ["basin", "--speed", "2400", "--x", "x_p=-60e-6..60e-6:24", "--y", "y_p=-60e-6..60e-6:16"],
    ),
    (
        "basin",
        "48 x 48 at a torus (2407.5 rad/s)",
        ["basin", "--speed", "2407.5", "--x", "x_p=-60e-6..60e-6:48", "--y", "y_p=-60e-6..60e-6:48"],
    ),
    ("orbit", "defaults", ["orbit", "--speed", "2000"]),
    ("orbit", "spectrum K=4", ["orbit", "--speed", "2394.5", "--lyapunov-spectrum", "4"]),
    ("orbit", "--dense-revs 1024", ["orbit", "--speed", "2000", "--dense-revs", "1024"]),
]

UNITS = {"kB": 1e3, "MB": 1e6, "GB": 1e9}


def figure(line, before):
    """The byte figure printed just before `before` in the estimate line."""
    m = re.search(r"([0-9.]+) (kB|MB|GB) " + re.escape(before), line)
    return float(m.group(1)) * UNITS[m.group(2)] if m else None


def written(out):
    total = 0
    for dirpath, dirs, files in os.walk(out):
        dirs[:] = [d for d in dirs if d != ".gpusweep-parts"]
        total += sum(os.lstat(os.path.join(dirpath, f)).st_size for f in files)
    return total


def checkpoint_at_removal(args, out):
    """The checkpoint's bytes when the run first unlinks a file in it (strace kills it there)."""
    cp = os.path.join(out, ".gpusweep-parts")
    subprocess.run(
        ["strace", "-f", "-qq", "-o", "/dev/null", "-e", "trace=unlink,unlinkat",
         "-e", "inject=unlink,unlinkat:signal=KILL:when=1", BIN, *args, "--out", out, "--quiet"],
        capture_output=True,
    )
    if not os.path.isdir(cp):
        return 0
    return sum(os.lstat(os.path.join(cp, f)).st_size for f in os.listdir(cp))


def main():
    root = tempfile.mkdtemp(prefix="estimates.")
    only = os.environ.get("ONLY")  # one command's shapes: ONLY=basin
    chosen = [sh for sh in SHAPES if only in (None, sh[0])]
    shapes = [(c, w, a + ["--backend", "cpu"] if c != "orbit" else a) for c, w, a in chosen]
    if GPU:
        shapes += [(c, w + ", lavapipe", a + ["--backend", "gpu"]) for c, w, a in SHAPES
                   if c in ("sweep", "map", "basin")][:4]
    print("| command | shape | memory est / peak | ratio | output est / written | ratio "
          "| checkpoint est / at removal | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    worst = 1.0
    for k, (command, what, args) in enumerate(shapes):
        out = os.path.join(root, f"s{k}")
        r = subprocess.run(["/usr/bin/time", "-f", "PEAK %M", BIN, *args, "--out", out],
                           capture_output=True, text=True)
        if r.returncode != 0:
            print(f"| {command} | {what} | failed: {r.stderr.strip()[-300:]} |")
            continue
        line = next((l for l in r.stderr.splitlines() if "estimate:" in l), "")
        peak = int(re.search(r"PEAK (\d+)", r.stderr).group(1)) * 1024
        mem, output = figure(line, "of memory"), figure(line, "of output")
        if mem is None or output is None:
            print(f"| {command} | {what} | no estimate printed |")
            worst = float("inf")
            continue
        got = written(out)
        cp_est = figure(line, "of checkpoint")
        cells = [f"{mem/1e6:.1f} / {peak/1e6:.1f} MB", mem / peak,
                 f"{output/1e6:.3f} / {got/1e6:.3f} MB", output / got]
        ratios = [mem / peak, output / got]
        if cp_est is not None and command != "orbit":
            shutil.rmtree(out)
            cp = checkpoint_at_removal(args, out)
            cells += [f"{cp_est/1e6:.3f} / {cp/1e6:.3f} MB", cp_est / cp if cp else float("nan")]
            if cp:
                ratios.append(cp_est / cp)
        else:
            cells += ["none", ""]
        shutil.rmtree(out, ignore_errors=True)
        worst = max([worst] + [max(r, 1 / r) for r in ratios])
        row = [command, what] + [f"{c:.2f}" if isinstance(c, float) else c for c in cells]
        print("| " + " | ".join(row) + " |", flush=True)
    shutil.rmtree(root, ignore_errors=True)
    print(f"\nworst ratio (either way): {worst:.2f}")
    return 0 if worst <= 1.3 else 1


if __name__ == "__main__":
    sys.exit(main())
