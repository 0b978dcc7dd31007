"""A/B of the controller step: this checkout against an earlier revision, in one process.

The earlier revision's ``drake_grasp`` is exported with ``git archive`` into a temporary
folder and imported as ``drake_grasp_ab`` (its imports rewritten), so both controllers run
in the same interpreter on the same plant, states and wrenches, their steps interleaved
one by one (A, B, A, B, ...): machine drift and load hit both alike. Reported: the medians
of each and their ratio B/A, and the largest difference of their contact forces.

    python benchmarks/ab_step.py --old 3b449fe --steps 2000 [--out ab.json]

``--loop SCENE`` instead runs whole closed loops (``simulate(SCENE, --duration)``, controller
keyword arguments ``--controller JSON`` for both) of the two revisions in turn, ``--repeats`` each
(A, B, B, A, ...), and reports the medians of their real-time factors, their ratio and each one's
wall split (the revision must have ``simulate`` for that scene).
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def _import_old(rev: str, folder: Path):
    """Exports ``drake_grasp/`` at ``rev`` into ``folder/drake_grasp_ab`` and imports it."""
    archive = subprocess.run(["git", "-C", str(REPO), "archive", rev, "drake_grasp"], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    src, dst = folder / "drake_grasp", folder / "drake_grasp_ab"
    src.rename(dst)
    for path in dst.glob("*.py"):
        text = re.sub(r"\bdrake_grasp\b(?!_models)", "drake_grasp_ab", path.read_text())
        path.write_text(text)
    sys.path.insert(0, str(folder))
    return importlib.import_module("drake_grasp_ab")


def _step_fn(ctrl, context):
    """A callable running one update of ``ctrl`` into a State of a clone of ``context``: its
    ``calc_update`` where it has one, else the forced update older revisions declared."""
    out = context.Clone()
    if hasattr(ctrl, "calc_update"):
        return lambda: ctrl.calc_update(context, out.get_mutable_state()), out
    return lambda: ctrl.CalcForcedUnrestrictedUpdate(context, out.get_mutable_state()), out


def _loop_ab(old_pkg, new_pkg, scene: str, duration: float, repeats: int, controller=None) -> dict:
    """Closed loops of the two revisions, interleaved: RTF medians and ratio, and the final drift of each."""
    import logging

    logging.getLogger("drake").setLevel(logging.ERROR)  # the hand models' parser warnings, each build
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from closed_loop import wall_split

    packages = {"new": new_pkg, "old": old_pkg}
    rtf, drift, splits = {"new": [], "old": []}, {}, {"new": [], "old": []}
    for k in range(repeats):
        for name in (("new", "old") if k % 2 == 0 else ("old", "new")):
            split, log = wall_split(scene, duration, package=packages[name], controller=controller)
            rtf[name].append(split["real_time_factor"])
            splits[name].append(split)
            drift[name] = log.summary()["max_drift_m"]
    med = {name: float(np.median(v)) for name, v in rtf.items()}
    # each part's median over the runs, ms of wall per simulated s (closed_loop.wall_split)
    parts = {name: {key: float(np.median([sp[key] for sp in runs])) for key in runs[0]}
             for name, runs in splits.items()}
    return {"scene": scene, "duration_s": duration, "repeats": repeats, "controller": controller,
            "rtf_median": med, "rtf_runs": rtf,
            "ratio_new_over_old": med["new"] / med["old"], "max_drift_m": drift, "wall_split_ms_per_s": parts}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--old", default="HEAD~1", help="the earlier revision (default %(default)s)")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--warmup", type=int, default=100)
    ap.add_argument("--out", default=None, help="write the result as JSON here")
    ap.add_argument("--loop", default=None, metavar="SCENE", help="closed loops of SCENE instead of steps")
    ap.add_argument("--duration", type=float, default=2.0, help="--loop: simulated time per run [s]")
    ap.add_argument("--repeats", type=int, default=3, help="--loop: runs of each revision")
    ap.add_argument("--controller", type=json.loads, default=None,
                    help="--loop: controller keyword arguments for both, as JSON (e.g. '{\"solve_skipping\": true}')")
    args = ap.parse_args(argv)

    import drake_grasp as new_pkg
    import drake_grasp.simulation  # noqa: F401  (new_pkg.simulation for --loop)

    with tempfile.TemporaryDirectory() as tmp:
        old_pkg = _import_old(args.old, Path(tmp))
        if args.loop is not None:
            for module in ("controller", "log", "simulation"):
                importlib.import_module(f"drake_grasp_ab.{module}")
            result = {"old_rev": args.old, **_loop_ab(old_pkg, new_pkg, args.loop, args.duration, args.repeats,
                                                      args.controller)}
            print(json.dumps(result, indent=2))
            if args.out:
                Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
            return result
        scene = new_pkg.make_grasp_scene("paper_hand")
        plant = scene.plant
        ctrl_new = new_pkg.WholeHandGraspController(plant, scene.object_body, scene_graph=scene.scene_graph)
        ctrl_old = old_pkg.WholeHandGraspController(plant, scene.object_body, scene_graph=scene.scene_graph)
        rng = np.random.default_rng(0)
        q0, nv = np.array(scene.q0), plant.num_velocities()
        weight = scene.object_weight()
        states, wrenches = [], []
        for _ in range(args.steps):
            q = q0 + np.where(np.arange(q0.size) < plant.num_actuators(), rng.uniform(-2e-3, 2e-3, q0.size), 0.0)
            states.append(np.concatenate([q, np.zeros(nv)]))
            wrenches.append(weight + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1.0, 1.0, 3)]))
        runs = {}
        for name, ctrl in (("new", ctrl_new), ("old", ctrl_old)):
            c = ctrl.CreateDefaultContext()
            f, out = _step_fn(ctrl, c)
            runs[name] = dict(ctrl=ctrl, context=c, step=f, out=out, times=[], x=[], parts=[])
        for k in range(args.steps):
            for name in (("new", "old") if k % 2 == 0 else ("old", "new")):
                r = runs[name]
                r["ctrl"].get_plant_state_input_port().FixValue(r["context"], states[k])
                r["ctrl"].get_external_wrench_input_port().FixValue(r["context"], wrenches[k])
                t0 = time.perf_counter()
                r["step"]()
                r["times"].append(time.perf_counter() - t0)
                diag = r["ctrl"].get_diagnostics_output_port().Eval(r["out"])
                r["x"].append(np.array(diag.x))
                r["parts"].append((diag.kinematics_time, diag.subspace_time, diag.solve_time))
        med = {name: float(np.median(r["times"][args.warmup:])) * 1e3 for name, r in runs.items()}
        # The step's own timers (kinematics, basis, update + solve) and the rest of the update.
        parts = {}
        for name, r in runs.items():
            p = np.array(r["parts"][args.warmup:]) * 1e3
            kin, sub, solve = (float(np.median(p[:, k])) for k in range(3))
            rest = float(np.median(np.array(r["times"][args.warmup:]) * 1e3 - p.sum(axis=1)))
            parts[name] = {"kinematics_ms": kin, "basis_ms": sub, "solve_ms": solve, "rest_ms": rest}
        dx = float(np.max(np.abs(np.array(runs["new"]["x"]) - np.array(runs["old"]["x"]))))
        result = {"old_rev": args.old, "steps": args.steps, "warmup": args.warmup,
                  "step_ms_median": med, "ratio_new_over_old": med["new"] / med["old"], "max_abs_dx_N": dx,
                  "parts_ms_median": parts}
    print(json.dumps(result, indent=2))
    if args.out:
        Path(args.out).write_text(json.dumps(result, indent=2) + "\n")
    return result


if __name__ == "__main__":
    main()
