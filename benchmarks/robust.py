"""Speed of the robust Problem 6 step (issue 14) beside the plain one: update + solve, built once.

    python benchmarks/robust.py [--steps 500] [--out benchmarks/robust_results.json]

On the paper's example (9 contacts, 8 actuators, Clarabel, default options): plain Problem 6
(``ForceProgram``, x-form) beside the robust one in its x-form and z-form,
a wrench that changes every step; the robust step also recomputes its offset ``L_w w + l0``
(the map L_u, L_w, l0 from ``prediction_map`` once, as a controller at a fixed grasp would).
Methods alternate step by step; medians after 20 warm-up steps. Writes a JSON; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from drake_grasp.compliance import GraspCompliance
from drake_grasp.example import paper_example
from drake_grasp.prediction import prediction_map
from drake_grasp.programs import ForceProgram
from drake_grasp.robust import RobustProblem6
from drake_grasp.subspaces import decompose


def run(steps: int = 500) -> dict:
    grasp, w0 = paper_example(mu=1.0)
    sub = decompose(grasp)
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=0.5, joint_stiffness=1.0)
    L_u, L_w, l0 = prediction_map(grasp, comp)
    design = dict(mu=1.0, mu_safety=1.5, min_normal_force=0.5)
    plain = ForceProgram(9, 8, problem=6, num_passive_internal=sub.V_PI.shape[1], **design)
    robust = RobustProblem6(9, 8, num_passive_internal=sub.V_PI.shape[1], **design)
    robust_z = RobustProblem6(9, 8, num_passive_internal=sub.V_PI.shape[1], form="z",
                              num_active_internal=sub.V_AI.shape[1], **design)
    # The z-form's basis: U_AI is fixed at a fixed grasp; x0 = -G^+ w changes with w.
    G_pinv = np.linalg.pinv(grasp.G)
    rng = np.random.default_rng(0)
    names = ("plain", "robust", "robust_z")
    times = {name: [] for name in names}
    failures = dict.fromkeys(names, 0)
    for k in range(steps + 20):
        w = w0 + np.concatenate([0.005 * rng.normal(size=3), 0.3 * rng.normal(size=3)])
        order = names[k % 3:] + names[: k % 3]
        for name in order:
            t0 = time.perf_counter()
            if name == "plain":
                plain.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
                ok = plain.solve(details=False)[1]
            elif name == "robust":
                robust.update(grasp.G, grasp.H, w, sub.V_PI, L_u, L_w @ w + l0, tau_min=grasp.tau_min,
                              tau_max=grasp.tau_max)
                ok = robust.solve().success
            elif name == "robust_z":
                robust_z.update(grasp.G, grasp.H, w, sub.V_PI, L_u, L_w @ w + l0, tau_min=grasp.tau_min,
                                tau_max=grasp.tau_max, V_AI=sub.V_AI, x0=-G_pinv @ w)
                ok = robust_z.solve().success
            dt = time.perf_counter() - t0
            if k >= 20:
                times[name].append(dt)
                failures[name] += int(not ok)
    med = {name: float(np.median(v) * 1e3) for name, v in times.items()}
    return dict(
        steps=steps, machine=platform.platform(),
        plain_step_ms_median=med["plain"], robust_step_ms_median=med["robust"],
        robust_z_step_ms_median=med["robust_z"],
        ratio_robust_over_plain=med["robust"] / med["plain"],
        ratio_robust_z_over_plain=med["robust_z"] / med["plain"],
        p90_ms={name: float(np.percentile(v, 90) * 1e3) for name, v in times.items()},
        failures=failures,
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=500)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "robust_results.json"))
    args = parser.parse_args(argv)
    result = run(args.steps)
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
