"""The Shadow hand's controller step in its closed loop: where the non-solve time goes (issue 12).

    python benchmarks/shadow_step.py [--duration 1] [--old REV] [--out FILE]

One ``simulate("shadow_hand", --duration, controller={"solve_skipping": True})`` run with
``perf_counter`` wrappers on the update's parts (cProfile misleads at this grain): µs per 1 kHz
update, mean and median, for ``_update``, ``_control``, ``ForceStep.__call__``,
``SolveSkipper.step``, ``update_H``, ``restore_by_torque``, ``residual_error``,
``invalid_state``, the contact tracking (per call, every 10 ms) and the diagnostics.

``--old REV`` adds a second run in which every step's ``ForceStep.__call__``,
``restore_by_torque``, ``update_H``, ``invalid_state`` and ``_update`` of this checkout also run
those of ``REV`` (exported as in ``ab_step.py``) on deep copies of the same inputs, the order
alternating step by step (a part inside ``ForceStep`` is timed in the first of its two calls
of a step only: the second runs warm): the largest difference of their outputs (u, x, status, every
diagnostics field but the timers; must be 0 or ~1e-15) and their in-loop medians. An old
function calls this checkout's pieces below it (its ``ForceStep`` this ``update_H``), so each
comparison is of that function's own code.

Each part's in-loop cost is several times its cost in a warm tight loop: the plant's SAP step
between two updates evicts the caches, so the first numpy or Drake call of an update pays for
it (``invalid_state``'s ``x @ x``, the first matmul of the update, ~11 µs in the loop against
~1 µs when repeated within the same update). Writes ``benchmarks/shadow_step_results.json``
(gitignored).
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import functools
import importlib
import json
import logging
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("shadow_step_results.json")
CONTROLLER = {"solve_skipping": True}


def _targets():
    from drake_grasp import contact_plans, controller, controller_setup, diagnostics, force_step, kinematics, skipping

    return [(controller.WholeHandGraspController, "_update", "update"),
            (controller.WholeHandGraspController, "_control", "control"),
            (force_step.ForceStep, "__call__", "force_step"),
            (skipping.SolveSkipper, "step", "skipper_step"),
            (kinematics.ContactKinematics, "update_H", "update_H"),
            (force_step, "restore_by_torque", "restore_by_torque"),
            (force_step.ForceStep, "residual_error", "residual_error"),
            (controller_setup, "invalid_state", "invalid_state"),
            (contact_plans.ContactPlans, "track", "tracking_call"),
            (diagnostics.GraspDiagnostics, "from_fields", "diagnostics")]


def profile(duration: float) -> dict:
    """µs per update (mean, median) of each wrapped part in one closed loop."""
    from drake_grasp import simulation

    samples, saved = {}, []
    for owner, name, key in _targets():
        f = getattr(owner, name)
        saved.append((owner, name, f))
        bucket = samples.setdefault(key, [])

        def wrapped(*args, _f=f, _b=bucket, **kwargs):
            t = time.perf_counter()
            try:
                return _f(*args, **kwargs)
            finally:
                _b.append(time.perf_counter() - t)

        setattr(owner, name, functools.wraps(f)(wrapped))
    try:
        t = time.perf_counter()
        log = simulation.simulate("shadow_hand", duration=duration, controller=CONTROLLER)
        wall = time.perf_counter() - t
    finally:
        for owner, name, f in saved:
            setattr(owner, name, f)
    updates = len(samples["update"])
    # update_H also runs in the log's post-processing (split_forces): the loop's calls only
    per_update = {k: float(np.sum(v[:updates] if k == "update_H" else v)) / updates * 1e6 for k, v in samples.items()}
    median = {k: float(np.median(v)) * 1e6 for k, v in samples.items() if v}
    return {"updates": updates, "wall_s": wall, "real_time_factor": log.summary().get("real_time_factor"),
            "us_per_update_mean": per_update, "us_per_call_median": median,
            "calls": {k: len(v) for k, v in samples.items()}}


def _diff(a, b) -> float:
    """Largest absolute difference of two step outputs (AssertionError on any other mismatch)."""
    if type(a).__name__ == "LazyParts":
        (_, Ga, Ha, xa), (_, Gb, Hb, xb) = a._args, b._args
        return max(_diff(Ga() if callable(Ga) else Ga, Gb() if callable(Gb) else Gb), _diff(Ha, Hb), _diff(xa, xb))
    if isinstance(a, dict):
        assert set(a) == set(b), set(a) ^ set(b)
        return max([_diff(a[k], b[k]) for k in a if not k.endswith("_time")] or [0.0])
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return max([_diff(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a)
                    if not f.name.endswith("_time")] or [0.0])
    if isinstance(a, (list, tuple)):
        return max([_diff(x, y) for x, y in zip(a, b, strict=True)] or [0.0])
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        assert a.shape == b.shape, (a.shape, b.shape)
        if a.dtype.kind not in "fc":
            assert (a == b).all()
            return 0.0
        assert (np.isnan(a) == np.isnan(b)).all()
        finite = ~np.isnan(a)
        return float(np.abs(a[finite] - b[finite]).max()) if finite.any() else 0.0
    if isinstance(a, float) and isinstance(b, float):
        return 0.0 if (a != a and b != b) else abs(a - b)
    if hasattr(a, "__dict__") and type(a).__module__.startswith("drake_grasp"):
        return _diff(vars(a), vars(b))
    assert a == b, (a, b)
    return 0.0


def compare(old_rev: str, duration: float) -> dict:
    """The closed loop with each step's parts run by this checkout and by ``old_rev`` (see the docstring)."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from ab_step import _import_old

    from drake_grasp import controller, controller_setup, force_step, kinematics, simulation

    _import_old(old_rev, Path(tempfile.mkdtemp()))
    old = {m: importlib.import_module(f"drake_grasp_ab.{m}")
           for m in ("force_step", "kinematics", "controller", "controller_setup", "regulation")}
    worst, times, flips = {}, {}, {}

    inner = {"record": True}  # the parts run inside both ForceStep calls of a step: timed in the first only

    def timed(key, run_old, run_new):
        if key != "force_step" and not inner["record"]:
            return run_old(), run_new()
        flip = flips[key] = not flips.get(key, False)
        order = (run_old, run_new) if flip else (run_new, run_old)
        out, spent = [], []
        for run in order:
            t = time.perf_counter()
            out.append(run())
            spent.append(time.perf_counter() - t)
        if not flip:
            out.reverse()
            spent.reverse()
        old_t, new_t = times.setdefault(key, ([], []))
        old_t.append(spent[0])
        new_t.append(spent[1])
        return out

    def note(key, a, b):
        worst[key] = max(worst.get(key, 0.0), _diff(a, b))

    new_call, old_call = force_step.ForceStep.__call__, old["force_step"].ForceStep.__call__

    def step(self, x_state, w, w_restore, skips, holds, u_prev, skip_memory=None):
        args_old = copy.deepcopy((x_state, w, w_restore, skips, holds, skip_memory))
        calls = {"n": 0}

        def counted(f):
            def run():
                inner["record"] = calls["n"] == 0
                calls["n"] += 1
                return f()
            return run

        ro, rn = timed("force_step", counted(lambda: old_call(self, *args_old[:5], u_prev, args_old[5])),
                       counted(lambda: new_call(self, x_state, w, w_restore, skips, holds, u_prev, skip_memory)))
        inner["record"] = True
        note("force_step", rn, ro)
        return rn

    new_rt, old_rt = force_step.restore_by_torque, old["regulation"].restore_by_torque

    def restore(*args):
        args_old = copy.deepcopy(args)
        ro, rn = timed("restore_by_torque", lambda: old_rt(*args_old), lambda: new_rt(*args))
        note("restore_by_torque", rn, ro)
        return rn

    new_H, old_H = kinematics.ContactKinematics.update_H, old["kinematics"].ContactKinematics.update_H

    def update_H(self, ctx):
        ho, hn = timed("update_H", lambda: old_H(self, ctx).copy(), lambda: new_H(self, ctx))
        note("update_H", hn, ho)
        return hn

    new_inv, old_inv = controller_setup.invalid_state, old["controller_setup"].invalid_state

    def invalid(x_state, regulator):
        ro, rn = timed("invalid_state", lambda: old_inv(x_state, regulator), lambda: new_inv(x_state, regulator))
        note("invalid_state", rn, ro)
        return rn

    new_upd, old_upd = controller.WholeHandGraspController._update, old["controller"].WholeHandGraspController._update

    def update(self, context, state, full=False):
        scratch = self.__dict__.setdefault("_ab_context", self.CreateDefaultContext())
        scratch.SetTimeStateAndParametersFrom(context)
        other = scratch.get_mutable_state()
        old_upd(self, context, other, full)
        result = new_upd(self, context, state, full)
        d = max(_diff(state.get_discrete_state().get_vector(i).get_value(),
                      other.get_discrete_state().get_vector(i).get_value())
                for i in range(state.get_discrete_state().num_groups()))
        worst["update"] = max(worst.get("update", 0.0), d, _diff(state.get_abstract_state(self._diag_i).get_value(),
                                                                  other.get_abstract_state(self._diag_i).get_value()))
        return result

    # Two runs: the parts timed (old and new in alternating order), then whole updates compared
    # (an old update runs this checkout's parts: timing those inside it would give one side the
    # cold first call of every step).
    statuses = {}
    runs = ([(force_step.ForceStep, "__call__", step), (force_step, "restore_by_torque", restore),
             (kinematics.ContactKinematics, "update_H", update_H), (controller_setup, "invalid_state", invalid)],
            [(controller.WholeHandGraspController, "_update", update)])
    for patches in runs:
        saved = [(owner, name, getattr(owner, name)) for owner, name, _ in patches]
        for owner, name, f in patches:
            setattr(owner, name, f)
        try:
            log = simulation.simulate("shadow_hand", duration=duration, controller=CONTROLLER)
        finally:
            for owner, name, f in saved:
                setattr(owner, name, f)
        statuses = {str(s): int(np.sum(np.asarray(log.status) == s)) for s in set(log.status)}
    return {"old_rev": old_rev, "max_abs_diff": worst, "statuses": statuses,
            "in_loop_median_us": {k: {"old": float(np.median(o)) * 1e6, "new": float(np.median(n)) * 1e6}
                                  for k, (o, n) in times.items()}}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=1.0, help="simulated time [s] (default %(default)s)")
    ap.add_argument("--old", default=None, help="also compare each step with this revision's code")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    logging.getLogger("drake").setLevel(logging.ERROR)  # the hand model's parser warnings
    result = {"scene": "shadow_hand", "controller": CONTROLLER, "duration_s": args.duration,
              "profile": profile(args.duration)}
    if args.old:
        result["compare"] = compare(args.old, args.duration)
    text = json.dumps(result, indent=2)
    print(text)
    Path(args.out).write_text(text + "\n")
    return result


if __name__ == "__main__":
    main()
