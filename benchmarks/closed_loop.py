"""Case (f) of run.py: real-time factors of the closed loop at 1 kHz and of its parts."""

from __future__ import annotations

import time

import numpy as np


def rtf_diagram(duration: float, with_controller: bool, fast: bool, u_const=None) -> float:
    """Real-time factor of the plant alone (constant torques ``u_const``) or plant + controller,
    no logger and no wrench source; the same scene and SAP settings as ``simulate``."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.scene import make_grasp_scene

    gs = make_grasp_scene("paper_hand", time_step=1e-3, contact_approximation="sap", contact_model="point")
    builder, plant = gs.builder, gs.plant
    if with_controller:
        ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph,
                                                          fast=fast))
        builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
        builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    else:
        src = builder.AddSystem(ConstantVectorSource(np.asarray(u_const, dtype=float)))
        builder.Connect(src.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(gs.build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), gs.q0)
    t0 = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - t0)


def real_time_factor(duration: float, repeats: int = 1) -> dict:
    """(f) with ``repeats`` runs of each diagram, interleaved; the medians are reported (the
    machine's speed drifts between runs), all runs in ``*_runs``."""
    from drake_grasp.simulation import simulate

    logs, plant_only, plant_ctrl, plant_default = [], [], [], []
    for _ in range(repeats):
        logs.append(simulate("paper_hand", duration=duration, controller={"fast": True}, time_step=1e-3,
                             contact_approximation="sap"))
        u0 = np.array(logs[-1].tau[1]) if len(logs[-1].tau) > 1 else np.array(logs[-1].tau[0])
        plant_only.append(rtf_diagram(duration, False, True, u0))
        plant_ctrl.append(rtf_diagram(duration, True, True))
        plant_default.append(rtf_diagram(duration, True, False))
    rtfs = [lg.summary()["real_time_factor"] for lg in logs]
    log = logs[int(np.argsort(rtfs)[len(rtfs) // 2])]  # the median run
    s = log.summary()
    keys = ("real_time_factor", "wall_time_s", "steps", "step_time_median_ms", "step_time_p95_ms",
            "kinematics_time_median_ms", "subspace_time_median_ms", "solve_time_median_ms", "max_drift_m",
            "solve_failures", "fallback_steps", "problems_used")
    out = {k: s[k] for k in keys if k in s}
    out["duration_s"] = duration
    out["controller_fast"] = True
    out["repeats"] = repeats
    out["real_time_factor_runs"] = rtfs
    # The floor and the parts: the plant alone holding the first command (no controller, no
    # logger), then plant + controller without simulate()'s logger and wrench source.
    out["plant_only_rtf"] = float(np.median(plant_only))
    out["plant_controller_rtf"] = float(np.median(plant_ctrl))
    out["plant_controller_default_rtf"] = float(np.median(plant_default))
    out["plant_only_rtf_runs"], out["plant_controller_rtf_runs"] = plant_only, plant_ctrl
    T = duration
    out["wall_s_per_sim_s"] = {
        "plant": 1.0 / out["plant_only_rtf"],
        "controller_fast": 1.0 / out["plant_controller_rtf"] - 1.0 / out["plant_only_rtf"],
        "logger": out["wall_time_s"] / T - 1.0 / out["plant_controller_rtf"],
    }
    return out


