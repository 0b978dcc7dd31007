"""Contacts between the hand and the object: :func:`find_contacts` and :func:`grasp_from_plant`.

Frames and conventions follow :mod:`drake_grasp.grasp`: W is the world frame, O
the object body frame (its origin Bo is the point wrenches are taken about), B a
hand body frame, C a contact frame with columns ``(t1, t2, n)`` in W and ``n``
pointing INTO the object. ``x_i = (t1, t2, n)`` is the force the hand applies
on the object at contact i; ``G @ x`` is ``[torque; force]`` about Bo in W;
``tau = H @ x`` [N·m] in the plant's actuator order.

Contact points: ``p_WC`` is the witness point on the OBJECT surface. For the
Jacobian the hand-fixed point coincident with it is used (``p_BC``, in the hand
body's frame), so a contact found with a small gap or penetration still gives
the velocity of a point of the hand at the object's surface.

Contact frames are deterministic: ``t1`` is the projection of +z_W onto the
tangent plane (the "uphill" direction; ``e_u`` of the paper's sphere
coordinates), or of +x_W when ``|n · z_W| > 0.9``; ``t2 = n × t1``. For the
paper's example this gives exactly the frames of :func:`drake_grasp.example.paper_geometry`.
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, fields, replace
from typing import Any

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex

from drake_grasp._records import array_equality, suffix_repeats
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import GraspModel, contact_frame_from_normal, real_number
from drake_grasp.model_checks import check_not_a_hand_body
from drake_grasp.proximity import hand_object_distances
from drake_grasp.scene import plant_context_of, resolve_body

__all__ = ["Contact", "DeclaredContact", "contacts_from_query", "find_contacts", "geometry_layout", "grasp_from_plant"]



@array_equality
@dataclass(frozen=True)
class DeclaredContact:
    """A contact a user knows: a point and normal fixed on a hand body.

    Args:
        body: hand body name (or RigidBody).
        p_BC: (3,) contact point in the body frame B [m].
        n_B: (3,) normal INTO the object, in B (normalized on use).
        name: contact name; defaults to the body name.
    """

    body: Any
    p_BC: Any
    n_B: Any
    name: str | None = None


@array_equality
@dataclass(frozen=True)
class Contact:
    """One hand–object contact at the configuration it was found or declared in.

    Attributes:
        name: contact name (the hand body's name; ``name[k]`` when a body has several).
        body_name: hand body name.
        body_index: hand body index (int).
        p_WC: (3,) contact point on the object surface, in W [m].
        n_W: (3,) unit normal INTO the object, in W.
        R_WC: (3, 3) contact frame, columns (t1, t2, n) in W.
        p_BC: (3,) the hand-fixed point coincident with ``p_WC``, in the hand body frame B [m].
        n_B: (3,) the normal in B.
        p_OC: (3,) the object-fixed point coincident with ``p_WC``, in the object frame O [m].
        R_OC: (3, 3) the contact frame in O (``R_WO^T R_WC``).
        distance: signed distance of the geometry pair [m] (negative: penetration; 0 if declared).
        mu: friction coefficient combined from the two geometries' proximity properties
            (``2 μa μb / (μa + μb)``), or None if unknown.
        hand_geometry: GeometryId of the hand geometry, or None if declared.
        object_geometry: GeometryId of the object geometry, or None if declared.
    """

    name: str
    body_name: str
    body_index: int
    p_WC: np.ndarray
    n_W: np.ndarray
    R_WC: np.ndarray
    p_BC: np.ndarray
    n_B: np.ndarray
    p_OC: np.ndarray
    R_OC: np.ndarray
    distance: float = 0.0
    mu: float | None = None
    hand_geometry: Any = field(default=None, compare=False)
    object_geometry: Any = field(default=None, compare=False)

    def __post_init__(self):
        # Frozen through: read-only copies (a Context's contact set is shared by its clones, shallowly).
        for f in ("p_WC", "n_W", "R_WC", "p_BC", "n_B", "p_OC", "R_OC"):
            value = np.array(getattr(self, f), dtype=float)
            value.setflags(write=False)
            object.__setattr__(self, f, value)

    def __reduce__(self):
        """Pickles without the GeometryIds, which pydrake cannot pickle (they name geometry of one
        SceneGraph in one process): an unpickled Contact has ``hand_geometry = object_geometry =
        None``, as a declared one. Copies (``copy.copy``, ``copy.deepcopy``) keep them."""
        values = [getattr(self, f.name) for f in fields(self)]
        return Contact, tuple(values[:-2]) + (None, None)

    def __copy__(self):
        return replace(self)

    def __deepcopy__(self, memo):
        return replace(self, **{f.name: copy.deepcopy(getattr(self, f.name), memo) for f in fields(self)
                                if f.name not in ("hand_geometry", "object_geometry")})


def _frame_hint(n_W: np.ndarray) -> np.ndarray:
    return np.array([1.0, 0.0, 0.0]) if abs(n_W[2]) > 0.9 else np.array([0.0, 0.0, 1.0])


def _query_object(plant: MultibodyPlant, plant_context):
    port = plant.get_geometry_query_input_port()
    if not port.HasValue(plant_context):
        raise ModelError(
            "contact discovery needs the plant's geometry_query input port connected to a SceneGraph: "
            "pass a context of the whole diagram (e.g. GraspScene.create_context()), not a standalone "
            "plant context, or pass contacts= to skip discovery"
        )
    return port.Eval(plant_context)


def _hand_bodies(plant: MultibodyPlant, object_body) -> set[int]:
    """Bodies of every model instance that owns an actuated joint, minus the object."""
    instances = {
        plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()
    }
    bodies = set()
    for instance in instances:
        bodies.update(int(b) for b in plant.GetBodyIndices(instance))
    bodies.discard(int(object_body.index()))
    bodies.discard(int(plant.world_body().index()))
    return bodies


def _friction(inspector, geometry_id) -> float | None:
    props = inspector.GetProximityProperties(geometry_id)
    if props is None or not props.HasProperty("material", "coulomb_friction"):
        return None
    return float(props.GetProperty("material", "coulomb_friction").dynamic_friction())


def _combine_mu(mu_a, mu_b) -> float | None:
    if mu_a is None or mu_b is None:
        return mu_a if mu_b is None else mu_b
    return 2.0 * mu_a * mu_b / (mu_a + mu_b)


def _make_contact(plant, plant_context, object_body, body, p_WC, n_W, name, distance, mu, ids) -> Contact:
    n_W = np.asarray(n_W, dtype=float) / np.linalg.norm(n_W)
    R_WC = contact_frame_from_normal(n_W, _frame_hint(n_W))
    X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
    X_WO = plant.EvalBodyPoseInWorld(plant_context, object_body)
    R_WB = X_WB.rotation().matrix()
    R_WO = X_WO.rotation().matrix()
    p_WC = np.asarray(p_WC, dtype=float).reshape(3)
    return Contact(
        name=name,
        body_name=body.name(),
        body_index=int(body.index()),
        p_WC=p_WC,
        n_W=n_W,
        R_WC=R_WC,
        p_BC=X_WB.inverse().multiply(p_WC),
        n_B=R_WB.T @ n_W,
        p_OC=X_WO.inverse().multiply(p_WC),
        R_OC=R_WO.T @ R_WC,
        distance=float(distance),
        mu=mu,
        hand_geometry=ids[0],
        object_geometry=ids[1],
    )


def find_contacts(
    plant: MultibodyPlant, context, object_body, *, distance_tol: float = 1e-3
) -> list[Contact]:
    """Hand–object contacts from SceneGraph signed-distance queries.

    A contact is a pair (hand collision geometry, object collision geometry) with
    signed distance ``<= distance_tol`` (penetrations included). Hand geometries
    are those of the bodies of every model instance owning an actuator (the
    object excluded); hand–hand and object–environment pairs are ignored.

    Args:
        plant: a finalized MultibodyPlant connected to a SceneGraph.
        context: the whole diagram's context, or the plant's subcontext of it.
        object_body: the object body or its name.
        distance_tol: largest gap still counted as a contact [m].

    Returns:
        Contacts ordered palm first (bodies welded to the world), then by hand body
        index, then by geometry. ``p_WC`` is on the object surface; ``n_W`` points
        into the object.

    Raises:
        ModelError: unknown object body, or a context whose geometry port is not connected.
        GraspInputError: a distance_tol that is not a finite number.
    """
    object_body = resolve_body(plant, object_body)
    plant_context = plant_context_of(plant, context)
    return contacts_from_query(plant, plant_context, _query_object(plant, plant_context), object_body,
                                _distance_tol(distance_tol), stacklevel=3)


def scene_grasp(scene, context, coupled, kwargs) -> GraspModel:
    """:meth:`GraspScene.grasp <drake_grasp.scene.GraspScene.grasp>`: the coupled or plain grasp of the scene
    at ``context``, contacts the pairs within 2 µm unless ``kwargs`` say otherwise, with the gaps warned
    of (or, when none is that close, the error naming the pairs within 1 mm)."""
    from drake_grasp.hand_contacts import TOUCHING_DISTANCE  # (hand_contacts builds on contacts)

    discover = kwargs.get("contacts") is None
    if discover:  # (one check for both paths: the coupled one raised raw TypeErrors on a str)
        kwargs["distance_tol"] = _distance_tol(kwargs.get("distance_tol", TOUCHING_DISTANCE))  # (>= 0, finite)
    default = discover and kwargs["distance_tol"] == TOUCHING_DISTANCE
    try:
        if scene.couplings and (coupled is None or coupled):
            from drake_grasp.couplings import coupled_grasp  # couplings builds on contacts

            grasp = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings, **kwargs).grasp
        else:
            grasp = grasp_from_plant(scene.plant, context, scene.object_body, **kwargs)
    except ModelError as exc:
        near = find_contacts(scene.plant, context, scene.object_body, distance_tol=1e-3) if default and \
            "no hand contact" in str(exc) else []
        if not near:
            raise
        listed = ", ".join(f"{c.name} {c.distance * 1e3:.3f} mm" for c in near)
        raise ModelError(f"{exc} (the controller's drop distance); within 1 mm: {listed}: close the hand onto the "
                         "object (close_hand), or pass distance_tol=1e-3 to count them") from exc
    if discover:  # deep starts at any tolerance; near pairs at the default (a closed hand's are close_hand's)
        tol = kwargs["distance_tol"]
        warn_contact_gaps(scene.plant, context, scene.object_body, tol, near=max(tol, 1e-3), stacklevel=4,
                          gaps=default and not hasattr(scene, "palm_body"))
    return grasp


def warn_contact_gaps(plant, context, object_body, touching: float, near: float = 1e-3, deep: float = 1e-3,
                      stacklevel: int = 3, gaps: bool = True) -> None:
    """Warns about hand–object pairs farther than ``touching`` but within ``near`` [m] (not contacts of
    the analysis, nor of the controller, which drops pairs beyond its 2 µm, though close enough that a
    user may have meant them to touch: e.g. a palm 0.4 mm from the object), and about pairs penetrating
    deeper than ``deep`` [m] (not a resting grasp: e.g. an object left at the origin inside the palm)."""
    found_gaps, depths = {}, {}
    for c in find_contacts(plant, context, object_body, distance_tol=near):
        if c.distance > touching:
            if gaps:
                found_gaps[c.name] = min(found_gaps.get(c.name, math.inf), c.distance)
        elif c.distance < -deep:
            depths[c.body_name] = min(depths.get(c.body_name, 0.0), c.distance)
    if found_gaps:
        listed = ", ".join(f"{name} {d * 1e3:.3f} mm" for name, d in found_gaps.items())
        warnings.warn(f"not contacts, {touching * 1e6:g} µm being the largest gap counted (the controller's too): "
                      f"{listed} from the object; close the hand onto it (close_hand) or move it if they should "
                      "touch", UserWarning, stacklevel=stacklevel)
    if depths:
        listed = ", ".join(f"'{name}' {-d * 1e3:.1f} mm" for name, d in depths.items())
        warnings.warn(f"the object starts inside the hand ({listed} deep, more than {deep * 1e3:g} mm): not a resting "
                      "grasp; place the object (its pose in the model file) or the hand (q0)", UserWarning,
                      stacklevel=stacklevel)


def _distance_tol(value) -> float:
    value = real_number("distance_tol", value, " [m]")
    if not math.isfinite(value) or value < 0:  # (a negative one had been taken: only pairs that deep)
        raise GraspInputError(f"distance_tol must be a finite number >= 0 [m]; got {value!r}")
    return value


def geometry_layout(plant: MultibodyPlant, object_body):
    """``(hand_ids, object_ids, welded)``: hand GeometryId -> (body index, k-th geometry of the body),
    object GeometryId -> its rank on the object body, and the bodies welded to the world. The pairs
    are asked in the order of ``hand_ids`` then ``object_ids``."""
    check_not_a_hand_body(plant, object_body)
    object_ids = {gid: k for k, gid in enumerate(plant.GetCollisionGeometriesForBody(object_body))}
    hand_ids = {}
    for b in _hand_bodies(plant, object_body):
        for k, gid in enumerate(plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(b)))):
            hand_ids[gid] = (b, k)
    welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    return hand_ids, object_ids, welded


def contacts_from_query(plant, plant_context, query, object_body, distance_tol: float, *, stacklevel: int = 2,
                         layout=None) -> list[Contact]:
    """:func:`find_contacts` with the QueryObject given (e.g. a controller's live ``geometry_query``
    input, instead of a copy fixed into ``plant_context``'s port); body poses from ``plant_context``.
    ``layout``: :func:`geometry_layout` of the plant, if the caller keeps it."""
    inspector = query.inspector()
    hand_ids, object_ids, welded = layout if layout is not None else geometry_layout(plant, object_body)
    found = []
    # Per (hand, object) pair: the all-pairs query visits hand-hand pairs too, and Drake's
    # capsule-capsule distance can hang on a real hand (drake_grasp.proximity).
    pairs, skipped = hand_object_distances(query, hand_ids, object_ids, max_distance=distance_tol)
    if skipped and not pairs and len(skipped) == len(hand_ids) * len(object_ids):
        # Every pair failed: e.g. a QueryObject not connected to a SceneGraph, whose inspector would end the
        # process (a Drake assertion) when asked for the names below.
        raise ModelError("the QueryObject answered no hand-object signed distance (is it a SceneGraph's?)")
    if skipped:
        warnings.warn(f"find_contacts: Drake cannot compute the signed distance of {len(skipped)} hand-object "
                      f"pair(s), skipped: {[(inspector.GetName(h), inspector.GetName(o)) for h, o, _ in skipped]}",
                      stacklevel=stacklevel)
    for pd in pairs:
        obj_id, hand_id, n_W, p_WC = pd.object_id, pd.hand_id, pd.n_W, pd.p_WCo
        if not np.all(np.isfinite(n_W)):
            raise ModelError(
                f"Drake gave no contact normal for {inspector.GetName(hand_id)} vs "
                f"{inspector.GetName(obj_id)} "
                "(unsupported shape pair at touching distance); use sphere pads or declare contacts="
            )
        b, k = hand_ids[hand_id]
        key = (0 if b in welded else 1, b, k, object_ids[obj_id])
        found.append((key, b, p_WC, n_W, pd.distance, hand_id, obj_id))
    found.sort(key=lambda item: item[0])
    counts: dict[int, int] = {}
    for _, b, *_rest in found:
        counts[b] = counts.get(b, 0) + 1
    seen: dict[int, int] = {}
    mu_object = {gid: _friction(inspector, gid) for gid in object_ids}
    contacts = []
    for _, b, p_WC, n_W, distance, hand_id, obj_id in found:
        body = plant.get_body(BodyIndex(b))
        seen[b] = seen.get(b, 0) + 1
        name = body.name() if counts[b] == 1 else f"{body.name()}[{seen[b]}]"
        mu = _combine_mu(_friction(inspector, hand_id), mu_object[obj_id])
        contacts.append(
            _make_contact(
                plant, plant_context, object_body, body, p_WC, n_W, name, distance, mu, (hand_id, obj_id)
            )
        )
    return contacts


def _declared_to_contacts(plant, plant_context, object_body, contacts, inspector=None) -> list[Contact]:
    out = []
    for k, c in enumerate(contacts):
        ids = (None, None)
        if isinstance(c, Contact):
            body, p_BC, n_B, name, mu = plant.get_body(BodyIndex(c.body_index)), c.p_BC, c.n_B, c.name, c.mu
            ids = (c.hand_geometry, c.object_geometry)  # the same geometry pair, re-evaluated here
        elif isinstance(c, DeclaredContact):
            body = resolve_body(plant, c.body, what=f"contacts[{k}].body")
            p_BC, n_B, name, mu = c.p_BC, c.n_B, c.name or body.name(), None
            if inspector is not None:
                mu_hand = [_friction(inspector, g) for g in plant.GetCollisionGeometriesForBody(body)]
                mu_obj = [_friction(inspector, g) for g in plant.GetCollisionGeometriesForBody(object_body)]
                mu = _combine_mu(
                    next((m for m in mu_hand if m is not None), None),
                    next((m for m in mu_obj if m is not None), None),
                )
        else:
            raise ModelError(f"contacts[{k}] must be a DeclaredContact or a Contact; got {type(c).__name__}")
        try:
            p_BC = np.asarray(p_BC, dtype=float).reshape(-1)
            n_B = np.asarray(n_B, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ModelError(f"contacts[{k}] needs numeric p_BC (3,) and n_B (3,); got {p_BC!r}, {n_B!r}") from None
        if (
            p_BC.shape != (3,)
            or n_B.shape != (3,)
            or not np.all(np.isfinite(p_BC))
            or not np.isfinite(np.linalg.norm(n_B))
            or np.linalg.norm(n_B) < 1e-12
        ):
            raise ModelError(
                f"contacts[{k}] needs p_BC (3,) and a nonzero finite n_B (3,); got {p_BC}, {n_B}"
            )
        if int(body.index()) == int(object_body.index()):
            raise ModelError(f"contacts[{k}] is on the object body '{body.name()}', not on the hand")
        X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
        p_WC = X_WB.multiply(p_BC)
        n_W = X_WB.rotation().matrix() @ n_B
        out.append(
            _make_contact(plant, plant_context, object_body, body, p_WC, n_W, name, 0.0, mu, ids)
        )
    return _distinct_names(out, contacts)


def _distinct_names(out: list, given) -> list:
    """Unnamed declared contacts that share a body get ``body[1]``, ``body[2]``, ... as discovery names them
    (the names key the contact sets and the logs); names given twice are a ModelError naming them."""
    named = [isinstance(c, Contact) or bool(c.name) for c in given]
    names = [c.name for c in out]
    twice = sorted({n for n, g in zip(names, named, strict=True) if g and names.count(n) > 1})
    if twice:
        raise ModelError(f"contacts: the names {twice} are given to more than one contact; name each once")
    return [replace(c, name=nm) if nm != c.name else c
            for c, nm in zip(out, suffix_repeats(names, [not g for g in named]), strict=True)]


def grasp_from_plant(
    plant: MultibodyPlant,
    context,
    object_body,
    *,
    mu=None,
    contacts: Sequence[DeclaredContact | Contact] | None = None,
    distance_tol: float = 1e-3,
) -> GraspModel:
    """The :class:`GraspModel` (G, H, mu, torque limits) of the grasp at ``context``.

    ``G`` (6×3n) has blocks ``[p_BoC_W× R_WC; R_WC]``, about the object frame's origin,
    in W. ``H`` (nu×3n) has blocks ``(R_WC^T J_i B)^T`` with ``J_i`` (3×nv) the
    translational velocity Jacobian (w.r.t. v) of the hand-fixed point at contact i,
    in W, and ``B = plant.MakeActuationMatrix()`` (nv×nu); rows follow the plant's
    actuator order. Torque limits are ``±actuator.effort_limit()`` (inf if unset).

    Args:
        plant: finalized MultibodyPlant.
        context: the whole diagram's context (needed for discovery) or a plant context
            (enough with ``contacts=``).
        object_body: the object body or its name.
        mu: friction coefficient (scalar or one per contact); default from the
            proximity properties (``2 μa μb / (μa + μb)`` per pair, 1.0 where unknown).
        contacts: skip discovery and use these (DeclaredContact: hand-fixed points
            and normals; Contact: re-evaluated from its ``p_BC`` and ``n_B``).
        distance_tol: discovery tolerance [m] (see :func:`find_contacts`).

    Returns:
        GraspModel with ``contact_names`` and ``contacts`` (a tuple of :class:`Contact`).

    Raises:
        ModelError: unknown object body, no actuators, no contacts found, an
            unconnected geometry port, or an object that moves with the hand.
    """
    object_body = resolve_body(plant, object_body)
    if plant.num_actuators() == 0:
        raise ModelError("the plant has no actuators, so H would be empty; declare transmissions/actuators")
    plant_context = plant_context_of(plant, context)
    if contacts is None:
        found = find_contacts(plant, plant_context, object_body, distance_tol=_distance_tol(distance_tol))
        if not found:
            raise ModelError(
                f"no hand contact within distance_tol={distance_tol} m of object body '{object_body.name()}'"
            )
    else:
        try:
            if isinstance(contacts, (str, bytes, GraspModel)):
                raise TypeError
            contacts = list(contacts)  # (a generator, dict.values(), ... as before)
        except TypeError:
            raise ModelError(f"contacts must be a sequence of DeclaredContact or Contact; "
                             f"got {type(contacts).__name__}") from None
        port = plant.get_geometry_query_input_port()
        inspector = port.Eval(plant_context).inspector() if port.HasValue(plant_context) else None
        found = _declared_to_contacts(plant, plant_context, object_body, contacts, inspector)
        if not found:
            raise ModelError("contacts= is empty; give at least one contact")
    from drake_grasp.kinematics import ContactKinematics  # kinematics builds on contacts

    # G and H the same way a controller updates them per step (one code path).
    return ContactKinematics(plant, object_body, found, mu=mu).grasp(plant_context)


