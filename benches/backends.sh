#!/usr/bin/env bash
# A small sweep through every GPU API this machine offers (Vulkan, Metal, DX12, GL), timed, and
# its samples against the CPU f64 path and against the first API (issue 23):
#
#   bash benches/backends.sh [OUT_MD] [SPEEDS]
#
# Each API runs `gpusweep --speeds SPEEDS --backend gpu --gpu-backend API --precision f32` (with
# the default analysis) under /usr/bin/time -v, once with Mesa's shader cache off (cold) and
# twice with it (warm, the second timed); the CPU f64 path runs the same sweep with
# `--backend cpu`. An API with no adapter here is listed as such. OUT_MD (default
# docs/backends/README.md) gets the table; the runs stay in a temporary folder. GPUSWEEP_BIN
# picks the binary (default target/release/gpusweep, built here when missing).
set -euo pipefail
cd "$(dirname "$0")/.."
out_md=${1:-docs/backends/README.md}
speeds=${2:-2000:2400:10}
bin=${GPUSWEEP_BIN:-target/release/gpusweep}
[ -x "$bin" ] || cargo build --release --locked
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

run() {
    local name=$1; shift
    if /usr/bin/time -v -o "$work/$name.time" "$bin" --speeds "$speeds" --quiet --force \
        --out "$work/$name" "$@" > "$work/$name.log" 2>&1; then
        echo ok > "$work/$name.status"
    else
        echo failed > "$work/$name.status"
    fi
}

run cpu --backend cpu --precision f64
for api in vulkan metal dx12 gl; do
    # Cold: every pipeline compiled afresh (Mesa's disk cache off); warm: the second run with
    # the cache, as a user's later runs go. The warm run's files are the ones compared.
    MESA_SHADER_CACHE_DISABLE=true run "$api-cold" --backend gpu --gpu-backend "$api" --precision f32
    run "$api-prime" --backend gpu --gpu-backend "$api" --precision f32
    run "$api" --backend gpu --gpu-backend "$api" --precision f32
done

mkdir -p "$(dirname "$out_md")"
python3 - "$work" "$speeds" "$(git describe --always --dirty 2>/dev/null || echo unknown)" > "$out_md.tmp" <<'EOF'
import csv, json, os, re, sys
work, speeds, commit = sys.argv[1:4]

def samples(name):
    rows = list(csv.reader(open(os.path.join(work, name, "poincare.csv"))))
    head = rows[0]
    return head, [[float(v) for v in r] for r in rows[1:]]

def wall_rss(name):
    t = open(os.path.join(work, name + ".time")).read()
    wall = re.search(r"Elapsed \(wall clock\) time.*: (\S+)", t).group(1)
    parts = [float(p) for p in wall.split(":")]
    s = sum(p * 60 ** k for k, p in enumerate(reversed(parts)))
    rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
    return s, rss / 1024

def worst(a, b, cols):
    return max(abs(x[i] - y[i]) for x, y in zip(a, b) for i in cols)

head, cpu = samples("cpu")
disp = [i for i, n in enumerate(head) if n.endswith("_m") and not n.startswith("v")]
vel = [i for i, n in enumerate(head) if n.endswith("_m_s")]
print("# The GPU kernel through each API on this machine")
print()
print(f"Written by `benches/backends.sh` at {commit}: `gpusweep --speeds {speeds}` with the "
      "default analysis, `--backend gpu --gpu-backend API --precision f32` against "
      "`--backend cpu --precision f64` (the same fixed-step RK4 in f64). Differences are the "
      "largest over every Poincaré sample of poincare.csv (displacements in m, velocities in "
      "m/s); times and memory are whole-process figures from `/usr/bin/time -v` (warm: the second run "
      "with Mesa's shader cache; cold: the cache off, every pipeline compiled afresh).")
print()
print("| API | adapter | wall s, warm | wall s, cold | peak RSS MB | max \\|Δ\\| displacement "
      "from CPU f64, m | max \\|Δ\\| velocity, m/s | samples as the first API's |")
print("|---|---|---|---|---|---|---|---|")
w, r = wall_rss("cpu")
print(f"| CPU f64 (reference) | {os.cpu_count()} threads | {w:.2f} | | {r:.0f} | 0 | 0 | |")
first = None
for api in ["vulkan", "metal", "dx12", "gl"]:
    status = open(os.path.join(work, api + ".status")).read().strip()
    if status != "ok":
        log = open(os.path.join(work, api + ".log")).read().strip().splitlines()
        why = log[-1] if log else "failed"
        why = why.replace("|", "/")
        print(f"| {api} | none here: {why} | | | | | | |")
        continue
    h, s = samples(api)
    assert h == head and len(s) == len(cpu), api
    info = json.load(open(os.path.join(work, api, "run.json")))["backend"]
    w, r = wall_rss(api)
    same = ""
    if first is None:
        first = (api, s)
        same = "(first)"
    else:
        d = worst(s, first[1], range(len(head)))
        same = "byte-identical" if open(os.path.join(work, api, "poincare.csv")).read() == \
            open(os.path.join(work, first[0], "poincare.csv")).read() else f"max |Δ| {d:.2e}"
    cold, _ = wall_rss(api + "-cold")
    print(f"| {api} | {info['adapter']} ({info['device_type']}) | {w:.2f} | {cold:.2f} | {r:.0f} | "
          f"{worst(s, cpu, disp):.2e} | {worst(s, cpu, vel):.2e} | {same} |")
EOF
mv "$out_md.tmp" "$out_md"
cat "$out_md"
