"""Closed-loop grasp simulation: :func:`simulate` → :class:`SimulationLog`.

The diagram is: a scene from :func:`~drake_grasp.plant.make_grasp_scene` (SAP, point
contact), a :class:`~drake_grasp.controller.WholeHandGraspController` reading the plant
state and driving the plant's actuation, an optional disturbance wrench on the object
(``ExternallyAppliedSpatialForce`` at the object origin, through the plant's
``applied_spatial_force`` port), a logger, and optionally Meshcat with Drake's
ContactVisualizer.

The log states contact forces in the controller's conventions: ``x_i = (t1, t2, n)``
is the force the HAND applies ON the OBJECT at controller contact i, in that contact's
frame (object-fixed, ``R_WC = R_WO R_OC``); simulated point-pair forces are matched to
controller contacts by hand body (nearest contact point when a body has several).
Friction-cone ratios ``|f_t| / f_n`` use the simulated pair's own normal. The
"passive-force story" is the split of ``x_sim - x_opt`` into the four subspaces at the
current configuration: the part in U_PI is force the hand did not command and cannot
change (statically indeterminate), set by the contact model and its history.

Timing: the logger publishes at the end of each control period, so a row at time t
holds the state at t, the contact forces of the step leaving t, and the controller's
diagnostics of its most recent update (the one at t - period; at t = 0 the initial one).

Observed on the built-in hands (SAP, point contact): the passive internal part is not
stationary. SAP regularizes stiction, so a contact that carries a tangential force creeps
(~0.05 mm/s here); the fingers drift by a few mrad over seconds and the U_PI part of
``x_sim - x_opt`` keeps growing (paper hand: ~0.9 N at 0.05 s, ~9 N at 2 s, ~14 N at 5 s)
while the object stays put.
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import weight_wrench
from drake_grasp.scene import make_grasp_scene

__all__ = ["Disturbance", "SimulationLog", "simulate"]

PARTS = ("AO", "PO", "AI", "PI")


@dataclass(frozen=True)
class Disturbance:
    """A wrench on the object, applied at its origin, in W.

    Args:
        profile: "step" (on from ``start``), "ramp" (0 at ``start`` to full at
            ``start + ramp_time``) or "sinusoid" (``sin(2π (t - start) / period)`` from ``start``).
        force: (3,) force [N]. torque: (3,) torque [N·m] about the object origin.
        start: onset time [s]. stop: end time [s] (None: never).
        period: sinusoid period [s]. ramp_time: ramp duration [s].
    """

    profile: str = "step"
    force: Any = (0.0, 0.0, 0.0)
    torque: Any = (0.0, 0.0, 0.0)
    start: float = 0.5
    stop: float | None = None
    period: float = 0.5
    ramp_time: float = 0.5

    def __post_init__(self):
        if self.profile not in ("step", "ramp", "sinusoid"):
            raise GraspInputError(f"disturbance profile must be 'step', 'ramp' or 'sinusoid'; got {self.profile!r}")
        for name in ("force", "torque"):
            v = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise GraspInputError(f"disturbance {name} must be a finite 3-vector; got {getattr(self, name)!r}")
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        for name in ("period", "ramp_time"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise GraspInputError(f"disturbance {name} must be finite and > 0 [s]; got {getattr(self, name)!r}")

    @classmethod
    def from_spec(cls, spec) -> Disturbance | None:
        """A Disturbance from None, a Disturbance, or a dict of its fields."""
        if spec is None or isinstance(spec, Disturbance):
            return spec
        if isinstance(spec, Mapping):
            unknown = set(spec) - set(cls.__dataclass_fields__)
            if unknown:
                raise GraspInputError(
                    f"unknown disturbance keys {sorted(unknown)}; allowed: {sorted(cls.__dataclass_fields__)}"
                )
            return cls(**spec)
        raise GraspInputError(f"disturbance must be None, a Disturbance or a dict; got {type(spec).__name__}")

    def scale(self, t: float) -> float:
        """The profile's factor at time t (0 before ``start`` and after ``stop``)."""
        if t < self.start or (self.stop is not None and t >= self.stop):
            return 0.0
        s = t - self.start
        if self.profile == "step":
            return 1.0
        if self.profile == "ramp":
            return min(1.0, s / self.ramp_time)
        return float(np.sin(2.0 * np.pi * s / self.period))

    def wrench(self, t: float) -> np.ndarray:
        """``[torque; force]`` (6,) at time t."""
        return self.scale(t) * np.concatenate([self.torque, self.force])


