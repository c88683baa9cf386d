"""Type stubs of gpusweep._native, the compiled half of the package (python/src/lib.rs)."""

from typing import Any, Callable, Dict, List, Optional

def run(
    argv: List[str],
    keep_samples: bool = True,
    progress: Optional[Callable[[int, int, Optional[str]], None]] = None,
) -> Dict[str, Any]:
    """Runs the command line ``argv`` (the program's name first) in-process with the GIL
    released. Every 100 ms the calling thread checks for Ctrl-C (the run then stops at its next
    chunk boundary, its checkpoint kept, and gpusweep.errors.Interrupted is raised) and calls
    ``progress(done, total, phase)`` with the instance-revolutions of the pass under way.

    Returns a dict with ``kind`` ('sweep', 'basin', 'map', 'orbit' or 'text') and ``out``,
    ``files``; a sweep's ``samples`` (column name → numpy array), a basin's ``labels``
    (flat, row-major, y slowest), ``x``, ``y``, ``nx``, ``ny``; a map's ``cells``; text
    commands' ``text``. Errors raise gpusweep.errors' classes with the CLI's messages.
    """

def version() -> str:
    """The gpusweep version this module was built from."""
