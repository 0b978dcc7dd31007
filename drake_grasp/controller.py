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
from functools import partial

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_grasp._bases import FixedDimensionBases, ObjectFrameBasis
from drake_grasp.analysis import active_force_closure
from drake_grasp.contacts import Contact, find_contacts, grasp_from_plant
from drake_grasp.couplings import actuation_map
from drake_grasp.diagnostics import (
    STATUS_FALLBACK,
    STATUS_HOLD,
    STATUS_INVALID,
    STATUS_OK,
    GraspDiagnostics,
    LazyParts,
)
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import GraspModel, weight_wrench_map
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.programs import ForceProgram, ReducedForceProgram
from drake_grasp.scene import resolve_body
from drake_grasp.solvers import solver_preset
from drake_grasp.subspaces import decompose

__all__ = ["DEFAULT_SOLVER_OPTIONS", "GraspDiagnostics", "WholeHandGraspController"]

# The controller's solver settings (solvers.solver_preset(name, "controller")); with fast=True the
# programs put them on top of the fast preset.
DEFAULT_SOLVER_OPTIONS = {"clarabel": solver_preset("clarabel", "controller")}

_SUCCEEDED = EventStatus.Succeeded()
# The loop memory (a discrete state vector): its entries.
_STEP, _FAILURES, _SKIPS, _HOLD0 = 0, 1, 2, 3  # _HOLD0 + k: guard-row holds of program k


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


