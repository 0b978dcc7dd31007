"""The controller's plans per contact set: :class:`ControlPlan` (:func:`make_plan`) and
:class:`ContactPlans`, a memo of ForceSteps and the tracking step.

A :class:`ControlPlan` is everything built once for one contact set: the per-step kinematics
(:class:`~drake_grasp.kinematics.ContactKinematics`), the fixed-dimension bases and the
built-once programs (Problem 6 and its Problem 5 fallback, or one named problem), with the
solve skipper and the robust step when asked for. The controller builds one for its nominal
contacts and, when contact tracking (:mod:`drake_grasp.tracking`) changes the set, one for the
new set (only then, so the per-step path builds no program): :class:`ContactPlans` makes it
on first use (a rebuild, counted by the controller) and keeps it for when the set comes back.
Which set a Context is on lives in that Context. The cache is keyed by the contacts' names. A set
of the nominal contacts only (some of them lost, the common case) is planned at the grasp
positions with the nominal contacts: the same plan whichever Context meets it first, and where.
A set with a contact the nominal grasp does not have is planned at the positions where it first
appears, in whichever Context meets it first, and reused by every Context of the controller and
when it comes back (with the points of that first appearance). So a trajectory that meets such a
set can depend on what other Contexts of the same controller met before (a framework user: 4.6e-13
in the state and 2.1e-11 N·m in the torques; before the nominal subsets were planned at the grasp,
a Shadow user's sample after another ended 0.86 µm and 3.2e-3 N·m apart); one controller per sample
keeps Monte Carlo runs bitwise reproducible.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_grasp._bases import FixedDimensionBases, ObjectFrameBasis
from drake_grasp.analysis import active_force_closure, force_closure
from drake_grasp.contacts import grasp_from_plant
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.force_step import DEFAULT_SOLVER_OPTIONS, ForceStep, StepSettings
from drake_grasp.grasp import GraspModel
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.programs import ForceProgram, ReducedForceProgram
from drake_grasp.regulation import torque_unreachable
from drake_grasp.robust import RobustStep
from drake_grasp.skipping import SolveSkipper
from drake_grasp.subspaces import decompose

__all__ = ["ContactPlans", "ControlPlan", "make_plan"]


@dataclass(frozen=True)
class ControlPlan:
    """What a controller builds once for one contact set (see the module docstring).

    Attributes:
        contacts: the contacts (tuple of :class:`~drake_grasp.contacts.Contact`), in the order of x.
        grasp: the GraspModel at the configuration the plan was built in.
        kinematics, subspaces, bases, frame_basis: per-step G and H, and the bases.
        programs: {problem: program}; problem_order: (primary,) or (primary, fallback).
        closure: the active-closure test of ``problem="auto"`` (or None).
        force_closed: the contact set is in force closure with the true mu (Proposition 1).
        solver_options: the options the programs got.
        active_wrench_map: (6, 6) ``A_O = G_O P_AO G_O^+`` in the object frame: the part of a
            wrench the hand produces with ACTIVE object forces (U_AO), along the oblique split
            ``w = G x_AO + G x_PO``. The regulator's restoring wrench goes through it: a passive
            direction (U_PO, e.g. the palm pushing the object up) cannot be commanded, and asking
            for it would only wind up the integrator and push Problem 6 out of its cones.
        skipper: the :class:`~drake_grasp.skipping.SolveSkipper` of the primary Problem 6 (the
            controller's ``solve_skipping``), or None: solve every step.
        robust: the :class:`~drake_grasp.robust.RobustStep` that replaces the primary Problem 6
            (the controller's ``robust``: cones on the predicted total force), or None.
        restore_unreachable: (6, k) the wrench directions, in the object frame, that the finger
            torques do not make at the plan's grasp (:func:`~drake_grasp.regulation.torque_unreachable`):
            the torque-made restoring force leaves them out.
    """

    contacts: tuple
    grasp: GraspModel
    kinematics: ContactKinematics
    subspaces: object
    bases: FixedDimensionBases
    frame_basis: ObjectFrameBasis | None
    programs: dict
    problem_order: tuple
    closure: object
    force_closed: bool
    solver_options: dict
    active_wrench_map: np.ndarray
    skipper: SolveSkipper | None = None
    robust: RobustStep | None = None
    restore_unreachable: np.ndarray | None = None

    @property
    def contact_names(self) -> tuple:
        return tuple(c.name for c in self.contacts)

    @property
    def build_count(self) -> int:
        return sum(fp.build_count for fp in self.programs.values())


def make_plan(plant: MultibodyPlant, plant_context, object_body, contacts, *, actuation, problem, solver,
              solver_options, weights, mu_safety, min_normal_force, fast, torque_limited, mu=None,
              grasp: GraspModel | None = None, skipping: dict | None = None, robust: dict | None = None,
              scene_graph=None, strict: bool = True) -> ControlPlan:
    """Builds the plan of a contact set at the positions of ``plant_context``.

    Args:
        contacts: a non-empty sequence of Contact. grasp: their grasp already made (else made here).
        actuation: (nu, nv) map from generalized forces to actuator torques (couplings).
        skipping: keyword arguments of :class:`~drake_grasp.skipping.SolveSkipper` (None: solve
            every step). Applies when the primary program is the reduced Problem 6; its squeeze
            direction comes from this grasp's basis, and ``carry`` is "z" on the object-frame
            basis (columns continuous in time) and "x" on the SVD one, unless given.
        robust: keyword arguments of :meth:`GraspCompliance.from_plant
            <drake_grasp.compliance.GraspCompliance.from_plant>` (None: the paper's Problem 6): the
            primary reduced Problem 6 is replaced by a :class:`~drake_grasp.robust.RobustStep` on
            this set's compliance (read from the plant's contact parameters through
            ``scene_graph`` or the context's geometry query). ``strict=False`` (a tracked set): a
            compliance that cannot be made leaves the plan with the plain Problem 6.
        Others: the controller's settings (see :class:`~drake_grasp.controller.WholeHandGraspController`).
    """
    contacts = tuple(contacts)
    if grasp is None:
        grasp = grasp_from_plant(plant, plant_context, object_body, mu=mu, contacts=list(contacts))
    kinematics = ContactKinematics.from_grasp(plant, object_body, grasp, actuation=actuation)
    grasp = kinematics.grasp(plant_context)  # H with the couplings
    nu = grasp.num_actuators
    sub = decompose(grasp)
    bases = FixedDimensionBases(sub.rank_G, sub.V_PO.shape[1], sub.V_PI.shape[1])
    if solver_options is None:
        solver_options = DEFAULT_SOLVER_OPTIONS.get(str(solver).lower(), {})
    if not isinstance(solver_options, Mapping):
        raise GraspInputError(f"solver_options must be a dict of option names to values; got {solver_options!r}")
    solver_options = dict(solver_options)
    mu_arr = np.array(grasp.mu)
    closed = force_closure(grasp, subspaces=sub).closed
    if problem == "auto":
        closure = active_force_closure(grasp.with_mu(mu_arr / mu_safety), subspaces=sub)
        primary, fallback = (6, 5) if closure.closed else (5, None)
    else:
        closure = None
        primary, fallback = int(problem), None
    common = dict(solver=solver, solver_options=solver_options, mu=mu_arr, mu_safety=mu_safety,
                  min_normal_force=min_normal_force, fast=fast, torque_limits=torque_limited,
                  num_passive_internal=sub.V_PI.shape[1])
    # The reduced form needs Lorentz cones (Clarabel/SCS) and rank G = 6; the cheap basis (constant
    # projector onto Ker G in the object frame) applies when dim U_AI = nu at the plan's grasp (else
    # SVDs every step). Idle actuators (zero rows of H) are left out of the basis.
    active = np.flatnonzero(np.abs(grasp.H).max(axis=1) > 0) if grasp.H.size else np.zeros(0, dtype=int)
    frame_basis = None
    if sub.rank_G == 6 and active.size and sub.V_AI.shape[1] == active.size:
        candidate = ObjectFrameBasis(kinematics.G_O, grasp.H, rows=None if active.size == nu else active)
        if candidate.full_rank(grasp.H):
            frame_basis = candidate
    reduced = fast and primary == 6 and sub.rank_G == 6 and str(solver).lower() != "csdp" and sub.V_AI.shape[1]
    n = grasp.num_contacts
    programs = {primary: ReducedForceProgram(n, nu, num_active_internal=sub.V_AI.shape[1], **common) if reduced
                else ForceProgram(n, nu, problem=primary, weights=weights, **common)}
    if fallback is not None:
        programs[fallback] = ForceProgram(n, nu, problem=fallback, weights=weights, **common)
    order = (primary,) if fallback is None else (primary, fallback)
    G_O = kinematics.G_O
    active_map = G_O @ sub.V_AO @ (sub.V_AO.T @ np.linalg.pinv(G_O))
    skipper = None
    if skipping is not None and isinstance(programs[primary], ReducedForceProgram):
        R_WO = plant.EvalBodyPoseInWorld(plant_context, object_body).rotation().matrix()
        skipper = _make_skipper(programs[primary], R_WO, grasp, frame_basis, bases, active, dict(skipping))
    robust_step = None
    if robust is not None and isinstance(programs[primary], ReducedForceProgram):
        robust_step = _make_robust(plant, plant_context, object_body, grasp, robust, scene_graph, strict,
                                   mu_safety=mu_safety, min_normal_force=min_normal_force, solver=solver,
                                   solver_options=solver_options, fast=fast, torque_limits=torque_limited)
    return ControlPlan(contacts, grasp, kinematics, sub, bases, frame_basis, programs, order, closure, closed,
                       solver_options, active_map, skipper, robust_step, torque_unreachable(G_O, grasp.H))


def _make_robust(plant, plant_context, object_body, grasp, kwargs, scene_graph, strict, **settings):
    """The plan's RobustStep on this grasp's compliance (None when not strict and it cannot be made)."""
    from drake_grasp.compliance import GraspCompliance  # compliance builds on contacts and SAP's parameters

    try:
        compliance = GraspCompliance.from_plant(plant, plant_context, grasp, object_body=object_body,
                                                scene_graph=scene_graph, **kwargs)
        return RobustStep(grasp, compliance, **settings)
    except (ModelError, GraspInputError) as exc:
        if strict:
            raise type(exc)(f"robust: {exc}") from exc
        return None


def _make_skipper(program, R_WO, grasp, frame_basis, bases, active, kwargs) -> SolveSkipper:
    """The plan's SolveSkipper: V_nominal in the coordinates the steps' V will have (the same basis
    at this grasp), the certificate on the actuators with contacts (idle rows of H carry no torque)."""
    w0 = np.zeros(6)
    if frame_basis is not None:
        V = frame_basis(R_WO, grasp.H, w0)[0]
        kwargs.setdefault("carry", "z")
    else:
        V = bases.problem6_z(grasp.G, grasp.H, w0)[0]
        kwargs.setdefault("carry", "x")  # SVD columns may rotate or flip between steps
    if active.size < grasp.num_actuators:
        kwargs.setdefault("rows", active)
    return SolveSkipper(program, V_nominal=V, **kwargs)



class ContactPlans:
    """The controller's ForceStep per contact set (built on first use: a rebuild) and its tracking.

    The cache is a memo keyed by the set's names (see the module docstring), not loop memory: which
    set a Context is on lives in that Context. Args: the shared :class:`StepSettings`, a
    :class:`~drake_grasp.tracking.ContactTracker`, the keyword arguments of :func:`make_plan`
    (``mu`` included) and the nominal set's ForceStep.
    """

    def __init__(self, settings: StepSettings, tracker, plan_args: dict, nominal: ForceStep, grasp_positions=None):
        self.settings, self.tracker, self.plan_args, self.nominal = settings, tracker, plan_args, nominal
        self.plant = settings.plant
        self.context = self.plant.CreateDefaultContext()  # scratch of the tracking steps and rebuilds
        # A set of nominal contacts only is planned at the grasp, with the nominal contacts: the same
        # plan whichever Context meets it first and wherever (grasp_positions None: where it appears).
        self.grasp_context = None
        if grasp_positions is not None and nominal.plan is not None:
            self.grasp_context = self.plant.CreateDefaultContext()
            self.plant.SetPositions(self.grasp_context, grasp_positions)
        self.nominal_contacts = {} if nominal.plan is None else {c.name: c for c in nominal.plan.contacts}
        self.steps = {frozenset(nominal.plan.contact_names): nominal}
        self.tracking_failed = 0  # tracking steps without an answer (a scratch count, for the warning)

    @property
    def build_count(self) -> int:
        return sum(fp.build_count for step in self.steps.values() for fp in step.programs.values())

    def track(self, query, x_state, contact_set):
        """The next contact set from a QueryObject at ``x_state`` (None: unchanged; a str: no answer, why).

        The signed distances decide most steps alone (:meth:`ContactTracker.unchanged`); the
        scratch context gets ``x_state`` (for the contacts and a new set's plan) only when they do not.
        """
        try:  # the query itself, not a copy fixed into the context (copying one costs ~1.5-3 ms)
            if self.tracker.unchanged(query, contact_set):
                return None
            self.plant.SetPositionsAndVelocities(self.context, x_state)
            return self.tracker.track(query, self.context, contact_set)
        except (RuntimeError, ValueError, ModelError) as exc:
            if not self.tracking_failed:  # once: the steps go on with the set they have
                warnings.warn(f"contact tracking got no answer from geometry_query ({str(exc).splitlines()[0]}); "
                              "the controller holds its last command (invalid_input) until it answers", stacklevel=2)
            self.tracking_failed += 1
            return f"geometry_query gave no answer ({str(exc).splitlines()[0]}; is it this plant's SceneGraph's?)"

    def step_for(self, contact_set) -> ForceStep:
        """The ForceStep of ``contact_set`` (a :class:`~drake_grasp.tracking.ContactSet`), its plan
        made at the last tracked positions on first use; a set that cannot be planned (or no
        contact) gets a ForceStep without a plan, whose ``message`` says why."""
        step_fn = self.steps.get(contact_set.key)
        if step_fn is None:
            key = contact_set.key
            plan, message = None, "no contacts"
            if len(contact_set):
                context, contacts = self.context, contact_set.contacts
                if self.grasp_context is not None and all(  # the same pairs: names and geometries
                        (n := self.nominal_contacts.get(c.name)) is not None and n.hand_geometry == c.hand_geometry
                        and n.object_geometry == c.object_geometry for c in contact_set.contacts):
                    context, contacts = self.grasp_context, [self.nominal_contacts[n] for n in contact_set.names]
                try:
                    plan = make_plan(self.plant, context, self.settings.object_body, contacts, strict=False,
                                     **self.plan_args)
                except (RuntimeError, ValueError, ModelError, GraspInputError, np.linalg.LinAlgError) as exc:
                    message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            step_fn = ForceStep(self.settings, plan, message)
            self.steps[key] = step_fn
        return step_fn
