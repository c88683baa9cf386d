"""gpusweep from Python: the commands of the ``gpusweep`` program as functions, their results
as pandas DataFrames and numpy arrays.

Each function builds the command line its keyword arguments stand for and runs it in-process
through the same parser and the same library as the program: the same checks, the same error
messages, the same files. Units are SI throughout (rad/s, m, m/s, s; column names carry them).

    >>> import gpusweep
    >>> r = gpusweep.sweep(speeds=(1700, 2500, 0.5))
    >>> r.summary[["omega_rad_s", "motion"]].head()
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import weakref
from numbers import Real
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

# Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid" on every adapter probe when it is
# unset (a headless server, CI); nothing here uses it, so it points at the temp folder, as the
# binary does.
os.environ.setdefault("XDG_RUNTIME_DIR", tempfile.gettempdir())

from . import _native  # noqa: E402
from .errors import (
    ConfigError,
    GpuError,
    GpusweepError,
    Interrupted,
    InvalidArgument,
    OutputError,
    RunStopped,
)

__all__ = [
    "sweep",
    "orbit",
    "basin",
    "map",
    "preset",
    "devices",
    "Config",
    "SweepResult",
    "OrbitResult",
    "BasinResult",
    "MapResult",
    "GpusweepError",
    "InvalidArgument",
    "ConfigError",
    "OutputError",
    "GpuError",
    "RunStopped",
    "Interrupted",
]

__version__: str = _native.version()

#: The state coordinates in order, as the CSV columns name them without their unit.
STATE: Tuple[str, ...] = (
    "x_R", "y_R", "x_p", "y_p", "x_L", "y_L",
    "vx_R", "vy_R", "vx_p", "vy_p", "vx_L", "vy_L",
)

Number = Union[int, float]
PathLike = Union[str, "os.PathLike[str]"]
ProgressArg = Union[bool, Callable[[int, int, Optional[str]], None]]


# --- configuration ---------------------------------------------------------------------------

class Config:
    """A model configuration: the embedded JIS6306 preset with any field overridden.

    Fields are addressed by their config key (``gamma``, ``m_p``, ``N_b``, ``R_o``, …; SI),
    as attributes or items: ``Config(gamma=10e-6)``, ``cfg["c_p"] = 1500.0``. ``to_toml()`` is
    the file the command line's ``--config`` reads. The values are checked when a run starts,
    with the program's messages (``ConfigError`` naming the field).
    """

    def __init__(self, **overrides: Any) -> None:
        object.__setattr__(self, "_sections", _parse_toml(_native_text("preset")))
        for key, value in overrides.items():
            self[key] = value

    @classmethod
    def from_toml(cls, path: PathLike) -> "Config":
        """The preset with the fields that the TOML file at ``path`` sets."""
        cfg = cls()
        text = Path(path).read_text()
        for section, fields in _parse_toml(text).items():
            for key, value in fields.items():
                cfg._set(section, key, value)
        return cfg

    def _find(self, key: str) -> str:
        for section, fields in self._sections.items():
            if key in fields:
                return section
        known = ", ".join(k for f in self._sections.values() for k in f)
        raise ConfigError(f"config field `{key}`: unknown field (known: {known})", key)

    def _set(self, section: str, key: str, value: Any) -> None:
        self._sections.setdefault(section, {})[key] = value

    def __getitem__(self, key: str) -> Any:
        return self._sections[self._find(key)][key]

    def __setitem__(self, key: str, value: Any) -> None:
        self._sections[self._find(key)][key] = value

    def __getattr__(self, key: str) -> Any:
        try:
            return self[key]
        except ConfigError as e:
            raise AttributeError(str(e)) from None

    def __setattr__(self, key: str, value: Any) -> None:
        self[key] = value

    def to_dict(self) -> Dict[str, Dict[str, Any]]:
        """Section → field → value, SI."""
        return {s: dict(f) for s, f in self._sections.items()}

    def to_toml(self) -> str:
        """The configuration as a TOML file for ``--config``."""
        lines = []
        for section, fields in self._sections.items():
            lines.append(f"[{section}]")
            for key, value in fields.items():
                lines.append(f"{key} = {_toml_value(value)}")
            lines.append("")
        return "\n".join(lines)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={v!r}" for f in self._sections.values() for k, v in f.items())
        return f"Config({fields})"

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and self.to_dict() == other.to_dict()


def preset() -> Config:
    """The embedded default configuration (JIS6306 bearing, the paper's rotor), as a Config."""
    return Config()


def preset_toml() -> str:
    """The embedded default configuration as the program prints it: TOML with the source of
    every value in its comments."""
    return _native_text("preset")


def devices(gpu_backend: str = "auto") -> List[str]:
    """The GPU adapters, one line each, in the order ``devices=`` indexes them."""
    text = _native_text("devices", "--gpu-backend", gpu_backend)
    return [line for line in text.splitlines() if line]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, Real):
        return _number(float(v))
    if isinstance(v, str):
        return json.dumps(v)
    raise ConfigError(f"config value {v!r}: not a number, string or boolean")


