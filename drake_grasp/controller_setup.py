"""Construction helpers of :class:`~drake_grasp.controller.WholeHandGraspController`.

Argument checks (each names the argument), the nominal grasp and its discovery context, the
object impedance from the object's inertia, and the check of a plant state before the update
uses it. Conventions as in :mod:`drake_grasp.controller`.
"""

from __future__ import annotations

import math
import numbers
import warnings
from collections.abc import Mapping

import numpy as np
from pydrake.geometry import SceneGraph
from pydrake.multibody.plant import MultibodyPlant

from drake_grasp.contacts import Contact, find_contacts, grasp_from_plant
from drake_grasp.errors import GraspInputError, ModelError, check_choice
from drake_grasp.grasp import GraspModel, real_number
from drake_grasp.regulation import ObjectImpedance, impedance_gains, rotation_error
from drake_grasp.scene import resolve_body

__all__ = ["ABSURD", "AUTO_SQUEEZE_FRACTION", "HAND_AWAY", "HandPositions", "auto_squeeze_limit",
           "baked_discovery_context", "check_context", "check_number", "check_nominal", "check_pair",
           "check_solver_runs", "free_object", "grasp_positions", "invalid_state", "make_regulator", "nominal_grasp",
           "pose_errors", "torque_limits"]

ABSURD = 1e6  # |q| or |v| beyond this is not a state (Drake aborts the process on ~1e154 m)
_ABSURD2 = ABSURD * ABSURD
# Untracked, a hand position this far from grasp_positions [rad or m] means the nominal contacts are not where
# the controller assumes (a controller made for another grasp read "ok"); measured holds and pushes moved the
# hands' joints by at most 0.124 rad (the Shadow hand under an unknown 5 N push).
HAND_AWAY = 0.3


def check_context(system, context, message: str) -> None:
    """A ModelError with ``message`` unless ``context`` is a context of ``system`` (the wrong one had
    ended the process from C++)."""
    try:
        system.ValidateContext(context)
    except (RuntimeError, TypeError) as exc:
        raise ModelError(message) from exc


class HandPositions:
    """The hand's rows of the plant positions (every position but the object's) and their grasp values."""

    def __init__(self, plant, object_body, q_grasp):
        q_obj = object_body.floating_positions_start()
        self.rows = np.array([i for i in range(plant.num_positions()) if not q_obj <= i < q_obj + 7], dtype=int)
        self.q_grasp = np.asarray(q_grasp, dtype=float)[self.rows]

    def away(self, x_state) -> str:
        """Why the hand is not at its grasp ('' when every position is within HAND_AWAY of it)."""
        if not self.rows.size:
            return ""
        d = np.abs(x_state[self.rows] - self.q_grasp)
        k = int(d.argmax())
        return "" if d[k] <= HAND_AWAY else (f"hand position {int(self.rows[k])} is {d[k]:.2f} from grasp_positions "
                                             "(untracked: the nominal contacts are not where assumed)")

# min_normal_force="auto": this fraction of the largest squeeze the primary problem admits at the
# nominal grasp. The rest of the torque range is left to the pose regulation and known pushes.
AUTO_SQUEEZE_FRACTION = 0.8

# regulation_bandwidth="auto": ω = AUTO_BANDWIDTH_PER_RATE / period, at most the cap (250 rad/s at 1 and
# 2 ms, below the contact mode); a given ω beyond BANDWIDTH_WARN / period warns. Measured on the paper
# hand under an unknown +z 15 N push at 5 and 10 ms periods (plant step = period): only ω·period = 1
# held the sphere, 0.5 (this default) and 0.25 lost it (README).
AUTO_BANDWIDTH_PER_RATE, AUTO_BANDWIDTH_CAP, BANDWIDTH_WARN = 0.5, 250.0, 1.0


def free_object(plant: MultibodyPlant, object_body):
    """The object body (a name or a body of ``plant``), checked to be a free body with a quaternion."""
    body = resolve_body(plant, object_body)  # (a body of this plant, or a ModelError)
    if not (body.is_floating_base_body() and body.has_quaternion_dofs()):
        raise ModelError(f"object_body '{body.name()}' must be a free body (a quaternion floating base, Drake's "
                         f"default for an unjointed body); it is welded or jointed to the plant")
    return body


