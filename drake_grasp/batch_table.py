"""The batch table's file formats: Parquet streamed one row group per chunk, or one NumPy .npz.

:func:`~drake_grasp.batch.evaluate_grasps` writes its rows through a :class:`TableWriter`
(columns are numpy arrays of one chunk each); :func:`read_table` reads either format back,
sorted by the ``index`` column. Parquet needs pyarrow (the ``scale`` extra); without it the
table is an .npz written at the end.
"""

from __future__ import annotations

import contextlib
import importlib.util
import os
import socket
from pathlib import Path

import numpy as np

from drake_grasp.errors import GraspInputError, check_output_path

__all__ = ["TableWriter", "check_output", "read_table", "table_format"]


ROW_GROUP_ROWS = 4096  # Parquet rows per row group: small chunks are gathered first (the writer keeps
# ~20 kB of metadata per row group: a user's 10,000 one-grasp chunks grew it by 207 MB)


class TableWriter:
    """Streams chunks to Parquet (row groups of at least :data:`ROW_GROUP_ROWS` rows, the chunks
    gathered until then) or collects them for one .npz at the end.

    Rows go to a temporary file beside ``path``, renamed to ``path`` only when the run completes:
    an interrupted or failed run never leaves a partial table under the final name (nor replaces
    an earlier complete one); its rows are kept as ``<stem>.partial<suffix>`` (``.partial-2`` ... when an
    earlier interrupted run's is there; see :meth:`close`).
    """

    def __init__(self, path, fmt, columns: dict | None = None):
        """``columns``: name -> dtype of the table, for an empty input's empty table (none: no file)."""
        if fmt not in ("parquet", "npz", "none"):  # (a "csv" had written an .npz under the csv name)
            raise ValueError(f"fmt must be 'parquet', 'npz' or 'none' (table_format's); got {fmt!r}")
        self.path, self.fmt, self.columns = path, fmt, columns
        # The temporary names this host and pid namespace: a dead one is judged only by its own kind (another
        # machine's or container's pid says nothing here: a live run's table had been removed across them).
        self._tmp = None if path is None else os.path.join(os.path.dirname(os.fspath(path)) or ".",
                                                           f".{os.path.basename(os.fspath(path))}.{_WHO}.{os.getpid()}.tmp")
        if path is not None:
            _remove_dead_temporaries(self._tmp)
        self._writer = None
        self._parts = []
        self._buffer, self._buffered = [], 0
        self.rows = 0

    def write(self, chunk: dict):
        if self.path is None:
            return
        self.rows += len(chunk["index"])
        if self.fmt == "parquet":
            self._buffer.append(chunk)
            self._buffered += len(chunk["index"])
            if self._buffered >= ROW_GROUP_ROWS:
                self._flush()
        else:
            self._parts.append(chunk)

    def _flush(self):
        """Writes the gathered chunks as one Parquet row group."""
        if not self._buffer:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: np.concatenate([c[k] for c in self._buffer]) for k in self._buffer[0]})
        if self._writer is None:
            self._writer = pq.ParquetWriter(self._tmp, table.schema)
        self._writer.write_table(table)
        self._buffer, self._buffered = [], 0

    def close(self, complete: bool = True) -> str | None:
        """Finishes the file; returns where it went: ``path`` when ``complete``, else the partial
        file ``<stem>.partial<suffix>`` (or ``.partial-2``, ...: the first free) holding the rows written so far
        (None: no rows, no file)."""
        if self.path is None:
            return None
        if complete and self._writer is None and not self._parts and not self._buffer and self.columns is not None:
            self.write({k: np.zeros(0, dtype=dt) for k, dt in self.columns.items()})  # the columns, no rows
        if self.fmt == "parquet":
            self._flush()
            if self._writer is not None:
                self._writer.close()
                self._writer = None
        elif self._parts:
            keys = self._parts[0].keys()
            with open(self._tmp, "wb") as fh:  # (a path numpy would extend with ".npz" unless it ends so exactly)
                np.savez(fh, **{k: np.concatenate([p[k] for p in self._parts]) for k in keys})
            self._parts = []
        if not os.path.exists(self._tmp):
            if self.rows:  # (rows written, no file: another process removed it; never a silent loss)
                raise FileNotFoundError(f"the table's temporary file {self._tmp} ({self.rows} rows) was removed "
                                        "before the run completed")
            return None
        if not complete and self.rows == 0:
            os.remove(self._tmp)
            return None
        target = Path(os.fspath(self.path))
        if not complete:  # an earlier interrupted run's partial table is kept: the next free number
            stem, k = f"{target.stem}.partial", 1
            target = target.with_name(f"{stem}{target.suffix}")
            while target.exists():
                k += 1
                target = target.with_name(f"{stem}-{k}{target.suffix}")
        os.replace(self._tmp, target)
        return os.fspath(target)


