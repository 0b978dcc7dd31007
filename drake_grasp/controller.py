"""A whole-hand grasp controller as a Drake LeafSystem: :class:`WholeHandGraspController`.

Every ``period`` seconds the controller reads the plant state, recomputes the
grasp map ``G`` and the force-to-torque map ``H`` from body-fixed contacts
(:class:`~drake_grasp.kinematics.ContactKinematics`, no scene-graph query), the
subspace bases it needs (dimensions fixed at construction) and solves the paper's
Problem 6 (or 5) with programs built once in the constructor; only coefficients
change per step. The command is

    u = H x* + u_g,    u_g = -B^T tau_g(q)

with ``x*`` the optimal contact forces (hand on object, contact frames
``(t1, t2, n)``, ``n`` into the object), ``tau_g`` the plant's gravity
generalized forces and ``B`` its actuation matrix: ``u_g`` holds the fingers
up against their own weight. The torque limits apply to the sum.

State: everything the loop remembers lives in the system's Context: the held
actuation and a small memory vector (steps run, failures in a row, fallback
steps left, guard-row holds of each program) as discrete state, and the last
step's :class:`~drake_grasp.diagnostics.GraspDiagnostics` as abstract state. One
periodic unrestricted update (and the same update at initialization) writes them.
The Python objects the update uses (the programs, a plant context) are scratch:
each step sets every coefficient and plant value it reads, so two Contexts of one
controller never see each other's memory.

A failed or infeasible step (or a non-finite input) keeps the last good
command, clipped to the effort limits, and says so in the diagnostics; the
output is never NaN and never beyond the limits.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_grasp._bases import FixedDimensionBases
from drake_grasp.contacts import Contact, find_contacts, grasp_from_plant
from drake_grasp.couplings import actuation_map
from drake_grasp.diagnostics import STATUS_GRASP_LOST, STATUS_INVALID, GraspDiagnostics, status_of
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.force_step import DEFAULT_SOLVER_OPTIONS, ForceStep, ResidualTolerance, StepSettings, make_plan
from drake_grasp.grasp import GraspModel
from drake_grasp.regulation import REGULATOR_STATE_SIZE, ObjectImpedance, impedance_gains
from drake_grasp.scene import resolve_body
from drake_grasp.tracking import ContactSet, ContactTracker

__all__ = ["DEFAULT_SOLVER_OPTIONS", "GraspDiagnostics", "WholeHandGraspController"]

_SUCCEEDED = EventStatus.Succeeded()
# The loop memory (a discrete state vector): its entries.
_STEP, _FAILURES, _SKIPS, _REBUILDS, _HOLD0 = 0, 1, 2, 3, 4  # _HOLD0 + k: guard-row holds of program k
_ABSURD = 1e6  # |q| or |v| beyond this is not a state (Drake aborts the process on ~1e154 m)


def _baked_discovery_context(plant: MultibodyPlant, scene_graph, q):
    """A plant context at positions q whose geometry-query port holds a baked QueryObject."""
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    sg_context = scene_graph.CreateDefaultContext()
    poses = plant.get_geometry_pose_output_port().Eval(plant_context)
    scene_graph.get_source_pose_port(plant.get_source_id()).FixValue(sg_context, poses)
    query = scene_graph.get_query_output_port().Eval(sg_context)
    plant.get_geometry_query_input_port().FixValue(plant_context, query)  # a copy is "baked"
    return plant_context


def _check_number(name: str, value, *, allow_zero: bool, unit: str = "") -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a number{unit}; got {value!r}") from exc
    if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
        raise GraspInputError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}{unit}; got {value!r}")
    return value


def _torque_limits(torque_limits, grasp: GraspModel, nu: int):
    if torque_limits is None:
        return np.array(grasp.tau_min), np.array(grasp.tau_max)
    try:
        lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (nu,)).copy() for v in torque_limits)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(
            f"torque_limits must be (tau_min, tau_max), each a scalar or shape ({nu},) [N·m] "
            f"(one per actuator); got {torque_limits!r}"
        ) from exc
    if np.isnan(lo).any() or np.isnan(hi).any() or not np.all(lo < hi):
        raise GraspInputError(f"torque_limits need tau_min < tau_max; got {lo}, {hi}")
    return lo, hi


def _grasp_positions(plant: MultibodyPlant, q) -> np.ndarray:
    if q is None:
        return plant.GetDefaultPositions()
    try:
        q = np.asarray(q, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GraspInputError(f"grasp_positions must be numeric ({plant.num_positions()},); got {q!r}") from None
    if q.shape != (plant.num_positions(),) or not np.all(np.isfinite(q)):
        raise GraspInputError(f"grasp_positions must be finite with shape ({plant.num_positions()},); "
                              f"got shape {q.shape}")
    return q


def _nominal_grasp(plant: MultibodyPlant, plant_context, object_body, contacts, scene_graph, mu) -> GraspModel:
    """The grasp at the plant's default positions from the given or discovered contacts."""
    if isinstance(contacts, GraspModel):
        if contacts.contacts is None or not all(isinstance(c, Contact) for c in contacts.contacts):
            raise ModelError("contacts= GraspModel must come from grasp_from_plant (with .contacts)")
        contacts = contacts.contacts
    if contacts is None:
        if scene_graph is None:
            raise ModelError(
                "WholeHandGraspController needs contacts= (a GraspModel from grasp_from_plant or a list of "
                "Contact) or scene_graph= to discover them at the plant's default positions"
            )
        q = plant.GetPositions(plant_context)
        contacts = find_contacts(plant, _baked_discovery_context(plant, scene_graph, q), object_body)
        if not contacts:
            raise ModelError(f"no hand contact found on '{object_body.name()}' at the grasp positions")
    # Re-evaluate G and H at the grasp positions from the body-fixed contacts.
    return grasp_from_plant(plant, plant_context, object_body, mu=mu, contacts=list(contacts))