def pose_errors(x_state, q_start: int, desired, q_grasp) -> tuple[float, float]:
    """(position [m], angle [rad]) of the object from ``desired`` ([p; quat]) or, if None, from its pose in
    ``q_grasp`` (the grasp's positions); ``q_start``: where its quaternion starts in the positions."""
    quat, p = x_state[q_start : q_start + 4], x_state[q_start + 4 : q_start + 7]
    if desired is None:
        p_des, quat_des = q_grasp[q_start + 4 : q_start + 7], q_grasp[q_start : q_start + 4]
    else:
        p_des, quat_des = desired[:3], desired[3:]
    return math.dist(p, p_des), float(np.linalg.norm(rotation_error(quat, quat_des)))


def auto_squeeze_limit(plant, context, body, plan, tau_min, tau_max, actuation, gravity_compensation,
                       mu_safety) -> float:
    """The largest min normal force [N] the plan's primary problem admits at the positions of
    ``context`` under the object's weight, the torque limits and the gravity compensation
    (:func:`~drake_grasp.analysis.squeeze_limit`); 0 when it is infeasible even without one.

    Raises:
        GraspInputError: no torque limit bounds the squeeze (``"auto"`` has nothing to scale).
    """
    from drake_grasp.analysis import squeeze_limit  # (analysis imports no controller module)
    from drake_grasp.scene import object_weight_wrench

    w = object_weight_wrench(plant, context, body)
    u_g = -np.asarray(actuation) @ plant.CalcGravityGeneralizedForces(context) if gravity_compensation else None
    grasp = plan.grasp.with_limits(tau_min, tau_max)
    limit = squeeze_limit(grasp, w, plan.problem_order[0], mu_safety=mu_safety, tau_offset=u_g)
    if limit == math.inf:
        raise GraspInputError('min_normal_force="auto" needs torque limits (torque_limits= or the model\'s '
                              'effort limits): without them no squeeze is too large')
    if math.isnan(limit):
        raise GraspInputError('min_normal_force="auto": the squeeze limit is unknown (the solve without a squeeze '
                              'failed, not infeasible); give min_normal_force a number [N]')
    return max(limit, 0.0)


def baked_discovery_context(plant: MultibodyPlant, scene_graph, q):
    """A plant context at positions q whose geometry-query port holds a baked QueryObject."""
    plant_context = plant.CreateDefaultContext()
    plant.SetPositions(plant_context, q)
    sg_context = scene_graph.CreateDefaultContext()
    poses = plant.get_geometry_pose_output_port().Eval(plant_context)
    try:
        port = scene_graph.get_source_pose_port(plant.get_source_id())
    except (RuntimeError, AttributeError, TypeError) as exc:
        raise ModelError("scene_graph must be the SceneGraph the plant registered its geometry with") from exc
    port.FixValue(sg_context, poses)
    query = scene_graph.get_query_output_port().Eval(sg_context)
    plant.get_geometry_query_input_port().FixValue(plant_context, query)  # a copy is "baked"
    return plant_context


def check_number(name: str, value, *, allow_zero: bool, unit: str = "", at_least: float = 0.0) -> float:
    """A finite number >= 0 (or > 0) and >= ``at_least``, else a GraspInputError naming it."""
    value = real_number(name, value, unit)  # float(True) is 1.0, float("2") 2.0: not what was meant
    if not (math.isfinite(value) and (value >= 0 if allow_zero else value > 0)):
        raise GraspInputError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}{unit}; got {value!r}")
    if value < at_least:  # (a period of 1e-9 s updated 1e6 times a plant step: a hang)
        raise GraspInputError(f"{name} must be at least {at_least:g}{unit}; got {value!r}")
    return value


def check_count(name: str, value) -> int:
    """An integer >= 0 (an integral float allowed), else a GraspInputError naming it (inf: OverflowError before)."""
    ok = not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating)) \
        and math.isfinite(value) and int(value) == value and value >= 0
    if not ok:
        raise GraspInputError(f"{name} must be an integer >= 0; got {value!r}")
    return int(value)


