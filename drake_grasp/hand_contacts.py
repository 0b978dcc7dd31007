"""Hand–object contacts of a third-party hand, found by per-pair distance queries.

:func:`find_hand_contacts` asks SceneGraph for the signed distance of every hand–object
geometry pair (never hand–hand pairs, which the analysis does not need) and returns them as
:class:`~drake_grasp.contacts.Contact` objects. The hand is the model instances that own an
actuator. Conventions follow :mod:`drake_grasp.grasp`: ``p_WC`` [m] on the object, ``n_W``
the unit normal INTO the object, contact frame ``R_WC`` with columns (t1, t2, n); distances
in m (negative: penetration). Re-exported by :mod:`drake_grasp.hands`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pydrake.multibody.tree import BodyIndex

from drake_grasp._records import array_equality
from drake_grasp.contacts import Contact
from drake_grasp.errors import ModelError
from drake_grasp.grasp import contact_frame_from_normal, number_or_nan
from drake_grasp.proximity import hand_object_distances
from drake_grasp.scene import plant_context_of, resolve_body

__all__ = ["TOUCHING_DISTANCE", "ContactReport", "find_hand_contacts"]

# A pair at a signed distance <= this touches [m] (closing, the hand analyses): the controller's default
# tracking drop distance, so the contacts a closed grasp is analysed with are the ones the controller
# keeps at its first step (a phalanx the closing left 0.2 mm short of the object is "near", not a contact).
TOUCHING_DISTANCE = 2e-6


@array_equality
@dataclass(frozen=True)
class ContactReport:
    """Hand–object contacts found by per-pair queries.

    Attributes:
        touching: Contacts with distance <= ``distance_tol`` (penetrations included), palm first.
        near: Contacts with ``distance_tol`` < distance <= ``near_distance``.
        skipped: ``(hand geometry name, object geometry name, reason)`` of pairs Drake could not answer.
        max_penetration: largest penetration among the pairs [m] (0 if none).
    """

    touching: tuple
    near: tuple
    skipped: tuple
    max_penetration: float


def _hand_geometries(plant, object_body):
    instances = {plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()}
    out = []
    for inst in sorted(instances, key=int):
        for b in plant.GetBodyIndices(inst):
            if b == object_body.index():
                continue
            for k, gid in enumerate(plant.GetCollisionGeometriesForBody(plant.get_body(b))):
                out.append((gid, int(b), k))
    return out


def _contact(plant, plant_context, object_body, body, p_WC, n_W, name, distance, mu, ids) -> Contact:
    n_W = np.asarray(n_W, dtype=float) / np.linalg.norm(n_W)
    hint = np.array([1.0, 0.0, 0.0]) if abs(n_W[2]) > 0.9 else np.array([0.0, 0.0, 1.0])
    R_WC = contact_frame_from_normal(n_W, hint)
    X_WB = plant.EvalBodyPoseInWorld(plant_context, body)
    X_WO = plant.EvalBodyPoseInWorld(plant_context, object_body)
    R_WO = X_WO.rotation().matrix()
    return Contact(name=name, body_name=body.name(), body_index=int(body.index()), p_WC=p_WC, n_W=n_W, R_WC=R_WC,
                   p_BC=X_WB.inverse().multiply(p_WC), n_B=X_WB.rotation().matrix().T @ n_W,
                   p_OC=X_WO.inverse().multiply(p_WC), R_OC=R_WO.T @ R_WC, distance=float(distance), mu=mu,
                   hand_geometry=ids[0], object_geometry=ids[1])


def _friction(inspector, gid):
    props = inspector.GetProximityProperties(gid)
    if props is None or not props.HasProperty("material", "coulomb_friction"):
        return None
    return float(props.GetProperty("material", "coulomb_friction").dynamic_friction())


def find_hand_contacts(plant, plant_context, object_body, *, distance_tol: float = TOUCHING_DISTANCE,
                       near_distance: float = 5e-3, object_first: bool = False) -> ContactReport:
    """Hand–object contacts of a plant connected to a SceneGraph, never querying hand–hand pairs.

    Args:
        plant: finalized plant; hand = the model instances owning an actuator.
        plant_context: the plant's context inside a diagram context (geometry port connected).
        object_body: the object RigidBody.
        distance_tol: a pair at signed distance <= this is touching [m] (:data:`TOUCHING_DISTANCE`).
        near_distance: pairs up to this distance are reported as near [m].
        object_first: the order the pairs are asked in (the answer does not depend on it).

    Returns:
        A :class:`ContactReport`; Contacts have ``p_WC`` on the object, ``n_W`` into it.
    """
    for name, v in (("distance_tol", distance_tol), ("near_distance", near_distance)):
        x = number_or_nan(v)
        if not math.isfinite(x):
            raise ModelError(f"{name} must be a finite number [m]; got {v!r}")
    if not (0 <= distance_tol <= near_distance):
        raise ModelError(f"need 0 <= distance_tol <= near_distance; got {distance_tol}, {near_distance}")
    plant_context = plant_context_of(plant, plant_context)
    object_body = resolve_body(plant, object_body)  # (a name too, as find_contacts takes)
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    inspector = query.inspector()
    hand = _hand_geometries(plant, object_body)
    where = {gid: (b, k) for gid, b, k in hand}
    obj_ids = list(plant.GetCollisionGeometriesForBody(object_body))
    pairs, skipped = hand_object_distances(query, [g for g, _, _ in hand], obj_ids, max_distance=near_distance,
                                           object_first=object_first)
    welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
    obj_rank = {g: k for k, g in enumerate(obj_ids)}
    pairs.sort(key=lambda p: (0 if where[p.hand_id][0] in welded else 1, *where[p.hand_id], obj_rank[p.object_id]))
    groups = {"touching": [], "near": []}
    for p in pairs:
        groups["touching" if p.distance <= distance_tol else "near"].append(p)
    out = {}
    for key, items in groups.items():
        counts: dict[int, int] = {}
        for p in items:
            counts[where[p.hand_id][0]] = counts.get(where[p.hand_id][0], 0) + 1
        seen: dict[int, int] = {}
        contacts = []
        for p in items:
            b = where[p.hand_id][0]
            body = plant.get_body(BodyIndex(b))
            seen[b] = seen.get(b, 0) + 1
            name = body.name() if counts[b] == 1 else f"{body.name()}[{seen[b]}]"
            if not np.all(np.isfinite(p.n_W)):
                skipped.append((p.hand_id, p.object_id, "no normal at this distance"))
                continue
            mu_a, mu_b = _friction(inspector, p.hand_id), _friction(inspector, p.object_id)
            mu = mu_a if mu_b is None else mu_b if mu_a is None else 2 * mu_a * mu_b / (mu_a + mu_b)
            contacts.append(_contact(plant, plant_context, object_body, body, p.p_WCo, p.n_W, name, p.distance, mu,
                                     (p.hand_id, p.object_id)))
        out[key] = tuple(contacts)
    pen = max([0.0] + [-p.distance for p in pairs])
    skipped_named = tuple((inspector.GetName(h), inspector.GetName(o), why) for h, o, why in skipped)
    return ContactReport(out["touching"], out["near"], skipped_named, pen)


def touches_beyond_palm(gs) -> bool:
    """A link beyond the palm touches the object at ``gs.q0`` (a HandScene closed before, e.g. by close_hand;
    the open hand's object rests on the palm only); the diagram stays unbuilt (a baked query)."""
    from drake_grasp.contacts import find_contacts
    from drake_grasp.controller_setup import baked_discovery_context

    context = baked_discovery_context(gs.plant, gs.scene_graph, gs.q0)
    contacts = find_contacts(gs.plant, context, gs.object_body, distance_tol=TOUCHING_DISTANCE)
    return any(c.body_name != gs.palm_body for c in contacts)
