"""Closing a hand onto an object: a whole-hand (power) grasp configuration.

Method (kinematic, deterministic; no dynamics): the object is held at its pose
over the palm and every hand collision geometry is pulled toward it. Each
iteration solves a small QP (Clarabel) for a step ``dv`` of the independent hand
coordinates (couplings folded in, welded joints absent)::

    minimize    sum_k (g_k dv - delta_k)^2 + 1e-6 |dv|^2 + 1e4 sum(s)
    subject to  d_k + g_k dv + s_k >= floor_m        (hand-object pairs closer than 2 cm)
                phi_l + h_l dv + s_l >= 1e-4         (penetrating hand-hand pairs the filters allow)
                joint limits (dependent joints too), |dv| <= trust, s >= 0

where ``g_k = -n_k^T J_k T`` is the rate of the signed distance ``d_k`` of
hand–object pair k (``n_k`` into the object, ``J_k`` the translational Jacobian
of the hand witness point, ``T`` the coupling map) and ``delta_k`` moves it
toward ``target_m`` by at most ``step_m``. The trust radius halves when the step
reverses and grows by 1.2 otherwise. Iteration stops when the step is below
``tol_rad`` for 3 iterations, after ``max_iters``, or after ``max_time_s``
(reported in ``cut_short``). Geometry is
queried per pair (:mod:`drake_grasp.proximity`), never all pairs. The closing runs
on a twin of the scene (rebuilt from ``scene.options``), so the caller's builder
stays unbuilt. ``object=`` rebuilds the twin with another object (e.g. the same hand
closed on a sphere, a cylinder and a box); the scene itself then keeps its own
configuration (its object is not the one closed on).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.solvers import ClarabelSolver, MathematicalProgram

from drake_grasp._records import array_equality
from drake_grasp.couplings import actuation_map, satisfy_couplings
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import number_or_nan
from drake_grasp.hand_contacts import TOUCHING_DISTANCE, find_hand_contacts
from drake_grasp.hands import HandScene, make_hand_scene
from drake_grasp.proximity import hand_object_distances

__all__ = ["ClosedGrasp", "close_hand"]


@array_equality
@dataclass(frozen=True)
class ClosedGrasp:
    """The result of :func:`close_hand`.

    Attributes:
        q: (nq,) plant positions of the closed grasp (object at its default pose).
        contacts: touching Contacts (distance <= contact_tol), palm first. Their geometry
            ids belong to the closing twin; re-discover on your own diagram for ids.
        near: Contacts within ``near_distance`` but not touching.
        max_penetration: deepest hand–object penetration [m].
        hand_hand_penetration: deepest hand–hand penetration among allowed pairs [m].
        fingers_touching: finger roots (bodies just below the palm) with a touching link.
        palm_touching: whether the palm (or a body welded to it) touches.
        iterations: iterations run.
        time_s: wall time of the loop [s].
        converged: the step fell below ``tol_rad``.
        cut_short: ``"max_time_s"``, ``"max_iters"`` or "" .
        object: the object closed on: ``"sphere"``, ``"cylinder"``, ``"box"`` or a model file.
        num_fingers: the hand's fingers (chains below the palm), thumb included (0: not counted).
    """

    q: np.ndarray
    contacts: tuple
    near: tuple
    max_penetration: float
    hand_hand_penetration: float
    fingers_touching: tuple
    palm_touching: bool
    iterations: int
    time_s: float = field(compare=False)  # wall clock: not part of ==
    converged: bool
    cut_short: str
    object: str = ""
    num_fingers: int = 0

    def is_power_grasp(self, *, min_fingers: int | None = None, max_penetration: float = 1e-3) -> bool:
        """Palm touching, at least ``min_fingers`` fingers (thumb counted; default 4, three and the
        thumb, or every finger of a hand with fewer) touching, shallow penetration."""
        return not self.power_grasp_misses(min_fingers=min_fingers, max_penetration=max_penetration)

    def power_grasp_misses(self, *, min_fingers: int | None = None, max_penetration: float = 1e-3) -> tuple:
        """Why :meth:`is_power_grasp` is False: one line per criterion missed (empty when it is True)."""
        if min_fingers is None:
            min_fingers = min(4, self.num_fingers) if self.num_fingers > 0 else 4
        elif isinstance(min_fingers, bool) or not isinstance(min_fingers, (int, np.integer)) or min_fingers < 1:
            raise GraspInputError(f"min_fingers must be an integer >= 1 (or None); got {min_fingers!r}")
        if isinstance(max_penetration, bool) or not isinstance(max_penetration, (int, float)) or \
                not max_penetration > 0:
            raise GraspInputError(f"max_penetration must be a number > 0 [m]; got {max_penetration!r}")
        misses = []
        if not self.palm_touching:
            misses.append("the palm does not touch the object")
        if len(self.fingers_touching) < min_fingers:
            of = f" of the hand's {self.num_fingers}" if self.num_fingers else ""
            misses.append(f"{len(self.fingers_touching)} fingers{of} touch (fewer than {min_fingers})")
        if not self.max_penetration < max_penetration:
            misses.append(f"hand-object penetration {1e3 * self.max_penetration:.2f} mm (>= {1e3 * max_penetration:g})")
        if not self.hand_hand_penetration < 1e-4:
            misses.append(f"hand-hand penetration {1e3 * self.hand_hand_penetration:.2f} mm (>= 0.1; two links of "
                          "the hand overlap: in the open hand too if its file leaves them unfiltered)")
        return tuple(misses)


def _qp_step(solver, C, c, F, f, Th, dq_lo, dq_hi, trust):
    """argmin |C dv - c|^2 + 1e-6 |dv|^2 + 1e4 sum(s) s.t. F dv + s >= f, s >= 0, limits, |dv| <= trust."""
    n = C.shape[1]
    prog = MathematicalProgram()
    dv = prog.NewContinuousVariables(n, "dv")
    prog.AddQuadraticCost(2.0 * (C.T @ C + 1e-6 * np.eye(n)), -2.0 * C.T @ c, dv, is_convex=True)
    prog.AddBoundingBoxConstraint(-trust, trust, dv)
    prog.AddLinearConstraint(Th, dq_lo - 1e-12, dq_hi + 1e-12, dv)
    if F.shape[0]:
        slack = prog.NewContinuousVariables(F.shape[0], "s")
        prog.AddBoundingBoxConstraint(0.0, np.inf, slack)
        prog.AddLinearCost(1e4 * np.ones(F.shape[0]), slack)
        prog.AddLinearConstraint(np.hstack([F, np.eye(F.shape[0])]), f, np.full(F.shape[0], np.inf),
                                 np.concatenate([dv, slack]))
    result = solver.Solve(prog)
    if not result.is_success():
        return np.zeros(n)
    return np.asarray(result.GetSolution(dv))


def _num_fingers(plant, roots) -> int:
    """The finger roots (of :func:`_finger_roots`) whose chain moves: a body welded under the palm (a pad, a
    camera) is no finger."""
    moving = {int(plant.get_joint(j).child_body().index()) for j in plant.GetJointIndices()
              if plant.get_joint(j).num_velocities() > 0}
    return len({root for body, root in roots.items() if body in moving})


def _finger_roots(plant, palm):
    """{body index: root body index just below the palm} for bodies distal to the palm."""
    roots = {}
    for b in range(plant.num_bodies()):
        body = plant.get_body(type(palm.index())(b))
        chain = [body]
        while chain[-1].index() != plant.world_body().index() and chain[-1].index() != palm.index():
            parent = _parent(plant, chain[-1])
            if parent is None:
                break
            chain.append(parent)
        if chain[-1].index() == palm.index() and len(chain) >= 2:
            roots[b] = int(chain[-2].index())
    return roots


def _parent(plant, body):
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.child_body().index() == body.index():
            return joint.parent_body()
    return None


def _twin_options(scene: HandScene, object, object_body) -> tuple[dict, bool]:
    """The options of the closing twin, and whether its object is the scene's own."""
    opts = dict(scene.options)
    opts.pop("q0", None)
    if object is None:
        return opts, True
    if not isinstance(object, str | os.PathLike):
        raise ModelError(f"object must be 'sphere', 'cylinder', 'box' or a model file; got {object!r}")
    same = os.fspath(object) == os.fspath(opts.get("object", "")) and object_body in (None, opts.get("object_body"))
    if not same:  # another object: its own default size and placement, not the scene's
        opts.update(object=object, object_body=object_body, object_size=None, object_in_palm=None)
    return opts, same


