//! gpusweep._native: the gpusweep library behind the Python module. A call is a command line
//! (built by gpusweep/__init__.py from keyword arguments), parsed by the binary's own parser and
//! run on a thread of its own while the GIL is released; the calling thread polls it for
//! Ctrl-C and progress, and hands back the kept results as numpy arrays.

use gpusweep::cli::args::{Cli, Request};
use gpusweep::commands::assemble::SweepOutcome;
use gpusweep::commands::basin::{BasinRecord, run_basin};
use gpusweep::commands::map::run_map;
use gpusweep::commands::orbit::run_orbit;
use gpusweep::commands::progress::{Watch, watch_this_thread};
use gpusweep::commands::stop;
use gpusweep::commands::sweep::run_sweep;
use gpusweep::error::Error;
use gpusweep::integrate::ensemble::Precision;
use numpy::IntoPyArray;
use pyo3::exceptions::PyRuntimeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

/// How often the calling thread looks at the run: Ctrl-C and the progress callback.
const POLL: Duration = Duration::from_millis(100);

/// The name a stop asked for by Ctrl-C carries into the error (and the checkpoint message).
const INTERRUPT: &str = "KeyboardInterrupt";

/// What a finished command hands back before it becomes Python objects.
enum Done {
    Sweep(Box<SweepOutcome>, PathBuf),
    Basin(Box<BasinRecord>, Vec<Vec<f64>>, PathBuf),
    Map(Vec<PathBuf>, usize, PathBuf),
    Orbit(Vec<PathBuf>, PathBuf),
    Text(String),
}

/// Runs the request as the binary would, the sweep keeping its samples in memory when asked.
fn execute(request: Request, command: Vec<String>, keep_samples: bool) -> Result<Done, Error> {
    Ok(match request {
        Request::Sweep(cfg, mut spec) => {
            spec.keep_samples = keep_samples;
            let out = run_sweep(&cfg, &spec, command)?;
            Done::Sweep(Box::new(out), spec.out)
        }
        Request::Basin(cfg, spec) => {
            let r = run_basin(&cfg, &spec)?;
            let axes = [&spec.x, &spec.y]
                .map(|a| (0..a.n).map(|i| a.value(i)).collect())
                .to_vec();
            Done::Basin(Box::new(r), axes, spec.sweep.out)
        }
        Request::Map(cfg, spec) => {
            let r = run_map(&cfg, &spec, command)?;
            Done::Map(r.files, r.cells, spec.out)
        }
        Request::Orbit { cfg, spec, .. } => {
            let r = run_orbit(&cfg, &spec)?;
            Done::Orbit(r.files, spec.out)
        }
        Request::Preset => Done::Text(gpusweep::model::config::DEFAULT_TOML.to_string()),
        Request::Devices(api) => {
            Done::Text(gpusweep::engine::gpu::device::adapter_list(api).join("\n"))
        }
        Request::Merge { .. } => {
            return Err(Error::arg(
                "merge",
                "not offered in Python: run `gpusweep merge` on the shard folders",
            ));
        }
    })
}

