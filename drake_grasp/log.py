"""The record of a closed-loop run: :class:`GraspLogger` (a LeafSystem) and :class:`SimulationLog`.

The log states contact forces in the controller's conventions: ``x_i = (t1, t2, n)``
is the force the HAND applies ON the OBJECT at controller contact i, in that contact's
frame (object-fixed, ``R_WC = R_WO R_OC``); simulated point-pair forces are matched to
controller contacts by hand body (nearest contact point when a body has several).
Friction-cone ratios ``|f_t| / f_n`` use the simulated pair's own normal. The
"passive-force story" is the split of ``x_sim - x_opt`` into the four subspaces at the
current configuration: the part in U_PI is force the hand did not command and cannot
change (statically indeterminate), set by the contact model and its history.

Timing: the logger publishes at the end of each control period, so a row at time t
holds the state at t, the contact forces of the step that arrived at t (Drake samples the
plant's outputs: those forces act over the step from t - period, computed at the geometry of
q(t - period), up to a few µm from q(t)), and the controller's diagnostics of its most recent
update (the one at t - period, whose command that step applied; at t = 0 the initial one).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import LeafSystem

from drake_grasp._records import array_equality
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.verdict import simulation_verdict

if TYPE_CHECKING:  # simulation builds on the log
    from drake_grasp.simulation import Disturbance

__all__ = ["PARTS", "GraspLogger", "SimulationLog"]

PARTS = ("AO", "PO", "AI", "PI")


class GraspLogger(LeafSystem):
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
        # Hydroelastic contacts name geometries: their bodies, found once.
        self._body_of = {g.get_value(): int(b) for b in range(plant.num_bodies())
                         for g in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(b)))}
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
        self.DeclareForcedPublishEvent(self._publish)  # (ForcedPublish: a row now, e.g. at the run's end)

    def _publish(self, context):
        # A copy of the ContactResults (one C++ copy) rather than reading its point pairs here
        # (~65 us a step on the paper hand): process() reads them after the run. Its Eval returns
        # the cached value itself (the next step overwrites it), a vector port's Eval a new array.
        # Of the diagnostics only what process() reads: the whole object held each step's G, H (its lazy
        # force split) and views of the torque restore's (8, 3n) trials, ~9 KB a step kept for the run.
        self.raw.append((context.get_time(), self._state.Eval(context), copy.copy(self._results.Eval(context)),
                         _Kept(self._diagnostics.Eval(context))))

    def _object_pairs(self, results) -> list[tuple]:
        """(bodyA, bodyB, force on B [N], point [m], nhat_BA_W) of the point pairs touching the object, in W;
        then its hydroelastic contacts: the contact surface's resultant force at its centroid, nhat None (a
        surface has a normal per face: the cone ratio is taken about the controller's contact normal)."""
        obj = self._object_index
        pairs = []
        for k in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(k)
            a, b = int(info.bodyA_index()), int(info.bodyB_index())
            if obj == a or obj == b:
                pairs.append((a, b, info.contact_force(), info.contact_point(), info.point_pair().nhat_BA_W))
        for k in range(results.num_hydroelastic_contacts()):  # (they had been left out: "no contact", 4.9 N held)
            info = results.hydroelastic_contact_info(k)
            surface = info.contact_surface()
            a, b = self._body_of.get(surface.id_M().get_value()), self._body_of.get(surface.id_N().get_value())
            if obj == a or obj == b:  # F_Ac_W: the force on M's body at the centroid; -it on N's (B here)
                pairs.append((a, b, -info.F_Ac_W().translational(), surface.centroid(), None))
        return pairs

    def _nominal_order(self, diag, n: int) -> np.ndarray:
        """The step's optimal forces in the controller's nominal contact order (3n,): zero at a
        nominal contact the step did not command (lost), a contact it added is left out; NaN
        without a solution."""
        names = tuple(diag.contact_names)
        nominal = tuple(self._controller.contact_names)
        x = np.asarray(diag.x)
        if not names or names == nominal:
            return x.copy() if x.size == 3 * n else np.full(3 * n, np.nan)
        if x.size != 3 * len(names):
            return np.full(3 * n, np.nan)
        out = np.zeros(3 * n)
        index = {nm: k for k, nm in enumerate(names)}
        for i, nm in enumerate(nominal):
            if nm in index:
                out[3 * i : 3 * i + 3] = x[3 * index[nm] : 3 * index[nm] + 3]
        return out

    def process(self) -> list[dict]:
        """Rows of logged quantities in the controller's conventions (see :class:`SimulationLog`).

        Reads the rows recorded since the last call and lets them go (``raw`` is empty afterwards: each
        holds the step's state, a copy of its contact results and the diagnostics fields read here). Nothing
        is kept: Drake never frees a Python system, so rows kept here would stay for the process's life."""
        plant, ctrl = self._plant, self._controller
        ctx = plant.CreateDefaultContext()
        obj_body = ctrl.object_body
        contacts = ctrl.contacts
        p_OC = np.array([c.p_OC for c in contacts])
        R_OC = np.array([c.R_OC for c in contacts])
        contact_body = np.array([c.body_index for c in contacts])
        # The controller contacts on each hand body, found once (a body with one is matched without a search).
        on_body = {int(bi): np.flatnonzero(contact_body == bi) for bi in set(contact_body.tolist())}
        n, nu = len(contacts), plant.num_actuators()
        rows, split = [], []
        raw, self.raw = self.raw, []  # each raw row is let go once read (a 60 s run had kept 2 GB to the end)
        for k in range(len(raw)):
            t, state, results, diag = raw[k]
            raw[k] = None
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
            loose = []
            for a, b, force, point, nhat_BA_W in pairs:
                nhat = None if nhat_BA_W is None else np.asarray(nhat_BA_W)
                if b == self._object_index:  # contact_force acts on B = the object
                    hand, f, n_in = a, np.asarray(force), None if nhat is None else -nhat
                else:
                    hand, f, n_in = b, -np.asarray(force), nhat
                candidates = on_body.get(hand)
                if candidates is None:
                    unmatched_force += math.sqrt(float(f @ f))  # = np.linalg.norm(f)
                    continue
                i = candidates[0] if candidates.size == 1 else \
                    candidates[np.argmin(np.linalg.norm(p_WC[candidates] - np.asarray(point), axis=1))]
                if nhat_BA_W is None:  # a hydroelastic contact: about the controller's normal (into the object)
                    n_in = R_WC[i][:, 2]
                f_W[i] += f
                matched[i] = True
                fn = float(f @ n_in)
                f_t = f - fn * n_in
                ft = math.sqrt(float(f_t @ f_t))  # = np.linalg.norm(f_t)
                if fn > 0:
                    cone[i] = max(cone[i], ft / fn)
                elif ft > 0:  # friction with no push (Lagged's, from the last step's normal): by the contact's total
                    loose.append(i)
            for i in loose:
                n_c = R_WC[i][:, 2]  # the controller's normal, into the object
                fn = float(f_W[i] @ n_c)
                ft = float(np.linalg.norm(f_W[i] - fn * n_c))
                cone[i] = max(cone[i], ft / fn if fn > 0 else np.inf)
            x_sim = np.einsum("nji,nj->ni", R_WC, f_W).reshape(-1)  # R_WC^T f per contact
            x_opt = self._nominal_order(diag, n)
            diff = x_sim - x_opt
            part_array = np.full((4, 3 * n), np.nan)  # split below, all rows at once
            if np.all(np.isfinite(diff)):
                split.append((len(rows), diff, *ctrl.kinematics.update(ctx)))
            q_obj = X_WO.rotation().ToQuaternion()
            rows.append(dict(
                time=t, p_WO=X_WO.translation().copy(), quat_WO=np.array([q_obj.w(), q_obj.x(), q_obj.y(), q_obj.z()]),
                num_contacts=int(np.count_nonzero(matched & (x_sim.reshape(-1, 3)[:, 2] > 0))), num_pairs=len(pairs),
                x_sim=x_sim, x_opt=x_opt, cone_ratio=cone, unmatched_force=unmatched_force,
                tau=np.array(diag.tau) if diag.tau.size else np.zeros(nu), w_ext=np.array(diag.w_ext),
                status=diag.status, problem=-1 if diag.problem is None else diag.problem, success=diag.success,
                solve_time=diag.solve_time, kinematics_time=diag.kinematics_time, subspace_time=diag.subspace_time,
                step_time=diag.step_time, diff=diff, diff_parts=part_array, finite_state=finite_state,
                w_restore=np.array(diag.w_restore), position_error=diag.position_error,
                angle_error=diag.angle_error, grasp_lost=diag.grasp_lost, clipped=diag.clipped,
                lost_contacts=diag.lost_contacts, tracked_contacts=len(diag.contact_names) if diag.step else n,
                rebuilds=diag.rebuilds, tracking_time=diag.tracking_time, solve_skipped=diag.solve_skipped,
                restore_mode=diag.restore_mode, restore_scale=diag.restore_scale,
            ))
            if len(split) == _SPLIT_BLOCK:
                _split_into(rows, split, ctrl.bases)
        _split_into(rows, split, ctrl.bases)
        return rows


