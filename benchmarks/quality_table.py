"""The README's grasp-quality table: standard measures, active ε and resistances per hand.

    python benchmarks/quality_table.py [--out benchmarks/quality_results.json]

Hands: the paper's example (``paper_example(mu=1)``: ±2 N·m, 0.5 kg), the three-finger hand's
built-in scene (0.3 kg cylinder) and the Shadow hand closed on its sphere (r = 4 cm, 0.1 kg, wrist
fixed; the coupled H with the zero-torque rows of its unactuated, uncoupled joints, as
``analyze_hand`` builds it). Per hand: the active ε over the 12 axis directions (design mu = mu,
``mu_safety`` = 1), the weakest direction, the resistance along every axis, the same with the
passive internal part allowed, and ``grasp_quality``. Writes JSON; asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from drake_grasp.contacts import grasp_from_plant
from drake_grasp.example import paper_example
from drake_grasp.quality import grasp_quality
from drake_grasp.resistance import active_epsilon
from drake_grasp.scene import make_grasp_scene


def _hands():
    grasp, w = paper_example(mu=1.0)
    yield "paper example", grasp, w
    scene = make_grasp_scene("three_finger_hand")
    context = scene.create_context()
    yield "three-finger hand", grasp_from_plant(scene.plant, scene.plant_context(context), scene.object_body), \
        scene.object_weight(context)
    try:
        from drake_grasp.hand_analysis import analyze_hand
    except ImportError:  # the hands extra is missing
        return
    scene = make_grasp_scene("shadow_hand", object="sphere")
    ha = analyze_hand(scene)
    cg = ha.coupled
    grasp = cg.grasp_with_zero_rows if cg.zero_rows.shape[0] else cg.grasp
    yield "Shadow hand, sphere (coupled H)", grasp, scene.object_weight(scene.create_context())


def _row(name, grasp, w):
    t0 = time.perf_counter()
    act = active_epsilon(grasp, w)
    pas = active_epsilon(grasp, w, passive=True)
    q = grasp_quality(grasp)
    return {
        "hand": name, "contacts": grasp.num_contacts, "actuators": grasp.num_actuators,
        "active_epsilon_N": act.epsilon, "weakest": act.label,
        "resistance": dict(zip(act.labels, np.round(np.where(["t" in lab for lab in act.labels],
                                                            act.torque_magnitude, act.force_magnitude), 4).tolist(),
                               strict=True)),
        "passive_epsilon_N": pas.epsilon, "passive_weakest": pas.label,
        "epsilon_l1": q.epsilon_l1, "epsilon_linf": q.epsilon_linf, "volume": q.volume,
        "sigma_min": q.sigma_min, "isotropy": q.isotropy, "seconds": time.perf_counter() - t0,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "quality_results.json"))
    args = ap.parse_args(argv)
    rows = [_row(*h) for h in _hands()]
    Path(args.out).write_text(json.dumps(rows, indent=1, default=float) + "\n")
    for r in rows:
        print(json.dumps(r, default=float))
    return rows


if __name__ == "__main__":
    main()