/// An instance of gpusweep.errors' class `class` with the message `msg`; `arg` names the
/// argument or field the message is about.
fn raise(py: Python<'_>, class: &str, msg: String, arg: Option<String>) -> PyErr {
    // As the binary prints it: control characters shown, a huge argument cut.
    let msg = gpusweep::error::printable(&msg, true);
    let made = py
        .import("gpusweep.errors")
        .and_then(|m| m.getattr(class))
        .and_then(|c| c.call1((msg.clone(), arg)));
    match made {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// The Python exception of a library error: the CLI's message, in the class that says what
/// kind of error it is.
fn error(py: Python<'_>, e: Error, interrupted: bool) -> PyErr {
    let msg = e.to_string();
    match e {
        Error::InvalidArg { arg, .. } => raise(py, "InvalidArgument", msg, Some(arg)),
        Error::ConfigField { field, .. } => raise(py, "ConfigError", msg, Some(field)),
        Error::ConfigSyntax { source_name, .. } => raise(py, "ConfigError", msg, Some(source_name)),
        Error::Io { path, .. } => raise(py, "OutputError", msg, Some(path.display().to_string())),
        Error::Gpu(_) => raise(py, "GpuError", msg, None),
        Error::Stopped(_) if interrupted => raise(py, "Interrupted", msg, None),
        Error::Stopped(_) => raise(py, "RunStopped", msg, None),
        Error::Plot(_) => raise(py, "GpusweepError", msg, None),
    }
}

/// A column as a numpy array, its buffer moved, not copied.
fn array<'py, T: numpy::Element>(py: Python<'py>, v: Vec<T>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

fn paths(py: Python<'_>, files: &[PathBuf]) -> PyResult<Py<PyAny>> {
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    Ok(PyList::new(py, names)?.into_any().unbind())
}

/// The finished command as a dict for gpusweep/__init__.py.
fn to_python(py: Python<'_>, done: Done) -> PyResult<Py<PyAny>> {
    let d = PyDict::new(py);
    match done {
        Done::Sweep(o, out) => {
            d.set_item("kind", "sweep")?;
            d.set_item("out", out.display().to_string())?;
            d.set_item("files", paths(py, &o.files)?)?;
            d.set_item("shard_only", o.shard_only)?;
            let f32 = o.record.precision == Precision::F32;
            if let Some(s) = o.samples {
                let cols = PyDict::new(py);
                cols.set_item("omega_rad_s", array(py, s.omega))?;
                cols.set_item("ic", array(py, s.ic))?;
                let names: Vec<String> = o
                    .record
                    .parameters
                    .iter()
                    .map(|p| p.column().to_string())
                    .collect();
                for (name, col) in names.iter().zip(s.params) {
                    cols.set_item(name, array(py, col))?;
                }
                cols.set_item("n", array(py, s.n))?;
                cols.set_item("t_s", array(py, s.t))?;
                for (name, col) in gpusweep::model::equations::STATE_COLUMNS
                    .iter()
                    .zip(s.state)
                {
                    // An f32 run's values are f32 numbers: as float32 they are exactly what
                    // was computed (and what poincare.csv's text reads back to in f32).
                    if f32 {
                        let c: Vec<f32> = col.iter().map(|v| *v as f32).collect();
                        cols.set_item(name, array(py, c))?;
                    } else {
                        cols.set_item(name, array(py, col))?;
                    }
                }
                d.set_item("samples", cols)?;
            }
        }
        Done::Basin(r, axes, out) => {
            d.set_item("kind", "basin")?;
            d.set_item("out", out.display().to_string())?;
            d.set_item("nx", r.nx)?;
            d.set_item("ny", r.ny)?;
            let labels: Vec<i64> = r.labels.iter().map(|&l| l as i64).collect();
            d.set_item("labels", array(py, labels))?;
            let [x, y]: [Vec<f64>; 2] = axes
                .try_into()
                .map_err(|_| PyRuntimeError::new_err("gpusweep: a basin has two axes"))?;
            d.set_item("x", array(py, x))?;
            d.set_item("y", array(py, y))?;
            d.set_item("shard_only", r.shard_only)?;
        }
        Done::Map(files, cells, out) => {
            d.set_item("kind", "map")?;
            d.set_item("out", out.display().to_string())?;
            d.set_item("files", paths(py, &files)?)?;
            d.set_item("cells", cells)?;
        }
        Done::Orbit(files, out) => {
            d.set_item("kind", "orbit")?;
            d.set_item("out", out.display().to_string())?;
            d.set_item("files", paths(py, &files)?)?;
        }
        Done::Text(t) => {
            d.set_item("kind", "text")?;
            d.set_item("text", t)?;
        }
    }
    Ok(d.into_any().unbind())
}

/// Runs the command line `argv` (the program's name first). The GIL is released while it
/// runs; every 100 ms the calling thread checks for Ctrl-C (which stops the run at its next
/// chunk boundary, the checkpoint kept, and raises gpusweep.errors.Interrupted) and calls
/// `progress(done, total, phase)` with the instance-revolutions of the pass under way.
#[pyfunction]
#[pyo3(signature = (argv, keep_samples = true, progress = None))]
fn run(
    py: Python<'_>,
    argv: Vec<String>,
    keep_samples: bool,
    progress: Option<Py<PyAny>>,
) -> PyResult<Py<PyAny>> {
    let cli = Cli::try_parse_from_with_defaults(&argv).map_err(|e| {
        let text = e.to_string();
        let msg = text.strip_prefix("error: ").unwrap_or(&text).trim_end();
        // clap names the option in its message; the first `--name` in it is the argument.
        let arg = msg
            .split(['\'', ' ', '<', '='])
            .find(|w| w.starts_with("--"))
            .map(String::from);
        raise(py, "InvalidArgument", msg.to_string(), arg)
    })?;
    let request = cli.request().map_err(|e| error(py, e, false))?;
    stop::reset();
    let watch = Arc::new(Watch::default());
    let seen_by_run = watch.clone();
    let handle = std::thread::Builder::new()
        .name("gpusweep-run".into())
        .spawn(move || {
            watch_this_thread(seen_by_run);
            execute(request, argv, keep_samples)
        })
        .map_err(|e| PyRuntimeError::new_err(format!("gpusweep: no thread for the run: {e}")))?;
    let mut interrupted: Option<PyErr> = None;
    let mut callback_failed: Option<PyErr> = None;
    loop {
        let finished = py.detach(|| {
            let t = std::time::Instant::now();
            while t.elapsed() < POLL && !handle.is_finished() {
                std::thread::sleep(Duration::from_millis(5));
            }
            handle.is_finished()
        });
        if let Err(e) = py.check_signals() {
            stop::request(INTERRUPT);
            interrupted.get_or_insert(e);
        }
        // A progress callback that raises stops the run as Ctrl-C does; Ctrl-C itself lands
        // there when it comes while the callback runs (a tqdm bar's update).
        if let (Some(cb), Some(seen), None) = (&progress, watch.seen(), &callback_failed)
            && let Err(e) = cb.call1(py, (seen.done, seen.total, seen.phase))
        {
            stop::request(INTERRUPT);
            if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                interrupted.get_or_insert(e);
            } else {
                callback_failed = Some(e);
            }
        }
        if finished {
            break;
        }
    }
    let outcome = handle.join().map_err(|_| {
        PyRuntimeError::new_err("gpusweep: the run panicked (a bug: please report it)")
    })?;
    stop::reset();
    if let Some(e) = callback_failed {
        return Err(e);
    }
    match (outcome, interrupted) {
        (Ok(done), None) => to_python(py, done),
        (Err(e), interrupted) => Err(error(py, e, interrupted.is_some())),
        // Ctrl-C came as the last files were written: they are complete, and the interrupt
        // still ends the caller's code.
        (Ok(done), Some(_)) => {
            let out = match &done {
                Done::Sweep(_, o)
                | Done::Basin(_, _, o)
                | Done::Map(_, _, o)
                | Done::Orbit(_, o) => o.display().to_string(),
                Done::Text(_) => String::new(),
            };
            Err(raise(
                py,
                "Interrupted",
                format!("interrupted after the run completed: its files are in {out}"),
                None,
            ))
        }
    }
}

/// The gpusweep version this module was built from.
#[pyfunction]
fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(version, m)?)?;
    Ok(())
}
