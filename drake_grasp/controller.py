"""A whole-hand grasp controller as a Drake LeafSystem: :class:`WholeHandGraspController`.

Every ``period`` seconds the controller reads the plant state, recomputes the
grasp map ``G`` and the force-to-torque map ``H`` from body-fixed contacts
(:class:`~drake_grasp.plant.ContactKinematics`, no scene-graph query), the
passive-internal basis ``V_PI`` (a cheaper equivalent of
:func:`~drake_grasp.subspaces.decompose`) and solves the paper's Problem 6
(or 5) with programs built once in the constructor; only coefficients change
per step. The command is

    u = H x* + u_g,    u_g = -B^T tau_g(q)

with ``x*`` the optimal contact forces (hand on object, contact frames
``(t1, t2, n)``, ``n`` into the object), ``tau_g`` the plant's gravity
generalized forces and ``B`` its actuation matrix: ``u_g`` holds the fingers
up against their own weight. The torque limits apply to the sum.

A failed or infeasible step (or a non-finite input) keeps the last good
command, clipped to the effort limits, and says so in the diagnostics; the
output is never NaN and never beyond the limits.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import partial

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import EventStatus, LeafSystem

from drake_grasp._bases import FixedDimensionBases, ObjectFrameBasis
from drake_grasp.analysis import active_force_closure
from drake_grasp.contacts import Contact, find_contacts, grasp_from_plant
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import GraspModel, weight_wrench_map
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.programs import ForceProgram
from drake_grasp.subspaces import decompose

__all__ = ["DEFAULT_SOLVER_OPTIONS", "GraspDiagnostics", "WholeHandGraspController"]

# Clarabel settings that pay off at this size (NOTES §5): tolerances 1e-7 (torques within ~1e-7 N·m of
# the default-tolerance optimum) and no equilibration. With fast=True these go on top of
# solvers.fast_options (which also turns iterative refinement and presolve off); a fast attempt
# that fails other than by infeasibility is retried with Clarabel's defaults (ForceProgram.solve).
DEFAULT_SOLVER_OPTIONS = {
    "clarabel": {
        "tol_gap_abs": 1e-7,
        "tol_gap_rel": 1e-7,
        "tol_feas": 1e-7,
        "equilibrate_enable": False,
    },
}

_SUCCEEDED = EventStatus.Succeeded()

STATUS_OK = "ok"  # the primary problem solved
STATUS_FALLBACK = "fallback"  # the primary failed, the fallback (Problem 5) solved
STATUS_HOLD = "hold_last"  # every solve failed: last good torques kept
STATUS_INVALID = "invalid_input"  # non-finite state or wrench: last good torques kept
STATUS_INIT = "not_started"  # no update has run yet


@dataclass(frozen=True)
class GraspDiagnostics:
    """What one control step did (the ``diagnostics`` output port's value).

    Attributes:
        time: context time of the step [s].
        status: "ok", "fallback", "hold_last", "invalid_input" or "not_started".
        problem: the problem whose solution is applied (4, 5, 6) or None when holding.
        success: a solve succeeded this step.
        cost: objective at x (NaN when no solve succeeded).
        x: (3n,) optimal contact forces [N] (hand on object, contact frames); NaN when failed.
        parts: dict "AO", "PO", "AI", "PI" → (3n,) orthogonal parts of x (NaN when failed).
        mu_design: (n,) the friction coefficients of the design cones (``mu / mu_safety``).
        friction_margin: (property) min over contacts of ``mu_design n - |f_t|`` [N] at x
            (>= 0 inside the design cones); NaN when failed.
        tau: (nu,) the actuation output [N·m] (clipped, finite).
        tau_gravity: (nu,) the gravity-compensation part ``u_g`` [N·m].
        w_ext: (6,) the external wrench used ``[torque; force]`` about the object origin, in W.
        solver_status: the solver's status string(s) this step.
        kinematics_time: wall time for the plant context, G, H and gravity [s].
        subspace_time: wall time for V_PI (and the bases of the parts) [s].
        solve_time: wall time of the coefficient updates and solves [s].
        step_time: wall time of the whole update [s].
        step: number of updates run so far (1 after the first).
        consecutive_failures: steps in a row without a successful solve.
        primary_skips_left: steps for which the primary problem (6 under "auto") is skipped
            after it failed and the fallback (5) solved; 0 when the primary is tried.
    """

    time: float = 0.0
    status: str = STATUS_INIT
    problem: int | None = None
    success: bool = False
    cost: float = float("nan")
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    parts: dict = field(default_factory=dict)
    mu_design: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_gravity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    w_ext: np.ndarray = field(default_factory=lambda: np.zeros(6))
    solver_status: str = ""
    kinematics_time: float = 0.0
    subspace_time: float = 0.0
    solve_time: float = 0.0
    step_time: float = 0.0
    step: int = 0
    consecutive_failures: int = 0
    primary_skips_left: int = 0

    def __post_init__(self):
        parts = self.parts.values() if isinstance(self.parts, dict) else ()  # _LazyParts: read-only already
        for value in (self.x, self.tau, self.tau_gravity, self.w_ext, self.mu_design, *parts):
            if isinstance(value, np.ndarray):
                value.setflags(write=False)

    @property
    def friction_margin(self) -> float:
        """min over contacts of ``mu_design n - |f_t|`` [N] at x; NaN without a solution."""
        x = self.x
        if x.size == 0 or x.size != 3 * self.mu_design.size or not np.isfinite(x).all():
            return float("nan")
        return float((self.mu_design * x[2::3] - np.hypot(x[0::3], x[1::3])).min())

    def __deepcopy__(self, memo):
        # Immutable (frozen, read-only arrays): Drake copies abstract state on every
        # unrestricted update, and a real deep copy cost ~0.1 ms per copy here.
        return self

    def __copy__(self):
        return self

    @classmethod
    def _make(cls, values: dict) -> GraspDiagnostics:
        """The controller's per-step constructor: ``cls(**values)`` without the frozen
        ``__init__``'s per-field ``object.__setattr__`` (same object, same read-only arrays)."""
        diag = object.__new__(cls)
        d = diag.__dict__
        d.update(_DIAG_DEFAULTS)
        d["parts"] = {}  # mutable: not shared
        d.update(values)
        if len(d) != len(_DIAG_DEFAULTS):  # a key that is not a field
            raise TypeError(f"unknown GraspDiagnostics fields {sorted(d.keys() - _DIAG_DEFAULTS.keys())}")
        diag.__post_init__()
        return diag


# Defaults of the fields for GraspDiagnostics._make (a default factory is called once: the
# arrays are empty and read-only, so they can be shared).
_DIAG_DEFAULTS = {f.name: f.default_factory() if callable(f.default_factory) else f.default
                  for f in fields(GraspDiagnostics)}
for _v in _DIAG_DEFAULTS.values():
    if isinstance(_v, np.ndarray):
        _v.setflags(write=False)


def _baked_discovery_context(plant: MultibodyPlant, scene_graph):
    """A plant context at default positions whose geometry-query port holds a baked QueryObject."""
    plant_context = plant.CreateDefaultContext()
    sg_context = scene_graph.CreateDefaultContext()
    poses = plant.get_geometry_pose_output_port().Eval(plant_context)
    scene_graph.get_source_pose_port(plant.get_source_id()).FixValue(sg_context, poses)
    query = scene_graph.get_query_output_port().Eval(sg_context)
    plant.get_geometry_query_input_port().FixValue(plant_context, query)  # a copy is "baked"
    return plant_context


class _LazyParts(Mapping):
    """The AO, PO, AI, PI parts of x (the diagnostics' ``parts``), computed on first access.

    The split needs three SVDs that the step itself does not; a reader pays for them, once.
    """

    __slots__ = ("_args", "_parts")

    def __init__(self, bases: FixedDimensionBases, G, H, x):
        """G: (6, 3n), or a callable returning it (made only if the parts are read)."""
        self._args = (bases, G, H, x)
        self._parts = None

    def _get(self) -> dict:
        if self._parts is None:
            bases, G, H, x = self._args
            parts = FixedDimensionBases.split(x, *bases(G() if callable(G) else G, H))
            for v in parts.values():
                v.setflags(write=False)
            self._parts, self._args = parts, None
        return self._parts

    def __getitem__(self, key):
        return self._get()[key]

    def __iter__(self):
        return iter(("AO", "PO", "AI", "PI"))

    def __len__(self):
        return 4

    def __repr__(self):
        return repr(self._get())

    def __deepcopy__(self, memo):
        return self


class WholeHandGraspController(LeafSystem):
    """Grasp-force controller: solves Problem 6 (or 5) each period and outputs joint torques.

    Ports:
        input ``plant_state`` (nq + nv): the plant's state ``[q; v]``.
        input ``external_wrench`` (6): ``[torque; force]`` on the object about its origin, in W
            [N·m; N], weight included. Unconnected: the object's weight from the plant.
        output ``actuation`` (nu): joint torques [N·m] for the plant's actuation input.
        output ``diagnostics`` (abstract): a :class:`GraspDiagnostics`.

    The controller owns a plant context (``plant.CreateDefaultContext()``) that it sets from
    ``plant_state``; it never touches the diagram's plant context.

    Args:
        plant: the finalized MultibodyPlant being controlled.
        object_body: the object's body (or its name).
        problem: "auto" (Problem 6 if the nominal grasp is active force closure with the design
            mu, with a built-once Problem 5 program as per-step fallback; else Problem 5), or
            4, 5, 6 (that problem only).
        period: control period [s].
        mu_safety: friction safety factor; the programs use ``mu / mu_safety`` (>= 1 narrows the
            cones). 1.5 keeps the paper hand (mu = 1) feasible: Problem 6 needs a design mu of
            about 0.57 there, i.e. mu_safety < ~1.75.
        min_normal_force: squeeze margin, lower bound on every normal force [N].
        solver: "clarabel", "scs" or "csdp".
        solver_options: options for SetOption; default :data:`DEFAULT_SOLVER_OPTIONS` for the solver.
        contacts: the contacts to control: a GraspModel from :func:`~drake_grasp.plant.grasp_from_plant`,
            or a sequence of :class:`~drake_grasp.plant.Contact`. None: discovered at the plant's
            default positions, which needs ``scene_graph``.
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
        fast: the real-time path: ``ForceProgram(fast=True)`` programs (the solver's fast
            preset under ``solver_options``) and Problem 6 in the z-form (x = x0 + V_AI z)
            with V_AI and x0 from :class:`~drake_grasp.subspaces.ObjectFrameBasis` (the
            projector onto Ker G is constant in the object frame: two matrix products a
            step, no factorization) when rank G = 6 and dim U_AI = nu at the nominal grasp. Same optimum as the
            default within an interior-point tolerance (|dx| <= 4.5e-4 N measured, 2e-3 N
            asserted; see ``benchmarks/README.md``), not to 1e-6. On by default: this is
            a real-time controller. False: the x-form programs with ``solver_options`` as
            given and SVD bases, equal to :func:`~drake_grasp.problems.optimize_forces`
            to solver precision.

    Raises:
        ModelError: no contacts (and no scene graph to find them), or an unknown object body.
        GraspInputError: a bad period, mu_safety, min_normal_force or problem.
    """

    def __init__(self, plant: MultibodyPlant, object_body, *, problem="auto", period: float = 1e-3,
                 mu_safety: float = 1.5, min_normal_force: float = 0.5, solver: str = "clarabel",
                 solver_options: dict | None = None, contacts=None, scene_graph=None, mu=None,
                 weights=(1.0, 10.0), gravity_compensation: bool = True, torque_limits=None,
                 fast: bool = True, fallback_hold_steps: int = 20):
        super().__init__()
        if not isinstance(plant, MultibodyPlant) or not plant.is_finalized():
            raise ModelError("plant must be a finalized MultibodyPlant")
        if problem not in ("auto", 4, 5, 6):
            raise GraspInputError(f"problem must be 'auto', 4, 5 or 6; got {problem!r}")
        period = float(period)
        if not (np.isfinite(period) and period > 0):
            raise GraspInputError(f"period must be finite and > 0 [s]; got {period!r}")
        if not (np.isfinite(float(mu_safety)) and float(mu_safety) > 0):
            raise GraspInputError(f"mu_safety must be finite and > 0; got {mu_safety!r}")
        if not (np.isfinite(float(min_normal_force)) and float(min_normal_force) >= 0):
            raise GraspInputError(f"min_normal_force must be finite and >= 0 [N]; got {min_normal_force!r}")
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        if isinstance(object_body, str):
            if not plant.HasBodyNamed(object_body):
                raise ModelError(f"object_body '{object_body}' is not a body of the plant")
            object_body = plant.GetBodyByName(object_body)
        self._object_body = object_body
        self.period = period
        self.gravity_compensation = bool(gravity_compensation)

        # Contacts and the nominal grasp.
        grasp = self._nominal_grasp(contacts, scene_graph, mu)
        self.kinematics = ContactKinematics.from_grasp(plant, object_body, grasp)
        self.contacts = self.kinematics.contacts
        self.contact_names = grasp.contact_names
        self.nominal_grasp = grasp
        n, nu = grasp.num_contacts, plant.num_actuators()
        self.num_contacts = n
        self._B = plant.MakeActuationMatrix()
        self._minus_BT = -np.ascontiguousarray(self._B.T)  # u_g = -B^T tau_g
        # The default weight uses the object's default mass and centre of mass (this
        # controller's own context is never given other parameters).
        self._weight_f_W = object_body.get_mass(self._context) * plant.gravity_field().gravity_vector()
        self._p_BoBcm_B = np.array(object_body.CalcCenterOfMassInBodyFrame(self._context))
        self._weight_A, self._weight_c = weight_wrench_map(self._p_BoBcm_B, self._weight_f_W)
        if torque_limits is None:
            self.tau_min, self.tau_max = np.array(grasp.tau_min), np.array(grasp.tau_max)
        else:
            try:
                lo, hi = (np.broadcast_to(np.asarray(v, dtype=float), (nu,)).copy() for v in torque_limits)
            except (TypeError, ValueError) as exc:
                raise GraspInputError(
                    f"torque_limits must be (tau_min, tau_max), each a scalar or shape ({nu},) [N·m] "
                    f"(one per actuator); got {torque_limits!r}"
                ) from exc
            if np.isnan(lo).any() or np.isnan(hi).any() or not np.all(lo < hi):
                raise GraspInputError(f"torque_limits need tau_min < tau_max; got {lo}, {hi}")
            self.tau_min, self.tau_max = lo, hi
        # Finite stand-ins for clipping (an unlimited actuator is clipped at ±1e6 N·m).
        self._clip_lo = np.where(np.isfinite(self.tau_min), self.tau_min, -1e6)
        self._clip_hi = np.where(np.isfinite(self.tau_max), self.tau_max, 1e6)
        sub = decompose(grasp)
        self.nominal_subspaces = sub
        self._bases = FixedDimensionBases(sub.rank_G, sub.V_PO.shape[1], sub.V_PI.shape[1])

        # Problems, built once.
        if solver_options is None:
            solver_options = DEFAULT_SOLVER_OPTIONS.get(str(solver).lower(), {})
        self.solver_options = dict(solver_options)
        self.mu = np.array(grasp.mu)
        self.mu_safety = float(mu_safety)
        self.min_normal_force = float(min_normal_force)
        if problem == "auto":
            self.closure = active_force_closure(grasp.with_mu(self.mu / self.mu_safety), subspaces=sub)
            primary, fallback = (6, 5) if self.closure.closed else (5, None)
        else:
            self.closure = None
            primary, fallback = int(problem), None
        self.fast = bool(fast)
        if isinstance(fallback_hold_steps, bool) or int(fallback_hold_steps) != fallback_hold_steps \
                or fallback_hold_steps < 0:
            raise GraspInputError(f"fallback_hold_steps must be an integer >= 0; got {fallback_hold_steps!r}")
        self.fallback_hold_steps = int(fallback_hold_steps)
        common = dict(weights=weights, solver=solver, solver_options=self.solver_options, mu=self.mu,
                      mu_safety=self.mu_safety, min_normal_force=self.min_normal_force,
                      torque_limits=bool(np.any(np.isfinite(self.tau_min)) or np.any(np.isfinite(self.tau_max))),
                      num_passive_internal=sub.V_PI.shape[1], fast=self.fast)
        # The z-form needs Lorentz cones (Clarabel/SCS) and fixed dims; the cheap basis (constant
        # projector onto Ker G in the object frame) applies when rank G = 6 and dim U_AI = nu at the
        # nominal grasp (else SVDs every step).
        self._frame_basis = None
        if sub.rank_G == 6 and sub.V_AI.shape[1] == nu:
            frame_basis = ObjectFrameBasis(self.kinematics.G_O, grasp.H)
            if frame_basis.full_rank(grasp.H):
                self._frame_basis = frame_basis
        self._z_form = self.fast and primary == 6 and sub.rank_G == 6 and str(solver).lower() != "csdp"
        self.programs = {primary: ForceProgram(n, nu, problem=primary, form="z" if self._z_form else "x",
                                               num_active_internal=sub.V_AI.shape[1] if self._z_form else None,
                                               **common)}
        if fallback is not None:
            self.programs[fallback] = ForceProgram(n, nu, problem=fallback, **common)
        self.problem_order = (primary,) if fallback is None else (primary, fallback)
        self.problem = primary

        # Ports and state.
        nx = plant.num_positions() + plant.num_velocities()
        self._state_port = self.DeclareVectorInputPort(name="plant_state", size=nx)
        self._wrench_port = self.DeclareVectorInputPort(name="external_wrench", size=6)
        self._u_index = self.DeclareDiscreteState(np.zeros(nu))
        self._diag_index = self.DeclareAbstractState(AbstractValue.Make(GraspDiagnostics()))
        self._actuation_port = self.DeclareStateOutputPort("actuation", self._u_index)
        self._diagnostics_port = self.DeclareStateOutputPort("diagnostics", self._diag_index)
        self.DeclarePeriodicUnrestrictedUpdateEvent(period_sec=period, offset_sec=0.0, update=self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(update=self._update)
        self.DeclareForcedUnrestrictedUpdateEvent(self._update)

    # ----------------------------------------------------------------------------------------
    def _nominal_grasp(self, contacts, scene_graph, mu) -> GraspModel:
        plant = self._plant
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
            discovery = _baked_discovery_context(plant, scene_graph)
            contacts = find_contacts(plant, discovery, self._object_body)
            if not contacts:
                raise ModelError(
                    f"no hand contact found on '{self._object_body.name()}' at the plant's default positions"
                )
        contacts = list(contacts)
        # Re-evaluate G and H at the default positions from the body-fixed contacts.
        return grasp_from_plant(plant, self._context, self._object_body, mu=mu, contacts=contacts)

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

    # ----------------------------------------------------------------------------------------
    def _update(self, context, state):
        t_start = time.perf_counter()
        plant, ctx = self._plant, self._context
        prev = context.get_abstract_state(self._diag_index).get_value()
        step = prev.step + 1
        t = context.get_time()

        def hold():  # the last command, finite and clipped
            u_prev = np.asarray(context.get_discrete_state(self._u_index).value())
            return np.clip(np.where(np.isfinite(u_prev), u_prev, 0.0), self._clip_lo, self._clip_hi)

        def finish(u, diag_kwargs):
            state.get_mutable_discrete_state(self._u_index).SetFromVector(u)
            diag_kwargs.update(time=t, tau=u, step=step, step_time=time.perf_counter() - t_start)
            diag = GraspDiagnostics._make(diag_kwargs)
            state.get_mutable_abstract_state(self._diag_index).set_value(diag)
            return _SUCCEEDED

        x_state = self._state_port.Eval(context)  # a new (nx,) array
        wrench_connected = self._wrench_port.HasValue(context)
        if not math.isfinite(x_state.sum()):  # NaN or inf anywhere (or an absurd 1e308)
            return finish(hold(), self._failed(STATUS_INVALID, "plant_state has non-finite entries", prev))
        t0 = time.perf_counter()
        plant.SetPositionsAndVelocities(ctx, x_state)
        R_WO = plant.EvalBodyPoseInWorld(ctx, self._object_body).GetAsMatrix34()[:, :3]  # one call, not three
        if wrench_connected:
            w = self._wrench_port.Eval(context)  # a new float array (Eval copies)
        else:
            w = self._weight_A @ R_WO.ravel() + self._weight_c  # = weight_wrench(R_WO, p_BoBcm_B, f_W)
        if not math.isfinite(w.sum()):
            return finish(hold(), self._failed(STATUS_INVALID, "external_wrench has non-finite entries", prev))
        # G = diag(R_WO, R_WO) G_O: the fast basis needs only G_O and R_WO, so G is made when used.
        H = self.kinematics.update_H(ctx)
        G = None if self._frame_basis is not None else self.kinematics.G_at(R_WO)
        if self.gravity_compensation:
            u_g = self._minus_BT @ plant.CalcGravityGeneralizedForces(ctx)
        else:
            u_g = np.zeros(plant.num_actuators())
        t1 = time.perf_counter()
        V_AI = x0 = V_PI = None
        skips = prev.primary_skips_left
        order = self.problem_order[1:] if skips > 0 and len(self.problem_order) > 1 else self.problem_order
        if self._z_form and order[0] == self.problem_order[0]:  # the z-form basis only if Problem 6 is tried
            if self._frame_basis is not None:
                V_AI, x0 = self._frame_basis(R_WO, H, w)  # V_PI only if Problem 5 runs
            else:  # dim U_AI != nu at the nominal grasp: SVDs, fixed dimensions
                V_AI, x0, V_PI = self._bases.problem6_z(G, H, w)
        else:
            if G is None:
                G = self.kinematics.G_at(R_WO)
            V_PI = self._bases(G, H)[3]
        t2 = time.perf_counter()
        statuses, solve_time = [], 0.0
        for problem in order:
            fp = self.programs[problem]
            t_solve = time.perf_counter()
            if fp.form == "z":
                fp.update(G, H, w, V_PI, self.tau_min, self.tau_max, u_g, V_AI=V_AI, x0=x0)
            else:
                if G is None:
                    G = self.kinematics.G_at(R_WO)
                if V_PI is None:
                    V_PI = self._bases(G, H)[3]
                fp.update(G, H, w, V_PI, self.tau_min, self.tau_max, u_g)
            x, success, info, _ = fp.solve(details=False)
            solve_time += time.perf_counter() - t_solve  # update + solve
            statuses.append(f"P{problem}: {info.status}")
            if success and math.isfinite(x.sum()):
                break
        else:
            kwargs = self._failed(STATUS_HOLD, "; ".join(statuses), prev)
            kwargs.update(tau_gravity=u_g, w_ext=w, kinematics_time=t1 - t0, subspace_time=t2 - t1,
                          solve_time=solve_time)
            return finish(hold(), kwargs)
        tau = fp.tau  # H x
        u = tau + u_g
        if not math.isfinite(u.sum()):
            u = np.where(np.isfinite(u), u, hold())
        np.minimum(np.maximum(u, self._clip_lo, out=u), self._clip_hi, out=u)  # u is ours: clipped in place
        primary = problem == self.problem_order[0]
        status = STATUS_OK if primary else STATUS_FALLBACK
        if primary:
            skips_left = 0
        elif skips > 0:  # the primary was skipped this step
            skips_left = skips - 1
        else:  # the primary failed this step and the fallback solved
            skips_left = self.fallback_hold_steps
        cost = fp.cost_at(x) if problem == 5 else math.sqrt(tau @ tau)  # ||H x|| for 4 and 6
        return finish(u, dict(
            status=status, problem=problem, success=True, cost=cost, x=x,
            parts=_LazyParts(self._bases, G if G is not None else partial(self.kinematics.G_at, R_WO), H, x),
            mu_design=fp.mu_design, tau_gravity=u_g, w_ext=w,
            solver_status="; ".join(statuses), kinematics_time=t1 - t0, subspace_time=t2 - t1,
            solve_time=solve_time, consecutive_failures=0, primary_skips_left=skips_left,
        ))

    def _failed(self, status: str, message: str, prev: GraspDiagnostics) -> dict:
        nan = np.full(3 * self.num_contacts, np.nan)
        return dict(status=status, problem=None, success=False, x=nan,
                    parts={k: nan for k in ("AO", "PO", "AI", "PI")}, solver_status=message,
                    consecutive_failures=prev.consecutive_failures + 1)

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
    def set_actuation(self, context, u) -> None:
        """Sets the held actuation (the discrete state) in this system's ``context``, e.g. a
        last-good command to hold if the first solves fail. ``u`` is clipped to the limits."""
        u = np.clip(np.asarray(u, dtype=float).reshape(-1), self._clip_lo, self._clip_hi)
        context.get_mutable_discrete_state(self._u_index).SetFromVector(u)
