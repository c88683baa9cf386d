#!/usr/bin/env bash
# The test command: installs what the tests need when it is missing (lavapipe; GNU time;
# Chromium for the report's browser test; slurm-wlm and munge for tests/slurm.sh; the Python
# module and pytest in target/python-venv), then checks
# the house rules (rustfmt, clippy with every warning an
# error) and runs every test.
# GPU tests run on the first adapter found (Vulkan first); on a machine without a GPU that is
# Mesa's lavapipe CPU driver, installed here (as root, through apt) when no Vulkan driver is
# present. The GPU tests then run a second time on the GL backend (WGPU_BACKEND=gl: naga's GLSL
# instead of SPIR-V), on Mesa's llvmpipe through headless EGL, also installed here when missing.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
    echo "tests/run.sh: cargo not found: install the Rust toolchain (https://rustup.rs) first" >&2
    exit 1
fi

have_vulkan_driver() {
    { compgen -G '/usr/share/vulkan/icd.d/*.json' || compgen -G '/etc/vulkan/icd.d/*.json'; } >/dev/null &&
        ldconfig -p 2>/dev/null | grep -q 'libvulkan\.so\.1'
}
if ! have_vulkan_driver; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "tests/run.sh: installing Mesa's Vulkan drivers (lavapipe) for the GPU tests"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq mesa-vulkan-drivers libvulkan1 >/dev/null
    else
        echo "tests/run.sh: no Vulkan driver and no root apt-get: GPU tests will skip (they fail under CI=true)" >&2
    fi
fi

# GNU time measures the peak memory the estimate is held to (tests/safety.rs).
have_gl_driver() {
    ldconfig -p 2>/dev/null | grep -q 'libEGL\.so\.1' &&
        compgen -G '/usr/share/glvnd/egl_vendor.d/*mesa*.json' >/dev/null &&
        compgen -G '/usr/lib/*/dri/swrast_dri.so' >/dev/null
}
if ! have_gl_driver; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "tests/run.sh: installing Mesa's EGL and llvmpipe for the GPU tests on the GL backend"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq libegl1 libegl-mesa0 libgl1-mesa-dri libgles2 >/dev/null
    else
        echo "tests/run.sh: no Mesa EGL and no root apt-get: the GL pass of the GPU tests will skip (it fails under CI)" >&2
    fi
fi

if [ ! -x /usr/bin/time ]; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "tests/run.sh: installing GNU time for the memory-estimate test"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq time >/dev/null
    else
        echo "tests/run.sh: no /usr/bin/time and no root apt-get: the memory-estimate test will skip (it fails under CI)" >&2
    fi
fi

# Chromium opens the report headless (tests/browser.rs).
if ! command -v chromium >/dev/null 2>&1 && ! command -v chromium-browser >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        echo "tests/run.sh: installing Chromium for the browser test of the report"
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq chromium >/dev/null
    else
        echo "tests/run.sh: no Chromium and no root apt-get: the browser test will skip (it fails under CI)" >&2
    fi
fi

# Mesa probes window systems and complains when this is unset on a headless machine.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
# The whole suite (no test filter given) starts with the house rules, which fail fast.
if [ $# = 0 ]; then
    cargo fmt --check
    cargo clippy --release --locked --all-targets -- -D warnings
    cargo clippy --release --locked -p gpusweep-python -- -D warnings
fi
cargo test --release --locked "$@"
# The GPU tests again through GL (naga's GLSL output, llvmpipe via EGL): f32 only, GL has no
# f64, and the f64 tests say so and skip.
if [ $# = 0 ]; then
    WGPU_BACKEND=gl cargo test --release --locked --test gpu
fi
# The Python module (python/): installed with pip, as docs/python.md says, into a virtual
# environment of its own under target/ (a system Python may refuse pip's packages, PEP 668),
# then its pytest tests, which compare it with target/release/gpusweep built above.
if [ $# = 0 ]; then
    venv=target/python-venv
    if [ ! -x "$venv/bin/python" ] && ! python3 -m venv "$venv" 2>/dev/null; then
        rm -rf "$venv"
        if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
            echo "tests/run.sh: installing Python's venv module for the Python module's tests"
            export DEBIAN_FRONTEND=noninteractive
            apt-get update -qq
            apt-get install -y -qq python3-venv python3-pip >/dev/null
        fi
        python3 -m venv "$venv"
    fi
    "$venv/bin/pip" install -q --disable-pip-version-check "./python[test]"
    GPUSWEEP_BIN="$PWD/target/release/gpusweep" "$venv/bin/python" -m pytest -q python/tests
fi
# The whole suite also checks that the docs quote docs/FIGURES.md as benches/figures.sh wrote it,
# and proves the shards on a real Slurm: a localhost slurmctld and slurmd, a 3-task array,
# merged (tests/slurm.sh; root only, skips otherwise).
if [ $# = 0 ]; then
    python3 benches/check_figures.py
    bash tests/slurm.sh
fi