_SPLIT_BLOCK = 1024  # rows whose G, H are stacked for one batched split (bounds the memory it takes)
_DIAG_FIELDS = ("tau", "w_ext", "status", "problem", "success", "solve_time", "kinematics_time", "subspace_time",
                "step_time", "w_restore", "position_error", "angle_error", "grasp_lost", "clipped", "lost_contacts",
                "contact_names", "step", "rebuilds", "tracking_time", "solve_skipped", "restore_mode",
                "restore_scale", "x")


class _Kept:
    """The fields of a step's GraspDiagnostics the log reads, its arrays copied (not views of larger ones)."""

    __slots__ = _DIAG_FIELDS

    def __init__(self, diag):
        for name in _DIAG_FIELDS:
            value = getattr(diag, name)
            setattr(self, name, np.array(value) if isinstance(value, np.ndarray) else value)


def _split_into(rows, split, bases) -> None:
    """The controller's split (split_forces) of the gathered finite rows, their SVDs stacked, into
    ``rows[k]["diff_parts"]``; empties ``split``."""
    if split:
        index, D, G, H = (np.array(v) for v in zip(*split, strict=True))
        for k, parts in zip(index, bases.split_batch(D, G, H), strict=True):
            rows[k]["diff_parts"] = parts
        split.clear()


