"""The robust Problem 6 in closed loop (issue 14): simulated cone ratios, plain vs robust.

    python benchmarks/robust_closed_loop.py [--duration 2.0] [--out benchmarks/robust_closed_loop_results.json]

The paper hand under gravity (SAP at 1 ms, 1 kHz control, contact tracking on), the default
``WholeHandGraspController`` beside ``robust=`` with compliance models of several tangential
stiffness ratios (``GraspCompliance.from_plant``: the plant's own normal stiffness, SAP's
near-rigid regime, torque control), each with the object-pose regulation's restoring force in
the true cones (the default), in the design cones + 5 % (``regulation_mu_safety``) and off.
Per run: the largest simulated ``|f_t|/f_n`` per contact after 0.1, 0.2 and 0.5 s, the
time after which every contact stays within the design cone + 5 % (``settle_time_s``; None if
never), the object's drift, the statuses and the control step's median. Writes JSON; asserts
nothing.

The design mu is ``mu / mu_safety`` = 1 / 1.5; the target of issue 14 is every contact at or
below 1.05 × that after the onset transient.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from drake_grasp.simulation import simulate

RATIOS = (None, 1.0, 0.3, 0.1, 3.0)  # None: the paper's Problem 6
# How the pose regulation's restoring force may use the cones: the true ones (the default), the design
# cones + 5 % (regulation_mu_safety = mu_safety / 1.05), or no regulation at all.
REGULATION = {"true cones": {"regulation_mu_safety": 1.0}, "design cones + 5 %": {"regulation_mu_safety": 1.5 / 1.05},
              "off": {"regulation_bandwidth": None}}


def _run(robust, regulation: str, duration: float) -> dict:
    ctrl = dict(REGULATION[regulation])
    if robust is not None:
        ctrl["robust"] = {"tangential_ratio": robust}
    t0 = time.perf_counter()
    log = simulate("paper_hand", duration=duration, controller=ctrl)
    wall = time.perf_counter() - t0
    s = log.summary()
    mu_d = float(np.max(log.mu_design))
    limit = 1.05 * mu_d
    t, cr = log.times, np.nan_to_num(log.cone_ratio, nan=0.0)
    over = np.flatnonzero((cr > limit).any(axis=1))
    settle = None if over.size and over[-1] == len(t) - 1 else (float(t[over[-1] + 1]) if over.size else 0.0)
    names = list(log.contact_names)
    return {
        "robust_tangential_ratio": robust, "regulation": regulation, "wall_s": wall,
        "status_counts": s["status_counts"], "max_drift_m": s["max_drift_m"], "final_drift_m": s["final_drift_m"],
        "step_time_median_ms": s["step_time_median_ms"], "design_mu": mu_d, "limit": limit,
        "settle_time_s": settle,
        "max_cone_ratio_after": {str(t0_): dict(zip(names, np.round(cr[t >= t0_].max(axis=0), 4).tolist(),
                                                    strict=True)) for t0_ in (0.1, 0.2, 0.5) if t0_ < t[-1]},
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=2.0)
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "robust_closed_loop_results.json"))
    args = ap.parse_args(argv)
    runs = []
    for regulation in REGULATION:
        for ratio in RATIOS:
            r = _run(ratio, regulation, args.duration)
            runs.append(r)
            worst = max(r["max_cone_ratio_after"]["0.2"].values())
            print(f"regulation={regulation:18s} robust={ratio!s:5} settle={r['settle_time_s']} "
                  f"max ratio after 0.2 s={worst:.3f} statuses={r['status_counts']}", flush=True)
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version()},
           "duration_s": args.duration, "runs": runs,
           "target": "every contact <= 1.05 x design mu after the onset transient"}
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    main()
