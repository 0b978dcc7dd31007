"""What one control step did: :class:`GraspDiagnostics`, the controller's ``diagnostics`` output.

Statuses (``GraspDiagnostics.status``):

* ``"ok"``: the primary problem solved, its residuals passed the check, its torques were applied
  unclipped, every contact of the grasp (the nominal set) exists and the object is within the
  tolerance of its desired pose;
* ``"fallback"``: the primary failed (or is skipped after failing) and the fallback (Problem 5) solved;
* ``"clipped"``: a solve succeeded but its torques were beyond the limits and were clipped;
* ``"held_last"``: every solve failed (or its residuals broke the tolerance); the last good
  command, clipped, is held;
* ``"solver_error"``: as ``"held_last"``, and a solver raised (its message is in ``solver_status``);
* ``"contact_lost"``: a contact of the grasp (the set the tracking finds at the first update, i.e. the
  nominal contacts that touch then; untracked, the nominal contacts) is gone
  (``lost_contacts`` names them); the controller commands force only at the contacts that exist;
* ``"grasp_lost"``: the object is beyond the tolerance from its desired pose, or the contacts
  left are not in force closure, or (untracked) a hand position is more than
  :data:`~drake_grasp.controller_setup.HAND_AWAY` (0.3 rad or m) from ``grasp_positions``
  (``grasp_lost_reason`` says which);
* ``"invalid_input"``: a non-finite or absurd state (|q| or |v| beyond 1e6, a quaternion far from
  unit norm), a non-finite wrench, or a ``geometry_query`` that gives no answer (until it does);
  the last good command is held;
* ``"not_started"``: no update has run yet.

A contact "exists" by the geometry, which is all the controller senses: with contact tracking, it
is within the tracker's drop distance (2 µm of separation by default) at the last sample (every
``tracking_period``); without, the nominal contacts are assumed while the object is near its place
in the grasp. A contact that stops pushing without separating that far (it slides, or lifts by less
than the drop distance) is not "lost": the simulation's own contact forces (the log's
``num_contacts``, the verdict of ``drake-grasp simulate``) are what says whether it pushes.

When several apply, the status is the first of invalid_input, grasp_lost, contact_lost,
solver_error, held_last, clipped, fallback, ok; the flags (``clipped``, ``lost_contacts``,
``grasp_lost``) say all that apply.

Forces follow :mod:`drake_grasp.grasp` (x_i = (t1, t2, n), hand on object, n into the object).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from operator import attrgetter
from types import MappingProxyType

import numpy as np

from drake_grasp._bases import FixedDimensionBases
from drake_grasp._records import array_equality

__all__ = ["STATUSES", "GraspDiagnostics", "LazyParts", "status_of"]

STATUS_OK = "ok"
STATUS_FALLBACK = "fallback"
STATUS_HOLD = "held_last"
STATUS_INVALID = "invalid_input"
STATUS_INIT = "not_started"
STATUS_CLIPPED = "clipped"
STATUS_SOLVER_ERROR = "solver_error"
STATUS_CONTACT_LOST = "contact_lost"
STATUS_GRASP_LOST = "grasp_lost"
STATUSES = (STATUS_OK, STATUS_FALLBACK, STATUS_CLIPPED, STATUS_HOLD, STATUS_SOLVER_ERROR, STATUS_CONTACT_LOST,
            STATUS_GRASP_LOST, STATUS_INVALID, STATUS_INIT)


@array_equality
@dataclass(frozen=True)
class GraspDiagnostics:
    """What one control step did (the ``diagnostics`` output port's value).

    Attributes:
        time: context time of the step [s].
        status: one of :data:`STATUSES` (see the module docstring).
        problem: the problem whose solution is applied (4, 5, 6) or None when holding.
        success: a solve succeeded this step.
        cost: objective at x (NaN when no solve succeeded).
        x: (3n,) the contact forces commanded [N] (hand on object, contact frames): the optimum, plus
            in "torque" mode the restoring force (so ``G x + w_ext = w_restore``); NaN when failed.
        parts: dict "AO", "PO", "AI", "PI" → (3n,) orthogonal parts of x (NaN when failed).
        mu_design: (n,) the friction coefficients of the design cones (``mu / mu_safety``).
        friction_margin: (property) min over contacts of ``mu_design n - |f_t|`` [N] at x
            (>= 0 inside the design cones); NaN when failed.
        tau: (nu,) the actuation output [N·m] (clipped, finite).
        tau_gravity: (nu,) the gravity-compensation part ``u_g`` [N·m].
        w_ext: (6,) the external wrench used ``[torque; force]`` about the object origin, in W.
        w_design: (6,) the wrench the programs balanced, same frame: ``w_ext - w_restore`` in "wrench"
            mode (the restoring wrench taken off), ``w_ext`` in "torque" mode (added to their optimum after).
        w_restore: (6,) the regulator's restoring wrench the hand adds on the object, same frame.
        restore_scale: the factor (0..1) the restoring force was scaled by to stay in the cones
            and torque limits (1: in full).
        restore_mode: how the restoring wrench was applied this step, "torque" or "wrench" (the
            controller's ``regulation_mode``; with "switch", the one it switched to); "" without
            regulation or when no force step ran.
        position_error: distance of the object origin from its desired position [m].
        angle_error: angle of the object's rotation from its desired orientation [rad].
        contact_names: names of the contacts the step commanded force at (the tracked set).
        lost_contacts: names of the grasp's contacts that are gone (the grasp's contacts: the
            nominal ones, or with tracking those the first update found touching).
        clipped: the command was clipped at the torque limits (beyond the residual tolerance).
        grasp_lost: the grasp is lost; grasp_lost_reason: why ("" when not).
        rebuilds: program rebuilds so far in this Context (contact-set changes).
        tracking_time: wall time of this step's contact tracking and any rebuild [s] (0 between
            tracking steps).
        solver_status: the solver's status string(s) this step.
        kinematics_time: wall time for the plant context, G, H and gravity [s].
        subspace_time: wall time for V_PI (and the bases of the parts) [s].
        solve_time: wall time of the coefficient updates and solves [s].
        step_time: wall time of the whole update [s].
        step: number of updates run so far (1 after the first).
        consecutive_failures: steps in a row without a successful solve.
        primary_skips_left: steps for which the primary problem (6 under "auto") is skipped
            after it failed and the fallback (5) solved; 0 when the primary is tried.
        solve_skipped: with the controller's ``solve_skipping``, the previous Problem 6 optimum (or
            its update on the previous active set) was applied instead of a solve: certified
            feasible and within ``skip_force_bound`` [N] / ``skip_torque_bound`` [N·m] of this
            step's optimum (:mod:`drake_grasp.skipping`). A kept step counts as "ok" (the optimum
            within the stated tolerance).
        skip_reason: the skipper's reason ("kept", "refined", or why it solved: "first", "jump",
            "max_skip_steps", "infeasible", "force_bound", ...); "" without skipping.
        x_pred: (3n,) with the controller's ``robust``, the compliance model's predicted total
            contact force for the commanded x (whose cones the robust Problem 6 constrains) [N];
            empty otherwise (and on a fallback step).
    """

    time: float = 0.0
    status: str = STATUS_INIT
    problem: int | None = None
    success: bool = False
    cost: float = float("nan")
    x: np.ndarray = field(default_factory=lambda: np.zeros(0))
    parts: Mapping = field(default_factory=dict)
    mu_design: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tau_gravity: np.ndarray = field(default_factory=lambda: np.zeros(0))
    w_ext: np.ndarray = field(default_factory=lambda: np.zeros(6))
    solver_status: str = ""
    kinematics_time: float = field(default=0.0, compare=False)  # wall clock: not part of ==
    subspace_time: float = field(default=0.0, compare=False)  # wall clock: not part of ==
    solve_time: float = field(default=0.0, compare=False)  # wall clock: not part of ==
    step_time: float = field(default=0.0, compare=False)  # wall clock: not part of ==
    step: int = 0
    consecutive_failures: int = 0
    primary_skips_left: int = 0
    w_design: np.ndarray = field(default_factory=lambda: np.zeros(6))
    w_restore: np.ndarray = field(default_factory=lambda: np.zeros(6))
    position_error: float = 0.0
    angle_error: float = 0.0
    contact_names: tuple = ()
    lost_contacts: tuple = ()
    clipped: bool = False
    grasp_lost: bool = False
    grasp_lost_reason: str = ""
    rebuilds: int = 0
    tracking_time: float = field(default=0.0, compare=False)  # wall clock: not part of ==
    restore_scale: float = 1.0
    restore_mode: str = ""
    solve_skipped: bool = False
    skip_reason: str = ""
    skip_force_bound: float = float("nan")
    skip_torque_bound: float = float("nan")
    x_pred: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def from_fields(cls, values: Mapping) -> GraspDiagnostics:
        """``GraspDiagnostics(**values)`` without the dataclass ``__init__`` (33 keyword arguments
        set one by one cost more than the rest of the construction): the same fields and values,
        the same read-only arrays (a field not in ``values`` gets its default; the defaults'
        arrays are made once and shared, read-only); the controller makes one each step this way.

        Raises:
            TypeError: a key that is not a field (as the constructor would).
        """
        if not values.keys() <= _FIELD_NAMES:
            raise TypeError(f"GraspDiagnostics got unexpected fields {sorted(values.keys() - _FIELD_NAMES)}")
        obj = object.__new__(cls)
        attrs = obj.__dict__
        attrs.update(_BASE)  # the defaults, the factories' values made once (read-only, so shared)
        attrs.update(values)
        obj.__post_init__()
        return obj

    def __post_init__(self):
        if isinstance(self.parts, dict):  # a LazyParts is read-only already
            for value in self.parts.values():
                if isinstance(value, np.ndarray):
                    value.setflags(write=False)
            object.__setattr__(self, "parts", MappingProxyType(self.parts))
        for value in _ARRAY_FIELDS(self):
            if isinstance(value, np.ndarray):
                value.setflags(False)  # write=False (positional: numpy parses a keyword at twice the cost)

    @property
    def friction_margin(self) -> float:
        """min over contacts of ``mu_design n - |f_t|`` [N] at x; NaN without a solution."""
        x = self.x
        if x.size == 0 or x.size != 3 * self.mu_design.size or not np.isfinite(x).all():
            return float("nan")
        return float((self.mu_design * x[2::3] - np.hypot(x[0::3], x[1::3])).min())

    def __deepcopy__(self, memo):
        # Immutable (frozen, read-only arrays, read-only parts): a copy would equal the original,
        # so copying returns it, as Python's own immutable types do. Drake copies abstract state
        # on every unrestricted update; a real deep copy costs more than the rest of the step's
        # bookkeeping together (benchmarks/README.md).
        return self

    def __copy__(self):
        return self


_FIELD_NAMES = frozenset(f.name for f in fields(GraspDiagnostics))
# The array fields __post_init__ makes read-only (one C call gets them all).
_ARRAY_FIELDS = attrgetter("x", "tau", "tau_gravity", "w_ext", "mu_design", "w_design", "w_restore", "x_pred")
# Every field's default for from_fields; the factory-made ones once, read-only (as __post_init__ leaves
# them), so each diagnostics object can share them.
_BASE = vars(GraspDiagnostics()).copy()


class LazyParts(Mapping):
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


def status_of(base: str, *, clipped: bool, lost_contacts: tuple, grasp_lost: bool) -> str:
    """The step's status from the solve's own (``base``) and the flags (precedence in the module docstring)."""
    if base == STATUS_INVALID:
        return base
    if grasp_lost:
        return STATUS_GRASP_LOST
    if lost_contacts:
        return STATUS_CONTACT_LOST
    if base in (STATUS_SOLVER_ERROR, STATUS_HOLD):
        return base
    if clipped:
        return STATUS_CLIPPED
    return base
