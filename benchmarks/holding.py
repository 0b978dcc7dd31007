"""Holding benchmark: unknown and known pushes on the paper hand, long holds (paper, Shadow hand).

Writes ``benchmarks/holding_results.json`` (gitignored) and prints a table.

    python benchmarks/holding.py [--quick] [--jobs 2] [--only unknown|known|hold]
                                 [--min-normal-force N|auto] [--controller JSON] [--ramp SECONDS]
                                 [--push-duration SECONDS] [--out FILE]

* Unknown pushes (+x, -x, +y, +z, -z at 2, 5, 10, 15, 20, 30 N from t = 0.5 s, 1.5 s runs; ``--push-duration``
  sets the 1 s after the push, for pushes and known pushes alike): held
  means no ``grasp_lost`` step; the analysis verdict is Problem 5 at the nominal grasp with the
  push known (design mu, the controller's min normal force and torque limits). Where the grasp is
  lost, ``detect_ms`` is the time from the object passing the lost tolerance to the first
  ``grasp_lost`` step.
* Known pushes: the largest push Problem 5 calls holdable per direction (bisection on the
  magnitude), a simulation at 80 % of it with the push known to the controller, and a grid of
  known pushes (+x, +z, -z; -x and +y are +x by the hand's symmetry) to find the largest held
  with all contacts. ``preload_penetration_um``: the smallest contact penetration before the push
  (simulated normal force / the point stiffness 2e5 N/m of models/paper_hand.urdf); a contact
  separates once the object moves away from it by more than its penetration.
* Long holds: the paper hand for 90 s, the Shadow hand (closed on its sphere) for 10 s.
* ``--ramp T``: every push ramps from 0 at 0.5 s to full at 0.5 s + T (runs T longer), instead
  of a step: what a step's transient costs (contacts open while the compliance catches up).
"""

from __future__ import annotations

import argparse
import json
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