def check_problem(problem):
    """'auto', 4, 5 or 6 (an array compared element-wise before: a raw ValueError)."""
    if isinstance(problem, bool) or not isinstance(problem, (str, int, np.integer)) or problem not in ("auto", 4, 5, 6):
        raise GraspInputError(f"problem must be 'auto', 4, 5 or 6; got {problem!r}")
    return problem


def check_couplings(couplings) -> tuple:
    """Couplings as Coupling objects: Couplings (e.g. a HandScene's ``scene.couplings``) or ``(joint0, joint1,
    ratio[, offset])`` tuples, as the rest of the API takes them (hands.as_couplings)."""
    from drake_grasp.hands import as_couplings  # (hands builds on scenes, as this module does)

    try:
        items = tuple(couplings or ())
    except TypeError:
        raise GraspInputError(f"couplings must be a sequence of Coupling or (joint0, joint1, ratio[, offset]); got "
                              f"{couplings!r}") from None
    try:
        return as_couplings(items)
    except ModelError as exc:
        raise GraspInputError(str(exc)) from None


def torque_limits(torque_limits, grasp: GraspModel, nu: int):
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
    if not np.all((lo <= 0) & (hi >= 0)):  # ([1, 2] is read as every actuator's window 1..2 N·m, not two limits)
        warnings.warn(f"torque_limits: the windows [tau_min, tau_max] of actuators "
                      f"{np.flatnonzero((lo > 0) | (hi < 0)).tolist()} exclude 0 N·m (every torque clipped into "
                      f"them); got tau_min {lo.tolist()}, tau_max {hi.tolist()}", stacklevel=3)
    beyond = np.flatnonzero((lo < grasp.tau_min) | (hi > grasp.tau_max))
    if beyond.size:
        warnings.warn(f"torque_limits beyond the model's effort limits at actuators {beyond.tolist()} "
                      f"(model {grasp.tau_min[beyond].tolist()} .. {grasp.tau_max[beyond].tolist()} N·m): the plant "
                      f"clips its actuation to those, so commanded torques beyond them are not applied", stacklevel=3)
    return lo, hi


def check_solver_runs(plan) -> None:
    """One solve at the nominal grasp: options the solver rejects are a constructor error."""
    for fp in plan.programs.values():
        message = fp.check_options()
        if message is not None:
            raise GraspInputError(f"solver_options rejected: {message}")


def check_nominal_step(step_fn, plant: MultibodyPlant, q) -> None:
    """One force step at the nominal grasp (positions ``q``, at rest, under the weight): a warning when its
    primary problem does not solve there (solver settings that cannot converge, e.g. max_iter 0, or torque
    limits the weight alone breaks). Such a controller only falls back and holds; it said so only per step."""
    x = np.concatenate([q, np.zeros(plant.num_velocities())])
    _, fields, *_ = step_fn(x, None, None, 0, [0, 0], None)
    if fields["status"] != "ok":
        warnings.warn(f"at the nominal grasp under the weight the controller's step is {fields['status']!r} "
                      f"({fields.get('solver_status', '')}): it will not apply the optimum there", stacklevel=3)


def check_nominal(plan, mu_safety: float, free_joints=()) -> None:
    """Warnings a user should see at construction: a nominal grasp not in force closure, cones widened,
    hand joints with neither an actuator nor a coupling (the controller's H has no row for them: welded)."""
    if free_joints:
        warnings.warn(f"joints {list(free_joints)} have no actuator and no coupling: the controller treats them as "
                      f"welded (a tendon-coupled hand needs couplings=, e.g. a HandScene's scene.couplings)",
                      stacklevel=3)
    if not plan.force_closed:
        warnings.warn(f"the nominal contacts {list(plan.contact_names)} are not in force closure (Proposition 1): "
                      f"the grasp cannot resist every wrench; are grasp_positions / the plant's default positions "
                      f"the grasp's?", stacklevel=3)
    if mu_safety < 1.0:
        warnings.warn(f"mu_safety={mu_safety:g} < 1 widens the friction cones beyond the contacts' friction: "
                      f"the commanded forces may slide", stacklevel=3)