def _make_programs(grasp: GraspModel, kinematics: ContactKinematics, *, problem, solver, solver_options, weights,
                   mu_safety, min_normal_force, fast, torque_limited) -> dict:
    """The controller's bases (dimensions fixed now) and programs, built once at the nominal grasp.

    Returns a dict: subspaces, bases (FixedDimensionBases), frame_basis (ObjectFrameBasis or None),
    solver_options, closure (the "auto" test, or None), programs {problem: program}, problem_order.
    """
    nu = grasp.num_actuators
    sub = decompose(grasp)
    bases = FixedDimensionBases(sub.rank_G, sub.V_PO.shape[1], sub.V_PI.shape[1])
    if solver_options is None:
        solver_options = DEFAULT_SOLVER_OPTIONS.get(str(solver).lower(), {})
    solver_options = dict(solver_options)
    mu = np.array(grasp.mu)
    if problem == "auto":
        closure = active_force_closure(grasp.with_mu(mu / mu_safety), subspaces=sub)
        primary, fallback = (6, 5) if closure.closed else (5, None)
    else:
        closure = None
        primary, fallback = int(problem), None
    common = dict(solver=solver, solver_options=solver_options, mu=mu, mu_safety=mu_safety,
                  min_normal_force=min_normal_force, fast=fast, torque_limits=torque_limited,
                  num_passive_internal=sub.V_PI.shape[1])
    # The reduced form needs Lorentz cones (Clarabel/SCS) and rank G = 6; the cheap basis (constant
    # projector onto Ker G in the object frame) applies when dim U_AI = nu at the nominal grasp
    # (else SVDs every step).
    # Idle actuators (zero rows of H: no contact on any link they move) are left out of the basis.
    active = np.flatnonzero(np.abs(grasp.H).max(axis=1) > 0) if grasp.H.size else np.zeros(0, dtype=int)
    frame_basis = None
    if sub.rank_G == 6 and sub.V_AI.shape[1] == active.size:
        candidate = ObjectFrameBasis(kinematics.G_O, grasp.H, rows=None if active.size == nu else active)
        if candidate.full_rank(grasp.H):
            frame_basis = candidate
    reduced = fast and primary == 6 and sub.rank_G == 6 and str(solver).lower() != "csdp"
    n = grasp.num_contacts
    programs = {primary: ReducedForceProgram(n, nu, num_active_internal=sub.V_AI.shape[1], **common) if reduced
                else ForceProgram(n, nu, problem=primary, weights=weights, **common)}
    if fallback is not None:
        programs[fallback] = ForceProgram(n, nu, problem=fallback, weights=weights, **common)
    return dict(subspaces=sub, bases=bases, frame_basis=frame_basis, solver_options=solver_options, closure=closure,
                programs=programs, problem_order=(primary,) if fallback is None else (primary, fallback))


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

    Attributes (beyond the arguments): ``nominal_grasp``, ``contacts``, ``idle_actuators``
    (actuators with no contact on any link they move: zero rows of H), ``closure`` (the
    "auto" test), ``programs``, ``problem_order``.

    Raises:
        ModelError: no contacts (and no scene graph to find them), an unknown object body or a
            coupling naming a joint the plant does not have.
        GraspInputError: a bad period, mu_safety, min_normal_force, problem, torque_limits or
            grasp_positions.
    """

    def __init__(self, plant: MultibodyPlant, object_body, *, problem="auto", period: float = 1e-3,
                 mu_safety: float = 1.5, min_normal_force: float = 0.5, solver: str = "clarabel",
                 solver_options: dict | None = None, contacts=None, scene_graph=None, mu=None,
                 weights=(1.0, 10.0), gravity_compensation: bool = True, torque_limits=None,
                 fast: bool = True, fallback_hold_steps: int = 20, couplings=(), grasp_positions=None):
        super().__init__()
        if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
            raise ModelError("plant must be a finalized MultibodyPlant")
        if problem not in ("auto", 4, 5, 6):
            raise GraspInputError(f"problem must be 'auto', 4, 5 or 6; got {problem!r}")
        self.period = _check_number("period", period, allow_zero=False, unit=" [s]")
        self.mu_safety = _check_number("mu_safety", mu_safety, allow_zero=False)
        self.min_normal_force = _check_number("min_normal_force", min_normal_force, allow_zero=True, unit=" [N]")
        if isinstance(fallback_hold_steps, bool) or int(fallback_hold_steps) != fallback_hold_steps \
                or fallback_hold_steps < 0:
            raise GraspInputError(f"fallback_hold_steps must be an integer >= 0; got {fallback_hold_steps!r}")
        self.fallback_hold_steps = int(fallback_hold_steps)
        self._plant = plant
        self._context = plant.CreateDefaultContext()  # scratch: every step sets its state first
        self.object_body = resolve_body(plant, object_body)
        self.grasp_positions = _grasp_positions(plant, grasp_positions)
        plant.SetPositions(self._context, self.grasp_positions)
        self.couplings = tuple(couplings or ())
        self.actuation = actuation_map(plant, self.couplings).E if self.couplings else \
            plant.MakeActuationMatrix().T  # (nu, nv): tau_act = E tau_v
        self.gravity_compensation = bool(gravity_compensation)
        self.fast = bool(fast)

        # Contacts and the nominal grasp.
        grasp = _nominal_grasp(plant, self._context, self.object_body, contacts, scene_graph, mu)
        self.kinematics = ContactKinematics.from_grasp(plant, self.object_body, grasp, actuation=self.actuation)
        grasp = self.kinematics.grasp(self._context)  # H with the couplings
        names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
        self.idle_actuators = tuple(nm for nm, row in zip(names, grasp.H, strict=True) if not np.abs(row).max() > 0)
        self.contacts = self.kinematics.contacts
        self.contact_names = grasp.contact_names
        self.nominal_grasp = grasp
        n, nu = grasp.num_contacts, plant.num_actuators()
        self.num_contacts = n
        self.tau_min, self.tau_max = _torque_limits(torque_limits, grasp, nu)
        made = _make_programs(grasp, self.kinematics, problem=problem, solver=solver, solver_options=solver_options,
                              weights=weights, mu_safety=self.mu_safety, min_normal_force=self.min_normal_force,
                              fast=self.fast, torque_limited=bool(np.isfinite(self.tau_min).any()
                                                                 or np.isfinite(self.tau_max).any()))
        self.nominal_subspaces, self._bases, self._frame_basis = made["subspaces"], made["bases"], made["frame_basis"]
        self.solver_options, self.closure = made["solver_options"], made["closure"]
        self.programs, self.problem_order = made["programs"], made["problem_order"]
        self.problem = self.problem_order[0]
        self.mu = np.array(grasp.mu)
        self._compute = _ForceStep(self)

        # Ports and state (all loop memory in the Context).
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort(name="plant_state", size=nx)
        self._wrench_port = self.DeclareVectorInputPort(name="external_wrench", size=6)
        self._u_index = self.DeclareDiscreteState(np.zeros(nu))
        self._memory_index = self.DeclareDiscreteState(np.zeros(_HOLD0 + len(self.problem_order)))
        self._diag_index = self.DeclareAbstractState(AbstractValue.Make(GraspDiagnostics()))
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

    @property
    def build_count(self) -> int:
        """Total (re)builds of the controller's MathematicalPrograms (one per program if none since)."""
        return sum(fp.build_count for fp in self.programs.values())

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
            G, H = self.kinematics.update(plant_context)
        return FixedDimensionBases.split(x, *self._bases(G, H))

    # ----------------------------------------------------------------------------------------
    def _update(self, context, state):
        t_start = time.perf_counter()
        memory = context.get_discrete_state(self._memory_index).value()
        step, failures, skips = int(memory[_STEP]) + 1, int(memory[_FAILURES]), int(memory[_SKIPS])
        holds = [int(h) for h in memory[_HOLD0:]]
        w = self._wrench_port.Eval(context) if self._wrench_port.HasValue(context) else None
        u_prev = context.get_discrete_state(self._u_index).value()
        u, diag, skips, holds = self._compute(self._state_port.Eval(context), w, skips, holds, u_prev)
        failures = 0 if diag["success"] else failures + 1
        state.get_mutable_discrete_state(self._u_index).SetFromVector(u)
        state.get_mutable_discrete_state(self._memory_index).SetFromVector(
            np.array([step, failures, skips, *holds], dtype=float))
        diag.update(time=context.get_time(), tau=u, step=step, step_time=time.perf_counter() - t_start,
                    consecutive_failures=failures, primary_skips_left=skips)
        state.get_mutable_abstract_state(self._diag_index).set_value(GraspDiagnostics(**diag))
        return _SUCCEEDED