class _WrenchSource(LeafSystem):
    """Outputs the disturbance for the plant and (weight + known disturbance) for the controller."""

    def __init__(self, plant, object_body, disturbance: Disturbance | None, known: bool):
        super().__init__()
        self._disturbance = disturbance
        self._known = known
        self._index = object_body.index()
        context = plant.CreateDefaultContext()
        self._f_W = object_body.get_mass(context) * plant.gravity_field().gravity_vector()
        self._p_BoBcm_B = np.array(object_body.CalcCenterOfMassInBodyFrame(context))
        self._poses = self.DeclareAbstractInputPort("body_poses", plant.get_body_poses_output_port().Allocate())
        self.DeclareAbstractOutputPort(
            "spatial_forces", lambda: AbstractValue.Make([ExternallyAppliedSpatialForce()]), self._calc_forces
        )
        self.DeclareVectorOutputPort("external_wrench", 6, self._calc_wrench)

    def _disturbance_at(self, t):
        return np.zeros(6) if self._disturbance is None else self._disturbance.wrench(t)

    def _calc_forces(self, context, output):
        w = self._disturbance_at(context.get_time())
        force = ExternallyAppliedSpatialForce()
        force.body_index = self._index
        force.p_BoBq_B = np.zeros(3)
        force.F_Bq_W = SpatialForce(tau=w[:3], f=w[3:])
        output.set_value([force])

    def _calc_wrench(self, context, output):
        X_WO = self._poses.Eval(context)[int(self._index)]
        w = weight_wrench(X_WO.rotation().matrix(), self._p_BoBcm_B, self._f_W)
        if self._known:
            w = w + self._disturbance_at(context.get_time())
        output.SetFromVector(w)


