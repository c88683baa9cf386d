#!/usr/bin/env bash
# The Python module against the CLI on the main job (--speeds 1700:2500:0.5, the embedded
# default), side by side on one machine: the two in turn, RUNS times each, every run timed as a
# whole process by GNU time (/usr/bin/time -v: wall clock and peak resident memory); medians and
# the ratio of the medians into docs/python/overhead.md. Also `import gpusweep` alone.
#
#   bash benches/python_overhead.sh [RUNS]      (default 3; the binary from cargo build --release,
#                                                the module from target/python-venv or $PYTHON)
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-3}"
exe=target/release/gpusweep
py="${PYTHON:-target/python-venv/bin/python}"
[ -x "$exe" ] || { echo "benches/python_overhead.sh: build $exe first (cargo build --release)" >&2; exit 1; }
"$py" -c "import gpusweep" || { echo "benches/python_overhead.sh: $py cannot import gpusweep (pip install ./python)" >&2; exit 1; }
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

# One timed run of "$@": prints "wall_s peak_kb".
timed() {
    /usr/bin/time -v -o "$work/time" "$@" >/dev/null 2>"$work/err" || { cat "$work/err" >&2; exit 1; }
    local wall rss
    wall="$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$work/time" |
        awk -F: '{ if (NF == 3) print $1*3600 + $2*60 + $3; else print $1*60 + $2 }')"
    rss="$(awk -F': ' '/Maximum resident set size/ {print $2}' "$work/time")"
    echo "$wall $rss"
}

cli=(env "$exe" --speeds 1700:2500:0.5 --out "$work/cli" --force --quiet)
module=("$py" -c "import gpusweep; gpusweep.sweep(speeds=(1700, 2500, 0.5), out='$work/py', force=True, progress=False)")
imp=("$py" -c "import gpusweep")

: >"$work/cli.txt"; : >"$work/py.txt"; : >"$work/imp.txt"
timed "${cli[@]}" >/dev/null   # warm-up: page cache, Mesa's shader cache
timed "${module[@]}" >/dev/null
for _ in $(seq "$runs"); do
    timed "${cli[@]}" >>"$work/cli.txt"
    timed "${module[@]}" >>"$work/py.txt"
    timed "${imp[@]}" >>"$work/imp.txt"
done
for f in poincare.csv summary.csv regimes.csv attractors.csv; do
    cmp -s "$work/cli/$f" "$work/py/$f" || { echo "benches/python_overhead.sh: $f differs" >&2; exit 1; }
done

calc() { awk "BEGIN { print $1 }"; }
median() { sort -g | awk '{ v[NR] = $1 } END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
col() { awk -v c="$2" '{ print $c }' "$work/$1.txt" | median; }
cw="$(col cli 1)"; pw="$(col py 1)"; iw="$(col imp 1)"
cm="$(col cli 2)"; pm="$(col py 2)"; im="$(col imp 2)"
backend="$("$py" -c "import json; print(json.load(open('$work/py/run.json'))['backend']['kind'])")"
cpu="$(awk -F': ' '/model name/ {print $2; exit}' /proc/cpuinfo)"

mkdir -p docs/python
{
    echo "# The Python module against the CLI on the main job"
    echo
    echo "Written by \`benches/python_overhead.sh $runs\` on $(date -u +%Y-%m-%d): $cpu, $(nproc) cores,"
    echo "Python $("$py" -c 'import sys; print(sys.version.split()[0])'), backend \`$backend\`."
    echo "Each figure is the median of $runs runs, the two commands in turn, each timed as a whole"
    echo "process by GNU time (\`/usr/bin/time -v\`)."
    echo
    echo "- CLI: \`gpusweep --speeds 1700:2500:0.5 --quiet\`"
    echo "- module: \`python -c \"import gpusweep; gpusweep.sweep(speeds=(1700, 2500, 0.5), progress=False)\"\`"
    echo "  (the samples kept in memory as numpy arrays, as by default)"
    echo
    echo "| | wall (s) | peak memory (MB) |"
    echo "|---|---|---|"
    printf '| CLI | %.2f | %.1f |\n' "$cw" "$(calc "$cm / 1024")"
    printf '| module | %.2f | %.1f |\n' "$pw" "$(calc "$pm / 1024")"
    printf '| module / CLI | %.3f | %.2f |\n' "$(calc "$pw / $cw")" "$(calc "$pm / $cm")"
    printf '| `import gpusweep` alone | %.2f | %.1f |\n' "$iw" "$(calc "$im / 1024")"
    echo
    echo "poincare.csv, summary.csv, regimes.csv and attractors.csv of the two runs are byte-identical"
    echo "(the script checks them)."
} >docs/python/overhead.md
cat docs/python/overhead.md