class _ForceStep:
    """The computation of one control step, apart from the systems framework.

    ``step(x_state, w, skips, holds, u_prev) -> (u, diagnostics fields, skips, holds)``: the plant
    state ``[q; v]``, the external wrench (None: the weight), the loop memory read from the
    Context (fallback steps left, guard-row holds per program) and the last command; it returns
    the command (finite, clipped), the diagnostics' fields and the memory to write back. It keeps
    no memory of its own; its plant context and programs are scratch, fully set each step.
    """

    def __init__(self, ctrl: WholeHandGraspController):
        self.plant, self.context, self.object_body = ctrl._plant, ctrl._context, ctrl.object_body
        self.kinematics, self.bases, self.frame_basis = ctrl.kinematics, ctrl._bases, ctrl._frame_basis
        self.programs, self.order = ctrl.programs, ctrl.problem_order
        self.tau_min, self.tau_max = ctrl.tau_min, ctrl.tau_max
        # Finite stand-ins for clipping (an unlimited actuator is clipped at ±1e6 N·m).
        self.clip_lo = np.where(np.isfinite(ctrl.tau_min), ctrl.tau_min, -1e6)
        self.clip_hi = np.where(np.isfinite(ctrl.tau_max), ctrl.tau_max, 1e6)
        self.minus_BT = -np.ascontiguousarray(ctrl.actuation)  # u_g = -E tau_g (E = B^T without couplings)
        self.gravity_compensation = ctrl.gravity_compensation
        self.fallback_hold_steps = ctrl.fallback_hold_steps
        self.n = ctrl.num_contacts
        # The default weight uses the object's default mass and centre of mass.
        body, plant = self.object_body, self.plant
        f_W = body.get_mass(self.context) * plant.gravity_field().gravity_vector()
        self.weight_A, self.weight_c = weight_wrench_map(body.CalcCenterOfMassInBodyFrame(self.context), f_W)

    def hold(self, u_prev) -> np.ndarray:
        """The last command, finite and clipped."""
        u = np.asarray(u_prev, dtype=float)
        return np.clip(np.where(np.isfinite(u), u, 0.0), self.clip_lo, self.clip_hi)

    def failed(self, status: str, message: str) -> dict:
        nan = np.full(3 * self.n, np.nan)
        return dict(status=status, problem=None, success=False, x=nan,
                    parts={k: nan for k in ("AO", "PO", "AI", "PI")}, solver_status=message)

    def __call__(self, x_state, w, skips, holds, u_prev):
        plant, ctx = self.plant, self.context
        if not math.isfinite(x_state.sum()):  # NaN or inf anywhere (or an absurd 1e308)
            return self.hold(u_prev), self.failed(STATUS_INVALID, "plant_state has non-finite entries"), skips, holds
        t0 = time.perf_counter()
        plant.SetPositionsAndVelocities(ctx, x_state)
        R_WO = plant.EvalBodyPoseInWorld(ctx, self.object_body).GetAsMatrix34()[:, :3]  # one call, not three
        if w is None:
            w = self.weight_A @ R_WO.ravel() + self.weight_c  # = weight_wrench(R_WO, p_BoBcm_B, f_W)
        if not math.isfinite(w.sum()):
            return self.hold(u_prev), self.failed(STATUS_INVALID, "external_wrench has non-finite entries"), skips, \
                holds
        # G = diag(R_WO, R_WO) G_O: the fast basis needs only G_O and R_WO, so G is made when used.
        H = self.kinematics.update_H(ctx)
        G = None if self.frame_basis is not None else self.kinematics.G_at(R_WO)
        u_g = self.minus_BT @ plant.CalcGravityGeneralizedForces(ctx) if self.gravity_compensation else \
            np.zeros(plant.num_actuators())
        t1 = time.perf_counter()
        order = self.order[1:] if skips > 0 and len(self.order) > 1 else self.order
        V_AI = x0 = V_PI = None
        if self.programs[order[0]].form == "z":  # the reduced basis, only if that program is tried
            if self.frame_basis is not None:
                V_AI, x0 = self.frame_basis(R_WO, H, w)  # V_PI only if Problem 5 runs
            else:  # dim U_AI != nu at the nominal grasp: SVDs, fixed dimensions
                V_AI, x0, V_PI = self.bases.problem6_z(G, H, w)
        else:
            if G is None:
                G = self.kinematics.G_at(R_WO)
            V_PI = self.bases(G, H)[3]
        t2 = time.perf_counter()
        statuses, solve_time = [], 0.0
        for problem in order:
            fp, k = self.programs[problem], self.order.index(problem)
            t_solve = time.perf_counter()
            if fp.form == "z":
                fp.update_reduced(H, V_AI, x0, self.tau_min, self.tau_max, u_g)
            else:
                if G is None:
                    G = self.kinematics.G_at(R_WO)
                if V_PI is None:
                    V_PI = self.bases(G, H)[3]
                fp.update(G, H, w, V_PI, self.tau_min, self.tau_max, u_g)
            fp.rows_hold = holds[k]  # the guard-row memory of this Context
            x, success, info, _ = fp.solve(details=False)
            holds[k] = fp.rows_hold
            solve_time += time.perf_counter() - t_solve  # update + solve
            statuses.append(f"P{problem}: {info.status}")
            if success and math.isfinite(x.sum()):
                break
        else:
            kwargs = self.failed(STATUS_HOLD, "; ".join(statuses))
            kwargs.update(tau_gravity=u_g, w_ext=w, kinematics_time=t1 - t0, subspace_time=t2 - t1,
                          solve_time=solve_time)
            return self.hold(u_prev), kwargs, skips, holds
        tau = fp.tau  # H x
        u = tau + u_g
        if not math.isfinite(u.sum()):
            u = np.where(np.isfinite(u), u, self.hold(u_prev))
        np.minimum(np.maximum(u, self.clip_lo, out=u), self.clip_hi, out=u)  # u is ours: clipped in place
        primary = problem == self.order[0]
        if primary:
            skips = 0
        elif skips > 0:  # the primary was skipped this step
            skips -= 1
        else:  # the primary failed this step and the fallback solved
            skips = self.fallback_hold_steps
        cost = fp.cost_at(x) if problem == 5 else math.sqrt(tau @ tau)  # ||H x|| for 4 and 6
        parts = LazyParts(self.bases, G if G is not None else partial(self.kinematics.G_at, R_WO), H, x)
        return u, dict(
            status=STATUS_OK if primary else STATUS_FALLBACK, problem=problem, success=True, cost=cost, x=x,
            parts=parts, mu_design=fp.mu_design, tau_gravity=u_g, w_ext=w, solver_status="; ".join(statuses),
            kinematics_time=t1 - t0, subspace_time=t2 - t1, solve_time=solve_time,
        ), skips, holds