def _parse_toml(text: str) -> Dict[str, Dict[str, Any]]:
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # pragma: no cover - exercised on Python 3.9 and 3.10
        import tomli as tomllib
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"config: {e}") from None
    sections: Dict[str, Dict[str, Any]] = {}
    for section, fields in data.items():
        if not isinstance(fields, dict):
            raise ConfigError(f"config field `{section}`: expected a [section] of fields", section)
        sections[section] = dict(fields)
    return sections


def _native_text(*args: str) -> str:
    return _native.run(["gpusweep", *args], False, None)["text"]


# --- arguments to a command line -------------------------------------------------------------

def _number(v: Number) -> str:
    """A number as the shortest text that reads back to the same double (Rust reads it alike)."""
    if isinstance(v, bool) or not isinstance(v, (Real, np.number)):
        raise InvalidArgument(f"{v!r}: not a number")
    f = float(v)
    if math.isfinite(f) and f == int(f) and abs(f) < 1e15:
        return str(int(f))
    return repr(f)


def _speeds(speeds: Union[str, Sequence[Number], Number]) -> str:
    if isinstance(speeds, str):
        return speeds
    if isinstance(speeds, (Real, np.number)):
        return f"{_number(speeds)}:{_number(speeds)}:1"
    s = list(speeds)
    if len(s) != 3:
        raise InvalidArgument(
            f"speeds: expected (lo, hi, step) in rad/s or 'LO:HI:STEP', got {speeds!r}", "speeds"
        )
    return ":".join(_number(x) for x in s)


def _params(params: Any) -> Mapping[str, Any]:
    if params is None:
        return {}
    if not isinstance(params, Mapping):
        raise InvalidArgument(
            f"params: expected a dict of config key → values, e.g. {{'gamma': [5e-6, 8e-6]}}, "
            f"got {type(params).__name__}", "params")
    return params


def _param(name: str, values: Any) -> str:
    if isinstance(values, str):
        return f"{name}={values}"
    if isinstance(values, (Real, np.number)):
        return f"{name}={_number(values)}"
    if np.ndim(values) > 1:
        raise InvalidArgument(
            f"params: {name}: expected one value or a 1-D sequence of values, got an array of "
            f"shape {np.shape(values)}", "params")
    vals = np.asarray(values, dtype=float).ravel()
    if vals.size == 0:
        raise InvalidArgument(f"params: {name}: no values", "params")
    return f"{name}=" + ",".join(_number(v) for v in vals)


def _state(ic: Union[str, Sequence[Number], Mapping[str, Number]]) -> str:
    if isinstance(ic, str):
        return ic
    if isinstance(ic, Mapping):
        full = [0.0] * len(STATE)
        for k, v in ic.items():
            name = k[:-4] if k.endswith("_m_s") else k[:-2] if k.endswith("_m") else k
            if name not in STATE:
                raise InvalidArgument(f"ic: unknown coordinate {k!r} (known: {', '.join(STATE)})", "ic")
            full[STATE.index(name)] = float(v)
        ic = full
    return ",".join(_number(v) for v in ic)


def _axis(name: str, axis: Union[str, Tuple[str, Number, Number, int]]) -> str:
    if isinstance(axis, str):
        return axis
    a = list(axis)
    if len(a) != 4:
        raise InvalidArgument(f"{name}: expected (coordinate, lo, hi, n) or 'COORD=LO..HI:N', got {axis!r}", name)
    coord, lo, hi, n = a
    return f"{coord}={_number(lo)}..{_number(hi)}:{int(n)}"


def _is_own_name(name: str) -> bool:
    """Whether ``name`` is one plain entry name of the kind gpusweep writes into a folder (its
    files, plots, subfolders and checkpoint), as report::names lists them."""
    if not name or name in (".", "..") or "/" in name or "\\" in name or "\0" in name:
        return False
    stem, _, ext = name.rpartition(".")
    return (
        ext in ("csv", "parquet", "md", "json", "html", "png", "svg")
        or name in ("up", "down", ".gpusweep-parts")
        or name.startswith("basin-")
    )


