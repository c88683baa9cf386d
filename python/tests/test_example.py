"""docs/python.md's example runs as written and draws its two figures.

Run as a script, ``python3 python/tests/test_example.py FOLDER`` runs the example in FOLDER:
``docs/python`` draws the figures the page shows."""

import os
import re
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[2] / "docs" / "python.md"


def example_code() -> str:
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 1, f"{DOC}: {len(blocks)} python blocks, expected the one example"
    return blocks[0]


def run_example(folder: Path) -> dict:
    here = os.getcwd()
    os.chdir(folder)
    try:
        scope: dict = {"__name__": "__example__"}
        exec(compile(example_code(), str(DOC), "exec"), scope)
        return scope
    finally:
        os.chdir(here)


def test_the_documented_example_runs_and_draws_its_figures(tmp_path, capsys):
    scope = run_example(tmp_path)
    for name in ["bifurcation.png", "basin.png"]:
        png = (tmp_path / name).read_bytes()
        assert png.startswith(b"\x89PNG") and len(png) > 10_000, name
    r, b = scope["r"], scope["b"]
    assert len(r.samples) == 401 * 200
    assert set(r.summary["motion"]) <= {"period-1", "period-2", "period-3", "period-4",
                                        "period-5", "period-6", "period-7", "period-8",
                                        "doubled-torus-1", "doubled-torus-2", "quasi-periodic", "chaotic", "undetermined",
                                        "outside-model-range"}
    assert b.labels.shape == (40, 40) and b.labels.max() + 1 == len(b.attractors)
    printed = capsys.readouterr().out
    assert "80200 samples" in printed


if __name__ == "__main__":
    out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
    out.mkdir(parents=True, exist_ok=True)
    run_example(out.resolve())
    print(f"drew {out}/bifurcation.png and {out}/basin.png")
