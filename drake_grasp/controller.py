"""A whole-hand grasp controller as a Drake LeafSystem: :class:`WholeHandGraspController`.

Every ``period`` seconds the controller reads the plant state, recomputes the grasp map ``G`` and
the force-to-torque map ``H`` from body-fixed contacts (:class:`~drake_grasp.kinematics.ContactKinematics`),
the subspace bases it needs and solves the paper's Problem 6 (or 5) for the external wrench with
programs built once per contact set (:mod:`drake_grasp.force_step`); only coefficients change. The command is

    u = H (x* + x_r) + u_g,    u_g = -B^T tau_g(q)

with ``x*`` the optimal contact forces (hand on object, contact frames ``(t1, t2, n)``, ``n`` into
the object), ``x_r`` the force the finger torques add to bring the object back to its desired pose
(:mod:`drake_grasp.regulation`: an impedance with integral action, critically damped on the object's
mass and inertia), ``tau_g`` the plant's gravity generalized forces and ``B`` its actuation matrix.
The torque limits apply to the sum.

Contact tracking: with the ``geometry_query`` input connected, every ``tracking_period`` the contacts are
re-derived from the geometry, hand-object pairs only (:mod:`drake_grasp.tracking`): a contact that separates
is dropped (no force is commanded there), one that appears is added, a new set's programs are built once
(``rebuilds``). Diagnostics (:mod:`drake_grasp.diagnostics`): "ok" only when the optimum was applied unclipped,
every contact of the grasp exists and the object is within the tolerance of its desired pose; "contact_lost",
"grasp_lost", "clipped", "held_last", "solver_error" and "invalid_input" otherwise. A solver's answer counts
only if its residuals pass (:class:`~drake_grasp.force_step.ResidualTolerance`).

State: everything the loop remembers lives in the system's Context: the held actuation (the
``actuation`` port's discrete group) and one memory vector (steps, failures in a row, fallback steps
left, rebuilds, guard-row holds, the regulator's desired pose and integrators) as discrete state; the
last :class:`~drake_grasp.diagnostics.GraspDiagnostics` and a :class:`~drake_grasp.controller_setup.LoopMemory`
(contact sets, skipper memory, tracking failure) as abstract state, written by one periodic unrestricted
update, the same as a forced one (``CalcForcedUnrestrictedUpdate``) and at initialization (a Context
that has run keeps its state: reset it with ``SetDefaultContext`` and ``SetTime(0)``, not by setting the time back). The
Python objects the update uses are scratch or memos; the one shared memo is a tracked set's plan
(:mod:`drake_grasp.contact_plans`).

A failed or infeasible step (or an absurd input) keeps the last good command (before any, the
gravity compensation alone when the state allows it), clipped to the effort limits, and says so in
the diagnostics; the output is never NaN nor beyond the limits.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import QueryObject
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import EventStatus, LeafSystem

import drake_grasp.controller_setup as setup
from drake_grasp._bases import FixedDimensionBases
from drake_grasp.contact_plans import ContactPlans, make_plan
from drake_grasp.couplings import actuation_map
from drake_grasp.diagnostics import STATUS_GRASP_LOST, STATUS_INVALID, GraspDiagnostics, status_of
from drake_grasp.errors import GraspInputError, ModelError, check_flag
from drake_grasp.force_step import DEFAULT_SOLVER_OPTIONS, ForceStep, ResidualTolerance, StepSettings
from drake_grasp.regulation import REGULATOR_STATE_SIZE
from drake_grasp.tracking import ContactSet, ContactTracker

__all__ = ["AUTO_SQUEEZE_FRACTION", "DEFAULT_SOLVER_OPTIONS", "GraspDiagnostics", "WholeHandGraspController"]

AUTO_SQUEEZE_FRACTION = setup.AUTO_SQUEEZE_FRACTION

_SUCCEEDED = EventStatus.Succeeded()
_ZEROS6 = np.zeros(6)
_ZEROS6.setflags(write=False)  # a diagnostics default, shared (read-only)
# The loop memory (a discrete state vector): its entries, then the regulator's memory from _REG0.
_STEP, _FAILURES, _SKIPS, _REBUILDS, _HOLD0 = 0, 1, 2, 3, 4  # _HOLD0 + k: guard-row holds of program k
_REG0 = _HOLD0 + 2  # (primary, fallback): at most two programs (_update unpacks the entries in this order)


class WholeHandGraspController(LeafSystem):
    """Grasp-force controller: solves Problem 6 (or 5) each period and outputs joint torques.

    Ports:
        input ``plant_state`` (nq + nv): the plant's state ``[q; v]``.
        input ``external_wrench`` (6): ``[torque; force]`` on the object about its origin, in W
            [N·m; N], weight included. Unconnected: the object's weight from the plant.
        input ``geometry_query`` (abstract, optional): the SceneGraph's QueryObject, for contact
            tracking. Unconnected: no tracking (the nominal contacts are assumed present).
        input ``object_pose`` (7, optional): the desired object pose ``[p_WO; quat_WO (w, x, y, z)]``
            (a commanded pose, or one from vision; held against creep and pushes, not reached from
            a new place in the hand). Unconnected: the pose at the grasp's start.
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
        min_normal_force: squeeze margin, lower bound on every normal force [N]; or "auto":
            :data:`AUTO_SQUEEZE_FRACTION` of the largest squeeze the primary problem admits at
            the nominal grasp under the weight, the torque limits and the gravity compensation
            (:func:`~drake_grasp.analysis.squeeze_limit`; kept in ``squeeze_limit``). A larger
            squeeze keeps the contacts pressed against pushes the controller does not know
            of, at the price of larger torques and less torque left for known pushes
            (``benchmarks/holding.py``; the README's holding table).
        solver: "clarabel", "scs" or "csdp" (an SDP solver: 25-390 ms a step on the built-in and Shadow
            hands in a user's runs, the closed loop far below real time; for comparisons, not loops).
        solver_options: options for SetOption; default :data:`DEFAULT_SOLVER_OPTIONS` for the solver.
        contacts: the contacts to control: a GraspModel from
            :func:`~drake_grasp.contacts.grasp_from_plant`, or a sequence of
            :class:`~drake_grasp.contacts.Contact`. None: discovered at the plant's default
            positions (pairs within the tracker's drop distance), which needs ``scene_graph``.
        scene_graph: the plant's SceneGraph, for that discovery (and ``robust``'s contact parameters).
        mu: friction coefficient of the contacts (default: from the contacts' proximity properties).
        weights: (W1, W2) of Problem 5.
        gravity_compensation: add ``u_g = -B^T tau_g``.
        torque_limits: (tau_min, tau_max) [N·m]; default ± the actuators' effort limits.
        fallback_hold_steps: after the primary problem (6 under "auto") fails and the fallback
            (5) solves, solve only the fallback this many steps before trying the primary again
            (Problem 5's optimum equals Problem 6's when 6 is feasible: no torque changes); 0: never.
        fast: the real-time path: the solver's fast preset (under ``solver_options``) and Problem 6
            as a :class:`~drake_grasp.programs.ReducedForceProgram` (x = x0 + V_AI z; V_AI, x0 from
            the constant projector onto Ker G in the object frame when rank G = 6 and dim U_AI = nu),
            the same optimum within an interior-point tolerance. False: the x-form programs and SVD
            bases, equal to :func:`~drake_grasp.analysis.optimize_forces` to solver precision.

        couplings: joint couplings ``q0 = ratio q1 + offset`` the plant enforces (e.g. a
            :class:`~drake_grasp.hands.HandScene`'s ``couplings``: MuJoCo tendons as coupler
            constraints): H and the gravity compensation then use the actuated generalized
            force of each coupled pair, ``tau1 + ratio tau0``
            (:func:`~drake_grasp.couplings.actuation_map`).
        grasp_positions: (nq,) plant positions of the grasp the contacts and the nominal grasp
            are taken at (e.g. ``close_hand(...).q``); default the plant's default positions,
            which :attr:`grasp_positions` then records.

        regulation_bandwidth: ω [rad/s] of the object impedance (:mod:`drake_grasp.regulation`:
            gains critically damped on the object's mass and inertia); "auto": ``0.5 / period``,
            at most 250 (250 at 1 and 2 ms; period: the plant's step if longer, warned); a given ω with
            ``ω · period > 1`` warns (the sampled loop loses its damping: at 10 ms, 150 and 250 rad/s
            threw the object out). None or 0: no regulation (lost checks from ``object_pose`` or the grasp).
        regulation_limits: (max_torque [N·m], max_force [N]) of the restoring wrench; default
            force 20 m g, torque that force times the largest contact lever arm.
        lost_tolerance: (position [m], angle [rad]) from the desired pose beyond which the grasp
            is reported lost; untracked, also the position from the object's place in the grasp
            (``grasp_positions``; the desired pose follows an object that starts elsewhere), and
            beyond 4x that no force is commanded (no contact can be there).
        tracking_period: contact tracking every this many seconds (rounded to whole control
            periods) while ``geometry_query`` is connected [s].
        tracking_distances: (add, drop) signed distances of :class:`~drake_grasp.tracking.ContactTracker` [m].
        residual_tolerance: ``rel`` of :class:`~drake_grasp.force_step.ResidualTolerance`.
        regulation_integral: the integral term (triple pole, the default); False: PD (double pole).
        regulation_mode: "switch" (the default): "wrench" for ``regulation_switch_hold`` [s] after
            the object moved faster than ``regulation_switch_speed`` [m/s] or lost a contact (not
            after a known wrench jump), else "torque"; or always "torque" or always "wrench"
            (:class:`~drake_grasp.force_step.StepSettings`; :mod:`drake_grasp.regulation` says
            why); ``diagnostics.restore_mode`` says which ran.
        regulation_switch_speed, regulation_switch_hold: defaults 0.01 m/s and 0.5 s.
        regulation_mu_safety: the "torque" restoring force keeps the commanded forces inside the
            cones ``mu / regulation_mu_safety`` (1: the true cones; ``mu_safety / 1.05``: the design
            cones + 5 %, ``docs/compliance.md``). None: 1, or ``mu_safety / 1.05`` with ``robust``.
        regulation_settle_time: the desired pose follows the object for this long after the first
            update (the contacts take the weight), then holds [s].
        solve_skipping: solve less (issue 15): None/False solves Problem 6 every step; True or a
            dict of :class:`~drake_grasp.skipping.SolveSkipper` options (``tolerance_N``,
            ``tolerance_Nm``, ``gap_tolerance``, ``max_skip_steps``, ``max_x0_change_N``, ...) keeps
            the previous optimum while it is feasible and certified within those tolerances of
            the step's optimum, and solves otherwise and at least every ``max_skip_steps + 1``
            steps (the rule and its proof: :mod:`drake_grasp.skipping`). Needs the fast reduced
            Problem 6 (``fast=True``, problem "auto" or 6, rank G = 6); the skipper's memory is
            the Context's, per contact set; ``solve_skipped``/``skip_reason`` in the diagnostics.
        robust: the robust Problem 6 (issue 14, :mod:`drake_grasp.robust`): None/False the paper's
            Problem 6; True or a dict of :meth:`GraspCompliance.from_plant
            <drake_grasp.compliance.GraspCompliance.from_plant>` options (``tangential_ratio``,
            ``joint_stiffness``, ``k_normal``, ...) replaces the primary Problem 6 by one whose
            cones and normal bounds hold on the PREDICTED total force ``x_pred = L_u u + L_w w +
            l0`` of each contact set's compliance (all contacts sticking, linearized at the set's
            plan; read from the plant's contact parameters, which needs ``scene_graph`` for the
            nominal set). The residual check then tests ``x_pred`` (``diagnostics.x_pred``). Needs
            the reduced Problem 6; not with ``solve_skipping``. With ``couplings`` the compliance
            is the coupled one (``GraspCompliance.from_plant(..., couplings=)``).

    Attributes (beyond the arguments): ``nominal_grasp``, ``contacts``, ``idle_actuators`` (zero rows
    of H: no contact on any link they move), ``closure`` ("auto"'s test), ``programs``, ``problem_order``.

    Raises:
        ModelError: no contacts (and no scene graph to find them), an unknown or non-free object
            body, or a coupling naming a joint the plant does not have.
        GraspInputError: a bad period, mu_safety, min_normal_force, problem, torque_limits,
            grasp_positions, regulation or tracking setting, or solver options the solver rejects.
    """

    def __init__(self, plant: MultibodyPlant, object_body, *, problem="auto", period: float = 1e-3,
                 mu_safety: float = 1.5, min_normal_force: float | str = 0.5, solver: str = "clarabel",
                 solver_options: dict | None = None, contacts=None, scene_graph=None, mu=None,
                 weights=(1.0, 10.0), gravity_compensation: bool = True, torque_limits=None,
                 fast: bool = True, fallback_hold_steps: int = 20, couplings=(), grasp_positions=None,
                 regulation_bandwidth: float | str | None = "auto", regulation_limits=None,
                 lost_tolerance=(5e-3, 0.25), tracking_period: float = 0.01, tracking_distances=(1e-7, 2e-6),
                 residual_tolerance: float = 1e-4, regulation_integral: bool = True,
                 regulation_mode: str = "switch", regulation_settle_time: float = 0.05,
                 solve_skipping=None, robust=None, regulation_mu_safety: float | None = None,
                 regulation_switch_speed: float = 0.01, regulation_switch_hold: float = 0.5):
        super().__init__()
        if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
            raise ModelError("plant must be a finalized MultibodyPlant")
        setup.check_problem(problem)
        self.period = setup.check_number("period", period, allow_zero=False, unit=" [s]", at_least=1e-6)
        self.mu_safety = setup.check_number("mu_safety", mu_safety, allow_zero=False)
        auto_squeeze = isinstance(min_normal_force, str) and min_normal_force == "auto"
        self.min_normal_force = 0.0 if auto_squeeze else \
            setup.check_number("min_normal_force", min_normal_force, allow_zero=True, unit=" [N]")
        self.squeeze_limit = None
        self.fallback_hold_steps = setup.check_count("fallback_hold_steps", fallback_hold_steps)
        self.lost_tolerance = setup.check_pair("lost_tolerance", lost_tolerance, " [m, rad]")
        self.tracking_period = setup.check_number("tracking_period", tracking_period, allow_zero=False, unit=" [s]",
                                                  at_least=1e-6)
        self._track_every = max(1, int(round(self.tracking_period / self.period)))
        switch = setup.switch_settings(regulation_mode, regulation_switch_speed, regulation_switch_hold)
        self.regulation_mode = regulation_mode
        residuals = ResidualTolerance(setup.check_number("residual_tolerance", residual_tolerance, allow_zero=False))
        self._plant = plant
        self._context = plant.CreateDefaultContext()  # scratch: every step sets its state first
        self.object_body = setup.free_object(plant, object_body)
        distances = setup.check_pair("tracking_distances", tracking_distances, " [m]", allow_zero=True)
        self.tracker = ContactTracker(plant, self.object_body, *distances)
        self.grasp_positions = setup.grasp_positions(plant, grasp_positions)
        plant.SetPositions(self._context, self.grasp_positions)
        self.couplings = setup.check_couplings(couplings)
        self.actuation = actuation_map(plant, self.couplings).E if self.couplings else \
            plant.MakeActuationMatrix().T  # (nu, nv): tau_act = E tau_v
        self.gravity_compensation = check_flag("gravity_compensation", gravity_compensation)
        self.fast = check_flag("fast", fast)

        # Contacts, the nominal grasp and its plan (kinematics, bases, programs).
        grasp = setup.nominal_grasp(plant, self._context, self.object_body, contacts, scene_graph, mu, distances[1])
        nu = plant.num_actuators()
        self.tau_min, self.tau_max = setup.torque_limits(torque_limits, grasp, nu)
        self._plan_args = dict(actuation=self.actuation, problem=problem, solver=solver,
                               solver_options=solver_options, weights=weights, mu_safety=self.mu_safety,
                               min_normal_force=self.min_normal_force, fast=self.fast,
                               torque_limited=bool(np.isfinite(self.tau_min).any() or np.isfinite(self.tau_max).any()),
                               skipping=setup.skipping_options(solve_skipping))
        robust = setup.robust_options(robust, skipping=self._plan_args["skipping"])
        if robust is not None and self.couplings:
            robust.setdefault("couplings", self.couplings)  # the compliance in the coupled subspace
        self._plan_args.update(robust=robust, scene_graph=scene_graph)
        plan = make_plan(plant, self._context, self.object_body, grasp.contacts, grasp=grasp, **self._plan_args)
        if auto_squeeze:  # a fraction of the largest squeeze the primary problem admits, then the plan with it
            self.squeeze_limit = setup.auto_squeeze_limit(plant, self._context, self.object_body, plan,
                                                          self.tau_min, self.tau_max, self.actuation,
                                                          self.gravity_compensation, self.mu_safety)
            self.min_normal_force = AUTO_SQUEEZE_FRACTION * self.squeeze_limit
            self._plan_args["min_normal_force"] = self.min_normal_force
            plan = make_plan(plant, self._context, self.object_body, grasp.contacts, grasp=grasp, **self._plan_args)
        if self._plan_args["skipping"] is not None and plan.skipper is None:
            raise GraspInputError("solve_skipping needs the reduced Problem 6 (fast=True, problem 'auto' or 6 with "
                                  "active closure at the nominal grasp, clarabel or scs, rank G = 6)")
        if self._plan_args["robust"] is not None and plan.robust is None:
            raise GraspInputError("robust needs the reduced Problem 6 (fast=True, problem 'auto' or 6 with active "
                                  "closure at the nominal grasp, clarabel or scs, rank G = 6)")
        self.solve_skipping, self.robust = self._plan_args["skipping"], plan.robust
        self._plan_args["mu"] = mu
        self.kinematics, grasp = plan.kinematics, plan.grasp
        names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
        self.idle_actuators = tuple(nm for nm, row in zip(names, grasp.H, strict=True) if not np.abs(row).max() > 0)
        self.contacts, self.contact_names = self.kinematics.contacts, grasp.contact_names
        self.nominal_grasp, self.num_contacts = grasp, grasp.num_contacts
        self.nominal_subspaces, self.bases = plan.subspaces, plan.bases  # (FixedDimensionBases: the per-step split)
        self.solver_options, self.closure = plan.solver_options, plan.closure
        self.programs, self.problem_order = plan.programs, plan.problem_order
        self.problem, self.mu = self.problem_order[0], np.array(grasp.mu)
        self.regulation_mu_safety = setup.restore_mu_safety(regulation_mu_safety, self._plan_args["robust"],
                                                             self.mu_safety)
        self._settings = StepSettings(plant, self._context, self.object_body, self.tau_min, self.tau_max,
                                      self.actuation, self.gravity_compensation, self.fallback_hold_steps, residuals,
                                      "torque" if regulation_mode == "switch" else regulation_mode,
                                      self.regulation_mu_safety)
        self._plans = ContactPlans(self._settings, self.tracker, self._plan_args, ForceStep(self._settings, plan),
                                   self.grasp_positions)
        self._nominal_set = ContactSet(self.contacts)
        self.regulator = setup.make_regulator(
            plant, self.object_body, self._context, regulation_bandwidth, regulation_limits, self.period, grasp,
            check_flag("regulation_integral", regulation_integral),
            setup.check_number("regulation_settle_time", regulation_settle_time, allow_zero=True, unit=" [s]"), switch)
        setup.check_solver_runs(plan)
        setup.check_nominal(plan, self.mu_safety, actuation_map(plant, self.couplings).free_joints)
        setup.check_nominal_step(self._plans.step_for(self._nominal_set), plant, self.grasp_positions)

        # Ports and state (all loop memory in the Context).
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort(name="plant_state", size=nx)
        self._wrench_port = self.DeclareVectorInputPort(name="external_wrench", size=6)
        self._query_port = self.DeclareAbstractInputPort("geometry_query", AbstractValue.Make(QueryObject()))
        self._pose_port = self.DeclareVectorInputPort(name="object_pose", size=7)
        # Two discrete groups and two abstract entries (each read and written once a step): the held
        # actuation (its own group: the actuation port outputs it as state, no calc), the loop memory
        # with the regulator's after it, the diagnostics and the loop's abstract memory (contact set,
        # grasp set, skipper memory: setup.LoopMemory).
        self._u_index = self.DeclareDiscreteState(np.zeros(nu))
        self._memory_index = self.DeclareDiscreteState(np.zeros(_REG0 + REGULATOR_STATE_SIZE))
        self._diag_index = self.DeclareAbstractState(AbstractValue.Make(GraspDiagnostics()))
        self._loop_i = int(self.DeclareAbstractState(AbstractValue.Make(
            setup.LoopMemory(self._nominal_set, self._nominal_set))))
        self._actuation_port = self.DeclareStateOutputPort("actuation", self._u_index)
        self._diagnostics_port = self.DeclareStateOutputPort("diagnostics", self._diag_index)
        self._diag_i = int(self._diag_index)
        self._closure_nominal = self._plans.nominal.plan.force_closed
        # Where the object sits in the nominal grasp (W): untracked, the desired pose (which follows the
        # object at the start) must be near it, or the object is not in the hand (started 1 m away).
        self._q_object = self.object_body.floating_positions_start()
        self._p_index, self._p_WO_nominal = slice(self._q_object + 4, self._q_object + 7), \
            self.grasp_positions[self._q_object + 4 : self._q_object + 7].tolist()
        self._hand = setup.HandPositions(plant, self.object_body, self.grasp_positions)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec=self.period, offset_sec=0.0, update=self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(update=self._initialize)
        self.DeclareForcedUnrestrictedUpdateEvent(update=self._update)  # CalcForcedUnrestrictedUpdate: one update

    # Port accessors (Drake style).
    def get_plant_state_input_port(self):
        """The ``plant_state`` input (nq + nv): the plant state ``[q; v]``."""
        return self._state_port

    def get_external_wrench_input_port(self):
        """The ``external_wrench`` input (6) ``[torque; force]`` [N·m; N] on the object, in W."""
        return self._wrench_port

    def get_actuation_output_port(self):
        """The ``actuation`` output (nu) [N·m], for the plant's actuation input."""
        return self._actuation_port

    def get_diagnostics_output_port(self):
        """The ``diagnostics`` output (abstract :class:`GraspDiagnostics`)."""
        return self._diagnostics_port

    def get_geometry_query_input_port(self):
        """The ``geometry_query`` input (abstract QueryObject), for contact tracking."""
        return self._query_port

    def get_object_pose_input_port(self):
        """The ``object_pose`` input (7) ``[p_WO; quat_WO]``, the desired pose."""
        return self._pose_port

    @property
    def build_count(self) -> int:
        """Total (re)builds of the controller's MathematicalPrograms (one per program if none since)."""
        return self._plans.build_count

    def calc_update(self, context, state) -> None:
        """Runs one control update now: reads ``context`` (a context of this system) and writes
        the next actuation, memory and diagnostics into ``state`` (e.g. ``context`` 's own
        ``get_mutable_state()``, or a State of a clone). The periodic event runs the same."""
        self._update(context, state, True)

    def step(self, context) -> GraspDiagnostics:
        """Runs one control update on ``context`` (this system's) in place; returns its diagnostics."""
        setup.check_context(self, context, "step needs a context of this controller (controller.CreateDefaultContext(),"
                            " or GetMyContextFromRoot of a diagram's)")
        state = context.get_mutable_state()
        self._update(context, state)
        return state.get_abstract_state(self._diag_i).get_value()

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
            setup.check_context(self._plant, plant_context, "plant_context must be a context of the controller's plant")
            G, H = self.kinematics.update(plant_context)
        return FixedDimensionBases.split(x, *self.bases(G, H))

    # ----------------------------------------------------------------------------------------
    def _initialize(self, context, state):  # the first update; a context already running keeps its state
        step = context.get_discrete_state(self._memory_index).get_value()[0]
        return _SUCCEEDED if step > 0 else self._update(context, state)

    def _update(self, context, state, full: bool = False):
        # full: write every state entry (calc_update into any State); Drake's own update starts
        # from a copy of the Context's state, so the event writes only the entries that changed.
        t_start = time.perf_counter()
        # [step, failures, skips, rebuilds, hold0, hold1, regulator memory...] (_STEP ... _REG0)
        step, failures, skips, rebuilds, hold0, hold1, *reg_memory = \
            context.get_discrete_state(self._memory_index).get_value().tolist()
        step, failures, skips, rebuilds, holds = int(step) + 1, int(failures), int(skips), int(rebuilds), \
            [int(hold0), int(hold1)]
        w = self._wrench_port.Eval(context) if self._wrench_port.HasValue(context) else None
        u_index = self._u_index

        def u_prev():  # the held command, read only when a step holds it (None: no step has succeeded yet)
            return None if failures == step - 1 else context.get_discrete_state(u_index).get_value()

        x_state = self._state_port.Eval(context)
        loop = loop_read = context.get_abstract_state(self._loop_i).get_value()
        contact_set, grasp_set = loop.contact_set, loop.grasp_set
        tracked = self._query_port.HasValue(context)
        tracking_time = 0.0
        problem_state = setup.invalid_state(x_state, self._q_object)
        if problem_state is None and self._pose_port.HasValue(context):
            desired = self._pose_port.Eval(context)
            if not (np.abs(desired[:3]).max() < setup.ABSURD and 0.5 < np.linalg.norm(desired[3:]) < 2.0):
                problem_state = f"object_pose must be finite, within {setup.ABSURD:g} m, with a unit quaternion"
        else:
            desired = None
        if problem_state is not None:
            step_fn = self._plans.step_for(contact_set)
            u, diag = step_fn.hold(u_prev()), step_fn.failed(STATUS_INVALID, problem_state)
        else:
            tracking_error = loop.tracking_error
            if tracked and (step - 1) % self._track_every == 0:
                t_track = time.perf_counter()
                new_set = self._plans.track(self._query_port.Eval(context), x_state, contact_set)  # str: failed
                tracking_error, new_set = (new_set, None) if isinstance(new_set, str) else ("", new_set)
                if new_set is not None:
                    contact_set, rebuilds = new_set, rebuilds + 1
                    self._plans.step_for(contact_set)  # builds the new set's programs now (counted in the step)
                if step == 1 or grasp_set is None:  # the grasp's set: the first answered tracking step's
                    grasp_set = None if tracking_error else contact_set
                tracking_time = time.perf_counter() - t_track
            if tracking_error:  # a broken geometry_query: no contact can be known
                step_fn = self._plans.step_for(contact_set)
                u, diag = step_fn.hold(u_prev()), step_fn.failed(STATUS_INVALID, tracking_error)
            else:
                u, diag, skips, holds, reg_memory, skip_memory = self._control(
                    x_state, w, desired, reg_memory, contact_set, skips, holds, u_prev, tracked, grasp_set,
                    loop.skip_memory if loop.skip_key == contact_set.key else None)
                if skip_memory is not None:
                    loop = setup.LoopMemory(contact_set, grasp_set, contact_set.key, skip_memory)
            if tracking_error != loop.tracking_error:
                loop = setup.LoopMemory(contact_set, grasp_set, loop.skip_key, loop.skip_memory, tracking_error)
        if loop is loop_read and (contact_set is not loop.contact_set or grasp_set is not loop.grasp_set):
            loop = setup.LoopMemory(contact_set, grasp_set, loop.skip_key, loop.skip_memory, loop.tracking_error)
        failures = 0 if diag["success"] else failures + 1
        discrete = state.get_mutable_discrete_state()
        discrete.set_value(u_index, u)
        discrete.set_value(self._memory_index, np.array([step, failures, skips, rebuilds, *holds, *reg_memory],
                                                        dtype=float))
        # (the State an unrestricted update gets starts as a copy of the Context's: write what changed)
        if full or loop is not loop_read:
            state.get_mutable_abstract_state(self._loop_i).set_value(loop)
        diag.update(time=context.get_time(), tau=u, step=step, step_time=time.perf_counter() - t_start,
                    consecutive_failures=failures, primary_skips_left=skips, rebuilds=rebuilds,
                    tracking_time=tracking_time)
        state.get_mutable_abstract_state(self._diag_i).set_value(GraspDiagnostics.from_fields(diag))
        return _SUCCEEDED

    def _control(self, x_state, w, desired, reg_memory, contact_set, skips, holds, u_prev, tracked, grasp_set,
                 skip_memory):
        """Regulation, the lost checks and the force step of a contact set (``skip_memory``: its skipper's, or None)."""
        present = contact_set.names
        lost = () if present == grasp_set.names else tuple(nm for nm in grasp_set.names if nm not in set(present))
        if self.regulator is not None:
            w_restore, reg_memory, e_p, e_a = self.regulator.update(x_state, reg_memory, desired, w, bool(lost))
            mode = self.regulator.restore_mode(reg_memory)  # None (the plan's) unless "switch"
        else:  # no regulation: the lost checks against the commanded pose, else the grasp's
            w_restore, mode = None, None
            e_p, e_a = setup.pose_errors(x_state, self._q_object, desired, self.grasp_positions)
        step_fn = self._plans.step_for(contact_set)
        if skip_memory is None and step_fn.skipper is not None:
            skip_memory = step_fn.initial_skip_memory()
        reason = ""
        if e_p > self.lost_tolerance[0] or e_a > self.lost_tolerance[1]:
            where = "desired pose" if self.regulator is not None or desired is not None else "pose in the grasp"
            reason = f"object {e_p * 1e3:.2f} mm / {e_a:.3f} rad from its {where}"
        elif step_fn.plan is None:
            reason = "no contact left" if not len(contact_set) else f"contact set unusable ({step_fn.message})"
        elif self._closure_nominal and not step_fn.plan.force_closed:
            reason = f"contacts {list(contact_set.names)} are not in force closure"
        # The desired pose (held, not commanded) against the grasp's place: a push while the grasp settles (the
        # desired pose follows the object) leaves it elsewhere. Untracked, an object far beyond the tolerance
        # (from its desired pose, or with it from the grasp) has no contact the controller could know of.
        placed = math.dist(reg_memory[1:4] if self.regulator is not None else x_state[self._p_index],
                           self._p_WO_nominal) if desired is None else 0.0
        far = not tracked and max(e_p, placed) > 4 * self.lost_tolerance[0]
        if placed > self.lost_tolerance[0] and not reason:
            reason = f"object {placed * 1e3:.1f} mm from its place in the grasp " + (
                "(untracked: no contacts known)" if not tracked else "(the grasp settled there)")
        if not tracked and not reason:
            reason = self._hand.away(x_state)
        if step_fn.plan is None or far:
            # Nothing to push on (no contact, or the object far away): no contact force at all.
            u, diag = step_fn.release(x_state, w, reason, STATUS_GRASP_LOST)
        else:
            u, diag, skips, holds, skip_memory = step_fn(x_state, w, w_restore, skips, holds, u_prev, skip_memory,
                                                         restore_mode=mode)
            if mode is not None:  # what the "torque" restore applied, for the next switch to "wrench"
                self.regulator.applied(reg_memory, diag.get("restore_mode", ""), diag.get("restore_scale", 1.0))
        status = status_of(diag["status"], clipped=diag.get("clipped", False), lost_contacts=lost,
                           grasp_lost=bool(reason))
        diag.update(status=status, lost_contacts=lost, grasp_lost=bool(reason), grasp_lost_reason=reason,
                    contact_names=contact_set.names, position_error=e_p, angle_error=e_a)
        diag.setdefault("w_restore", _ZEROS6)
        return u, diag, skips, holds, reg_memory, skip_memory

    @property
    def closure_nominal(self) -> bool:
        """The nominal contacts are in force closure (Proposition 1, true mu)."""
        return self._plans.nominal.plan.force_closed