@array_equality
@dataclass
class SimulationLog:
    """What :func:`simulate` recorded, one row per control period.

    Attributes (N rows; n contacts, nu actuators):
        times (N,) [s]; p_WO (N, 3) object origin [m]; quat_WO (N, 4) (w, x, y, z).
        num_contacts (N,): controller contacts with a pushing simulated force;
            num_pairs (N,): simulated point pairs (and hydroelastic contacts) touching the object.
        x_sim, x_opt (N, 3n): simulated and optimal forces, hand on object, controller frames [N].
        cone_ratio (N, n): |f_t| / f_n of the simulated force about the pair's own normal (the largest of
            the contact's pairs; a pair with friction and no normal force counts by the total force of the
            pairs matched to that contact, about the controller's normal: inf only if that does not push).
        tau (N, nu): commanded torques [N·m]; w_ext (N, 6): the wrench the controller assumed.
        status (N,) strings; problem (N,) (-1: none); success (N,).
        solve_time, kinematics_time, subspace_time, step_time (N,) [s] per control step.
        diff (N, 3n) = x_sim - x_opt; diff_parts (N, 4, 3n): its AO, PO, AI, PI parts.
        diff_norms: dict part → (N,) norms [N].
        contact_names, mu (n,) true friction (the geometry's), mu_design (n,), tau_limit (nu,) the
        controller's upper torque limits and tau_min (nu,) or None its lower ones [N·m]
        (``summary()["torques_within_limits"]``), wall_time [s], duration [s],
        scene, disturbance, known_disturbance, problem_order, closure_margin.
        html: path of the saved Meshcat recording, or None.
        x_pred (N, 3n) or None: the compliance model's forces (``simulate(predict_forces=True)``).
        solve_skipped (N,) bool or None: the step kept the previous optimum (the controller's
            ``solve_skipping``); ``summary()["solve_skipped_fraction"]``.
        restore_mode (N,) str or None: how the step applied the restoring wrench, "torque",
            "wrench" or "" (``GraspDiagnostics.restore_mode``); ``summary()["restore_wrench_fraction"]``.
        restore_scale (N,) or None: the factor (0..1) the "torque" mode scaled the restoring force by to
            keep the cones and limits (``GraspDiagnostics.restore_scale``; 1 where it was not scaled).
        min_normal_force: the controller's squeeze [N] (``"auto"`` resolved), or None.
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
    w_restore: np.ndarray
    position_error: np.ndarray
    angle_error: np.ndarray
    grasp_lost: np.ndarray
    clipped: np.ndarray
    lost_contacts: np.ndarray
    tracked_contacts: np.ndarray
    rebuilds: np.ndarray
    tracking_time: np.ndarray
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
    x_pred: np.ndarray | None = None
    solve_skipped: np.ndarray | None = None
    restore_mode: np.ndarray | None = None
    restore_scale: np.ndarray | None = None
    min_normal_force: float | None = None
    tau_min: np.ndarray | None = None

    @classmethod
    def from_rows(cls, rows, **meta) -> SimulationLog:
        """A log from :meth:`GraspLogger.process` rows and the run's metadata (the fields not per row)."""
        def stack(key, dtype=float):
            return np.array([r[key] for r in rows], dtype=dtype)

        keys = ("time", "p_WO", "quat_WO", "num_contacts", "num_pairs", "x_sim", "x_opt", "cone_ratio",
                "unmatched_force", "tau", "w_ext", "status", "problem", "success", "solve_time",
                "kinematics_time", "subspace_time", "step_time", "diff", "diff_parts", "finite_state",
                "w_restore", "position_error", "angle_error", "grasp_lost", "clipped", "lost_contacts",
                "tracked_contacts", "rebuilds", "tracking_time")
        dtypes = {"num_contacts": int, "num_pairs": int, "status": object, "problem": int, "success": bool,
                  "finite_state": bool, "grasp_lost": bool, "clipped": bool, "tracked_contacts": int,
                  "rebuilds": int}
        if rows and any(not isinstance(r["lost_contacts"], tuple) for r in rows):
            raise ValueError("lost_contacts rows must be tuples")
        lost = np.empty(len(rows), dtype=object)
        lost[:] = [r["lost_contacts"] for r in rows]
        data = {("times" if k == "time" else k): stack(k, dtypes.get(k, float)) for k in keys if k != "lost_contacts"}
        if rows and "solve_skipped" in rows[0]:
            meta.setdefault("solve_skipped", stack("solve_skipped", bool))
        if rows and "restore_mode" in rows[0]:
            meta.setdefault("restore_mode", stack("restore_mode", object))
        if rows and "restore_scale" in rows[0]:
            meta.setdefault("restore_scale", stack("restore_scale"))
        return cls(**data, lost_contacts=lost, **meta)

    @property
    def diff_norms(self) -> dict:
        """Norms of the AO, PO, AI, PI parts of ``x_sim - x_opt`` per row [N]."""
        return {p: np.linalg.norm(self.diff_parts[:, k], axis=1) for k, p in enumerate(PARTS)}

    @property
    def drift(self) -> np.ndarray:
        """Distance of the object origin from its starting position, per row [m]."""
        return np.linalg.norm(self.p_WO - self.p_WO[0], axis=1)

    def restoring_force(self) -> dict:
        """``max_restore_force_N``: the pose regulation's largest restoring force ||w_restore[3:]|| [N];
        ``restore_over_wrench``: it over the largest force the controller was told to hold (the weight
        and a known push, at least 1e-9 N). Well above 1 (say 3), a force the controller does not model
        is fighting the grasp, e.g. an object starting pressed into the palm."""
        f = np.linalg.norm(self.w_restore[:, 3:], axis=1) if self.w_restore.size else np.zeros(1)
        told = np.linalg.norm(np.nan_to_num(self.w_ext[:, 3:]), axis=1) if self.w_ext.size else np.zeros(1)
        peak = float(np.max(f))  # (NaN if a row is: not "no restoring force")
        return {"max_restore_force_N": peak, "restore_over_wrench": peak / max(float(np.max(told)), 1e-9)}

    def summary(self, settle_time: float = 0.05) -> dict:
        """Scalar figures of the run (see the keys; times in s, forces in N, torques in N·m).

        Args:
            settle_time: rows before this time [s] are left out of ``min_contacts``,
                ``lost_contact`` and ``max_cone_ratio_settled``: the run starts at exact
                tangency, with no penetration and so no contact force at t = 0.

        ``held`` (bool) is the verdict's: not "lost", i.e. the run stayed finite, the object moved
        less than 1 mm, turned less than 0.1 rad and the last step did not report ``grasp_lost``
        or ``invalid_input``; ``verdict`` is the command
        line's: "held" (and every contact kept), "held, contacts opened" or "lost"
        (:func:`~drake_grasp.verdict.simulation_verdict`). ``grasp_lost_reported``: some step reported
        ``grasp_lost`` (e.g. for a few steps only), ``grasp_lost_time`` the first [s] (None if none).
        ``tau_limit`` is the smallest upper limit [N·m] (the limits may differ per actuator).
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
        lost = np.flatnonzero(self.grasp_lost)
        verdict = simulation_verdict(self)  # the command line's words: drift and contacts as well
        return {
            "held": bool(verdict.held and finite),
            "verdict": verdict.verdict,
            "grasp_lost_reported": bool(lost.size),
            "grasp_lost_time": float(self.times[lost[0]]) if lost.size else None,
            "status_counts": {str(k): int(v) for k, v in zip(*np.unique(self.status.astype(str), return_counts=True),
                                                             strict=True)},
            "max_position_error_m": float(np.max(self.position_error)),
            "rebuilds": int(np.max(self.rebuilds)) if self.rebuilds.size else 0,
            "solve_skipped_fraction": float(np.mean(self.solve_skipped)) if self.solve_skipped is not None
            and self.solve_skipped.size else 0.0,
            "restore_wrench_fraction": float(np.mean(self.restore_mode == "wrench")) if self.restore_mode is not None
            and self.restore_mode.size else 0.0,
            **self.restoring_force(),
            "scene": self.scene,
            "duration_s": self.duration,
            "steps": int(len(self.times)),
            "max_drift_m": float(np.max(self.drift)),
            "final_drift_m": float(self.drift[-1]),
            "max_rotation_rad": verdict.max_rotation_rad,  # (the verdict's: quaternions normalized)
            "num_controller_contacts": n,
            "min_contacts": int(np.min(self.num_contacts[settled])),
            "min_pairs": int(np.min(self.num_pairs[settled])),
            "max_cone_ratio": float(np.max(cone)) if cone.size else 0.0,
            "max_cone_ratio_settled": float(np.max(cone[settled])) if cone.size else 0.0,
            "max_cone_ratio_per_contact": dict(zip(self.contact_names, np.max(cone, axis=0).tolist(), strict=True)),
            "mu": float(np.min(self.mu)),
            "mu_design": float(np.min(self.mu_design)),
            "min_normal_force": self.min_normal_force,
            "max_abs_tau": float(np.max(np.abs(self.tau))),
            "tau_limit": float(np.min(self.tau_limit)),
            # Every command within [tau_min, tau_limit] per actuator (the limits may be asymmetric).
            "torques_within_limits": bool(np.all(self.tau <= np.asarray(self.tau_limit) + 1e-12) and (
                self.tau_min is None or np.all(self.tau >= np.asarray(self.tau_min) - 1e-12))),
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
                "stop": self.disturbance.stop, "period": self.disturbance.period,
                "ramp_time": self.disturbance.ramp_time, "known": self.known_disturbance},
            "problem_order": list(self.problem_order),
            "closure_margin": self.closure_margin,
            "html": self.html,
        }