DIRS = {"+x": (1, 0, 0), "-x": (-1, 0, 0), "+y": (0, 1, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}
MAGS = (2, 5, 10, 15, 20, 30)
OUT = Path(__file__).with_name("holding_results.json")


def _run(args):
    from drake_grasp.simulation import simulate

    name, scene, duration, force, known, controller, ramp, *q0 = args  # q0: a closed third-party grasp
    t0 = time.perf_counter()
    dist = None if force is None else dict(force=force, start=0.5)
    if dist is not None and ramp > 0:
        dist.update(profile="ramp", ramp_time=ramp)
        duration += ramp  # the full push for as long as a step's
    log = simulate(scene, duration=duration, disturbance=dist, known_disturbance=known, controller=controller,
                   q0=q0[0] if q0 else None)
    s = log.summary()
    after = log.times >= 0.5 if force is not None else log.times >= 0.05
    tol = 5e-3
    passed = np.flatnonzero(log.position_error > tol)
    lost = np.flatnonzero(log.grasp_lost)
    detect = None
    if lost.size and passed.size:
        detect = float((log.times[lost[0]] - log.times[passed[0]]) * 1e3)
    before = np.flatnonzero(log.times < 0.5)[-1] if force is not None else 0
    normals = log.x_sim[before].reshape(-1, 3)[:, 2]
    return name, dict(
        preload_penetration_um=float(np.min(normals) / 2e5 * 1e6) if scene == "paper_hand" else None,
        displacement_um=float(np.max(log.drift[after]) * 1e6),
        scene=scene, duration_s=duration, force=force, known=known, held=s["held"],
        grasp_lost_time=s["grasp_lost_time"], detect_ms=detect,
        max_drift_mm=float(np.max(log.drift[after]) * 1e3), final_drift_mm=float(log.drift[-1] * 1e3),
        min_sim_contacts=int(np.min(log.num_contacts[after])), num_contacts=len(log.contact_names),
        contacts_before=int(log.num_contacts[before]),
        final_sim_contacts=int(log.num_contacts[-1]), recovered_ms=_recovered_ms(log, after),
        lost_report_ms=_lost_report_ms(log, after),
        min_tracked_contacts=int(np.min(log.tracked_contacts[after])), status_counts=s["status_counts"],
        all_ok=bool(np.all(log.status[1:] == "ok")), rebuilds=s["rebuilds"],
        step_median_ms=s["step_time_median_ms"], step_p95_ms=s["step_time_p95_ms"],
        tracking_median_ms=float(np.median(log.tracking_time[log.tracking_time > 0]) * 1e3)
        if np.any(log.tracking_time > 0) else None,
        wall_s=time.perf_counter() - t0)


def _short_steps(log, after) -> np.ndarray:
    """Indices of the steps in ``after`` with fewer simulated contacts than the last step before it."""
    before = int(log.num_contacts[np.flatnonzero(~after)[-1]]) if (~after).any() else int(log.num_contacts[0])
    return np.flatnonzero(after & (log.num_contacts < before))


def _recovered_ms(log, after) -> float | None:
    """ms from the first step after the push with fewer simulated contacts than before it to the
    first step from which every later one has them all again (0: none lost; None: not back by the end)."""
    short = _short_steps(log, after)
    if short.size == 0:
        return 0.0
    if short[-1] == len(log.times) - 1:
        return None
    return float((log.times[short[-1] + 1] - log.times[short[0]]) * 1e3)


def _lost_report_ms(log, after) -> float | None:
    """ms from the first step after the push with fewer simulated contacts than before it to the
    first step that reports a lost contact (``lost_contacts`` or a lost status); None: none opened
    or none reported."""
    short = _short_steps(log, after)
    if short.size == 0:
        return None
    told = np.flatnonzero(after & ((log.status == "contact_lost") | (log.status == "grasp_lost")
                                   | np.array([len(c) > 0 for c in log.lost_contacts])))
    told = told[told >= short[0]] if told.size else told
    return float((log.times[told[0]] - log.times[short[0]]) * 1e3) if told.size else None


def _controller_min_normal_force(ctrl: dict) -> float:
    """The min normal force [N] the paper-hand controller uses with ``ctrl`` (resolves "auto")."""
    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand")
    return WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                    **ctrl).min_normal_force