class _Call:
    """A command line being built, and the temporary files it names (a config, an IC table)."""

    def __init__(self, *command: str) -> None:
        self.argv: List[str] = ["gpusweep", *command]
        self.scratch: Optional[tempfile.TemporaryDirectory] = None

    def opt(self, flag: str, value: Any, conv: Callable[[Any], str] = str) -> None:
        if value is not None:
            self.argv += [flag, conv(value)]

    def flag(self, flag: str, on: bool) -> None:
        if on:
            self.argv.append(flag)

    def file(self, name: str, text: str) -> str:
        if self.scratch is None:
            self.scratch = tempfile.TemporaryDirectory(prefix="gpusweep-args-")
        path = os.path.join(self.scratch.name, name)
        with open(path, "w") as f:
            f.write(text)
        return path

    def model(self, config: Any, ic: Any) -> None:
        if config is not None:
            if isinstance(config, Config):
                self.opt("--config", self.file("config.toml", config.to_toml()))
            elif isinstance(config, Mapping):
                self.opt("--config", self.file("config.toml", Config(**config).to_toml()))
            else:
                self.opt("--config", os.fspath(config))
        self.opt("--ic", ic, _state)

    def ics(self, ics: Any) -> None:
        if ics is None or isinstance(ics, str):
            self.opt("--ics", ics)
            return
        # A table of initial conditions (a DataFrame, a dict of columns, a 2-D array with one
        # row per IC and the 12 coordinates): the CLI's file:PATH, a CSV headed by coordinates.
        if isinstance(ics, np.ndarray) or (isinstance(ics, Sequence) and not isinstance(ics, Mapping)):
            a = np.atleast_2d(np.asarray(ics, dtype=float))
            if a.shape[1] != len(STATE):
                raise InvalidArgument(f"ics: an array needs {len(STATE)} columns (one per coordinate), got {a.shape[1]}", "ics")
            cols = {c: a[:, k] for k, c in enumerate(STATE)}
        else:
            cols = {k: np.asarray(v, dtype=float).ravel() for k, v in dict(ics).items()}
            lengths = {k: len(v) for k, v in cols.items()}
            if len(set(lengths.values())) > 1:
                raise InvalidArgument(
                    "ics: every coordinate needs one value per initial condition, got "
                    + ", ".join(f"{k}: {n}" for k, n in lengths.items()), "ics")
        names = list(cols)
        rows = zip(*(cols[n] for n in names))
        text = ",".join(names) + "\n" + "".join(",".join(_number(v) for v in r) + "\n" for r in rows)
        self.opt("--ics", "file:" + self.file("ics.csv", text))

    def schedule(self, steps_per_rev, transient_revs, record_revs, lyapunov_revs, lyapunov_max_revs, max_transient_revs) -> None:
        self.opt("--steps-per-rev", steps_per_rev)
        self.opt("--transient-revs", transient_revs)
        self.opt("--record-revs", record_revs)
        self.opt("--lyapunov-revs", lyapunov_revs)
        self.opt("--lyapunov-max-revs", lyapunov_max_revs)
        self.opt("--max-transient-revs", max_transient_revs)

    def engine(self, method, precision, rtol, atol, backend, dispatch_steps, devices, gpu_backend) -> None:
        self.opt("--method", method)
        self.opt("--precision", precision)
        self.opt("--rtol", rtol, _number)
        self.opt("--atol", atol, _number)
        self.opt("--backend", backend)
        self.opt("--dispatch-steps", dispatch_steps)
        if devices is not None and not isinstance(devices, str):
            devices = ",".join(str(int(d)) for d in devices)
        self.opt("--devices", devices)
        self.opt("--gpu-backend", gpu_backend)

    def output(self, out: Optional[PathLike], force: bool, resume: bool = False) -> Tuple[str, bool]:
        """The output folder: the one asked for, or a new temporary one the result owns."""
        temporary = out is None
        folder = tempfile.mkdtemp(prefix="gpusweep-") if temporary else os.fspath(out)
        self.opt("--out", folder)
        self.flag("--force", force)
        self.flag("--resume", resume)
        return folder, temporary

    def run(self, keep_samples: bool = True, progress: ProgressArg = True) -> Dict[str, Any]:
        # The program's own progress bar and file list stay off; progress is shown here.
        self.argv.append("--quiet")
        try:
            with _Progress(progress) as p:
                return _native.run(self.argv, keep_samples, p.callback)
        finally:
            if self.scratch is not None:
                self.scratch.cleanup()


