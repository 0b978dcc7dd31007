"""Progress of :func:`~drake_grasp.batch.evaluate_grasps`: a tqdm bar on a terminal or in Jupyter,
whole lines (one per tenth of the grasps) into a log or a pipe, where tqdm's carriage-return redraws
would garble it."""

from __future__ import annotations

import sys
import time

__all__ = ["progress_bar"]


def progress_bar(total: int, enabled: bool):
    """A tqdm bar on a terminal or in Jupyter; into a log or a pipe (no carriage-return redraws) one
    line per 10 %."""
    if not enabled:
        return None
    if not (getattr(sys.stderr, "isatty", lambda: False)() or _in_jupyter()):
        return _LineProgress(total)
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return _LineProgress(total)
    return tqdm(total=total, unit="grasp", desc="evaluate_grasps")


def _in_jupyter() -> bool:
    """Running in a Jupyter kernel (where tqdm draws a widget), not merely with ipykernel imported."""
    ipython = sys.modules.get("IPython")
    try:
        shell = ipython.get_ipython() if ipython is not None else None
    except Exception:  # an IPython too old or half-imported: not a notebook we can tell
        return False
    return type(shell).__name__ == "ZMQInteractiveShell"


class _LineProgress:
    """Progress as whole lines on stderr: once per tenth of ``total`` reached, and at the end."""

    def __init__(self, total: int):
        self.total, self.done, self._decile, self._t0 = int(total), 0, 0, time.perf_counter()

    def update(self, n: int) -> None:
        self.done += int(n)
        decile = 10 * self.done // self.total if self.total else 0  # whole tenths: no float drift
        if decile > self._decile and self.done < self.total:
            self._line()
        self._decile = max(self._decile, decile)

    def close(self) -> None:
        self._line()

    def _line(self) -> None:
        wall = time.perf_counter() - self._t0
        share = f" ({self.done / self.total:.0%})" if self.total else ""
        print(f"evaluate_grasps: {self.done}/{self.total} grasps{share}, {wall:.1f} s"
              + (f", {self.done / wall:.0f} grasp/s" if wall > 0 else ""), file=sys.stderr, flush=True)
