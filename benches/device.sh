#!/usr/bin/env bash
# The device check for a machine with a real GPU (issue 10, item 8), in two halves:
#
#   bash benches/device.sh prepare      # here: release build, stripped binaries in target/device/
#   bash benches/device.sh run [OUT]    # on the GPU machine, from the repository root
#
# `run` uses target/device/ (carry it to the device machine; the stripped binaries are ~15 MB
# in all) and needs no toolchain or network there. It prints the adapter, then runs, each under
# a time limit:
#   1. the throughput benchmark, f32 and f64, at 10^3, 10^4, 10^5 and 10^6 instances;
#   2. the main sweep with analysis (--speeds 1700:2500:0.5 --backend gpu);
#   3. a 512 x 512 basin (the benchmark's --basin 512 gpu);
#   4. the main sweep on every GPU (--devices all), and a device fault then --resume;
#   5. the GPU accuracy tests (tests/gpu.rs, CI=true: a missing adapter or f64 fails), then the
#      main sweep through every API the machine offers (Vulkan, GL) and the GPU tests on GL;
#   6. the host's CPU path: the kernel's square-root bound and the fraction reached (throughput
#      --bound), and the main sweep on --backend cpu (one integration per instance: the run's
#      tail holds λ1's first round and the dense windows).
# It writes OUT/device.json (OUT defaults to $OUT, else ./device-out) with every figure printed,
# each step's wall time and exit status, and the logs beside it. Budget: under 8 minutes on an
# H100. Record what it printed in docs/PERFORMANCE.md. DEVICE_QUICK=1 shrinks every step (a dry
# run on lavapipe: small ensembles, a 20 rad/s sweep, a 64 x 64 basin).
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=target/device

prepare() {
    cargo build --release --locked --bins
    mkdir -p "$BIN"
    local gpu_test bench
    gpu_test=$(cargo test --release --locked --test gpu --no-run 2>&1 | grep -o 'target/release/deps/gpu-[0-9a-f]*' | tail -1)
    bench=$(cargo bench --locked --bench throughput --no-run 2>&1 | grep -o 'target/release/deps/throughput-[0-9a-f]*' | tail -1)
    for f in target/release/gpusweep "$gpu_test" "$bench"; do
        [ -x "$f" ] || { echo "device.sh: no binary $f" >&2; exit 1; }
    done
    cp target/release/gpusweep "$BIN/gpusweep"
    cp "$gpu_test" "$BIN/gpu-tests"
    cp "$bench" "$BIN/throughput"
    strip "$BIN"/gpusweep "$BIN"/gpu-tests "$BIN"/throughput
    git rev-parse HEAD > "$BIN/commit" 2>/dev/null || true
    du -sh "$BIN"
}

json_string() {
    # A file's text as a JSON string: control characters dropped, backslash and quote escaped,
    # newlines as \n.
    local s
    s=$(tr -d '\000-\010\013-\037' < "$1" | sed -e 's/\\/\\\\/g' -e 's/"/\\"/g' -e 's/\t/\\t/g' | awk 'BEGIN { ORS = "\\n" } { print }')
    printf '"%s"' "$s"
}