class _Progress:
    """Progress of a run: a tqdm bar when tqdm is installed, else a line on stderr per 5 %; or
    the caller's own ``progress(done, total, phase)``; or nothing (``progress=False``)."""

    def __init__(self, progress: ProgressArg) -> None:
        self.callback: Optional[Callable[[int, int, Optional[str]], None]] = None
        self.bar = None
        self.shown = -5
        if callable(progress):
            self.callback = progress
        elif progress is True:
            self.callback = self._show
        elif progress is not False:
            raise InvalidArgument(
                f"progress: expected True, False or a callable progress(done, total, phase), "
                f"got {progress!r}", "progress")

    def __enter__(self) -> "_Progress":
        return self

    def _show(self, done: int, total: int, phase: Optional[str]) -> None:
        if self.bar is None:
            try:
                from tqdm.auto import tqdm
            except ImportError:
                tqdm = None
            if tqdm is not None:
                self.bar = tqdm(total=total, unit="inst-rev", unit_scale=True, desc="gpusweep")
            else:
                self.bar = False
        if self.bar:
            if self.bar.total != total:
                self.bar.reset(total=total)
            self.bar.update(done - self.bar.n)
            if phase:
                self.bar.set_postfix_str(phase, refresh=False)
        else:
            percent = 100 * done // max(total, 1)
            if percent >= self.shown + 5:
                self.shown = percent - percent % 5
                print(f"gpusweep: {percent:3d} % of {total} inst-revs" + (f", {phase}" if phase else ""),
                      file=sys.stderr)

    def __exit__(self, *exc: Any) -> None:
        if self.bar:
            self.bar.close()


# --- results ---------------------------------------------------------------------------------

def _frame(columns: Mapping[str, np.ndarray], kind: str = "pandas") -> Any:
    if kind == "numpy":
        return dict(columns)
    if kind == "pandas":
        import pandas as pd
        return pd.DataFrame(dict(columns), copy=False)
    if kind == "arrow":
        import pyarrow as pa
        return pa.table(dict(columns))
    if kind == "polars":
        import polars as pl
        return pl.DataFrame(dict(columns))
    raise InvalidArgument(f"kind: one of 'pandas', 'arrow', 'polars', 'numpy', got {kind!r}", "kind")


def _read_table(folder: Path, name: str, kind: str = "pandas") -> Any:
    """A table the run wrote (`name`.csv or `name`.parquet), read as it was written."""
    csv, parquet = folder / f"{name}.csv", folder / f"{name}.parquet"
    if parquet.exists() and not csv.exists():
        if kind == "arrow":
            import pyarrow.parquet as pq
            return pq.read_table(parquet)
        if kind == "polars":
            import polars as pl
            return pl.read_parquet(parquet)
        import pandas as pd
        return pd.read_parquet(parquet)
    if not csv.exists():
        raise OutputError(f"{csv}: not written by this run", str(csv))
    if kind == "arrow":
        import pyarrow.csv as pcsv
        return pcsv.read_csv(csv)
    if kind == "polars":
        import polars as pl
        return pl.read_csv(csv)
    # keep_default_na=False: a class named "NA" or an empty cell stays text, as in the file.
    return _read_csv(csv, keep_default_na=False, na_values=[""])


def _read_csv(path: Path, **options: Any) -> Any:
    """pandas.read_csv with every number the double its text stands for: the files hold the
    shortest text that round-trips, and pandas before 3.0 parses floats only to within an ulp
    unless asked for round_trip (3.0 parses them exactly, and deprecates the option)."""
    import pandas as pd
    if int(pd.__version__.split(".")[0]) < 3:
        options.setdefault("float_precision", "round_trip")
    return pd.read_csv(path, **options)


