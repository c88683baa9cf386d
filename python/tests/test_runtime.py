"""How a run behaves in a Python process: the GIL is released while it runs, Ctrl-C stops it
with its checkpoint kept (and the resumed run completes it), progress is reported, and bad
input raises the exception class that says what is wrong, with the command line's message."""

import os
import signal
import threading
import time

import numpy as np
import pytest

import gpusweep

# 0.7 s on the 2-core Xeon this is developed on: long enough to be interrupted, GIL-tested.
LONG = dict(speeds=(2000, 2300, 1), backend="cpu", transient_revs=200, record_revs=20,
            analysis=False, chunk=12)


def test_a_second_python_thread_runs_while_a_sweep_runs():
    ticks = []
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    t = threading.Thread(target=count)
    t.start()
    start = time.perf_counter()
    try:
        gpusweep.sweep(**LONG, progress=False)
    finally:
        stop.set()
        t.join()
    took = time.perf_counter() - start
    during = [x for x in ticks if start < x < start + took]
    assert took > 0.5, f"the sweep took {took:.2f} s: too short to show anything"
    # With the GIL held throughout, the counting thread would get no tick in (its switch
    # interval is 5 ms, but the sweep never hands the GIL back); released, it ticks about
    # every millisecond.
    assert len(during) > 100 * took, f"{len(during)} ticks in {took:.2f} s"


def test_ctrl_c_stops_the_run_with_its_checkpoint_and_resume_completes_it(cli, tmp_path):
    out = tmp_path / "run"
    # SIGINT, as Ctrl-C sends it, from another thread once the run is under way: it lands
    # while the GIL is released (seen at the next poll) or while the progress callback runs.
    started = threading.Event()
    sender = threading.Thread(target=lambda: started.wait(30) and os.kill(os.getpid(), signal.SIGINT))
    sender.start()
    with pytest.raises(KeyboardInterrupt) as caught:
        gpusweep.sweep(**LONG, out=out, progress=lambda done, total, phase: done > 0 and started.set())
    sender.join()
    e = caught.value
    assert isinstance(e, gpusweep.Interrupted) and isinstance(e, gpusweep.GpusweepError)
    assert "stopped by KeyboardInterrupt" in str(e), str(e)
    assert "are kept in the checkpoint" in str(e) and "--resume" in str(e)
    assert not (out / "poincare.csv").exists()
    r = gpusweep.sweep(**LONG, out=out, resume=True, progress=False)
    assert r.run["instances"] == 301
    argv = [a for a in r.run["command"][1:] if a != "--resume"]
    argv[argv.index("--out") + 1] = str(tmp_path / "cli")
    code, err = cli(argv)
    assert code == 0, err
    assert (out / "poincare.csv").read_bytes() == (tmp_path / "cli" / "poincare.csv").read_bytes()


def test_progress_reaches_the_total_and_a_raising_callback_stops_the_run(tmp_path):
    seen = []
    gpusweep.sweep(**LONG, progress=lambda done, total, phase: seen.append((done, total, phase)))
    assert seen, "no progress reported"
    dones = [d for d, _, _ in seen]
    assert dones == sorted(dones)
    assert seen[-1][0] == seen[-1][1] == 301 * 219
    assert "integrating" in {p for _, _, p in seen}

    class Enough(Exception):
        pass

    def stop_me(done, total, phase):
        if done > 0:
            raise Enough()

    with pytest.raises(Enough):
        gpusweep.sweep(**LONG, out=tmp_path / "cb", progress=stop_me)
    assert not (tmp_path / "cb" / "poincare.csv").exists()


def test_progress_without_tqdm_prints_lines(monkeypatch, capsys):
    import builtins
    real = builtins.__import__

    def no_tqdm(name, *a, **k):
        if name.startswith("tqdm"):
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_tqdm)
    gpusweep.sweep(**LONG)
    lines = [l for l in capsys.readouterr().err.splitlines() if l.startswith("gpusweep:")]
    assert lines and lines[-1].startswith("gpusweep: 100 % of 65919 inst-revs"), lines


@pytest.mark.parametrize(
    "kwargs, cls, argv",
    [
        (dict(speeds=(2000, 1000, 10)), gpusweep.InvalidArgument, ["--speeds", "2000:1000:10"]),
        (dict(speeds=(2000, 2100, 0)), gpusweep.InvalidArgument, ["--speeds", "2000:2100:0"]),
        (dict(params={"mass": [1, 2]}), gpusweep.InvalidArgument,
         ["--speeds", "2000:2100:10", "--param", "mass=1,2"]),
        (dict(steps_per_rev=0), gpusweep.InvalidArgument,
         ["--speeds", "2000:2100:10", "--steps-per-rev", "0"]),
        (dict(backend="quantum"), gpusweep.InvalidArgument,
         ["--speeds", "2000:2100:10", "--backend", "quantum"]),
    ],
)
def test_bad_input_raises_the_clis_message(cli, tmp_path, kwargs, cls, argv):
    kwargs = {"speeds": (2000, 2100, 10), **kwargs}
    with pytest.raises(cls) as caught:
        gpusweep.sweep(**kwargs, out=tmp_path / "py", progress=False)
    assert isinstance(caught.value, ValueError)
    code, err = cli([*argv, "--out", str(tmp_path / "cli")])
    assert code != 0
    assert err.strip() == f"gpusweep: {caught.value}", (err, str(caught.value))
    assert not (tmp_path / "py" / "poincare.csv").exists()


