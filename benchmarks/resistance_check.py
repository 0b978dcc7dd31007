"""The active wrench resistance checked in closed loop (issue 15, part 1).

    python benchmarks/resistance_check.py [--duration 2.0] [--factors 0.8 1.2] [--out FILE]

On the paper hand: the predicted active resistance t*(d) along the six force axis directions
(``resistance.active_wrench_resistance`` on the plant's grasp, the weight as w_ext, the controller's
design mu = mu / 1.5), then a step push of ``factor * t*(d) * d`` from t = 0.5 s, known to the
controller (``simulate(..., known_disturbance=True)``, default controller: Problem 6, Problem 5
as fallback). Per run: the object's drift, the contacts kept, the problems the controller used
and its statuses. Writes JSON (default ``benchmarks/resistance_results.json``, not committed).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from drake_grasp.resistance import active_wrench_resistance
from drake_grasp.scene import make_grasp_scene
from drake_grasp.simulation import simulate

DIRECTIONS = {"+fx": (0, 0, 0, 1, 0, 0), "-fx": (0, 0, 0, -1, 0, 0), "+fy": (0, 0, 0, 0, 1, 0),
              "-fy": (0, 0, 0, 0, -1, 0), "+fz": (0, 0, 0, 0, 0, 1), "-fz": (0, 0, 0, 0, 0, -1)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--factors", type=float, nargs="+", default=[0.8, 1.2])
    ap.add_argument("--mu-safety", type=float, default=1.5, help="the controller's default")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "resistance_results.json"))
    args = ap.parse_args(argv)
    scene = make_grasp_scene("paper_hand")
    context = scene.create_context()
    grasp = scene.grasp(context)
    w = scene.object_weight(context)
    rows = []
    for name, d in DIRECTIONS.items():
        res = active_wrench_resistance(grasp, w, np.array(d, dtype=float), mu_safety=args.mu_safety)
        for factor in args.factors:
            push = factor * res.t * np.array(d[3:], dtype=float)
            log = simulate("paper_hand", duration=args.duration, known_disturbance=True,
                           disturbance={"profile": "step", "force": push.tolist(), "start": 0.5})
            s = log.summary()
            statuses = {st: int(np.count_nonzero(log.status == st)) for st in sorted(set(log.status))}
            row = dict(direction=name, resistance_N=float(res.t), capped=bool(res.capped), factor=factor,
                       push_N=float(np.linalg.norm(push)), max_drift_m=s["max_drift_m"],
                       min_contacts=s["min_contacts"], contacts=s["num_controller_contacts"],
                       held=bool(s["max_drift_m"] < 1e-3 and not s["lost_contact"]),
                       problems_used=s["problems_used"], statuses=statuses, solve_failures=s["solve_failures"])
            rows.append(row)
            print(f"{name} t* = {res.t:7.2f} N{' (capped)' if res.capped else ''}  x{factor:.1f}: push "
                  f"{row['push_N']:7.2f} N  drift {1e3 * row['max_drift_m']:8.3f} mm  contacts "
                  f"{row['min_contacts']}/{row['contacts']}  problems {row['problems_used']}  {statuses}", flush=True)
    Path(args.out).write_text(json.dumps({"rows": rows, "duration_s": args.duration,
                                          "mu_safety": args.mu_safety}, indent=2) + "\n")
    return {"rows": rows}


if __name__ == "__main__":
    main()