class _Result:
    """What every command returns: its output folder and files, and how to copy them."""

    def __init__(self, raw: Dict[str, Any], temporary: bool) -> None:
        self.folder = Path(raw["out"])
        self.files: List[Path] = [Path(f) for f in raw.get("files", [])]
        self._temporary = temporary
        if temporary:
            # The run's temporary folder lives as long as its result.
            self._cleanup = weakref.finalize(self, shutil.rmtree, str(self.folder), True)

    def _json(self, name: str) -> Dict[str, Any]:
        with open(self.folder / name) as f:
            return json.load(f)

    def report(self, path: PathLike, force: bool = False) -> Path:
        """Writes the run's files into ``path``, the same files the command line writes into
        its ``--out`` (byte for byte; each file under a temporary name, then renamed).

        A folder holding another run's files is refused unless ``force=True``, which replaces
        those files only; a file of the user's own with one of these names is never replaced.
        """
        dest = Path(path)
        if dest.resolve() == self.folder.resolve():
            return dest
        manifest = self.folder / ".gpusweep-files"
        ours = [l for l in manifest.read_text().splitlines() if l] if manifest.exists() else []
        dest.mkdir(parents=True, exist_ok=True)
        theirs_manifest = dest / ".gpusweep-files"
        theirs = [l for l in theirs_manifest.read_text().splitlines() if l] if theirs_manifest.exists() else []
        if theirs and not force:
            raise OutputError(
                f"{dest}: holds another run's files ({len(theirs)}, listed in .gpusweep-files): "
                "pass force=True to replace them", str(dest))
        for name in ours:
            target = dest / name.rstrip("/")
            if target.exists() and name not in theirs:
                raise OutputError(f"{target}: a file this run did not write is in the way; move it first", str(target))
        for name in theirs:
            if name not in ours:
                # A hand-edited list may name anything: only a plain name inside dest, never
                # through a link, and only what the program writes (as the CLI's --force).
                plain = name.rstrip("/")
                if not _is_own_name(plain):
                    continue
                old = dest / plain
                if old.is_symlink():
                    continue
                if old.is_dir():
                    shutil.rmtree(old)
                elif old.exists():
                    old.unlink()
        for name in ours + [".gpusweep-files"]:
            src, target = self.folder / name.rstrip("/"), dest / name.rstrip("/")
            if src.is_dir():
                if target.exists():
                    shutil.rmtree(target)
                tmp = dest / f".{src.name}.partial"
                shutil.copytree(src, tmp)
                os.replace(tmp, target)
            elif src.exists():
                tmp = dest / f".{src.name}.partial"
                shutil.copyfile(src, tmp)
                os.replace(tmp, target)
        return dest

    def __repr__(self) -> str:
        return f"{type(self).__name__}(folder={str(self.folder)!r})"


class SweepResult(_Result):
    """A sweep's results.

    ``samples``: one row per stroboscopic sample (once per revolution): ``omega_rad_s``,
    ``ic``, the varied parameters (SI), ``n``, ``t_s``, the 12 state columns (m, m/s; float32
    from an f32 run, the values as computed). ``summary``: one row per instance (motion class,
    period, λ1 in 1/s, amplitudes…). ``attractors``, ``regimes``: as in attractors.csv and
    regimes.csv. ``run``: run.json as a dict. Where the analysis was off (``analysis=False``)
    only ``samples`` and ``run`` exist.
    """

    def __init__(self, raw: Dict[str, Any], temporary: bool) -> None:
        super().__init__(raw, temporary)
        #: The sample columns as numpy arrays (None when keep_samples=False).
        self.arrays: Optional[Dict[str, np.ndarray]] = raw.get("samples")
        self.shard_only: bool = raw.get("shard_only", False)
        #: A continuation's directions, each a complete sweep in its subfolder ("up", "down").
        self.directions: List[str] = [d for d in ("up", "down") if (self.folder / d / "run.json").exists()]

    def direction(self, name: str) -> "SweepResult":
        """A continuation's sweep in one direction (``"up"`` or ``"down"``): its samples,
        summary, regimes and run.json, read from its subfolder."""
        if name not in self.directions:
            raise InvalidArgument(f"direction: {name!r} is not one of this run's ({self.directions})", "direction")
        sub = SweepResult({"out": str(self.folder / name), "files": []}, False)
        sub._parent = self  # the temporary folder stays while the direction is used
        return sub

    def _here(self, name: str) -> Path:
        if self.directions:
            raise InvalidArgument(
                f"{name}: a continuation writes one sweep per direction: use "
                + " or ".join(f".direction({d!r}).{name}" for d in self.directions), name)
        return self.folder

    @property
    def run(self) -> Dict[str, Any]:
        self._here("run")
        return self._json("run.json")

    @property
    def samples(self) -> Any:
        return self.samples_as("pandas")

    def samples_as(self, kind: str = "pandas") -> Any:
        """The samples as ``pandas``, ``arrow`` (a pyarrow Table), ``polars`` or ``numpy``
        (a dict of arrays)."""
        if self.arrays is not None:
            return _frame(self.arrays, kind)
        return _read_table(self._here("samples"), "poincare", kind)

    @property
    def summary(self) -> Any:
        return _read_table(self._here("summary"), "summary")

    @property
    def attractors(self) -> Any:
        return _read_table(self._here("attractors"), "attractors")

    @property
    def regimes(self) -> Any:
        return _read_table(self._here("regimes"), "regimes")

    @property
    def jumps(self) -> Any:
        """A continuation's jumps along every chain (jumps.csv)."""
        return _read_table(self.folder, "jumps")

    def table(self, name: str, kind: str = "pandas") -> Any:
        """Any table the run wrote (``summary``, ``waterfall``, …) as ``pandas``, ``arrow`` or
        ``polars``."""
        return _read_table(self.folder, name, kind)


