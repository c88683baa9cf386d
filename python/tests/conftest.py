"""Fixtures of the module's tests: the gpusweep binary the module is compared with."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    """Runs the gpusweep binary of this checkout (target/release, as tests/run.sh builds it, or
    GPUSWEEP_BIN): returns (exit code, stderr)."""
    exe = Path(os.environ.get("GPUSWEEP_BIN", ROOT / "target" / "release" / "gpusweep"))
    if not exe.exists():
        if os.environ.get("CI") == "true":
            pytest.fail(f"{exe}: no gpusweep binary to compare with (cargo build --release)")
        pytest.skip(f"{exe}: no gpusweep binary to compare with (cargo build --release)")

    def run(args):
        p = subprocess.run([str(exe), *args], capture_output=True, text=True)
        return p.returncode, p.stderr

    return run


#: A short analysed CPU sweep: 3 speeds, 2 clearances, 2 ICs; about a second.
SMALL = dict(
    speeds=(2000, 2080, 40),
    params={"gamma": [5e-6, 10e-6]},
    ics="grid:x_p=-1e-5..1e-5:2",
    backend="cpu",
    transient_revs=40,
    record_revs=16,
    lyapunov_revs=40,
)