def close_hand(
    scene: HandScene,
    *,
    object: str | os.PathLike | None = None,
    object_body: str | None = None,
    max_time_s: float = 10.0,
    max_iters: int = 600,
    step_m: float = 2e-3,
    target_m: float = -2e-4,
    floor_m: float = -5e-4,
    contact_tol: float = TOUCHING_DISTANCE,
    near_distance: float = 5e-3,
    max_step_rad: float = 0.05,
    tol_rad: float = 1e-4,
    q_start=None,
    apply: bool | None = None,
) -> ClosedGrasp:
    """Closes the hand of ``scene`` onto its object (see the module docstring for the method).

    Args:
        scene: a :class:`HandScene` (from :func:`make_hand_scene`).
        object: close on this object instead of the scene's: ``"sphere"``, ``"cylinder"``,
            ``"box"`` (default size and placement of :func:`make_hand_scene`) or a model file
            (then ``object_body`` names its body). Default: the scene's own object.
        object_body: the object's body, with an object file.
        max_time_s: wall-time bound of the loop [s].
        max_iters: iteration bound.
        step_m: largest approach per iteration [m].
        target_m: signed distance a touching pair is driven to [m] (negative: press).
        floor_m: no hand–object pair goes deeper than this (a linearized hard row, soft
            with a 1e4 penalty when it cannot be met) [m].
        contact_tol: a pair at distance <= this touches [m] (default 2 µm, the controller's drop distance).
        near_distance: also report pairs up to this distance [m].
        max_step_rad: largest joint change per iteration [rad].
        tol_rad: convergence threshold on the step [rad].
        q_start: (nq,) start positions (default the scene's q0, the open hand unless closed
            before; the open hand for another ``object``).
        apply: set ``scene.q0`` and the plant's default positions to the result. Default
            (None): when the object closed on is the scene's own, not for another ``object``.

    Returns:
        A :class:`ClosedGrasp`.

    Raises:
        ModelError: not a HandScene, bad bounds, an unknown object (or ``apply=True`` with
            another object than the scene's), or an object no hand geometry reaches.
    """
    if not isinstance(scene, HandScene) or not scene.options:
        raise ModelError("close_hand needs a HandScene from make_hand_scene (it rebuilds a twin from its options)")
    for name, v in (("max_time_s", max_time_s), ("step_m", step_m), ("max_step_rad", max_step_rad),
                    ("contact_tol", contact_tol), ("near_distance", near_distance)):
        x = number_or_nan(v)
        if not (math.isfinite(x) and (x >= 0 if name == "contact_tol" else x > 0)):
            raise ModelError(f"{name} must be a finite number {'>= 0' if name == 'contact_tol' else '> 0'}; "
                             f"got {v!r}")
    if contact_tol > near_distance:
        raise ModelError(f"contact_tol ({contact_tol}) must be <= near_distance ({near_distance})")
    if isinstance(max_iters, bool) or not (isinstance(max_iters, int) and max_iters > 0):
        raise ModelError(f"max_iters must be a positive int; got {max_iters!r}")
    opts, same_object = _twin_options(scene, object, object_body)
    if apply is None:
        apply = same_object
    elif apply and not same_object:
        raise ModelError(f"apply=True closes the scene's hand on {os.fspath(object)!r}, which is not the scene's "
                         f"object ({os.fspath(scene.options['object'])!r}):"
                         " leave apply unset, or build the scene with that object")
    model = opts.pop("model")
    with warnings.catch_warnings():  # the scene's own load said them already (welded roots, unnamed wrist joints)
        warnings.filterwarnings("ignore", message=r".*(no joint to the world|between the world and the palm|no effort)")
        twin = make_hand_scene(model, **opts)
    plant = twin.plant
    diagram = twin.build()
    context = diagram.CreateDefaultContext()
    pc = plant.GetMyMutableContextFromRoot(context)
    if q_start is None:  # the scene's configuration, or the open hand for another object
        q_start = scene.q0 if same_object else twin.q0
    try:
        q = np.array(q_start, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ModelError(f"q_start must be ({plant.num_positions()},) numbers; got {q_start!r}") from None
    if isinstance(q_start, str) or q.shape != (plant.num_positions(),) or not np.all(np.isfinite(q)):
        raise ModelError(f"q_start must be a finite ({plant.num_positions()},) vector; got shape {q.shape}")
    q = satisfy_couplings(plant, q, scene.couplings)  # the closing moves along dq0 = r dq1: start on the constraint
    obj = twin.object_body
    amap = actuation_map(plant, scene.couplings)
    T = amap.T  # (nv, n_ind)
    # hand one-dof joints: position index per velocity index
    qi_of_v = {}
    lo = np.full(plant.num_velocities(), -np.inf)
    hi = np.full(plant.num_velocities(), np.inf)
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.model_instance() == twin.hand_model_instance and joint.num_velocities() == 1:
            qi_of_v[joint.velocity_start()] = joint.position_start()
            lo[joint.velocity_start()] = joint.position_lower_limits()[0]
            hi[joint.velocity_start()] = joint.position_upper_limits()[0]
    for name in scene.wrist_joints:  # an actuated wrist stays where it is (a welded one has no dof)
        if plant.HasJointNamed(name, twin.hand_model_instance):
            joint = plant.GetJointByName(name, twin.hand_model_instance)
            if joint.num_velocities() == 1:
                lo[joint.velocity_start()] = hi[joint.velocity_start()] = np.nan
    qi_of_v = {v: i for v, i in qi_of_v.items() if not np.isnan(lo[v])}
    vs = np.array(sorted(qi_of_v))
    qs = np.array([qi_of_v[v] for v in vs])
    Th = T[vs]  # rows of hand dofs
    cols = np.flatnonzero(np.any(Th != 0.0, axis=0))
    Th = Th[:, cols]
    lo_h, hi_h = lo[vs], hi[vs]

    hand_ids = [g for b in plant.GetBodyIndices(twin.hand_model_instance)
                for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))]
    obj_ids = list(plant.GetCollisionGeometriesForBody(obj))
    body_of = {g: plant.GetBodyFromFrameId(twin.scene_graph.model_inspector().GetFrameId(g)) for g in hand_ids}
    world = plant.world_frame()

    solver = ClarabelSolver()
    t0 = time.perf_counter()
    trust, dv_prev = max_step_rad, None
    small, it, cut, converged = 0, 0, "", False
    unmoved = set()  # hand bodies touching the object that the closing cannot move (the palm, a frozen wrist)
    for it in range(1, max_iters + 1):  # noqa: B007
        if time.perf_counter() - t0 > max_time_s:
            cut = "max_time_s"
            break
        plant.SetPositions(pc, q)
        query = plant.get_geometry_query_input_port().Eval(pc)
        pairs, _ = hand_object_distances(query, hand_ids, obj_ids)
        cost_rows, cost_rhs, floor_rows, floor_rhs = [], [], [], []
        for p in pairs:
            if not np.all(np.isfinite(p.n_W)):
                continue
            body = body_of[p.hand_id]
            p_BC = plant.EvalBodyPoseInWorld(pc, body).inverse().multiply(p.p_WCh)
            J = plant.CalcJacobianTranslationalVelocity(pc, JacobianWrtVariable.kV, body.body_frame(), p_BC,
                                                        world, world)[:, vs]
            g = -(p.n_W @ J) @ Th
            if not np.any(np.abs(g) > 1e-9):  # a body the closing cannot move (the palm)
                unmoved.add(int(body.index()))
                if it == 1 and p.distance < floor_m - 1e-3:  # (an object placed inside it: no grasp to close)
                    raise ModelError(f"the object starts {-p.distance * 1e3:.1f} mm inside '{body.name()}', which "
                                     "the closing cannot move: place it against the palm (object_in_palm, object_size)")
                continue
            # approach (or hold at) the target distance; never deeper than the floor
            cost_rows.append(g)
            cost_rhs.append(-float(np.clip(p.distance - target_m, -step_m, step_m)))
            if p.distance < 0.02:
                floor_rows.append(g)
                floor_rhs.append(floor_m - p.distance)
        for pen in query.ComputePointPairPenetration():
            if pen.id_A not in body_of or pen.id_B not in body_of:
                continue
            ba, bb = body_of[pen.id_A], body_of[pen.id_B]
            Ja = plant.CalcJacobianTranslationalVelocity(
                pc, JacobianWrtVariable.kV, ba.body_frame(),
                plant.EvalBodyPoseInWorld(pc, ba).inverse().multiply(pen.p_WCa), world, world)[:, vs]
            Jb = plant.CalcJacobianTranslationalVelocity(
                pc, JacobianWrtVariable.kV, bb.body_frame(),
                plant.EvalBodyPoseInWorld(pc, bb).inverse().multiply(pen.p_WCb), world, world)[:, vs]
            floor_rows.append((pen.nhat_BA_W @ (Ja - Jb)) @ Th)
            floor_rhs.append(pen.depth + 1e-4)
        if not cost_rows:
            raise ModelError("no hand geometry can move toward the object: check the object's placement")
        dv = _qp_step(solver, np.array(cost_rows), np.array(cost_rhs), np.array(floor_rows).reshape(-1, Th.shape[1]),
                      np.array(floor_rhs), Th, lo_h - q[qs], hi_h - q[qs], trust)
        q[qs] = np.clip(q[qs] + Th @ dv, lo_h, hi_h)
        if dv_prev is not None and float(dv @ dv_prev) < 0.0:
            trust = max(0.5 * trust, 0.1 * tol_rad)
        else:
            trust = min(1.2 * trust, max_step_rad)
        dv_prev = dv
        if np.max(np.abs(dv), initial=0.0) < tol_rad:
            small += 1
            if small >= 3:
                converged = True
                break
        else:
            small = 0
    else:
        cut = "max_iters"
    elapsed = time.perf_counter() - t0
    plant.SetPositions(pc, q)
    report = find_hand_contacts(plant, pc, obj, distance_tol=contact_tol, near_distance=near_distance)
    if not report.touching:
        closest = min(hand_object_distances(query_after := plant.get_geometry_query_input_port().Eval(pc),
                                            hand_ids, obj_ids)[0], key=lambda p: p.distance, default=None)
        where = "" if closest is None else (  # the body (a mesh geometry's name says only "Mesh")
            f"; closest: body '{plant.GetBodyFromFrameId(query_after.inspector().GetFrameId(closest.hand_id)).name()}' "
            f"({query_after.inspector().GetName(closest.hand_id)}) at {closest.distance * 1e3:.1f} mm")
        raise ModelError(f"the object cannot be reached: no hand contact after closing ({it} iterations{where}); "
                         "move it (object_in_palm) or size it (object_size)")
    query = plant.get_geometry_query_input_port().Eval(pc)
    hh = [pen.depth for pen in query.ComputePointPairPenetration()
          if pen.id_A in body_of and pen.id_B in body_of]
    palm = plant.GetBodyByName(twin.palm_body, twin.hand_model_instance)
    palm_group = {int(b.index()) for b in plant.GetBodiesWeldedTo(palm)} | {int(palm.index())}
    roots = _finger_roots(plant, palm)
    fingers = sorted({plant.get_body(type(palm.index())(roots[c.body_index])).name()
                      for c in report.touching if c.body_index in roots and c.body_index not in palm_group})
    closed = ClosedGrasp(q=q.copy(), contacts=report.touching, near=report.near,
                         max_penetration=report.max_penetration, hand_hand_penetration=max(hh, default=0.0),
                         fingers_touching=tuple(fingers),
                         palm_touching=any(c.body_index in palm_group for c in report.touching),
                         iterations=it, time_s=elapsed, converged=converged, cut_short=cut,
                         object=os.fspath(opts["object"]), num_fingers=_num_fingers(plant, roots))
    if closed.hand_hand_penetration > 2e-3:
        warnings.warn(f"close_hand: hand links penetrate each other by {closed.hand_hand_penetration * 1e3:.1f} mm at "
                      "the closed grasp (the closing keeps them apart from where they start): check the model's "
                      "collision filters (MuJoCo <exclude>, contype/conaffinity) and the open hand", stacklevel=2)
    deep = [c for c in report.touching if c.distance < floor_m - 1e-4 and c.body_index in palm_group | unmoved]
    if deep:  # a body the closing cannot move, placed into the object (the floor keeps the fingers' pairs)
        listed = ", ".join(f"{c.name} {-c.distance * 1e3:.2f} mm" for c in deep)
        warnings.warn(f"close_hand: the object starts pressed into a body the closing cannot move ({listed}, deeper "
                      f"than the {-floor_m * 1e3:g} mm the fingers are kept to): its contact force starts large and "
                      "pushes the object (the controller's pose regulation then fights it); place the object against "
                      "the palm (object_in_palm, object_size)", stacklevel=2)
    if apply:
        scene.q0 = q.copy()
        scene.plant.SetDefaultPositions(scene.q0)
    return closed