class _Logger(LeafSystem):
    """Records the closed loop at the control period (periodic publish into Python lists).

    The per-step work is only copying raw data out of the ports (state, point pairs, the
    controller's diagnostics); :meth:`process` does the matching, frames and subspace split
    after the run, so the logger costs little simulation time.
    """

    def __init__(self, plant, controller: WholeHandGraspController, period: float):
        super().__init__()
        self._plant = plant
        self._controller = controller
        self._object_index = int(controller.object_body.index())
        self._state = self.DeclareVectorInputPort(
            "plant_state", plant.num_positions() + plant.num_velocities()
        )
        self._results = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self._diagnostics = self.DeclareAbstractInputPort(
            "diagnostics", controller.get_diagnostics_output_port().Allocate()
        )
        self.raw: list[tuple] = []
        self.DeclarePeriodicPublishEvent(period_sec=period, offset_sec=0.0, publish=self._publish)

    def _publish(self, context):
        # A copy of the ContactResults (one C++ copy, ~1 us) rather than reading its point
        # pairs here (~65 us a step on the paper hand): process() reads them after the run.
        self.raw.append((context.get_time(), np.array(self._state.Eval(context)),
                         copy.copy(self._results.Eval(context)), self._diagnostics.Eval(context)))

    def _object_pairs(self, results) -> list[tuple]:
        """(bodyA, bodyB, force on B [N], point [m], nhat_BA_W) of the point pairs touching the object, in W."""
        obj = self._object_index
        pairs = []
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if obj == a or obj == b:
                pairs.append((a, b, info.contact_force(), info.contact_point(), info.point_pair().nhat_BA_W))
        return pairs

    def process(self) -> list[dict]:
        """Rows of logged quantities in the controller's conventions (see :class:`SimulationLog`)."""
        plant, ctrl = self._plant, self._controller
        ctx = plant.CreateDefaultContext()
        obj_body = ctrl.object_body
        contacts = ctrl.contacts
        p_OC = np.array([c.p_OC for c in contacts])
        R_OC = np.array([c.R_OC for c in contacts])
        contact_body = np.array([c.body_index for c in contacts])
        n, nu = len(contacts), plant.num_actuators()
        rows = []
        for t, state, results, diag in self.raw:
            pairs = self._object_pairs(results)
            finite_state = bool(np.all(np.isfinite(state)))
            plant.SetPositionsAndVelocities(ctx, np.where(np.isfinite(state), state, 0.0))
            X_WO = plant.EvalBodyPoseInWorld(ctx, obj_body)
            R_WO = X_WO.rotation().matrix()
            p_WC = p_OC @ R_WO.T + X_WO.translation()
            R_WC = np.matmul(R_WO, R_OC)
            f_W = np.zeros((n, 3))
            cone = np.zeros(n)
            matched = np.zeros(n, dtype=bool)
            unmatched_force = 0.0
            for a, b, force, point, nhat_BA_W in pairs:
                if b == self._object_index:  # contact_force acts on B = the object
                    hand, f, n_in = a, np.asarray(force), -np.asarray(nhat_BA_W)
                else:
                    hand, f, n_in = b, -np.asarray(force), np.asarray(nhat_BA_W)
                candidates = np.flatnonzero(contact_body == hand)
                if candidates.size == 0:
                    unmatched_force += float(np.linalg.norm(f))
                    continue
                i = candidates[np.argmin(np.linalg.norm(p_WC[candidates] - np.asarray(point), axis=1))]
                f_W[i] += f
                matched[i] = True
                fn = float(f @ n_in)
                ft = float(np.linalg.norm(f - fn * n_in))
                cone[i] = max(cone[i], ft / fn if fn > 0 else (np.inf if ft > 0 else 0.0))
            x_sim = np.einsum("nji,nj->ni", R_WC, f_W).reshape(-1)  # R_WC^T f per contact
            x_opt = np.asarray(diag.x) if diag.x.size == 3 * n else np.full(3 * n, np.nan)
            diff = x_sim - x_opt
            if np.all(np.isfinite(diff)):
                parts = ctrl.split_forces(diff, ctx)
                part_array = np.array([parts[p] for p in PARTS])
            else:
                part_array = np.full((4, 3 * n), np.nan)
            q_obj = X_WO.rotation().ToQuaternion()
            rows.append(dict(
                time=t, p_WO=X_WO.translation().copy(), quat_WO=np.array([q_obj.w(), q_obj.x(), q_obj.y(), q_obj.z()]),
                num_contacts=int(np.count_nonzero(matched & (x_sim.reshape(-1, 3)[:, 2] > 0))), num_pairs=len(pairs),
                x_sim=x_sim, x_opt=x_opt, cone_ratio=cone, unmatched_force=unmatched_force,
                tau=np.array(diag.tau) if diag.tau.size else np.zeros(nu), w_ext=np.array(diag.w_ext),
                status=diag.status, problem=-1 if diag.problem is None else diag.problem, success=diag.success,
                solve_time=diag.solve_time, kinematics_time=diag.kinematics_time, subspace_time=diag.subspace_time,
                step_time=diag.step_time, diff=diff, diff_parts=part_array, finite_state=finite_state,
            ))
        return rows