def test_a_bad_config_names_its_field(tmp_path):
    with pytest.raises(gpusweep.ConfigError) as caught:
        gpusweep.sweep((2000, 2000, 1), config={"m_p": -32.1}, progress=False)
    assert caught.value.argument == "rotor.m_p" and "must be > 0" in str(caught.value)
    with pytest.raises(gpusweep.ConfigError, match="unknown field"):
        gpusweep.Config(mass=3.0)
    bad = tmp_path / "bad.toml"
    bad.write_text("[rotor]\nm_p = 'heavy'\n")
    with pytest.raises(gpusweep.ConfigError) as caught:
        gpusweep.sweep((2000, 2000, 1), config=bad, progress=False)
    assert "m_p" in str(caught.value)


def test_an_output_folder_that_cannot_be_made_is_refused_by_name(tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    with pytest.raises(gpusweep.InvalidArgument) as caught:
        gpusweep.sweep((2000, 2000, 1), backend="cpu", out=blocker / "out", progress=False)
    assert caught.value.argument == "--out" and str(blocker) in str(caught.value)
    assert blocker.read_text() == "not a folder"


def test_another_runs_folder_is_refused_unless_forced(tmp_path):
    small = dict(speeds=(2000, 2000, 1), backend="cpu", transient_revs=20, record_revs=4,
                 analysis=False, out=tmp_path / "o", progress=False)
    gpusweep.sweep(**small)
    with pytest.raises(gpusweep.GpusweepError, match="--force"):
        gpusweep.sweep(**{**small, "record_revs": 5})
    r = gpusweep.sweep(**{**small, "record_revs": 5}, force=True)
    assert len(r.samples) == 5
    assert np.all(r.samples["omega_rad_s"] == 2000.0)


# --- The second hostile review, finding 13: Python's own input checks.

TINY = dict(speeds=(2000, 2000, 1), backend="cpu", transient_revs=4, record_revs=3,
            analysis=False, progress=False)


def test_ragged_initial_conditions_are_refused_not_cut_short():
    with pytest.raises(gpusweep.InvalidArgument) as caught:
        gpusweep.sweep(**TINY, ics={"x_p": [1e-6, 2e-6], "y_p": [1e-6]})
    assert caught.value.argument == "ics" and "x_p: 2, y_p: 1" in str(caught.value)
    r = gpusweep.sweep(**TINY, ics={"x_p": [1e-6, 2e-6], "y_p": [1e-6, 3e-6]})
    assert sorted(set(r.samples["ic"].tolist())) == [0, 1]


def test_params_must_be_a_mapping_of_one_dimensional_values():
    with pytest.raises(gpusweep.InvalidArgument, match="a dict of config key") as caught:
        gpusweep.sweep(**TINY, params=[1, 2])
    assert caught.value.argument == "params"
    with pytest.raises(gpusweep.InvalidArgument, match=r"shape \(2, 2\)"):
        gpusweep.sweep(**TINY, params={"gamma": np.array([[5e-6, 6e-6], [7e-6, 8e-6]])})
    with pytest.raises(gpusweep.InvalidArgument, match="a dict of config key"):
        gpusweep.map((2000, 2000, 1), params=[("gamma", [5e-6])], backend="cpu", progress=False)


@pytest.mark.parametrize("progress", [5, "yes", None, 0.5])
def test_progress_is_true_false_or_a_callable(progress):
    with pytest.raises(gpusweep.InvalidArgument, match="progress") as caught:
        gpusweep.sweep(**{**TINY, "progress": progress})
    assert caught.value.argument == "progress"


def test_the_module_records_the_command_line_the_cli_would(tmp_path):
    """No option the caller did not give (the module once added --method rk4, so its pages
    differed from the command line's)."""
    r = gpusweep.sweep(**TINY, out=tmp_path / "py")
    argv = r.run["command"]
    assert "--method" not in argv, argv
    r = gpusweep.sweep(**TINY, method="adaptive", out=tmp_path / "py2")
    assert r.run["command"][r.run["command"].index("--method") + 1] == "adaptive"


def test_report_removes_only_plain_names_inside_its_folder(tmp_path):
    """A hand-edited list of another run's files in the report's folder may name anything: only
    plain names of what gpusweep writes, inside the folder and not through a link, are
    removed."""
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "keep.csv").write_text("mine")
    dest = tmp_path / "r"
    dest.mkdir()
    (dest / "link.csv").symlink_to(victim / "keep.csv")
    (dest / ".gpusweep-files").write_text("../victim/\n../victim/keep.csv\nlink.csv\n/etc/passwd\n")
    r = gpusweep.sweep(**TINY)
    r.report(dest, force=True)
    assert (victim / "keep.csv").read_text() == "mine"
    assert (dest / "link.csv").is_symlink()
    assert (dest / "poincare.csv").exists()