class OrbitResult(_Result):
    """One speed in detail: ``record`` (orbit.json: class, λ1, spectrum), ``samples``
    (poincare.csv), ``orbit`` (the dense window, orbit.csv), ``spectrum`` (spectrum.csv),
    ``contact_force`` (contact_force.csv)."""

    @property
    def record(self) -> Dict[str, Any]:
        return self._json("orbit.json")

    @property
    def samples(self) -> Any:
        return _read_table(self.folder, "poincare")

    @property
    def orbit(self) -> Any:
        return _read_table(self.folder, "orbit")

    @property
    def spectrum(self) -> Any:
        return _read_table(self.folder, "spectrum")

    @property
    def contact_force(self) -> Any:
        return _read_table(self.folder, "contact_force")


class BasinResult(_Result):
    """Basins of attraction at one speed: ``labels`` (ny × nx numpy array, row j at ``y[j]``,
    column i at ``x[i]``, each point's attractor index), ``x`` and ``y`` (the axes' values, SI),
    ``attractors`` (basin_attractors.csv), ``record`` (basin.json), ``points`` (basin.csv)."""

    def __init__(self, raw: Dict[str, Any], temporary: bool) -> None:
        super().__init__(raw, temporary)
        self.nx, self.ny = raw["nx"], raw["ny"]
        self.labels: np.ndarray = raw["labels"].reshape(self.ny, self.nx)
        self.x: np.ndarray = raw["x"]
        self.y: np.ndarray = raw["y"]
        self.files = sorted(p for p in self.folder.iterdir() if not p.name.startswith("."))

    @property
    def record(self) -> Dict[str, Any]:
        return self._json("basin.json")

    @property
    def attractors(self) -> Any:
        return _read_table(self.folder, "basin_attractors")

    @property
    def points(self) -> Any:
        return _read_table(self.folder, "basin")

    @property
    def extent(self) -> Tuple[float, float, float, float]:
        """(x lo, x hi, y lo, y hi), for matplotlib's ``imshow(..., extent=)``."""
        return (float(self.x[0]), float(self.x[-1]), float(self.y[0]), float(self.y[-1]))


class MapResult(_Result):
    """A regime map: ``cells`` (map.csv: class, pieces, λ1, amplitude, loads per cell),
    ``run`` (run.json)."""

    def __init__(self, raw: Dict[str, Any], temporary: bool) -> None:
        super().__init__(raw, temporary)
        self.cell_count: int = raw["cells"]

    @property
    def cells(self) -> Any:
        return _read_table(self.folder, "map")

    @property
    def run(self) -> Dict[str, Any]:
        return self._json("run.json")


def _finish(call: _Call, folder: str, temporary: bool, keep_samples: bool, progress: ProgressArg) -> Dict[str, Any]:
    try:
        return call.run(keep_samples, progress)
    except RunStopped:
        # The checkpoint is in the folder: it stays, for ``out=folder, resume=True``.
        raise
    except BaseException:
        if temporary:
            shutil.rmtree(folder, ignore_errors=True)
        raise


# --- the commands ----------------------------------------------------------------------------