def grasp_positions(plant: MultibodyPlant, q) -> np.ndarray:
    if q is None:
        return plant.GetDefaultPositions()
    try:
        q = np.asarray(q, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GraspInputError(f"grasp_positions must be numeric ({plant.num_positions()},); got {q!r}") from None
    if q.shape != (plant.num_positions(),) or not np.abs(q).max(initial=0.0) < ABSURD:
        raise GraspInputError(f"grasp_positions must be finite, within {ABSURD:g}, with shape "
                              f"({plant.num_positions()},); got shape {q.shape}")
    for index in plant.GetFloatingBaseBodies():
        body = plant.get_body(index)
        i = body.floating_positions_start()
        if body.has_quaternion_dofs() and not np.linalg.norm(q[i : i + 4]) > 1e-6:
            raise GraspInputError(f"grasp_positions: the quaternion of '{body.name()}' (entries {i}..{i + 3}) is zero")
    return q


def nominal_grasp(plant: MultibodyPlant, plant_context, object_body, contacts, scene_graph, mu,
                  distance_tol: float) -> GraspModel:
    """The grasp at the plant's default positions from the given or discovered contacts (pairs within
    ``distance_tol`` [m]: the tracker's drop distance, so a gap the first tracked step would drop,
    e.g. a closed hand's phalanx 0.2 mm short of the object, is not a nominal contact either)."""
    if isinstance(contacts, GraspModel):
        if contacts.contacts is None or not all(isinstance(c, Contact) for c in contacts.contacts):
            raise ModelError("contacts= GraspModel must come from grasp_from_plant (with .contacts)")
        contacts = contacts.contacts
    if scene_graph is not None and not isinstance(scene_graph, SceneGraph):
        raise ModelError(f"scene_graph must be the plant's SceneGraph; got {type(scene_graph).__name__}")
    if contacts is None:
        if scene_graph is None:
            raise ModelError(
                "WholeHandGraspController needs contacts= (a GraspModel from grasp_from_plant or a list of "
                "Contact) or scene_graph= to discover them at the plant's default positions"
            )
        q = plant.GetPositions(plant_context)
        contacts = find_contacts(plant, baked_discovery_context(plant, scene_graph, q), object_body,
                                 distance_tol=distance_tol)
        if not contacts:
            raise ModelError(f"no hand contact within {distance_tol:g} m of '{object_body.name()}' at the grasp "
                             "positions")
    # Re-evaluate G and H at the grasp positions from the body-fixed contacts.
    return grasp_from_plant(plant, plant_context, object_body, mu=mu, contacts=list(contacts))


def invalid_state(x_state, q_object: int) -> str | None:
    """Why ``x_state`` is not a state the update can use, or None (``q_object``: where the object's
    quaternion starts in it; checked with the regulation on or off)."""
    # One dot product first: ||x||^2 <= ABSURD^2 means every entry is finite and within ABSURD
    # (NaN and overflow fail the comparison); only otherwise the entries are looked at.
    with np.errstate(over="ignore", invalid="ignore"):  # (an overflow is the answer, not a warning)
        square = float(x_state @ x_state)
    if not square <= _ABSURD2:
        largest = float(np.abs(x_state).max())
        if not math.isfinite(largest):
            return "plant_state has non-finite entries"
        if largest > ABSURD:
            return f"plant_state has entries beyond {ABSURD:g} (not a physical state)"
    quat = x_state[q_object : q_object + 4]
    nq = math.sqrt(float(quat @ quat))
    if not 0.5 < nq < 2.0:
        return f"plant_state: the object's quaternion has norm {nq:.3g} (not a rotation)"
    return None


def restore_mu_safety(value, robust, mu_safety: float) -> float:
    """The controller's ``regulation_mu_safety``: None gives 1 (the true cones), or ``mu_safety / 1.05``
    with ``robust``; else a number in [1, mu_safety] (between the true and the design cones)."""
    if value is None:
        return 1.0 if robust is None else max(1.0, mu_safety / 1.05)
    value = check_number("regulation_mu_safety", value, allow_zero=False)
    if value < 1.0 or value > mu_safety:
        raise GraspInputError(f"regulation_mu_safety must be in [1, mu_safety = {mu_safety:g}] (between the "
                              f"true and the design cones); got {value!r}")
    return value


def check_pair(name: str, value, unit: str, allow_zero: bool = False) -> tuple[float, float]:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise GraspInputError(f"{name} must be a pair of numbers{unit}; got {value!r}") from None
    for v in (a, b):
        if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
            raise GraspInputError(f"{name} must be finite and {'>= 0' if allow_zero else '> 0'}{unit}; got {value!r}")
    return a, b


# regulation_mode="wrench" (always): the integrators hold below these errors (m, rad). Measured on the
# paper hand's 2 s quiet hold: without, the restoring force grew from 0.02 to 30.9 N (torques at their
# limits, "fallback" at 966 steps); with, it stays under 0.59 N, "ok" at every step (drift 0.0126 mm).
WRENCH_INTEGRAL_DEADBAND = (1e-5, 5e-4)


def switch_settings(mode, speed, hold) -> tuple:
    """``(switch_speed or None, switch_hold, integral_deadband)`` of :class:`ObjectImpedance` for a
    controller's checked ``regulation_mode``, ``regulation_switch_speed`` [m/s] and
    ``regulation_switch_hold`` [s]."""
    check_choice("regulation_mode", mode, ("torque", "wrench", "switch"))
    speed = check_number("regulation_switch_speed", speed, allow_zero=False, unit=" [m/s]")
    hold = check_number("regulation_switch_hold", hold, allow_zero=False, unit=" [s]")
    return (speed if mode == "switch" else None), hold, (WRENCH_INTEGRAL_DEADBAND if mode == "wrench" else (0.0, 0.0))


def make_regulator(plant, body, context, bandwidth, limits, period, grasp, integral,
                   settle_time, switch=(None, 0.5, (0.0, 0.0))) -> ObjectImpedance | None:
    """The object impedance, or None (no bandwidth, or an object that is not a quaternion floating body);
    ``switch``: ``(switch_speed [m/s] or None, switch_hold [s])``, the "switch" restore mode's trigger.

    The loop samples the object every ``max(period, plant step)``: a plant stepping slower than the
    controller gives it the same state several updates in a row (warned), and ``"auto"`` and the
    ω·period warning use that sampling time; the impedance's integrators and step counts keep the
    update ``period`` (they advance every update). (A helper's three-finger hand on a 5 ms plant with
    the 1 ms controller's 250 rad/s lost the cylinder to an unknown 5 N push; 100 rad/s held it.)"""
    plant_step, sample = plant.time_step(), period
    if plant_step > period * (1 + 1e-9):
        warnings.warn(f"the plant steps every {plant_step:g} s and the controller every {period:g} s: it updates "
                      f"{plant_step / period:.3g} times per plant step on the same state; set period={plant_step:g} "
                      "(or a multiple)", stacklevel=3)
        sample = plant_step
    if bandwidth is None or (not isinstance(bandwidth, str) and bandwidth == 0):
        return None
    if isinstance(bandwidth, str) and bandwidth.lower() == "auto":
        bandwidth = min(AUTO_BANDWIDTH_CAP, AUTO_BANDWIDTH_PER_RATE / sample)
    elif not (isinstance(bandwidth, numbers.Real) and not isinstance(bandwidth, (bool, np.bool_))
              and 0 < bandwidth <= 1e5):  # (1e300 overflowed in the gains)
        raise GraspInputError(f'regulation_bandwidth must be "auto", None or a number in (0, 1e5] [rad/s]; got '
                              f"{bandwidth!r}")
    elif bandwidth * sample > BANDWIDTH_WARN:
        warnings.warn(f"regulation_bandwidth={bandwidth:g} rad/s at a {sample:g} s sampling (ω·period = "
                      f"{bandwidth * sample:.2g} > {BANDWIDTH_WARN}): the sampled regulation loses its damping and "
                      f"can throw the object; \"auto\" gives {AUTO_BANDWIDTH_PER_RATE / sample:.3g} rad/s",
                      stacklevel=3)
    if not (body.is_floating_base_body() and body.has_quaternion_dofs()):
        return None
    mass = body.get_mass(context)
    inertia = body.CalcSpatialInertiaInBodyFrame(context).CalcRotationalInertia().CopyToFullMatrix3()
    g = float(np.linalg.norm(plant.gravity_field().gravity_vector())) or 9.81
    lever = max(float(np.max(np.linalg.norm([c.p_OC for c in grasp.contacts], axis=1))), 1e-3)
    if limits is None:
        limits = (20.0 * mass * g * lever, 20.0 * mass * g)
    max_torque, max_force = check_pair("regulation_limits", limits, " [N·m, N]")
    gains = impedance_gains(mass, float(np.trace(inertia)) / 3.0, bandwidth, max_force=max_force,
                            max_torque=max_torque, integral=integral)
    return ObjectImpedance(gains, period, body.floating_positions_start(),
                          plant.num_positions() + body.floating_velocities_start_in_v(),
                          settle_steps=int(round(settle_time / period)), switch_speed=switch[0],
                          switch_hold=switch[1], integral_deadband=switch[2] if len(switch) > 2 else (0.0, 0.0))


# The SolveSkipper keywords a controller's ``solve_skipping`` may set (the program, the squeeze
# basis and the idle rows come from each contact set's plan).
SKIPPING_KEYS = ("tolerance_N", "tolerance_Nm", "gap_tolerance", "max_skip_steps", "feasibility_tol_N", "carry",
                 "squeeze", "active_tol", "refine_iterations", "max_x0_change_N")


def skipping_options(value) -> dict | None:
    """``solve_skipping`` as SolveSkipper keywords: None/False → None (solve every step), True → {}
    (the defaults), a mapping → its copy (unknown keys are an error; values are checked when the
    skipper is built)."""
    if value is None or value is False:
        return None
    if value is True:
        return {}
    if not isinstance(value, Mapping):
        raise GraspInputError(f"solve_skipping must be None, a bool or a dict of SolveSkipper options; got {value!r}")
    unknown = sorted(set(value) - set(SKIPPING_KEYS))
    if unknown:
        raise GraspInputError(f"solve_skipping: unknown option(s) {unknown}; known: {list(SKIPPING_KEYS)}")
    return dict(value)


class LoopMemory:
    """The controller's abstract loop memory in its Context (one abstract state entry, written only
    when it changes; immutable, so a copy is itself): the contact set the steps are on, the grasp's
    contact set (the reference of "contact_lost": the nominal set, or the set the first tracking
    step finds: a contact found near but not touching at the start was never there) and the
    skipper's memory (a read-only flat vector, or None) with the key of the
    contact set it belongs to (``skip_key``); ``tracking_error``: why the last tracking step got no
    answer from ``geometry_query`` ("" when it answered: until then every step is "invalid_input")."""

    __slots__ = ("contact_set", "grasp_set", "skip_key", "skip_memory", "tracking_error")

    def __init__(self, contact_set, grasp_set, skip_key=None, skip_memory=None, tracking_error=""):
        self.contact_set, self.grasp_set = contact_set, grasp_set
        self.skip_key, self.skip_memory = skip_key, skip_memory
        self.tracking_error = tracking_error  # the last tracking step's failure ("": it answered)
        if skip_memory is not None:
            skip_memory.setflags(False)  # write=False

    def __deepcopy__(self, memo):
        return self

    def __copy__(self):
        return self


# The GraspCompliance.from_plant keywords a controller's ``robust`` may set.
ROBUST_KEYS = ("joint_stiffness", "tangential_ratio", "k_normal", "k_tangential", "gravity", "sigma")


def robust_options(value, *, skipping) -> dict | None:
    """``robust`` as GraspCompliance.from_plant keywords: None/False → None (the paper's Problem 6),
    True → {} (the plant's contact parameters, isotropic elastic contacts), a mapping → its copy."""
    if value is None or value is False:
        return None
    if value is True:
        value = {}
    if not isinstance(value, Mapping):
        raise GraspInputError(f"robust must be None, a bool or a dict of GraspCompliance.from_plant options; "
                              f"got {value!r}")
    unknown = sorted(set(value) - set(ROBUST_KEYS))
    if unknown:
        raise GraspInputError(f"robust: unknown option(s) {unknown}; known: {list(ROBUST_KEYS)}")
    if skipping is not None:
        raise GraspInputError("robust and solve_skipping cannot be combined (the skipper certifies the plain "
                              "Problem 6)")
    return dict(value)