def _holdable(direction, min_normal_force, hi=400.0, tol=1.0):
    """The largest push [N] along ``direction`` Problem 5 holds at the nominal grasp (bisection)."""
    from drake_grasp.analysis import optimize_forces
    from drake_grasp.contacts import grasp_from_plant
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand")
    grasp = grasp_from_plant(scene.plant, scene.create_context(), scene.object_body)
    weight = scene.object_weight()

    def ok(f):
        w = weight + np.concatenate([np.zeros(3), f * np.asarray(direction, dtype=float)])
        return optimize_forces(grasp, w, problem=5, mu_safety=1.5, min_normal_force=min_normal_force).success

    lo = 0.0
    if ok(hi):
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="short long-holds (10 s paper, 2 s Shadow)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--min-normal-force", default="0.5",
                    help="the controller's (and the analysis') squeeze margin [N], or 'auto' (default %(default)s, "
                         "the controller's)")
    ap.add_argument("--only", choices=("unknown", "known", "hold"), default=None, help="run one group only")
    ap.add_argument("--controller", type=json.loads, default={},
                    help='more WholeHandGraspController options as JSON, e.g. \'{"regulation_mode": "wrench"}\'')
    ap.add_argument("--ramp", type=float, default=0.0,
                    help="pushes ramp from 0 at 0.5 s to full over this many seconds (default 0: steps)")
    ap.add_argument("--push-duration", type=float, default=1.0,
                    help="how long the runs go on after the push starts [s] (default 1: 1.5 s runs)")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    ctrl = {"min_normal_force": args.min_normal_force if args.min_normal_force == "auto" else
            float(args.min_normal_force), **args.controller}
    f_min = _controller_min_normal_force(ctrl)
    holdable = {d: _holdable(v, f_min) for d, v in DIRS.items()}
    verdict = {}
    from drake_grasp.analysis import optimize_forces
    from drake_grasp.contacts import grasp_from_plant
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand")
    grasp = grasp_from_plant(scene.plant, scene.create_context(), scene.object_body)
    for d, v in DIRS.items():
        for m in MAGS:
            w = scene.object_weight() + np.concatenate([np.zeros(3), m * np.asarray(v, dtype=float)])
            verdict[f"{d} {m}"] = bool(optimize_forces(grasp, w, problem=5, mu_safety=1.5,
                                                       min_normal_force=f_min).success)
    groups = {"hold": [("hold paper", "paper_hand", 10.0 if args.quick else 90.0, None, True, ctrl),
                       ("hold shadow", "shadow_hand", 2.0 if args.quick else 10.0, None, True, ctrl)]}
    run = 0.5 + args.push_duration
    groups["unknown"] = [(f"unknown {d} {m}", "paper_hand", run, [m * c for c in v], False, ctrl)
                         for d, v in DIRS.items() for m in MAGS]
    grid = {"+x": (20, 30, 40, 50, 60, 80, 100), "+z": (20, 40, 60, 80, 100), "-z": (40, 80, 120, 160, 240)}
    groups["known"] = [(f"known {d} 80%", "paper_hand", run, [0.8 * holdable[d] * c for c in v], True, ctrl)
                       for d, v in DIRS.items()]
    groups["known"] += [(f"known {d} {m}", "paper_hand", run, [m * c for c in DIRS[d]], True, ctrl)
                        for d, ms in grid.items() for m in ms]
    jobs = [(*job, args.ramp) for name, group in groups.items() if args.only in (None, name) for job in group]
    with Pool(args.jobs) as pool:
        results = dict(pool.map(_run, jobs, chunksize=1))
    for d in DIRS:
        for m in MAGS:
            if f"unknown {d} {m}" in results:
                results[f"unknown {d} {m}"]["analysis_holdable"] = verdict[f"{d} {m}"]
    all_contacts = {d: max([m for m in ms if results[f"known {d} {m}"]["held"]
                            and results[f"known {d} {m}"]["min_sim_contacts"] == 9
                            and results[f"known {d} {m}"]["max_drift_mm"] < 1.0] or [0]) for d, ms in grid.items()
                    if f"known {d} {ms[0]}" in results}
    out = dict(min_normal_force=args.min_normal_force, min_normal_force_N=f_min, ramp_s=args.ramp,
               push_duration_s=args.push_duration,
               controller=args.controller,
               holdable_known_N=holdable,
               known_held_all_contacts_N=all_contacts,
               runs=results)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"{'run':22s} {'held':5s} {'an.':5s} {'drift mm':>9s} {'contacts':>9s} {'end':>3s} {'back ms':>7s} "
          f"{'lost t':>7s} {'det ms':>7s} statuses")
    for name, r in results.items():
        print(f"{name:22s} {r['held']!s:5s} {r.get('analysis_holdable', '')!s:5s} {r['max_drift_mm']:9.3f} "
              f"{r['min_sim_contacts']:>4d}/{r['num_contacts']:<4d} {r['final_sim_contacts']:>3d} "
              f"{'never' if r['recovered_ms'] is None else round(r['recovered_ms'])!s:>7} "
              f"{r['grasp_lost_time'] or '':>7} "
              f"{'' if r['detect_ms'] is None else round(r['detect_ms'], 1)!s:>7} {r['status_counts']} "
              f"pen {r['preload_penetration_um'] or 0:.0f} um")
    print("largest holdable known push (Problem 5) [N]:", holdable)
    print("largest known push of the grid held with all 9 contacts, drift < 1 mm [N]:", all_contacts)
    return out


if __name__ == "__main__":
    main()