def sweep(
    speeds: Union[str, Sequence[Number]] = (1700, 2500, 0.5),
    *,
    params: Optional[Mapping[str, Any]] = None,
    ics: Any = None,
    ic: Any = None,
    config: Union[Config, Mapping[str, Any], PathLike, None] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    method: Optional[str] = None,
    analysis: bool = True,
    steps_per_rev: Optional[int] = None,
    transient_revs: Optional[int] = None,
    record_revs: Optional[int] = None,
    lyapunov_revs: Optional[int] = None,
    lyapunov_max_revs: Optional[int] = None,
    max_transient_revs: Optional[int] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    dispatch_steps: Optional[int] = None,
    devices: Union[str, Sequence[int], None] = None,
    gpu_backend: Optional[str] = None,
    diagram: Optional[str] = None,
    continuation: Optional[str] = None,
    basin_speeds: Optional[Sequence[Number]] = None,
    basin_x: Any = None,
    basin_y: Any = None,
    format: Optional[str] = None,
    out: Optional[PathLike] = None,
    force: bool = False,
    resume: bool = False,
    shard: Optional[str] = None,
    chunk: Optional[int] = None,
    keep_samples: bool = True,
    progress: ProgressArg = True,
) -> SweepResult:
    """A sweep over shaft speed: ``gpusweep --speeds LO:HI:STEP``.

    speeds: (lo, hi, step) in rad/s, hi included when on the grid, or 'LO:HI:STEP'.
    params: config key → values, varied per instance (the ensemble is speeds × every
        parameter's values × ICs): a number, a sequence or array of values, or the CLI's
        'LO..HI:N' / 'LO..HI:N:log' text. SI units.
    ics: initial conditions per speed on top of ``ic``: the CLI's text ('grid:…', 'random:…',
        'file:PATH'), or a table (DataFrame, dict of coordinate → values, or an N × 12 array).
    ic: the base initial state: 12 values (m, m/s) or a dict coordinate → value.
    config: a Config, a dict of overrides, or a TOML file's path.
    backend: 'auto', 'gpu' or 'cpu'. precision: 'f32' or 'f64' (default: f32 on a GPU, f64
        on the CPU). method: 'rk4' (the CLI's default) or 'adaptive' (the DOP853 reference).
    analysis: False writes only the samples and run.json (``--no-analysis``).
    out: the output folder (default: a temporary folder that lives as long as the result;
        ``report(path)`` copies its files). force, resume, shard, chunk: as on the CLI; after
        Ctrl-C (``Interrupted``) the same call with ``resume=True`` and the same ``out``
        finishes the run from its checkpoint.
    keep_samples: hand the samples back in memory (numpy, no copy); False reads them from
        poincare.csv when asked for.
    progress: True (tqdm when installed, else a line per 5 % on stderr), False, or a
        callable ``progress(done, total, phase)`` of instance-revolutions.

    The other arguments are the CLI's options of the same name (``--steps-per-rev`` …).
    """
    c = _Call()
    c.opt("--speeds", speeds, _speeds)
    for name, values in _params(params).items():
        c.opt("--param", _param(name, values))
    c.model(config, ic)
    c.ics(ics)
    c.schedule(steps_per_rev, transient_revs, record_revs, lyapunov_revs, lyapunov_max_revs, max_transient_revs)
    c.engine(method, precision, rtol, atol, backend, dispatch_steps, devices, gpu_backend)
    c.opt("--diagram", diagram)
    c.opt("--continuation", continuation)
    if basin_speeds is not None:
        c.opt("--basin-speeds", ",".join(_number(w) for w in basin_speeds))
    c.opt("--basin-x", basin_x, lambda a: _axis("basin_x", a))
    c.opt("--basin-y", basin_y, lambda a: _axis("basin_y", a))
    c.opt("--format", format)
    c.flag("--no-analysis", not analysis)
    c.opt("--shard", shard)
    c.opt("--chunk", chunk)
    folder, temporary = c.output(out, force, resume)
    # A continuation's samples are per direction, in its subfolders: read from there.
    keep = keep_samples and continuation is None
    return SweepResult(_finish(c, folder, temporary, keep, progress), temporary)


def orbit(
    speed: Number,
    *,
    ic: Any = None,
    config: Union[Config, Mapping[str, Any], PathLike, None] = None,
    steps_per_rev: Optional[int] = None,
    transient_revs: Optional[int] = None,
    record_revs: Optional[int] = None,
    lyapunov_revs: Optional[int] = None,
    lyapunov_max_revs: Optional[int] = None,
    max_transient_revs: Optional[int] = None,
    dense_revs: Optional[int] = None,
    plot_revs: Optional[int] = None,
    linear_spectrum: bool = False,
    lyapunov_spectrum: Optional[int] = None,
    spectrum_backend: Optional[str] = None,
    gpu_backend: Optional[str] = None,
    out: Optional[PathLike] = None,
    force: bool = False,
) -> OrbitResult:
    """One speed (rad/s) in detail: ``gpusweep orbit --speed W``: Poincaré map, dense window,
    orbits, spectrum, motion class, optionally the leading K Lyapunov exponents
    (``lyapunov_spectrum=K``). Arguments as the CLI's options of the same name."""
    c = _Call("orbit")
    c.opt("--speed", speed, _number)
    c.model(config, ic)
    c.schedule(steps_per_rev, transient_revs, record_revs, lyapunov_revs, lyapunov_max_revs, max_transient_revs)
    c.opt("--dense-revs", dense_revs)
    c.opt("--plot-revs", plot_revs)
    c.flag("--linear-spectrum", linear_spectrum)
    c.opt("--lyapunov-spectrum", lyapunov_spectrum)
    c.opt("--spectrum-backend", spectrum_backend)
    c.opt("--gpu-backend", gpu_backend)
    folder, temporary = c.output(out, force)
    return OrbitResult(_finish(c, folder, temporary, False, False), temporary)


