"""The exceptions gpusweep raises: each carries the message the command line prints (after
``gpusweep: ``) and, where there is one, the argument, config field or path it is about."""

from typing import Optional


class GpusweepError(Exception):
    """Every error of a gpusweep run.

    ``argument`` names the option, config field or path the message is about, as the
    command line spells it (``--speeds``, ``gamma``, a file's path), or is None.
    """

    def __init__(self, message: str, argument: Optional[str] = None) -> None:
        super().__init__(message)
        self.message = message
        self.argument = argument


class InvalidArgument(GpusweepError, ValueError):
    """A value the run cannot take: an empty speed range, an unknown parameter, a bad grid."""


class ConfigError(InvalidArgument):
    """A configuration that does not hold: a malformed file, an unknown or negative field."""


class OutputError(GpusweepError, OSError):
    """The output folder or a file in it cannot be written (or holds another run's files)."""


class GpuError(GpusweepError):
    """No GPU adapter (of the API asked for), or one that failed."""


class RunStopped(GpusweepError):
    """A run that stopped before it finished (a failed device, a full disk): the completed
    parts are kept in the output folder's checkpoint, and the message says how to resume."""


class Interrupted(RunStopped, KeyboardInterrupt):
    """Ctrl-C (or a raising progress callback) stopped the run at a chunk boundary with its
    checkpoint kept: the same call with ``resume=True`` and the same ``out`` finishes it."""