def _who() -> str:
    """This host and pid namespace, as a temporary table's name carries them."""
    try:
        ns = str(os.stat("/proc/self/ns/pid").st_ino)
    except OSError:
        ns = "0"
    host = "".join(c if c.isalnum() or c in "-_" else "_" for c in socket.gethostname()) or "host"
    return f"{host}-{ns}"


_WHO = _who()


def _remove_dead_temporaries(tmp: str) -> None:
    """Removes the temporary tables of ``tmp``'s target that a killed run of this host and pid namespace
    left (``.<name>.<host>-<ns>.<pid>.tmp`` whose process is gone: a SIGKILL leaves one, unreadable, with no
    footer); another host's or namespace's are left alone."""
    folder, name = os.path.split(tmp)
    prefix = name[: name.rindex(".", 0, len(name) - 4) + 1]  # ".<name>.<host>-<ns>."
    for entry in os.listdir(folder or "."):
        pid = entry[len(prefix):-4]
        if not (entry.startswith(prefix) and entry.endswith(".tmp") and pid.isdigit() and len(pid) <= 9):
            continue
        if int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:  # (PermissionError: alive, another user's)
            with contextlib.suppress(OSError):
                os.remove(os.path.join(folder, entry))
        except (OSError, OverflowError, ValueError):
            pass


def check_output(out) -> None:
    """A GraspInputError naming ``out`` before any work when the table cannot be written there: a suffix
    other than .parquet or .npz (any case), a missing folder, a directory, or .parquet without pyarrow."""
    if out is None:
        return
    path = Path(os.fspath(out)).expanduser()
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".npz"):
        raise GraspInputError(f"out must end in .parquet or .npz; got {os.fspath(out)!r}")
    check_output_path(path, "out")
    if suffix == ".parquet" and importlib.util.find_spec("pyarrow") is None:
        raise GraspInputError('out: .parquet needs pyarrow (pip install "drake_grasp[scale]"); or write .npz')


def table_format(out) -> str:
    """The format :func:`evaluate_grasps` writes to ``out``: "none", "npz" (.npz path or no pyarrow) or "parquet"."""
    if out is None:
        return "none"
    if str(out).lower().endswith(".npz"):
        return "npz"
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return "npz"
    return "parquet"


def _check_columns(path, wanted, present) -> None:
    missing = [c for c in wanted or () if c not in present and c != "index"]
    if missing:
        raise GraspInputError(f"{path} has no column(s) {missing}; its columns: {sorted(present)}")


def read_table(path, columns=None) -> dict:
    """Reads a table written by :func:`evaluate_grasps` (Parquet or .npz): column -> array, sorted by index.

    ``columns``: the names to read (``index`` is always read; default all): a large table's statistics
    need a few columns, not every row of every one in memory.

    Raises:
        GraspInputError: a suffix other than .parquet/.npz, .parquet without pyarrow, a file that is
            not readable as its suffix says, or one with no ``index`` column (not such a table).
        FileNotFoundError: no such file.
    """
    path = Path(os.fspath(path)).expanduser()
    suffix = path.suffix.lower()
    if suffix not in (".parquet", ".npz"):
        raise GraspInputError(f"path must end in .parquet or .npz (a table of evaluate_grasps); got {str(path)!r}")
    if not path.is_file():
        raise FileNotFoundError(f"no such file: {path}")
    if suffix == ".parquet" and importlib.util.find_spec("pyarrow") is None:
        raise GraspInputError('path: reading .parquet needs pyarrow (pip install "drake_grasp[scale]")')
    try:
        if isinstance(columns, str):
            columns = [columns]  # one name, not its letters
        wanted = None if columns is None else list(dict.fromkeys(["index", *columns]))
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as data:
                _check_columns(path, wanted, data.files)
                cols = {k: data[k] for k in (data.files if wanted is None else wanted)}
        else:
            import pyarrow.parquet as pq

            if wanted is not None:
                _check_columns(path, wanted, pq.read_schema(path).names)
            table = pq.read_table(path, columns=wanted)
            cols = {k: table.column(k).to_numpy(zero_copy_only=False) for k in table.column_names}
            for k, v in cols.items():
                if v.dtype == object:
                    cols[k] = v.astype(str)
    except GraspInputError:
        raise
    except Exception as exc:  # not a zip archive / not Parquet (numpy's and pyarrow's own errors)
        raise GraspInputError(f"{path} is not a readable {suffix} table ({type(exc).__name__}: {exc})") from exc
    if "index" not in cols:
        raise GraspInputError(f"{path} is not a table of evaluate_grasps (no 'index' column)")
    order = np.argsort(cols["index"], kind="stable")
    return {k: v[order] for k, v in cols.items()}