def basin(
    speed: Number,
    x: Union[str, Tuple[str, Number, Number, int]],
    y: Union[str, Tuple[str, Number, Number, int]],
    *,
    ic: Any = None,
    config: Union[Config, Mapping[str, Any], PathLike, None] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    method: Optional[str] = None,
    steps_per_rev: Optional[int] = None,
    transient_revs: Optional[int] = None,
    record_revs: Optional[int] = None,
    lyapunov_revs: Optional[int] = None,
    lyapunov_max_revs: Optional[int] = None,
    max_transient_revs: Optional[int] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    dispatch_steps: Optional[int] = None,
    devices: Union[str, Sequence[int], None] = None,
    gpu_backend: Optional[str] = None,
    full_length: bool = False,
    out: Optional[PathLike] = None,
    force: bool = False,
    resume: bool = False,
    shard: Optional[str] = None,
    chunk: Optional[int] = None,
    progress: ProgressArg = True,
) -> BasinResult:
    """Basins of attraction at one speed (rad/s) over a grid of two state coordinates:
    ``gpusweep basin``. x, y: ('x_p', lo, hi, n) in SI or the CLI's 'x_p=LO..HI:N'. The label
    grid comes back as a 2-D numpy array (``labels[j, i]`` at ``(x[i], y[j])``)."""
    c = _Call("basin")
    c.opt("--speed", speed, _number)
    c.opt("--x", x, lambda a: _axis("x", a))
    c.opt("--y", y, lambda a: _axis("y", a))
    c.model(config, ic)
    c.schedule(steps_per_rev, transient_revs, record_revs, lyapunov_revs, lyapunov_max_revs, max_transient_revs)
    c.engine(method, precision, rtol, atol, backend, dispatch_steps, devices, gpu_backend)
    c.flag("--full-length", full_length)
    c.opt("--shard", shard)
    c.opt("--chunk", chunk)
    folder, temporary = c.output(out, force, resume)
    return BasinResult(_finish(c, folder, temporary, False, progress), temporary)


def map(
    speeds: Union[str, Sequence[Number], Number],
    params: Mapping[str, Any],
    *,
    ics: Any = None,
    ic: Any = None,
    config: Union[Config, Mapping[str, Any], PathLike, None] = None,
    backend: str = "auto",
    precision: Optional[str] = None,
    method: Optional[str] = None,
    steps_per_rev: Optional[int] = None,
    transient_revs: Optional[int] = None,
    record_revs: Optional[int] = None,
    lyapunov_revs: Optional[int] = None,
    lyapunov_max_revs: Optional[int] = None,
    max_transient_revs: Optional[int] = None,
    rtol: Optional[float] = None,
    atol: Optional[float] = None,
    dispatch_steps: Optional[int] = None,
    devices: Union[str, Sequence[int], None] = None,
    gpu_backend: Optional[str] = None,
    format: Optional[str] = None,
    out: Optional[PathLike] = None,
    force: bool = False,
    resume: bool = False,
    shard: Optional[str] = None,
    chunk: Optional[int] = None,
    progress: ProgressArg = True,
) -> MapResult:
    """A regime map over speed × one parameter, or parameter × parameter at one speed
    (``speeds`` a single number): ``gpusweep map``. params: one or two config keys → values,
    as for ``sweep``."""
    c = _Call("map")
    c.opt("--speeds", speeds, _speeds)
    for name, values in _params(params).items():
        c.opt("--param", _param(name, values))
    c.model(config, ic)
    c.ics(ics)
    c.schedule(steps_per_rev, transient_revs, record_revs, lyapunov_revs, lyapunov_max_revs, max_transient_revs)
    c.engine(method, precision, rtol, atol, backend, dispatch_steps, devices, gpu_backend)
    c.opt("--format", format)
    c.opt("--shard", shard)
    c.opt("--chunk", chunk)
    folder, temporary = c.output(out, force, resume)
    return MapResult(_finish(c, folder, temporary, False, progress), temporary)
