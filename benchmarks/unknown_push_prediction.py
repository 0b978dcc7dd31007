"""Which unknown pushes open a contact: the compliance model against the closed loop (issue 13).

    python benchmarks/unknown_push_prediction.py [--squeezes 0.5 1.5 3 auto] [--reaction-ms 2 3 6]
                                                 [--jobs 2] [--out FILE]
    python benchmarks/unknown_push_prediction.py --scene shadow_hand --squeezes 0.5 \
        --dirs=+x,-x,+y,-y,+z,-z --mags 0.5 1 2 5          # the hands extra: the Shadow hand, closed first

For each squeeze (the controller's ``min_normal_force``; default ``regulation_mode="switch"``):

* a 0.5 s quiet hold of the scene (default the paper hand; a third-party hand is closed on its
  object first, as ``simulate`` does) in closed loop (SAP, 1 kHz) gives the command and the
  known wrench the hand applied (``log.tau``, ``log.w_ext``);
* :func:`drake_grasp.push_response.unknown_push_response` runs the compliance model (SAP's
  parameters and contact law, inertia; linearized at the nominal grasp, the coupled one of a
  third-party hand as ``compliance_validation.py`` builds it) through that hold, then for each
  unknown push (default the holding grid's +x, -x, +y, +z, -z at 2-30 N) holds the last
  command for ``--reaction-ms`` with the push added: the contacts it predicts to open;
* the closed loop with the same push unknown to the controller from t = 0.5 s (1.5 s runs, as
  ``holding.py``): whether a simulated contact opened (fewer pushing at some step than just
  before the push),
  whether the grasp was held (no ``grasp_lost`` step), and ``lost_report_ms``, the time from the
  first simulated opening to the first step that reports a lost contact.

Reported per squeeze and window: how many of the 30 pushes the model and the simulation agree on
(a contact opens, or none does). Writes ``benchmarks/unknown_push_results.json`` (gitignored) and
prints a table.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from multiprocessing import Pool
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compliance_validation import closed_q0, model_grasp  # noqa: E402  (the validated model's set-up)
from holding import DIRS, MAGS, _run  # noqa: E402  (the same closed-loop runs as the holding benchmark)

ALL_DIRS = {**DIRS, "-y": (0, -1, 0)}

OUT = Path(__file__).with_name("unknown_push_results.json")


def _squeeze(value: str):
    return value if value == "auto" else float(value)


def predictions(scene, q0, squeeze, windows_ms, dirs, mags) -> dict:
    """{push name: {window: opened contact names}} from the model fed a quiet hold's command."""
    from drake_grasp.compliance import GraspCompliance
    from drake_grasp.push_response import unknown_push_response
    from drake_grasp.scene import make_grasp_scene
    from drake_grasp.simulation import simulate

    quiet = simulate(scene, duration=0.5, q0=q0, controller={"min_normal_force": squeeze})
    gs = make_grasp_scene(scene, q0=q0)
    ctx = gs.create_context()
    grasp, couplings = model_grasp(gs, ctx)
    if tuple(grasp.contact_names) != tuple(quiet.contact_names):
        raise RuntimeError(f"the model's contacts {grasp.contact_names} are not the controller's {quiet.contact_names}")
    sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0, couplings=couplings)
    out = {}
    for d in dirs:
        v = ALL_DIRS[d]
        for m in mags:
            push = np.concatenate([np.zeros(3), m * np.asarray(v, dtype=float)])
            out[f"unknown {d} {m}"] = {
                w: list(unknown_push_response(grasp, sap, quiet.times, quiet.tau, quiet.w_ext, push,
                                              reaction_time=w * 1e-3).opened_names) for w in windows_ms}
    return out


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="paper_hand")
    ap.add_argument("--squeezes", nargs="+", default=["0.5", "1.5", "3", "auto"])
    ap.add_argument("--dirs", default=",".join(DIRS),
                    help=f"push directions, comma-separated, of {','.join(ALL_DIRS)} (default %(default)s)")
    ap.add_argument("--mags", nargs="+", type=float, default=list(MAGS), help="push magnitudes [N]")
    ap.add_argument("--reaction-ms", nargs="+", type=float, default=[2.0, 3.0, 6.0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    logging.getLogger("drake").setLevel(logging.ERROR)
    t0 = time.perf_counter()
    mags = [int(m) if float(m).is_integer() else m for m in args.mags]
    dirs = args.dirs.split(",")
    if not set(dirs) <= set(ALL_DIRS):
        ap.error(f"--dirs: unknown {sorted(set(dirs) - set(ALL_DIRS))}; use {','.join(ALL_DIRS)}")
    q0 = closed_q0(args.scene)
    res = {"scene": args.scene, "reaction_ms": args.reaction_ms, "squeezes": {}}
    for sq in args.squeezes:
        ctrl = {"min_normal_force": _squeeze(sq)}
        jobs = [(f"unknown {d} {m}", args.scene, 1.5, tuple(m * np.asarray(ALL_DIRS[d], dtype=float)), False,
                 ctrl, 0.0, q0) for d in dirs for m in mags]
        with Pool(args.jobs) as pool:
            sims = dict(pool.map(_run, jobs, chunksize=1))
        pred = predictions(args.scene, q0, _squeeze(sq), args.reaction_ms, dirs, mags)
        rows = {}
        for name, r in sims.items():
            sim_opened = r["min_sim_contacts"] < r["contacts_before"]  # fewer pushing than just before the push
            rows[name] = dict(sim_opened=sim_opened, sim_open_count=r["contacts_before"] - r["min_sim_contacts"],
                              contacts_before=r["contacts_before"],
                              held=r["held"], final_sim_contacts=r["final_sim_contacts"],
                              recovered_ms=r["recovered_ms"], lost_report_ms=r["lost_report_ms"],
                              max_drift_mm=r["max_drift_mm"], predicted_opened=pred[name])
        agree = {str(w): sum((len(row["predicted_opened"][w]) > 0) == row["sim_opened"] for row in rows.values())
                 for w in args.reaction_ms}
        total = len(rows)
        reports = [row["lost_report_ms"] for row in rows.values() if row["sim_opened"]]
        res["squeezes"][sq] = dict(
            pushes=total, agree=agree, sim_opened=sum(row["sim_opened"] for row in rows.values()),
            lost_report_ms_max=max((x for x in reports if x is not None), default=None),
            opened_unreported=sum(x is None for x in reports), runs=rows)
        print(f"{args.scene}, squeeze {sq}: pushes that open a contact in the simulation "
              f"{res['squeezes'][sq]['sim_opened']} of {total}; model agrees on {agree} (window ms -> of {total}); "
              f"lost contact reported within "
              f"{res['squeezes'][sq]['lost_report_ms_max']} ms "
              f"({res['squeezes'][sq]['opened_unreported']} openings never reported)", flush=True)
    res["elapsed_s"] = time.perf_counter() - t0
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main()