class WholeHandGraspController(LeafSystem):
    """Grasp-force controller: solves Problem 6 (or 5) each period and outputs joint torques.

    Ports:
        input ``plant_state`` (nq + nv): the plant's state ``[q; v]``.
        input ``external_wrench`` (6): ``[torque; force]`` on the object about its origin, in W
            [N·m; N], weight included. Unconnected: the object's weight from the plant.
        input ``geometry_query`` (abstract, optional): the SceneGraph's QueryObject, for contact
            tracking. Unconnected: no tracking (the nominal contacts are assumed present).
        input ``object_pose`` (7, optional): the desired object pose ``[p_WO; quat_WO (w, x, y, z)]``
            (a commanded pose, or one from vision). Unconnected: the pose of the first update.
        output ``actuation`` (nu): joint torques [N·m] for the plant's actuation input.
        output ``diagnostics`` (abstract): a :class:`~drake_grasp.diagnostics.GraspDiagnostics`.

    Args:
        plant: the finalized MultibodyPlant being controlled.
        object_body: the object's body (or its name).
        problem: "auto" (Problem 6 if the nominal grasp is active force closure with the design
            mu, with a built-once Problem 5 program as per-step fallback; else Problem 5), or
            4, 5, 6 (that problem only).
        period: control period [s].
        mu_safety: friction safety factor; the programs use ``mu / mu_safety`` (>= 1 narrows the
            cones; Problem 6 stays feasible only while the design mu exceeds the grasp's
            threshold, see :func:`~drake_grasp.analysis.mu_threshold`).
        min_normal_force: squeeze margin, lower bound on every normal force [N].
        solver: "clarabel", "scs" or "csdp".
        solver_options: options for SetOption; default :data:`DEFAULT_SOLVER_OPTIONS` for the solver.
        contacts: the contacts to control: a GraspModel from
            :func:`~drake_grasp.contacts.grasp_from_plant`, or a sequence of
            :class:`~drake_grasp.contacts.Contact`. None: discovered at the plant's default
            positions, which needs ``scene_graph``.
        scene_graph: the plant's SceneGraph, used only for discovery when ``contacts`` is None.
        mu: friction coefficient of the contacts (default: from the contacts' proximity properties).
        weights: (W1, W2) of Problem 5.
        gravity_compensation: add ``u_g = -B^T tau_g``.
        torque_limits: (tau_min, tau_max) [N·m]; default ± the actuators' effort limits.
        fallback_hold_steps: after the primary problem (6 under "auto") fails and the
            fallback (5) solves, solve only the fallback for this many steps before trying
            the primary again. Problem 5's optimum equals Problem 6's whenever 6 is feasible
            (its passive-internal penalty is exact), so this saves solves on an infeasible
            stretch (e.g. under a large push) and changes no torque; 0: try the primary
            every step.
        fast: the real-time path: ``fast=True`` programs (the solver's fast preset under
            ``solver_options``) and Problem 6 as a
            :class:`~drake_grasp.programs.ReducedForceProgram` (x = x0 + V_AI z) with V_AI and
            x0 from the constant projector onto Ker G in the object frame (two matrix products
            a step, no factorization) when rank G = 6 and dim U_AI = nu at the nominal grasp.
            Same optimum as the default within an interior-point tolerance (the benchmark
            asserts it), not to 1e-6. False: the x-form programs with ``solver_options`` as
            given and SVD bases, equal to :func:`~drake_grasp.analysis.optimize_forces` to
            solver precision.

        couplings: joint couplings ``q0 = ratio q1 + offset`` the plant enforces (e.g. a
            :class:`~drake_grasp.hands.HandScene`'s ``couplings``: MuJoCo tendons as coupler
            constraints): H and the gravity compensation then use the actuated generalized
            force of each coupled pair, ``tau1 + ratio tau0``
            (:func:`~drake_grasp.couplings.actuation_map`).
        grasp_positions: (nq,) plant positions of the grasp the contacts and the nominal grasp
            are taken at (e.g. ``close_hand(...).q``); default the plant's default positions,
            which :attr:`grasp_positions` then records.

        regulation_bandwidth: ω [rad/s] of the object impedance (:mod:`drake_grasp.regulation`:
            gains critically damped on the object's mass and inertia); None or 0: no regulation.
        regulation_limits: (max_torque [N·m], max_force [N]) of the restoring wrench; default
            force 20 m g, torque that force times the largest contact lever arm.
        lost_tolerance: (position [m], angle [rad]) from the desired pose beyond which the grasp
            is reported lost.
        tracking_period: contact tracking every this many seconds (rounded to whole control
            periods) while ``geometry_query`` is connected [s].
        tracking_distances: (add, drop) signed distances of :class:`~drake_grasp.tracking.ContactTracker` [m].
        residual_tolerance: ``rel`` of :class:`~drake_grasp.force_step.ResidualTolerance`.
        regulation_integral: the integral term (triple pole, the default); False: PD (double pole).
        regulation_mode: "torque" or "wrench" (:class:`~drake_grasp.force_step.StepSettings`).
        regulation_settle_time: the desired pose follows the object for this long after the first
            update (the contacts take the weight), then holds [s].

    Attributes (beyond the arguments): ``nominal_grasp``, ``contacts``, ``idle_actuators``
    (actuators with no contact on any link they move: zero rows of H), ``closure`` (the
    "auto" test), ``programs``, ``problem_order``.

    Raises:
        ModelError: no contacts (and no scene graph to find them), an unknown object body or a
            coupling naming a joint the plant does not have.
        GraspInputError: a bad period, mu_safety, min_normal_force, problem, torque_limits,
            grasp_positions, regulation or tracking setting, or solver options the solver rejects.
    """

    def __init__(self, plant: MultibodyPlant, object_body, *, problem="auto", period: float = 1e-3,
                 mu_safety: float = 1.5, min_normal_force: float = 0.5, solver: str = "clarabel",
                 solver_options: dict | None = None, contacts=None, scene_graph=None, mu=None,
                 weights=(1.0, 10.0), gravity_compensation: bool = True, torque_limits=None,
                 fast: bool = True, fallback_hold_steps: int = 20, couplings=(), grasp_positions=None,
                 regulation_bandwidth: float | None = 250.0, regulation_limits=None,
                 lost_tolerance=(5e-3, 0.25), tracking_period: float = 0.01, tracking_distances=(1e-7, 2e-6),
                 residual_tolerance: float = 1e-4, regulation_integral: bool = True,
                 regulation_mode: str = "torque", regulation_settle_time: float = 0.05):
        super().__init__()
        if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
            raise ModelError("plant must be a finalized MultibodyPlant")
        if problem not in ("auto", 4, 5, 6):
            raise GraspInputError(f"problem must be 'auto', 4, 5 or 6; got {problem!r}")
        self.period = _check_number("period", period, allow_zero=False, unit=" [s]")
        self.mu_safety = _check_number("mu_safety", mu_safety, allow_zero=False)
        self.min_normal_force = _check_number("min_normal_force", min_normal_force, allow_zero=True, unit=" [N]")
        if isinstance(fallback_hold_steps, bool) or not isinstance(fallback_hold_steps, (int, float, np.integer)) \
                or int(fallback_hold_steps) != fallback_hold_steps or fallback_hold_steps < 0:
            raise GraspInputError(f"fallback_hold_steps must be an integer >= 0; got {fallback_hold_steps!r}")
        self.fallback_hold_steps = int(fallback_hold_steps)
        self.lost_tolerance = _pair("lost_tolerance", lost_tolerance, " [m, rad]")
        self.tracking_period = _check_number("tracking_period", tracking_period, allow_zero=False, unit=" [s]")
        self._track_every = max(1, int(round(self.tracking_period / self.period)))
        if regulation_mode not in ("torque", "wrench"):
            raise GraspInputError(f"regulation_mode must be 'torque' or 'wrench'; got {regulation_mode!r}")
        residuals = ResidualTolerance(_check_number("residual_tolerance", residual_tolerance, allow_zero=False))
        self._plant = plant
        self._context = plant.CreateDefaultContext()  # scratch: every step sets its state first
        self._track_context = plant.CreateDefaultContext()  # scratch of the tracking steps
        self.object_body = resolve_body(plant, object_body)
        self.tracker = ContactTracker(plant, self.object_body, *_pair("tracking_distances", tracking_distances,
                                                                        " [m]", allow_zero=True))
        self.grasp_positions = _grasp_positions(plant, grasp_positions)
        plant.SetPositions(self._context, self.grasp_positions)
        self.couplings = tuple(couplings or ())
        self.actuation = actuation_map(plant, self.couplings).E if self.couplings else \
            plant.MakeActuationMatrix().T  # (nu, nv): tau_act = E tau_v
        self.gravity_compensation = bool(gravity_compensation)
        self.fast = bool(fast)

        # Contacts, the nominal grasp and its plan (kinematics, bases, programs).
        grasp = _nominal_grasp(plant, self._context, self.object_body, contacts, scene_graph, mu)
        nu = plant.num_actuators()
        self.tau_min, self.tau_max = _torque_limits(torque_limits, grasp, nu)
        self._plan_args = dict(actuation=self.actuation, problem=problem, solver=solver,
                               solver_options=solver_options, weights=weights, mu_safety=self.mu_safety,
                               min_normal_force=self.min_normal_force, fast=self.fast,
                               torque_limited=bool(np.isfinite(self.tau_min).any() or np.isfinite(self.tau_max).any()))
        plan = make_plan(plant, self._context, self.object_body, grasp.contacts, grasp=grasp, **self._plan_args)
        self._plan_args["mu"] = mu
        self.kinematics, grasp = plan.kinematics, plan.grasp
        names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
        self.idle_actuators = tuple(nm for nm, row in zip(names, grasp.H, strict=True) if not np.abs(row).max() > 0)
        self.contacts, self.contact_names = self.kinematics.contacts, grasp.contact_names
        self.nominal_grasp, self.num_contacts = grasp, grasp.num_contacts
        self.nominal_subspaces, self._bases = plan.subspaces, plan.bases
        self.solver_options, self.closure = plan.solver_options, plan.closure
        self.programs, self.problem_order = plan.programs, plan.problem_order
        self.problem, self.mu = self.problem_order[0], np.array(grasp.mu)
        self._settings = StepSettings(plant, self._context, self.object_body, self.tau_min, self.tau_max,
                                      self.actuation, self.gravity_compensation, self.fallback_hold_steps, residuals,
                                      regulation_mode)
        self._steps = {frozenset(self.contact_names): ForceStep(self._settings, plan)}  # one per contact set
        self._nominal_set = ContactSet(self.contacts)
        self.regulator = _make_regulator(plant, self.object_body, self._context, regulation_bandwidth,
                                         regulation_limits, self.period, grasp, bool(regulation_integral),
                                         _check_number("regulation_settle_time", regulation_settle_time,
                                                       allow_zero=True, unit=" [s]"))
        _check_solver_runs(self, plan)

        # Ports and state (all loop memory in the Context).
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort(name="plant_state", size=nx)
        self._wrench_port = self.DeclareVectorInputPort(name="external_wrench", size=6)
        self._query_port = self.DeclareAbstractInputPort("geometry_query", AbstractValue.Make(QueryObject()))
        self._pose_port = self.DeclareVectorInputPort(name="object_pose", size=7)
        self._u_index = self.DeclareDiscreteState(np.zeros(nu))
        self._memory_index = self.DeclareDiscreteState(np.zeros(_HOLD0 + 2))
        self._regulator_index = self.DeclareDiscreteState(np.zeros(REGULATOR_STATE_SIZE))
        self._diag_index = self.DeclareAbstractState(AbstractValue.Make(GraspDiagnostics()))
        self._set_index = self.DeclareAbstractState(AbstractValue.Make(self._nominal_set))
        self._actuation_port = self.DeclareStateOutputPort("actuation", self._u_index)
        self._diagnostics_port = self.DeclareStateOutputPort("diagnostics", self._diag_index)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec=self.period, offset_sec=0.0, update=self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(update=self._update)

    # Port accessors (Drake style).
    def get_plant_state_input_port(self):
        return self._state_port

    def get_external_wrench_input_port(self):
        return self._wrench_port

    def get_actuation_output_port(self):
        return self._actuation_port

    def get_diagnostics_output_port(self):
        return self._diagnostics_port

    def get_geometry_query_input_port(self):
        return self._query_port

    def get_object_pose_input_port(self):
        return self._pose_port

    @property
    def build_count(self) -> int:
        """Total (re)builds of the controller's MathematicalPrograms (one per program if none since)."""
        return sum(fp.build_count for step in self._steps.values() for fp in step.programs.values())

    def calc_update(self, context, state) -> None:
        """Runs one control update now: reads ``context`` (a context of this system) and writes
        the next actuation, memory and diagnostics into ``state`` (e.g. ``context`` 's own
        ``get_mutable_state()``, or a State of a clone). The periodic event runs the same."""
        self._update(context, state)

    def step(self, context) -> GraspDiagnostics:
        """Runs one control update on ``context`` in place; returns its diagnostics."""
        state = context.get_mutable_state()
        self._update(context, state)
        return state.get_abstract_state(int(self._diag_index)).get_value()

    def split_forces(self, x, plant_context=None) -> dict:
        """The AO, PO, AI, PI parts (dict of (3n,)) of a contact force ``x`` (3n,) at the
        configuration of ``plant_context`` (a context of ``plant``; default: the nominal one),
        with the bases the controller uses per step (dimensions fixed at construction)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (3 * self.num_contacts,):
            raise GraspInputError(f"x must have shape ({3 * self.num_contacts},); got {x.shape}")
        if plant_context is None:
            G, H = self.nominal_grasp.G, self.nominal_grasp.H
        else:
            try:
                self._plant.ValidateContext(plant_context)
            except (RuntimeError, TypeError) as exc:
                raise ModelError("plant_context must be a context of the controller's plant") from exc
            G, H = self.kinematics.update(plant_context)
        return FixedDimensionBases.split(x, *self._bases(G, H))

    # ----------------------------------------------------------------------------------------
    def _update(self, context, state):
        t_start = time.perf_counter()
        memory = context.get_discrete_state(self._memory_index).value()
        step, failures, skips = int(memory[_STEP]) + 1, int(memory[_FAILURES]), int(memory[_SKIPS])
        rebuilds, holds = int(memory[_REBUILDS]), [int(h) for h in memory[_HOLD0:]]
        w = self._wrench_port.Eval(context) if self._wrench_port.HasValue(context) else None
        u_prev = context.get_discrete_state(self._u_index).value()
        x_state = self._state_port.Eval(context)
        reg_memory = context.get_discrete_state(self._regulator_index).value()
        contact_set = context.get_abstract_state(int(self._set_index)).get_value()
        tracked = self._query_port.HasValue(context)
        tracking_time = 0.0
        problem_state = _invalid_state(x_state, self.regulator)
        if problem_state is None and self._pose_port.HasValue(context):
            desired = self._pose_port.Eval(context)
            if not (math.isfinite(desired.sum()) and 0.5 < np.linalg.norm(desired[3:]) < 2.0):
                problem_state = "object_pose must be finite with a unit quaternion"
        else:
            desired = None
        if problem_state is not None:
            step_fn = self._steps[frozenset(contact_set.names)]
            u, diag = step_fn.hold(u_prev), step_fn.failed(STATUS_INVALID, problem_state)
        else:
            if tracked and (step - 1) % self._track_every == 0:
                t_track = time.perf_counter()
                new_set = self._track(context, x_state, contact_set)
                if new_set is not None:
                    contact_set, rebuilds = new_set, rebuilds + 1
                    self._step_for(contact_set)  # builds the new set's programs now (counted in the step)
                tracking_time = time.perf_counter() - t_track
            u, diag, skips, holds, reg_memory = self._control(x_state, w, desired, reg_memory, contact_set, skips,
                                                              holds, u_prev, tracked)
        failures = 0 if diag["success"] else failures + 1
        state.get_mutable_discrete_state(self._u_index).SetFromVector(u)
        state.get_mutable_discrete_state(self._memory_index).SetFromVector(
            np.array([step, failures, skips, rebuilds, *holds], dtype=float))
        state.get_mutable_discrete_state(self._regulator_index).SetFromVector(reg_memory)
        state.get_mutable_abstract_state(int(self._set_index)).set_value(contact_set)
        diag.update(time=context.get_time(), tau=u, step=step, step_time=time.perf_counter() - t_start,
                    consecutive_failures=failures, primary_skips_left=skips, rebuilds=rebuilds,
                    tracking_time=tracking_time)
        state.get_mutable_abstract_state(self._diag_index).set_value(GraspDiagnostics(**diag))
        return _SUCCEEDED

    def _control(self, x_state, w, desired, reg_memory, contact_set, skips, holds, u_prev, tracked):
        """Regulation, the lost checks and the force step of the current contact set."""
        if self.regulator is not None:
            w_restore, reg_memory, e_p, e_a = self.regulator(x_state, reg_memory, desired)
        else:
            w_restore, e_p, e_a = None, 0.0, 0.0
        lost = tuple(nm for nm in self.contact_names if nm not in set(contact_set.names))
        step_fn = self._step_for(contact_set)
        reason = ""
        if e_p > self.lost_tolerance[0] or e_a > self.lost_tolerance[1]:
            reason = f"object {e_p * 1e3:.2f} mm / {e_a:.3f} rad from its desired pose"
        elif step_fn.plan is None:
            reason = "no contact left" if not len(contact_set) else f"contact set unusable ({step_fn.message})"
        elif self.closure_nominal and not step_fn.plan.force_closed:
            reason = f"contacts {list(contact_set.names)} are not in force closure"
        # Untracked, an object far beyond the tolerance has no contact the controller could know of.
        far = not tracked and e_p > 4 * self.lost_tolerance[0]
        if step_fn.plan is None or far:
            # Nothing to push on (no contact, or the object far away): no contact force at all.
            u, diag = step_fn.release(x_state, w, reason, STATUS_GRASP_LOST)
        else:
            u, diag, skips, holds = step_fn(x_state, w, w_restore, skips, holds, u_prev)
        status = status_of(diag["status"], clipped=diag.get("clipped", False), lost_contacts=lost,
                           grasp_lost=bool(reason))
        diag.update(status=status, lost_contacts=lost, grasp_lost=bool(reason), grasp_lost_reason=reason,
                    contact_names=contact_set.names, position_error=e_p, angle_error=e_a)
        diag.setdefault("w_restore", np.zeros(6))
        return u, diag, skips, holds, reg_memory

    def _track(self, context, x_state, contact_set):
        """The next contact set from the geometry (None: unchanged)."""
        ctx = self._track_context
        self._plant.SetPositionsAndVelocities(ctx, x_state)
        self._plant.get_geometry_query_input_port().FixValue(ctx, self._query_port.Eval(context))
        try:
            found = self.tracker.find(ctx)
        except (RuntimeError, ValueError, ModelError):
            return None
        return self.tracker.next_set(contact_set, found)

    def _step_for(self, contact_set) -> ForceStep:
        """The ForceStep of a contact set, its plan built on first use (a rebuild)."""
        key = frozenset(contact_set.names)
        step_fn = self._steps.get(key)
        if step_fn is None:
            plan, message = None, "no contacts"
            if len(contact_set):
                try:
                    plan = make_plan(self._plant, self._track_context, self.object_body, contact_set.contacts,
                                     **self._plan_args)
                except (RuntimeError, ValueError, ModelError, GraspInputError, np.linalg.LinAlgError) as exc:
                    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            step_fn = ForceStep(self._settings, plan, message)
            self._steps[key] = step_fn
        return step_fn

    @property
    def closure_nominal(self) -> bool:
        """The nominal contacts are in force closure (Proposition 1, true mu)."""
        return self._steps[frozenset(self.contact_names)].plan.force_closed


def _invalid_state(x_state, regulator) -> str | None:
    """Why ``x_state`` is not a state the update can use, or None."""
    total = x_state.sum()
    if not math.isfinite(total):
        return "plant_state has non-finite entries"
    if np.abs(x_state).max() > _ABSURD:
        return f"plant_state has entries beyond {_ABSURD:g} (not a physical state)"
    if regulator is not None:
        nq = float(np.linalg.norm(regulator.pose(x_state)[1]))
        if not 0.5 < nq < 2.0:
            return f"plant_state: the object's quaternion has norm {nq:.3g} (not a rotation)"
    return None


def _pair(name: str, value, unit: str, allow_zero: bool = False) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise GraspInputError(f"{name} must be a pair of numbers{unit}; got {value!r}") from None
    for v in (a, b):
        if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
            raise GraspInputError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}{unit}; got {value!r}")
    return a, b


def _make_regulator(plant, body, context, bandwidth, limits, period, grasp, integral,
                    settle_time) -> ObjectImpedance | None:
    """The object impedance, or None (no bandwidth, or an object that is not a quaternion floating body)."""
    if bandwidth is None or (not isinstance(bandwidth, str) and bandwidth == 0):
        return None
    if not (body.is_floating_base_body() and body.has_quaternion_dofs()):
        return None
    mass = body.get_mass(context)
    inertia = body.CalcSpatialInertiaInBodyFrame(context).CalcRotationalInertia().CopyToFullMatrix3()
    g = float(np.linalg.norm(plant.gravity_field().gravity_vector())) or 9.81
    lever = max(float(np.max(np.linalg.norm([c.p_OC for c in grasp.contacts], axis=1))), 1e-3)
    if limits is None:
        limits = (20.0 * mass * g * lever, 20.0 * mass * g)
    max_torque, max_force = _pair("regulation_limits", limits, " [N·m, N]")
    gains = impedance_gains(mass, float(np.trace(inertia)) / 3.0, bandwidth, max_force=max_force,
                            max_torque=max_torque, integral=integral)
    return ObjectImpedance(gains, period, body.floating_positions_start(),
                          plant.num_positions() + body.floating_velocities_start_in_v(),
                          settle_steps=int(round(settle_time / period)))


def _check_solver_runs(ctrl: WholeHandGraspController, plan) -> None:
    """One solve at the nominal grasp: options the solver rejects are a constructor error."""
    for fp in plan.programs.values():
        message = fp.check_options()
        if message is not None:
            raise GraspInputError(f"solver_options rejected: {message}")
