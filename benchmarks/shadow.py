"""Shadow hand (and Adroit) benchmark: import, contact discovery, closing, coupled vs uncoupled analysis.

Run: ``python benchmarks/shadow.py [--out benchmarks/shadow_results.json] [--repeat 20]``
(needs ``pip install ".[hands]"``). Writes JSON (not for committing) and prints a summary.

Per hand and object (sphere r = 4 cm, cylinder, box; 0.1 kg; wrist fixed):
- ``import_s``: make_hand_scene with a warm cache (meshes already converted);
- ``discovery_ms_median`` / ``_max``: :func:`drake_grasp.hands.find_hand_contacts` on the
  closed grasp (per-pair queries, hand-object pairs only), ``--repeat`` calls;
- ``close_s``: :func:`drake_grasp.closing.close_hand` wall time, iterations, penetration;
- the analysis: G/H shapes and ranks, the four subspace dims, idle actuators, and the
  coupled vs uncoupled verdicts (:func:`drake_grasp.couplings.compare_verdicts`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from drake_grasp.closing import close_hand  # noqa: E402
from drake_grasp.couplings import compare_verdicts, coupled_grasp  # noqa: E402
from drake_grasp.hands import find_hand_contacts, make_hand_scene  # noqa: E402


def run_case(hand: str, obj: str, repeat: int, *, fix_wrist: bool = True) -> dict:
    make_hand_scene(hand, object=obj, fix_wrist=fix_wrist)  # warm the cache
    t = time.perf_counter()
    scene = make_hand_scene(hand, object=obj, fix_wrist=fix_wrist)
    import_s = time.perf_counter() - t
    closed = close_hand(scene)
    context = scene.create_context()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        report = find_hand_contacts(scene.plant, context, scene.object_body)
        times.append(time.perf_counter() - t)
    t = time.perf_counter()
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings, contacts=report.touching)
    grasp_ms = (time.perf_counter() - t) * 1e3
    g = cg.grasp
    return {
        "hand": hand, "object": obj, "fix_wrist": fix_wrist, "import_s": import_s,
        "close_s": closed.time_s, "close_iterations": closed.iterations, "close_converged": closed.converged,
        "close_cut_short": closed.cut_short, "power_grasp": closed.is_power_grasp(),
        "max_penetration_mm": closed.max_penetration * 1e3,
        "hand_hand_penetration_mm": closed.hand_hand_penetration * 1e3,
        "contacts": [c.name for c in report.touching],
        "contact_distances_mm": [round(c.distance * 1e3, 3) for c in report.touching],
        "near": {c.name: round(c.distance * 1e3, 3) for c in report.near},
        "fingers_touching": list(closed.fingers_touching),
        "discovery_ms_median": float(np.median(times) * 1e3), "discovery_ms_max": float(np.max(times) * 1e3),
        "grasp_matrices_ms": grasp_ms,
        "G_shape": list(g.G.shape), "G_rank": int(np.linalg.matrix_rank(g.G)),
        "H_shape": list(g.H.shape), "H_rank": int(np.linalg.matrix_rank(g.H)),
        "idle_actuators": list(cg.idle_actuators), "free_joints": list(cg.free_joints),
        "couplings": [(c.joint0, c.joint1, c.ratio) for c in scene.couplings],
        "verdicts": compare_verdicts(cg),
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "shadow_results.json"))
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--hands", nargs="+", default=["shadow_hand", "adroit_hand"])
    ap.add_argument("--objects", nargs="+", default=["sphere", "cylinder", "box"])
    args = ap.parse_args(argv)
    cases = [run_case(h, o, args.repeat) for h in args.hands for o in args.objects]
    if "shadow_hand" in args.hands:
        cases.append(run_case("shadow_hand", "sphere", args.repeat, fix_wrist=False))
    res = {"machine": platform.platform(), "python": platform.python_version(), "cases": cases}
    with open(args.out, "w") as f:
        json.dump(res, f, indent=2)
    for c in cases:
        v = c["verdicts"]
        print(f"{c['hand']:12s} {c['object']:8s} wrist {'fixed' if c['fix_wrist'] else 'free '} "
              f"close {c['close_s']:.2f}s/{c['close_iterations']}it power={c['power_grasp']} "
              f"pen {c['max_penetration_mm']:.2f}mm  find {c['discovery_ms_median']:.2f}ms "
              f"(max {c['discovery_ms_max']:.2f})  n={len(c['contacts'])} G{c['G_shape']} r{c['G_rank']} "
              f"H{c['H_shape']} r{c['H_rank']} idle={c['idle_actuators']}")
        for k in ("coupled", "uncoupled"):
            print(f"    {k:9s} margin {v[k]['active_closure_margin']:.3f}  mu* {v[k]['mu_threshold']:.3f}  "
                  f"heaviest {v[k]['heaviest_held_kg']:.3f} kg  dims {v[k]['dims']}")
    return res


if __name__ == "__main__":
    main()
