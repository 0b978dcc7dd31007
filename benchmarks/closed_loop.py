"""Case (f) of run.py: real-time factors of the closed loop at 1 kHz and of its parts.

:func:`wall_split` times one ``simulate()`` run by part: the controller's update (wrapped, so
its diagnostics construction and state writes count), inside it the contact tracking and the
step's own timers (kinematics, basis, update + solve of the programs), the logger's publish,
and the rest of the wall time (the plant's SAP step and the systems framework);
:func:`replay_rtf` drives the same plant with the recorded torques and no Python system, the
SAP cost of that very command sequence. Used by ``shadow.py`` and ``run.py``.
"""

from __future__ import annotations

import contextlib
import sys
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
    logs, splits, plant_only, plant_ctrl, plant_default = [], [], [], [], []
    for _ in range(repeats):
        split, log = wall_split("paper_hand", duration, controller={"fast": True}, time_step=1e-3,
                                contact_approximation="sap")
        logs.append(log)
        splits.append(split)
        u0 = np.array(logs[-1].tau[1]) if len(logs[-1].tau) > 1 else np.array(logs[-1].tau[0])
        plant_only.append(rtf_diagram(duration, False, True, u0))
        plant_ctrl.append(rtf_diagram(duration, True, True))
        plant_default.append(rtf_diagram(duration, True, False))
    rtfs = [lg.summary()["real_time_factor"] for lg in logs]
    median = int(np.argsort(rtfs)[len(rtfs) // 2])
    log = logs[median]  # the median run
    s = log.summary()
    keys = ("real_time_factor", "wall_time_s", "steps", "step_time_median_ms", "step_time_p95_ms",
            "kinematics_time_median_ms", "subspace_time_median_ms", "solve_time_median_ms", "max_drift_m",
            "solve_failures", "fallback_steps", "problems_used")
    out = {k: s[k] for k in keys if k in s}
    out["duration_s"] = duration
    out["controller_fast"] = True
    out["repeats"] = repeats
    out["real_time_factor_runs"] = rtfs
    # Where the median run's wall time went, ms per simulated s (wall_split).
    out["wall_split_ms_per_s"] = splits[median]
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




@contextlib.contextmanager
def _timed(cls, name: str, totals: dict, key: str):
    """Wraps ``cls.name`` with a wall timer summing into ``totals[key]`` (restored on exit). A
    LeafSystem binds its event methods when it is built: build it inside the block."""
    original = cls.__dict__[name]

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] = totals.get(key, 0.0) + time.perf_counter() - t0

    setattr(cls, name, timed)
    try:
        yield
    finally:
        setattr(cls, name, original)


def wall_split(scene: str = "shadow_hand", duration: float = 2.0, *, package=None,
               **simulate_kwargs) -> tuple[dict, object]:
    """One ``simulate(scene, duration, ...)`` run and where its wall time went.

    Returns ``(split, log)``: ``split`` in ms of wall time per simulated second (keys ``plant_and_framework``,
    ``controller_step`` (the update without the tracking) with its parts ``solve`` (program updates
    + solves), ``kinematics`` (plant context, G/H, gravity), ``basis``, ``step_other`` (regulation,
    torque restore, residual checks, diagnostics, state writes, port reads), then ``tracking``
    (contact tracking and rebuilds), ``logger`` (its per-step publish) and ``total``), plus
    ``real_time_factor`` and ``rtf_without_solve`` (the run's RTF with the solve part taken out:
    the floor a solve-skipping option can approach). ``package``: another revision's ``drake_grasp``
    (``ab_step.py --loop``), with ``controller``, ``log`` and ``simulation`` imported.
    """
    if package is None:
        import drake_grasp.simulation  # noqa: F401  (imports controller and log too)

        package = sys.modules["drake_grasp"]
    WholeHandGraspController = package.controller.WholeHandGraspController
    GraspLogger, simulate = package.log.GraspLogger, package.simulation.simulate

    totals: dict = {}
    with _timed(WholeHandGraspController, "_update", totals, "update"), \
            _timed(GraspLogger, "_publish", totals, "logger"):
        log = simulate(scene, duration=duration, **simulate_kwargs)
    per_s = 1e3 / duration  # s of wall -> ms per simulated s
    update, logger, wall = totals.get("update", 0.0), totals.get("logger", 0.0), log.wall_time
    tracking, solve = float(np.sum(log.tracking_time)), float(np.sum(log.solve_time))
    kin, basis = float(np.sum(log.kinematics_time)), float(np.sum(log.subspace_time))
    step = update - tracking
    split = {
        "plant_and_framework": (wall - update - logger) * per_s,
        "controller_step": step * per_s,
        "solve": solve * per_s,
        "kinematics": kin * per_s,
        "basis": basis * per_s,
        "step_other": (step - solve - kin - basis) * per_s,
        "tracking": tracking * per_s,
        "logger": logger * per_s,
        "total": wall * per_s,
        "real_time_factor": duration / wall,
        "rtf_without_solve": duration / (wall - solve),
        "steps": int(len(log.times)),
    }
    return split, log


def replay_rtf(scene: str, log, duration: float, q0, *, scene_kwargs=None) -> tuple[float, float]:
    """RTF of the plant alone driven by ``log``'s torques (a C++ trajectory source, no Python
    system): the SAP cost of the closed loop's own command sequence. Returns ``(rtf, max |p_WO -
    log's p_WO|)`` [m], the second a check that the replay reproduces the run (0 when it does)."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import TrajectorySource
    from pydrake.trajectories import PiecewisePolynomial

    from drake_grasp.scene import make_grasp_scene

    gs = make_grasp_scene(scene, time_step=1e-3, contact_approximation="sap", contact_model="point", q0=q0,
                          **dict(scene_kwargs or {}))
    # A row at t_k holds the update made at t_(k-1) (log.py): the torque applied on [t_k, t_k+1)
    # is the next row's.
    times, tau = np.asarray(log.times), np.asarray(log.tau)
    breaks = np.append(times[:-1], times[-1] + 1.0)
    values = np.hstack([tau[1:].T, tau[-1:].T])
    src = gs.builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(breaks, values)))
    gs.builder.Connect(src.get_output_port(), gs.plant.get_actuation_input_port())
    simulator = Simulator(gs.build())
    plant_context = gs.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    gs.plant.SetPositions(plant_context, q0)
    t0 = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(times[-1])
    rtf = times[-1] / (time.perf_counter() - t0)
    X_WO = gs.plant.EvalBodyPoseInWorld(plant_context, gs.object_body)
    return rtf, float(np.max(np.abs(X_WO.translation() - log.p_WO[-1])))
