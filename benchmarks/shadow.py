"""Shadow hand (and Adroit) benchmark: import, contact discovery, closing, coupled vs uncoupled analysis.

Run: ``python benchmarks/shadow.py [--out benchmarks/shadow_results.json] [--repeat 20]``
(needs ``pip install ".[hands]"``; ``--loop-only``: the controller step and the closed loops
alone). Writes JSON (not for committing) and prints a summary.

Per hand and object (sphere r = 4 cm, cylinder, box; 0.1 kg; wrist fixed):
- ``import_s``: make_hand_scene with a warm cache (meshes already converted);
- ``discovery_ms_median`` / ``_max``: :func:`drake_grasp.hand_contacts.find_hand_contacts` on the
  closed grasp (per-pair queries, hand-object pairs only), ``--repeat`` calls;
- ``close_s``: :func:`drake_grasp.closing.close_hand` wall time, iterations, penetration;
- the analysis: G/H shapes and ranks, the four subspace dims, idle actuators, and the
  coupled vs uncoupled verdicts (:func:`drake_grasp.couplings.compare_verdicts`).

The controller on the closed Shadow grasp (sphere, wrist fixed), ``--no-control`` to skip:
- ``shadow_step_ms_median``: ``WholeHandGraspController.step`` in place (couplings, idle actuators,
  the reduced Problem 6) on states within ±2 mrad of the grasp and wrenches within ±0.2 N of the
  weight, each step's data new;
- ``shadow_real_time_factor``: ``simulate("shadow_hand", 2 s)`` (SAP, 1 kHz control, the
  closing not timed; the median of ``--loop-repeats`` runs), and ``shadow_plant_only_rtf``: the
  same plant holding the grasp's first command with no controller (the floor the controller adds to);
- ``shadow_wall_split_ms_per_s``: where that run's wall time went, ms per simulated second
  (``closed_loop.wall_split``): ``plant_and_framework`` (SAP and the systems framework: the wall
  time outside the controller's update and the logger's publish), ``controller_step`` (the update
  without the tracking) with its parts ``solve`` / ``kinematics`` / ``basis`` / ``step_other``,
  ``tracking``, ``logger``; ``shadow_rtf_without_solve``: the RTF with the solve part taken out
  (the floor a solve-skipping option can approach); ``shadow_plant_replay_rtf``: the plant alone
  driven by the run's recorded torques (C++ only: the SAP cost of that command sequence);
- ``shadow_real_time_factor_skipping`` (its split, ``shadow_kept_fraction``): the same closed loop
  with the controller's ``solve_skipping=True``, its runs interleaved with the every-step ones.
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
from drake_grasp.hand_contacts import find_hand_contacts  # noqa: E402
from drake_grasp.hands import make_hand_scene  # noqa: E402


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


def controller_case(steps: int, duration: float, loop_repeats: int = 3) -> dict:
    from closed_loop import replay_rtf, wall_split
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_grasp.controller import WholeHandGraspController

    scene = make_hand_scene("shadow_hand", object="sphere")
    close_hand(scene)
    plant = scene.plant
    ctrl = WholeHandGraspController(plant, scene.object_body, scene_graph=scene.scene_graph,
                                    couplings=scene.couplings, grasp_positions=scene.q0)
    rng = np.random.default_rng(0)
    weight, nv = scene.object_weight(), plant.num_velocities()
    c = ctrl.CreateDefaultContext()
    times, statuses = [], []
    for _ in range(steps):
        q = scene.q0.copy()
        hand_q = [plant.get_joint_actuator(i).joint().position_start() for i in plant.GetJointActuatorIndices()]
        q[hand_q] += rng.uniform(-2e-3, 2e-3, len(hand_q))
        ctrl.get_plant_state_input_port().FixValue(c, np.concatenate([q, np.zeros(nv)]))
        ctrl.get_external_wrench_input_port().FixValue(c, weight + np.concatenate([np.zeros(3),
                                                                                 rng.uniform(-0.2, 0.2, 3)]))
        t = time.perf_counter()
        diag = ctrl.step(c)  # in place: the loop memory (guard-row holds) carries over as in closed loop
        times.append(time.perf_counter() - t)
        statuses.append(diag.status)
    warm = max(1, steps // 10)
    # Every-step and solve-skipping closed loops, interleaved (the machine's load hits both alike).
    runs, skip_runs = [], []
    for _ in range(max(1, loop_repeats)):
        runs.append(wall_split("shadow_hand", duration))
        skip_runs.append(wall_split("shadow_hand", duration, controller={"solve_skipping": True}))
    rtfs = [split["real_time_factor"] for split, _ in runs]
    split, log = runs[int(np.argsort(rtfs)[len(rtfs) // 2])]  # the median run
    skip_rtfs = [sp["real_time_factor"] for sp, _ in skip_runs]
    skip_split, skip_log = skip_runs[int(np.argsort(skip_rtfs)[len(skip_rtfs) // 2])]
    skip_summary = skip_log.summary()
    summary = log.summary()
    replay, replay_dev = replay_rtf("shadow_hand", log, duration, scene.q0)
    # The floor: the same plant with the first command held and no controller.
    floor = make_hand_scene("shadow_hand", object="sphere")
    floor.plant.SetDefaultPositions(scene.q0)
    src = floor.builder.AddSystem(ConstantVectorSource(np.array(log.tau[1])))
    floor.builder.Connect(src.get_output_port(), floor.plant.get_actuation_input_port())
    simulator = Simulator(floor.build())
    t = time.perf_counter()
    simulator.AdvanceTo(duration)
    plant_only = duration / (time.perf_counter() - t)
    return {
        "shadow_step_ms_median": float(np.median(times[warm:]) * 1e3),
        "shadow_step_ms_p90": float(np.percentile(times[warm:], 90) * 1e3),
        "shadow_step_statuses": sorted(set(statuses)),
        "shadow_real_time_factor": summary["real_time_factor"],
        "shadow_real_time_factor_runs": rtfs,
        "shadow_plant_only_rtf": plant_only,
        "shadow_plant_replay_rtf": replay, "shadow_replay_max_dev_m": replay_dev,
        "shadow_wall_split_ms_per_s": split,
        "shadow_rtf_without_solve": split["rtf_without_solve"],
        "shadow_real_time_factor_skipping": skip_summary["real_time_factor"],
        "shadow_real_time_factor_skipping_runs": skip_rtfs,
        "shadow_wall_split_skipping_ms_per_s": skip_split,
        "shadow_kept_fraction": skip_summary["solve_skipped_fraction"],
        "shadow_hold_skipping": {k: skip_summary[k] for k in ("max_drift_m", "min_contacts", "status_counts")},
        "shadow_hold": {k: summary[k] for k in ("max_drift_m", "min_contacts", "num_controller_contacts",
                                                "solve_failures", "step_time_median_ms", "problems_used")},
        "idle_actuators": list(ctrl.idle_actuators), "couplings": len(ctrl.couplings),
        "controller_steps": steps, "sim_duration_s": duration,
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "shadow_results.json"))
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--hands", nargs="+", default=["shadow_hand", "adroit_hand"])
    ap.add_argument("--objects", nargs="+", default=["sphere", "cylinder", "box"])
    ap.add_argument("--no-control", action="store_true", help="skip the controller step and closed loop")
    ap.add_argument("--loop-only", action="store_true",
                    help="only the controller step and the closed loops (no import/discovery/closing cases)")
    ap.add_argument("--steps", type=int, default=1000, help="controller steps timed")
    ap.add_argument("--duration", type=float, default=2.0, help="closed-loop simulated time [s]")
    ap.add_argument("--loop-repeats", type=int, default=3, help="closed-loop runs (the median is reported)")
    args = ap.parse_args(argv)
    cases = [] if args.loop_only else [run_case(h, o, args.repeat) for h in args.hands for o in args.objects]
    if "shadow_hand" in args.hands and not args.loop_only:
        cases.append(run_case("shadow_hand", "sphere", args.repeat, fix_wrist=False))
    res = {"machine": platform.platform(), "python": platform.python_version(), "cases": cases}
    if not args.no_control:
        res.update(controller_case(args.steps, args.duration, args.loop_repeats))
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
    if not args.no_control:
        print(f"controller step {res['shadow_step_ms_median']:.3f} ms (p90 {res['shadow_step_ms_p90']:.3f}); "
              f"closed loop RTF {res['shadow_real_time_factor']:.2f} (plant alone {res['shadow_plant_only_rtf']:.2f}); "
              f"hold {res['shadow_hold']}")
        sp = res["shadow_wall_split_ms_per_s"]
        print("wall per simulated s [ms]: " + ", ".join(f"{k} {sp[k]:.0f}" for k in (
              "plant_and_framework", "controller_step", "solve", "kinematics", "basis", "step_other", "tracking",
              "logger", "total")) + f"; RTF without the solve {sp['rtf_without_solve']:.2f}, plant replaying the "
              f"torques {res['shadow_plant_replay_rtf']:.2f}")
    return res


if __name__ == "__main__":
    main()
