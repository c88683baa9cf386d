#!/usr/bin/env bash
# The test command. It installs what the tests need when it is missing (as root, through apt:
# Mesa's lavapipe Vulkan driver and llvmpipe's EGL, GNU time, strace, Chromium, slurm-wlm and munge;
# through pip: the Python module's test requirements in target/python-venv), in the background
# while the crate compiles. It compiles the crate once, through clippy-driver with every warning
# an error (so the lints and the build share one compilation), then runs every test binary, the
# GPU tests a second time through GL, the Python module's tests, the figure citations and a
# Slurm array. At the end (or at a failure) it prints the time of each stage.
#
#   bash tests/run.sh                          the whole suite (what .ci/run calls)
#   bash tests/run.sh --test end_to_end safety::   one test binary, one module (cargo test's
#                                              arguments; no house rules, GL pass, Python or Slurm)
#
# GPU tests run on the first adapter found (Vulkan first): on a machine without a GPU that is
# lavapipe; the second pass (WGPU_BACKEND=gl) goes through naga's GLSL on llvmpipe via EGL.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
    echo "tests/run.sh: cargo not found: install the Rust toolchain (https://rustup.rs) first" >&2
    exit 1
fi
whole=0
[ $# = 0 ] && whole=1
target=${CARGO_TARGET_DIR:-target}
logs=$target/test-logs
mkdir -p "$logs"

# ---- stage times ------------------------------------------------------------------------------
stage_names=()
stage_secs=()
current=""
started=$EPOCHREALTIME
t0=$EPOCHREALTIME
begin() {
    current=$1
    t0=$EPOCHREALTIME
    echo "== $current"
}
end() {
    stage_names+=("$current")
    stage_secs+=("$(awk -v a="$t0" -v b="${1:-$EPOCHREALTIME}" 'BEGIN { printf "%.1f", b - a }')")
    current=""
}
table() {
    local status=$?
    [ -n "$current" ] && end
    echo
    echo "tests/run.sh: time of each stage (s, wall clock)"
    for i in "${!stage_names[@]}"; do
        printf '  %-66s %7s\n' "${stage_names[$i]}" "${stage_secs[$i]}"
    done
    printf '  %-66s %7s\n' "whole run" "$(awk -v a="$started" -v b="$EPOCHREALTIME" 'BEGIN { printf "%.1f", b - a }')"
    if [ "$status" != 0 ]; then
        echo "tests/run.sh: FAILED in stage: ${stage_names[-1]:-start-up} (exit status $status)"
    fi
    # A failure beside the Python module's build ends with it, not with it still compiling.
    [ -z "${pip_pid:-}" ] || wait "$pip_pid" 2>/dev/null || true
}
trap table EXIT

# ---- installs, in the background --------------------------------------------------------------
have_vulkan_driver() {
    { compgen -G '/usr/share/vulkan/icd.d/*.json' || compgen -G '/etc/vulkan/icd.d/*.json'; } >/dev/null &&
        ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'
}
have_gl_driver() {
    ldconfig -p 2>/dev/null | grep -q 'libEGL\.so\.1' &&
        compgen -G '/usr/share/glvnd/egl_vendor.d/*mesa*.json' >/dev/null &&
        compgen -G '/usr/lib/*/dri/swrast_dri.so' >/dev/null
}
packages=()
missing=()
have_vulkan_driver || { packages+=(mesa-vulkan-drivers libvulkan1); missing+=("a Vulkan driver: GPU tests skip (they fail under CI)"); }
have_gl_driver || { packages+=(libegl1 libegl-mesa0 libgl1-mesa-dri libgles2); missing+=("Mesa's EGL: the GL pass skips (it fails under CI)"); }
# GNU time measures the peak memory the estimate is held to (tests/safety.rs).
[ -x /usr/bin/time ] || { packages+=(time); missing+=("/usr/bin/time: the memory-estimate test skips (it fails under CI)"); }
# strace injects a kill or an error at each rename, unlink, rmdir and mkdir (tests/safety.rs).
command -v strace >/dev/null 2>&1 || { packages+=(strace); missing+=("strace: the syscall fault campaign skips (it fails under CI)"); }
# Chromium opens the report headless (tests/browser.rs).
command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 ||
    { packages+=(chromium); missing+=("Chromium: the browser test skips (it fails under CI)"); }
if [ $whole = 1 ]; then
    { command -v slurmctld && command -v munged; } >/dev/null 2>&1 || packages+=(slurm-wlm munge)
    python3 -c 'import ensurepip, venv' 2>/dev/null || packages+=(python3-venv python3-pip)
fi
venv=$target/python-venv
installs() {
    if [ ${#packages[@]} -gt 0 ]; then
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
            echo "apt-get install ${packages[*]}"
            export DEBIAN_FRONTEND=noninteractive
            apt-get update -qq
            apt-get install -y -qq "${packages[@]}" >/dev/null
        else
            for m in "${missing[@]}"; do echo "tests/run.sh: no root apt-get, and no $m" >&2; done
        fi
    fi
    [ $whole = 1 ] || return 0
    # The Python module's requirements and its tests' (python/pyproject.toml), into the virtual
    # environment its tests run in (a system Python may refuse pip's packages, PEP 668); the
    # module itself is built later, from the compiled crate. maturin, which pip's isolated build
    # fetches, goes into pip's cache now.
    [ -x "$venv/bin/python" ] || python3 -m venv "$venv"
    mapfile -t reqs < <("$venv/bin/python" - <<'PY'
import sys
try:
    import tomllib
except ImportError:  # Python < 3.11: pip resolves the requirements when the module is built
    sys.exit(0)
p = tomllib.load(open("python/pyproject.toml", "rb"))
print("\n".join(p["project"]["dependencies"] + p["project"]["optional-dependencies"]["test"]))
PY
    )
    if [ ${#reqs[@]} -gt 0 ]; then
        "$venv/bin/pip" install -q --disable-pip-version-check "${reqs[@]}"
    fi
    "$venv/bin/pip" download -q --disable-pip-version-check --no-deps -d "$logs/wheels" "maturin>=1.9,<2"
}
install_log=$logs/installs.log
install_t0=$EPOCHREALTIME
rm -f "$logs/installs.end"
# At the lowest CPU and I/O priority: they have the build's minutes to finish in, and the build
# is the suite's longest stage (apt's unpacking and triggers and pip took 175 s beside it).
(
    renice -n 19 -p "$BASHPID" >/dev/null 2>&1 || true
    ionice -c 3 -p "$BASHPID" >/dev/null 2>&1 || true
    installs
    echo "$EPOCHREALTIME" >"$logs/installs.end"
) >"$install_log" 2>&1 &
install_pid=$!

# The installs' own time is their stage's; the wait for them, if any, is a stage of its own.
wait_installs() {
    begin "waiting for the installs"
    local rc=0
    wait "$install_pid" || rc=$?
    end
    cat "$install_log"
    [ $rc = 0 ] || { echo "tests/run.sh: the installs failed (exit status $rc)" >&2; exit $rc; }
    begin "installs (apt, pip; in the background from the start)"
    t0=$install_t0
    end "$(cat "$logs/installs.end")"
}

# ---- build ------------------------------------------------------------------------------------
# Mesa probes window systems and complains when this is unset on a headless machine.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
# clippy-driver compiles this workspace's crates (cargo clippy uses the same two variables, with
# `cargo check`): the build every test runs is also the lint, with -D warnings. Every cargo
# command below, maturin's and tests/slurm.sh's included, sees these and so shares its output.
clippy=$(rustup which clippy-driver 2>/dev/null || command -v clippy-driver || true)
if [ -z "$clippy" ]; then
    echo "tests/run.sh: clippy-driver not found: rustup component add clippy" >&2
    exit 1
fi
export RUSTC_WORKSPACE_WRAPPER=$clippy
export CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__"

if [ $whole = 0 ]; then
    wait_installs
    begin "cargo test $*"
    cargo test --release --locked "$@"
    end
    exit 0
fi

begin "rustfmt"
cargo fmt --check
end
begin "build and clippy: every target, once (release profile)"
cargo test --release --locked --no-run --all-targets --timings 2>&1 | tee "$logs/test-build.log"
end
# Where the build's time went: cargo's own report (target/cargo-timings/cargo-timing.html), its
# slowest units here.
python3 - "$target/cargo-timings/cargo-timing.html" <<'PY' || true
import json, re, sys
units = json.loads(re.search(r"const UNIT_DATA = (\[.*?\]);\n", open(sys.argv[1]).read(), re.S).group(1))
print("slowest units of the build (s):", ", ".join(
    f"{u['name']}{(' ' + u['target'].strip()) if u.get('target', '').strip() else ''} {u['duration']:.0f}"
    for u in sorted(units, key=lambda u: -u["duration"])[:8]))
PY
wait_installs

# The Python module (python/), installed with pip as docs/python.md says, in the background
# beside the Rust tests: it compiles only its own crate (on the library just built), and cargo
# holds the build folder's lock only while it compiles, so the test binaries below, run
# directly and not through cargo, never wait for it.
pip_t0=$EPOCHREALTIME
(
    rc=0
    "$venv/bin/pip" install -v --disable-pip-version-check --find-links "$logs/wheels" "./python[test]" >"$logs/pip.log" 2>&1 || rc=$?
    echo "$rc $EPOCHREALTIME" >"$logs/pip.end"
) &
pip_pid=$!

# ---- tests ------------------------------------------------------------------------------------
# Each test binary as the build listed it ("Executable tests/gpu.rs (target/release/deps/…)").
test_binary() {
    sed -n "s|^ *Executable $1 (\(.*\))\$|\1|p" "$logs/test-build.log" | head -n 1
}
for t in "unittests src/lib.rs" "unittests src/main.rs" tests/in_process.rs tests/end_to_end.rs tests/gpu.rs tests/library.rs; do
    exe=$(test_binary "$t")
    [ -n "$exe" ] || { echo "tests/run.sh: the build listed no test binary for $t" >&2; exit 1; }
    begin "tests: $t"
    "$exe"
    end
done
begin "tests: tests/gpu.rs, through GL (WGPU_BACKEND=gl)"
# naga's GLSL output on llvmpipe via EGL: f32 only, GL has no f64, and the f64 tests say so
# and skip.
WGPU_BACKEND=gl "$(test_binary tests/gpu.rs)"
end

begin "waiting for the Python module's build"
wait "$pip_pid" || true
end
read -r pip_rc pip_end <"$logs/pip.end"
begin "Python module: pip install ./python (in the background beside the tests)"
t0=$pip_t0
end "$pip_end"
if [ "$pip_rc" != 0 ]; then
    tail -n 60 "$logs/pip.log"
    exit "$pip_rc"
fi
grep -E '^ *(Compiling|Finished) ' "$logs/pip.log" || true
if grep -q '^ *Compiling gpusweep v' "$logs/pip.log"; then
    echo "tests/run.sh: the Python module's build compiled the library again" >&2
    exit 1
fi
begin "cargo test --doc"
cargo test --release --locked --doc
end

# The builds below reuse the one above: a crate compiled again means that a dependency resolves
# to other features in that build (Cargo.toml's feature unification lists them).
begin "cargo build (the binary tests/slurm.sh uses): nothing to compile"
cargo build --release --locked 2>&1 | tee "$logs/build.log"
if grep -q '^ *Compiling ' "$logs/build.log"; then
    echo "tests/run.sh: cargo build compiled crates the test build had compiled" >&2
    exit 1
fi
end

# The Python module's tests compare it with target/release/gpusweep built above.
begin "pytest python/tests"
GPUSWEEP_BIN="$(realpath "$target")/release/gpusweep" "$venv/bin/python" -m pytest -q python/tests
end

# The docs quote docs/FIGURES.md as benches/figures.sh wrote it; the shards on a real Slurm (a
# localhost slurmctld and slurmd, a 3-task array, merged: tests/slurm.sh; root only).
begin "figure citations (benches/check_figures.py)"
python3 benches/check_figures.py
end
begin "Slurm array (tests/slurm.sh)"
bash tests/slurm.sh
end