@dataclass
class SimulationLog:
    """What :func:`simulate` recorded, one row per control period.

    Attributes (N rows; n contacts, nu actuators):
        times (N,) [s]; p_WO (N, 3) object origin [m]; quat_WO (N, 4) (w, x, y, z).
        num_contacts (N,): controller contacts with a pushing simulated force;
            num_pairs (N,): simulated point pairs touching the object.
        x_sim, x_opt (N, 3n): simulated and optimal forces, hand on object, controller frames [N].
        cone_ratio (N, n): |f_t| / f_n of the simulated force about the pair's own normal.
        tau (N, nu): commanded torques [N·m]; w_ext (N, 6): the wrench the controller assumed.
        status (N,) strings; problem (N,) (-1: none); success (N,).
        solve_time, kinematics_time, subspace_time, step_time (N,) [s] per control step.
        diff (N, 3n) = x_sim - x_opt; diff_parts (N, 4, 3n): its AO, PO, AI, PI parts.
        diff_norms: dict part → (N,) norms [N].
        contact_names, mu (n,) true friction, mu_design (n,), wall_time [s], duration [s],
        scene, disturbance, known_disturbance, problem_order, closure_margin.
        html: path of the saved Meshcat recording, or None.
    """

    times: np.ndarray
    p_WO: np.ndarray
    quat_WO: np.ndarray
    num_contacts: np.ndarray
    num_pairs: np.ndarray
    x_sim: np.ndarray
    x_opt: np.ndarray
    cone_ratio: np.ndarray
    unmatched_force: np.ndarray
    tau: np.ndarray
    w_ext: np.ndarray
    status: np.ndarray
    problem: np.ndarray
    success: np.ndarray
    solve_time: np.ndarray
    kinematics_time: np.ndarray
    subspace_time: np.ndarray
    step_time: np.ndarray
    diff: np.ndarray
    diff_parts: np.ndarray
    finite_state: np.ndarray
    contact_names: tuple
    mu: np.ndarray
    mu_design: np.ndarray
    tau_limit: np.ndarray
    wall_time: float
    duration: float
    scene: str
    disturbance: Disturbance | None
    known_disturbance: bool
    problem_order: tuple
    closure_margin: float | None
    html: str | None = None
    extra: dict = field(default_factory=dict)

    @classmethod
    def _from_rows(cls, rows, **meta) -> SimulationLog:
        def stack(key, dtype=float):
            return np.array([r[key] for r in rows], dtype=dtype)

        keys = ("time", "p_WO", "quat_WO", "num_contacts", "num_pairs", "x_sim", "x_opt", "cone_ratio",
                "unmatched_force", "tau", "w_ext", "status", "problem", "success", "solve_time",
                "kinematics_time", "subspace_time", "step_time", "diff", "diff_parts", "finite_state")
        dtypes = {"num_contacts": int, "num_pairs": int, "status": object, "problem": int, "success": bool,
                  "finite_state": bool}
        data = {("times" if k == "time" else k): stack(k, dtypes.get(k, float)) for k in keys}
        return cls(**data, **meta)

    @property
    def diff_norms(self) -> dict:
        """Norms of the AO, PO, AI, PI parts of ``x_sim - x_opt`` per row [N]."""
        return {p: np.linalg.norm(self.diff_parts[:, k], axis=1) for k, p in enumerate(PARTS)}

    @property
    def drift(self) -> np.ndarray:
        """Distance of the object origin from its starting position, per row [m]."""
        return np.linalg.norm(self.p_WO - self.p_WO[0], axis=1)

    def summary(self, settle_time: float = 0.05) -> dict:
        """Scalar figures of the run (see the keys; times in s, forces in N, torques in N·m).

        Args:
            settle_time: rows before this time [s] are left out of ``min_contacts``,
                ``lost_contact`` and ``max_cone_ratio_settled``: the run starts at exact
                tangency, with no penetration and so no contact force at t = 0.
        """
        settled = self.times >= min(settle_time, self.times[-1])
        valid = np.all(np.isfinite(self.diff_parts), axis=(1, 2))
        energy = {p: float(np.sum(self.diff_parts[valid, k] ** 2)) for k, p in enumerate(PARTS)}
        total = sum(energy.values())
        fractions = {p: (e / total if total > 0 else float("nan")) for p, e in energy.items()}
        finite = bool(
            np.all(self.finite_state) and np.all(np.isfinite(self.p_WO)) and np.all(np.isfinite(self.tau))
            and np.all(np.isfinite(self.x_sim))
        )
        n = len(self.contact_names)
        pushing = self.x_sim.reshape(len(self.times), -1, 3)[:, :, 2] > 1e-6
        cone = np.where(pushing, self.cone_ratio, 0.0)
        ok = self.success
        return {
            "scene": self.scene,
            "duration_s": self.duration,
            "steps": int(len(self.times)),
            "max_drift_m": float(np.max(self.drift)),
            "final_drift_m": float(self.drift[-1]),
            "max_rotation_rad": float(np.max(2 * np.arccos(np.clip(np.abs(self.quat_WO @ self.quat_WO[0]), 0, 1)))),
            "num_controller_contacts": n,
            "min_contacts": int(np.min(self.num_contacts[settled])),
            "min_pairs": int(np.min(self.num_pairs[settled])),
            "max_cone_ratio": float(np.max(cone)) if cone.size else 0.0,
            "max_cone_ratio_settled": float(np.max(cone[settled])) if cone.size else 0.0,
            "max_cone_ratio_per_contact": dict(zip(self.contact_names, np.max(cone, axis=0).tolist(), strict=True)),
            "mu": float(np.min(self.mu)),
            "mu_design": float(np.min(self.mu_design)),
            "max_abs_tau": float(np.max(np.abs(self.tau))),
            "tau_limit": float(np.min(self.tau_limit)),
            "all_finite": finite,
            "solve_failures": int(np.count_nonzero(~ok)),
            "fallback_steps": int(np.count_nonzero(self.status == "fallback")),
            "problems_used": sorted({int(p) for p in self.problem if p >= 0}),
            "real_time_factor": float(self.duration / self.wall_time) if self.wall_time > 0 else float("inf"),
            "wall_time_s": self.wall_time,
            "step_time_median_ms": float(np.median(self.step_time) * 1e3),
            "step_time_p95_ms": float(np.percentile(self.step_time, 95) * 1e3),
            "kinematics_time_median_ms": float(np.median(self.kinematics_time) * 1e3),
            "subspace_time_median_ms": float(np.median(self.subspace_time) * 1e3),
            "solve_time_median_ms": float(np.median(self.solve_time) * 1e3),
            "passive_internal_fraction": fractions["PI"],
            "diff_energy_fractions": fractions,
            "diff_rms_norms": {p: float(np.sqrt(np.mean(v[valid] ** 2))) if valid.any() else float("nan")
                               for p, v in self.diff_norms.items()},
            "mean_sim_force_norm": float(np.mean(np.linalg.norm(self.x_sim, axis=1))),
            "mean_opt_force_norm": float(np.nanmean(np.linalg.norm(self.x_opt, axis=1))) if valid.any()
            else float("nan"),
            "unmatched_force_max": float(np.max(self.unmatched_force)),
            "lost_contact": bool(np.any(self.num_contacts[settled] < n)),
            "disturbance": None if self.disturbance is None else {
                "profile": self.disturbance.profile, "force": self.disturbance.force.tolist(),
                "torque": self.disturbance.torque.tolist(), "start": self.disturbance.start,
                "known": self.known_disturbance},
            "problem_order": list(self.problem_order),
            "closure_margin": self.closure_margin,
            "html": self.html,
        }


