"""A run from Python writes the files the command line writes, byte for byte, and hands back
the same values in memory."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import gpusweep
from conftest import SMALL

# The records (run.json, basin.json, orbit.json) and the report page hold the run's timings,
# command and folder; every other file is compared byte for byte.
RECORDS = {"run.json", "index.html", "basin.json", "orbit.json"}


def cli_args(run_json, out):
    """The command the module ran, as run.json records it, with another output folder."""
    argv = list(run_json["command"][1:])
    k = argv.index("--out")
    argv[k + 1] = str(out)
    return argv


def same_files(a: Path, b: Path):
    names = sorted(p.name for p in a.iterdir() if p.is_file())
    assert names == sorted(p.name for p in b.iterdir() if p.is_file())
    compared = []
    for name in names:
        if name in RECORDS:
            continue
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
        compared.append(name)
    return compared


@pytest.mark.parametrize("precision", ["f64", "f32"])
def test_a_sweep_writes_the_clis_files_and_returns_their_values(cli, tmp_path, precision):
    r = gpusweep.sweep(**SMALL, precision=precision, progress=False)
    mine = r.report(tmp_path / "py")
    code, err = cli(cli_args(r.run, tmp_path / "cli"))
    assert code == 0, err
    compared = same_files(mine, tmp_path / "cli")
    for f in ["poincare.csv", "summary.csv", "regimes.csv", "attractors.csv", "waterfall.csv",
              "bifurcation.svg", "regimes.md"]:
        assert f in compared

    # The samples in memory are poincare.csv's values: exactly in f64; in f32, the file's
    # text read back as f32 is the value kept.
    csv = gpusweep._read_csv(tmp_path / "cli" / "poincare.csv")
    s = r.samples
    assert list(s.columns) == list(csv.columns)
    assert len(s) == 3 * 2 * 2 * 16
    state = [c for c in csv.columns if c.endswith("_m") or c.endswith("_m_s")]
    state.remove("gamma_m")
    for c in csv.columns:
        if precision == "f32" and c in state:
            assert s[c].dtype == np.float32
            np.testing.assert_array_equal(s[c].to_numpy(), csv[c].to_numpy().astype(np.float32))
        else:
            np.testing.assert_array_equal(s[c].to_numpy(), csv[c].to_numpy(), err_msg=c)
    # The tables are the files'.
    summary = gpusweep._read_csv(tmp_path / "cli" / "summary.csv", keep_default_na=False,
                                 na_values=[""])
    pd.testing.assert_frame_equal(r.summary, summary, check_exact=True)
    assert r.run["precision"].lower() == precision
    assert len(r.regimes) >= 1 and len(r.attractors) >= 1


def test_samples_come_as_arrays_without_a_copy(tmp_path):
    r = gpusweep.sweep(**SMALL, analysis=False, progress=False)
    a = r.arrays
    # The array's memory is the Rust Vec the samples were gathered in (numpy's base object is
    # the container that owns it), and the DataFrame's column is that memory again.
    x = a["x_p_m"]
    assert not x.flags["OWNDATA"] and type(x.base).__name__ == "PySliceContainer"
    assert x.dtype == np.float64 and x.flags["C_CONTIGUOUS"]
    assert np.shares_memory(r.samples["x_p_m"].to_numpy(), x)
    assert a["ic"].dtype == np.int64 and a["n"].dtype == np.int64
    arrow = pytest.importorskip("pyarrow")
    t = r.samples_as("arrow")
    assert isinstance(t, arrow.Table) and t.num_rows == len(a["x_p_m"])
    # The folder holds only the samples and run.json without the analysis.
    assert sorted(p.name for p in r.folder.iterdir() if not p.name.startswith(".")) == [
        "poincare.csv", "run.json"]
    with pytest.raises(gpusweep.OutputError):
        r.summary


def test_a_temporary_folder_lives_as_long_as_its_result():
    r = gpusweep.sweep(**SMALL, analysis=False, progress=False)
    folder = r.folder
    assert (folder / "poincare.csv").exists()
    del r
    import gc
    gc.collect()
    assert not folder.exists()


def test_basin_labels_are_the_grid_of_basin_csv(cli, tmp_path):
    b = gpusweep.basin(2000, ("x_p", -2e-5, 2e-5, 5), "y_p=-2e-5..2e-5:4", backend="cpu",
                       transient_revs=30, record_revs=16, lyapunov_revs=20,
                       out=tmp_path / "py", progress=False)
    assert b.labels.shape == (4, 5)
    pts = b.points
    grid = np.full((4, 5), -1)
    grid[pts["j"], pts["i"]] = pts["attractor"]
    np.testing.assert_array_equal(b.labels, grid)
    np.testing.assert_allclose(b.x, np.linspace(-2e-5, 2e-5, 5), rtol=0, atol=1e-20)
    assert b.extent == (-2e-5, 2e-5, -2e-5, 2e-5)
    assert len(b.attractors) == b.labels.max() + 1
    argv = ["basin", "--speed", "2000", "--x", "x_p=-2e-05..2e-05:5", "--y", "y_p=-2e-5..2e-5:4",
            "--backend", "cpu", "--transient-revs", "30", "--record-revs", "16",
            "--lyapunov-revs", "20", "--quiet", "--out", str(tmp_path / "cli")]
    code, err = cli(argv)
    assert code == 0, err
    same_files(tmp_path / "py", tmp_path / "cli")


def test_orbit_and_map_write_the_clis_files(cli, tmp_path):
    o = gpusweep.orbit(2000, transient_revs=50, record_revs=40, dense_revs=16, lyapunov_revs=20,
                       out=tmp_path / "orbit")
    assert o.record["motion"] and len(o.orbit) == 16 * 256 + 1
    code, err = cli(["orbit", "--speed", "2000", "--transient-revs", "50", "--record-revs", "40",
                     "--dense-revs", "16", "--lyapunov-revs", "20", "--quiet",
                     "--out", str(tmp_path / "orbit-cli")])
    assert code == 0, err
    assert "spectrum.csv" in same_files(tmp_path / "orbit", tmp_path / "orbit-cli")
    m = gpusweep.map((2000, 2040, 20), {"gamma": [5e-6, 1e-5]}, backend="cpu", transient_revs=30,
                     record_revs=16, lyapunov_revs=20, progress=False)
    assert m.cell_count == 6 and len(m.cells) == 6
    code, err = cli(cli_args(m.run, tmp_path / "map-cli"))
    assert code == 0, err
    assert "map.csv" in same_files(m.folder, tmp_path / "map-cli")


def test_a_config_overrides_the_preset_as_a_config_file_does(cli, tmp_path):
    cfg = gpusweep.preset()
    assert cfg.gamma == 5e-6 and cfg["N_b"] == 8
    cfg.gamma = 10e-6
    assert gpusweep.Config(gamma=10e-6) == cfg
    r = gpusweep.sweep((2000, 2000, 1), config=cfg, backend="cpu", transient_revs=20,
                       record_revs=8, analysis=False, progress=False)
    assert r.run["config"]["bearing"]["gamma"] == 10e-6
    toml = tmp_path / "c.toml"
    toml.write_text("[bearing]\ngamma = 10e-6\n")
    assert gpusweep.Config.from_toml(toml) == cfg
    assert "JIS6306" in gpusweep.preset_toml() or "jis6306" in gpusweep.preset_toml().lower()


def test_report_refuses_another_runs_files_unless_forced(tmp_path):
    a = gpusweep.sweep(**SMALL, analysis=False, progress=False)
    b = gpusweep.sweep((2000, 2000, 1), backend="cpu", transient_revs=20, record_revs=8,
                       progress=False)
    a.report(tmp_path / "r")
    with pytest.raises(gpusweep.OutputError, match="force=True"):
        b.report(tmp_path / "r")
    (tmp_path / "r" / "notes.txt").write_text("mine")
    b.report(tmp_path / "r", force=True)
    assert (tmp_path / "r" / "summary.csv").exists()
    assert (tmp_path / "r" / "notes.txt").read_text() == "mine"
    assert (tmp_path / "r" / "poincare.csv").read_bytes() == (b.folder / "poincare.csv").read_bytes()
    # A file of the user's own in the way is never replaced.
    (tmp_path / "u").mkdir()
    (tmp_path / "u" / "poincare.csv").write_text("my own table")
    with pytest.raises(gpusweep.OutputError, match="did not write"):
        a.report(tmp_path / "u", force=True)
    assert (tmp_path / "u" / "poincare.csv").read_text() == "my own table"


def test_the_stubs_match_the_compiled_module():
    """gpusweep/_native.pyi states the compiled functions' signatures as they are."""
    import ast
    import inspect

    from gpusweep import _native

    stub = ast.parse((Path(gpusweep.__file__).parent / "_native.pyi").read_text())
    stubbed = {f.name: f for f in stub.body if isinstance(f, ast.FunctionDef)}
    compiled = {n for n in dir(_native) if not n.startswith("_") and callable(getattr(_native, n))}
    assert set(stubbed) == compiled
    for name, f in stubbed.items():
        params = list(inspect.signature(getattr(_native, name)).parameters.values())
        assert [p.name for p in params] == [a.arg for a in f.args.args], name
        defaults = [p.default for p in params if p.default is not inspect.Parameter.empty]
        assert defaults == [ast.literal_eval(d) for d in f.args.defaults], name


def test_a_continuation_is_read_per_direction(tmp_path):
    r = gpusweep.sweep((2380, 2400, 10), continuation="both", backend="cpu", transient_revs=40,
                       record_revs=16, lyapunov_revs=40, progress=False)
    assert r.directions == ["up", "down"]
    with pytest.raises(gpusweep.InvalidArgument, match=r"\.direction\('up'\)\.samples"):
        r.samples
    for d in r.directions:
        sub = r.direction(d)
        csv = gpusweep._read_csv(r.folder / d / "poincare.csv")
        pd.testing.assert_frame_equal(sub.samples, csv, check_exact=True)
        assert sub.run["instances"] == 3 and len(sub.summary) == 3
    assert list(r.jumps.columns)[:3] == ["direction", "chain", "from_rad_s"]
