"""Typed errors raised by drake_grasp.

Every error a user can trigger with bad input is a subclass of ``ValueError``
(so ``except ValueError`` keeps working) and its message names the argument and,
where it applies, the shapes involved.
"""

import os
import tempfile
from pathlib import Path


class GraspInputError(ValueError):
    """An argument given to the analysis core is malformed (shape, NaN/inf, range)."""


class ModelError(ValueError):
    """A model file, body name or plant does not fit what drake_grasp needs."""


class SolverUnavailableError(RuntimeError):
    """The requested MathematicalProgram solver is not available in this pydrake build."""


class SimulationError(RuntimeError):
    """Drake's simulation of the plant failed (e.g. its discrete contact solver did not converge)."""


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C (a KeyboardInterrupt) during :func:`~drake_grasp.simulation.simulate`: ``log`` is the
    :class:`~drake_grasp.log.SimulationLog` of the run up to that moment (its ``duration`` the time reached)."""

    def __init__(self, message: str, log=None):
        super().__init__(message)
        self.log = log

    def __reduce__(self):  # (pickled with its log: a worker process's interrupt reaches its parent whole)
        return type(self), (str(self), self.log)


def check_output_path(path, what: str) -> Path:
    """``path`` (``~`` expanded) if a file can be written there, else a GraspInputError starting with
    ``what`` (the argument's name): a directory, a folder that does not exist, or not writable. The
    suffix is the caller's to check (each output has its own)."""
    try:
        text = os.fspath(path)
        if not isinstance(text, str) or "\0" in text:
            raise TypeError
        path = Path(text).expanduser()
    except (TypeError, ValueError):
        raise GraspInputError(f"{what} must be a file path (a str or os.PathLike); got {path!r}") from None
    except RuntimeError as exc:  # ~user of no such user
        raise GraspInputError(f"{what} {path!r}: {exc}") from None
    if text.endswith(("/", os.sep)):
        raise GraspInputError(f"{what} {text!r} ends with a separator: give a file name")
    try:
        return _writable(path, what)
    except OSError as exc:  # e.g. a name too long for the file system (ENAMETOOLONG from is_dir)
        raise GraspInputError(f"{what} {os.fspath(path)!r}: {exc.strerror or exc}") from None


def _writable(path: Path, what: str) -> Path:
    if path.is_dir():
        raise GraspInputError(f"{what} {os.fspath(path)!r} is a directory; give a file name")
    parent = path.parent if str(path.parent) else Path(".")
    file_on_the_way = next((p for p in [parent, *parent.parents] if p.exists() and not p.is_dir()), None)
    if file_on_the_way is not None:
        raise GraspInputError(f"{what} {os.fspath(path)!r}: {os.fspath(file_on_the_way)!r} is a file, not a folder")
    if not parent.is_dir():
        raise GraspInputError(f"{what} {os.fspath(path)!r}: the folder {os.fspath(parent)!r} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise GraspInputError(f"{what} {os.fspath(path)!r}: not writable")
    try:  # a file made and removed there (access() said yes for /sys, where no file can be made)
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".drake_grasp_probe_")
        os.close(fd)
        os.remove(probe)
    except OSError as exc:
        raise GraspInputError(f"{what} {os.fspath(path)!r}: no file can be made in {os.fspath(parent)!r} "
                              f"({exc.strerror or exc})") from None
    return path


def check_choice(name: str, value, choices, *, error: type | None = None) -> str:
    """``value`` when it is one of the strings ``choices``, else an error (default GraspInputError)
    naming ``name`` and the choices, and the right spelling when only the case differs: the
    options are case-sensitive (solver names are read in any case, as Drake's and cvxpy's)."""
    if isinstance(value, str) and value in choices:
        return value
    hint = ""
    if isinstance(value, str):
        same = [c for c in choices if c.lower() == value.lower()]
        if same:
            hint = f" (did you mean {same[0]!r}? the options are lower case)"
    raise (GraspInputError if error is None else error)(f"{name} must be one of {tuple(choices)}; got {value!r}{hint}")


def check_flag(name: str, value) -> bool:
    """``value`` as a bool when it is one (a numpy bool, or the ints 0 and 1, too), else a GraspInputError
    naming ``name``: ``bool("no")`` is True, which silently turned ``fix_wrist="no"`` into a welded wrist."""
    import numpy as np

    if isinstance(value, (bool, np.bool_)) or (isinstance(value, (int, np.integer)) and value in (0, 1)):
        return bool(value)
    raise GraspInputError(f"{name} must be True or False; got {value!r}")