run() {
    local out="${1:-${OUT:-device-out}}"
    mkdir -p "$out"
    [ -x "$BIN/gpusweep" ] || { echo "device.sh: $BIN/gpusweep missing: run 'bash benches/device.sh prepare' first" >&2; exit 1; }
    export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
    local steps=() t0 rc
    step() {
        local name=$1 limit=$2; shift 2
        echo "== $name: $*" >&2
        t0=$(date +%s.%N)
        set +e
        timeout "$limit" "$@" > "$out/$name.log" 2>&1
        rc=$?
        set -e
        local wall
        wall=$(printf '%.3f' "$(echo "$(date +%s.%N) - $t0" | bc)")
        tail -n 40 "$out/$name.log" >&2
        steps+=("{\"name\": \"$name\", \"rc\": $rc, \"wall_s\": $wall, \"log\": $(json_string "$out/$name.log")}")
    }
    step adapter 60 bash -c "nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv 2>/dev/null; vulkaninfo --summary 2>/dev/null | grep -E 'deviceName|driverInfo|apiVersion' || true"
    local sizes=1000,10000,100000,1000000 work=4294967296 speeds=1700:2500:0.5 basin=512
    if [ -n "${DEVICE_QUICK:-}" ]; then
        sizes=1000,10000 work=4194304 speeds=1700:2500:20 basin=64
    fi
    step throughput 180 env GPUSWEEP_BENCH_SIZES=$sizes GPUSWEEP_BENCH_STEPS=$work "$BIN/throughput" --gpu-only
    step main-sweep 120 /usr/bin/time -v "$BIN/gpusweep" --speeds $speeds --backend gpu --quiet --force --out "$out/main-sweep"
    step basin 120 "$BIN/throughput" --basin $basin gpu
    # Every GPU of the node on one run (issue 11): the chunks split across the adapters.
    step devices 120 /usr/bin/time -v "$BIN/gpusweep" --speeds $speeds --backend gpu --devices all --quiet --force --out "$out/devices"
    # A device lost mid-run keeps the checkpoint; the same command with --resume finishes it.
    step fault-resume 180 bash -c "GPUSWEEP_FAULT=device-lost:3 $BIN/gpusweep --speeds $speeds --backend gpu --chunk 200 --quiet --force --out $out/fault; echo exit \$?; $BIN/gpusweep --speeds $speeds --backend gpu --chunk 200 --quiet --out $out/fault --resume && echo resumed && cmp $out/fault/summary.csv $out/main-sweep/summary.csv && echo summary.csv identical to the main sweep's"
    step gpu-tests 150 env CI=true "$BIN/gpu-tests" --nocapture --test-threads 1
    # Every API the machine offers besides the first (issue 23): the main sweep through each
    # (f32), its summary against the first API's, and the GPU tests again through GL where the
    # driver offers it (NVIDIA's EGL; skipped, said so, where it does not).
    step apis 240 bash -c "for api in vulkan gl; do echo \"== \$api\"; /usr/bin/time -f '%e s wall, %M KB peak' $BIN/gpusweep --speeds $speeds --backend gpu --gpu-backend \$api --quiet --force --out $out/api-\$api || { echo \"\$api: no adapter or failed\"; continue; }; cmp $out/api-\$api/poincare.csv $out/api-vulkan/poincare.csv && echo \"\$api: poincare.csv identical to vulkan's\"; done; WGPU_BACKEND=gl timeout 100 $BIN/gpu-tests --test-threads 1 2>&1 | tail -n 5"
    step cpu-bound 90 "$BIN/throughput" --bound
    step main-sweep-cpu 120 /usr/bin/time -v "$BIN/gpusweep" --speeds $speeds --backend cpu --quiet --force --out "$out/main-sweep-cpu"
    rm -f "$out"/api-*/poincare.csv "$out/main-sweep/poincare.csv" "$out/devices/poincare.csv" "$out/fault/poincare.csv" "$out/main-sweep-cpu/poincare.csv"
    {
        echo "{"
        echo "  \"commit\": \"$(cat "$BIN/commit" 2>/dev/null || echo unknown)\","
        echo "  \"date\": \"$(date -u +%Y-%m-%dT%H:%M:%SZ)\","
        echo "  \"host\": \"$(hostname)\", \"cpus\": $(nproc),"
        echo "  \"steps\": ["
        local i
        for i in "${!steps[@]}"; do
            [ "$i" -gt 0 ] && echo ","
            echo "    ${steps[$i]}"
        done
        echo "  ]"
        echo "}"
    } > "$out/device.json"
    echo "device.sh: wrote $out/device.json" >&2
}

case "${1:-}" in
    prepare) prepare ;;
    run) shift; run "$@" ;;
    *) echo "usage: bash benches/device.sh prepare | run [OUT]" >&2; exit 2 ;;
esac