def simulate(scene: str | os.PathLike = "paper_hand", duration: float = 2.0, disturbance=None, controller=None,
             meshcat=None, record: str | os.PathLike | None = None, known_disturbance: bool = True, *,
             time_step: float = 1e-3, contact_approximation: str = "sap", object_body: str | None = None,
             q0=None, realtime_rate: float = 0.0, visualize_period: float = 1 / 64) -> SimulationLog:
    """Simulates the controlled grasp and returns what happened.

    Args:
        scene: a built-in model name ("paper_hand", "three_finger_hand") or a model file
            (see :func:`~drake_grasp.plant.make_grasp_scene`).
        duration: simulated time [s].
        disturbance: None, a :class:`Disturbance` or a dict of its fields: a wrench on the
            object at its origin, in W.
        controller: None (defaults) or a dict of :class:`WholeHandGraspController` keyword
            arguments (its contacts are discovered at the scene's nominal configuration
            unless ``contacts=`` is given).
        meshcat: None, True (``StartMeshcat()``) or a Meshcat instance; adds a
            MeshcatVisualizer and a ContactVisualizer.
        record: a path: record the run in Meshcat and save ``meshcat.StaticHtml()`` there
            (starts a Meshcat if none is given; localhost, works offline).
        known_disturbance: feed weight + disturbance to the controller's ``external_wrench``;
            False leaves it assuming the weight only.
        time_step: plant time step [s] (SAP). contact_approximation: "sap" (recommended).
        object_body, q0: passed to :func:`~drake_grasp.plant.make_grasp_scene`.
        realtime_rate: Simulator target rate (0: as fast as possible).
        visualize_period: Meshcat publish period [s].

    Returns:
        :class:`SimulationLog`; ``log.summary()`` gives the headline numbers.
    """
    duration = float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise GraspInputError(f"duration must be finite and > 0 [s]; got {duration!r}")
    dist = Disturbance.from_spec(disturbance)
    kwargs = dict(controller or {})
    if not isinstance(kwargs, dict):
        raise GraspInputError(f"controller must be None or a dict of controller kwargs; got {type(controller)}")
    gs = make_grasp_scene(scene, time_step=time_step, contact_approximation=contact_approximation,
                          contact_model="point", object_body=object_body, q0=q0)
    builder, plant = gs.builder, gs.plant
    if "contacts" not in kwargs:
        kwargs["scene_graph"] = gs.scene_graph
    ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, **kwargs))
    ctrl.set_name("grasp_controller")
    builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
    builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    if dist is not None:  # without one, the controller's unconnected external_wrench is the weight
        source = builder.AddSystem(_WrenchSource(plant, gs.object_body, dist, known_disturbance))
        source.set_name("object_wrench")
        builder.Connect(plant.get_body_poses_output_port(), source.get_input_port(0))
        builder.Connect(source.get_output_port(0), plant.get_applied_spatial_force_input_port())
        if known_disturbance:
            builder.Connect(source.get_output_port(1), ctrl.get_external_wrench_input_port())
    logger = builder.AddSystem(_Logger(plant, ctrl, ctrl.period))
    logger.set_name("grasp_logger")
    builder.Connect(plant.get_state_output_port(), logger.get_input_port(0))
    builder.Connect(plant.get_contact_results_output_port(), logger.get_input_port(1))
    builder.Connect(ctrl.get_diagnostics_output_port(), logger.get_input_port(2))

    visualizer = None
    if record is not None and meshcat is None:
        meshcat = True
    if meshcat is not None and meshcat is not False:
        from pydrake.geometry import MeshcatVisualizer, MeshcatVisualizerParams, StartMeshcat
        from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams

        if meshcat is True:
            meshcat = StartMeshcat()
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, gs.scene_graph, meshcat, MeshcatVisualizerParams(publish_period=visualize_period)
        )
        ContactVisualizer.AddToBuilder(
            builder, plant, meshcat, ContactVisualizerParams(publish_period=visualize_period, newtons_per_meter=40.0)
        )
    diagram = gs.build()
    simulator = Simulator(diagram)
    simulator.set_target_realtime_rate(realtime_rate)
    context = simulator.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(context), gs.q0)
    if visualizer is not None and record is not None:
        visualizer.StartRecording()
    wall0 = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - wall0
    html = None
    if visualizer is not None and record is not None:
        visualizer.StopRecording()
        visualizer.PublishRecording()
        html = os.fspath(record)
        with open(html, "w", encoding="utf-8") as fh:
            fh.write(meshcat.StaticHtml())
    return SimulationLog._from_rows(
        logger.process(),
        contact_names=tuple(ctrl.contact_names),
        mu=np.array(ctrl.mu),
        mu_design=np.array(ctrl.mu) / ctrl.mu_safety,
        tau_limit=np.array(ctrl.tau_max),
        wall_time=wall,
        duration=duration,
        scene=gs.model,
        disturbance=dist,
        known_disturbance=bool(known_disturbance),
        problem_order=tuple(ctrl.problem_order),
        closure_margin=None if ctrl.closure is None else float(ctrl.closure.margin),
        html=html,
    )
