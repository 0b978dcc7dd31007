"""Hand–object signed distances, one geometry pair at a time.

``QueryObject.ComputeSignedDistancePairwiseClosestPoints`` visits every
unfiltered pair of the scene, hand–hand included; on a real hand (the Shadow
hand's thumb capsules, whose segments meet at an end point) Drake's
capsule–capsule distance never returns. Here only (hand geometry, object
geometry) pairs are queried, with ``ComputeSignedDistancePairClosestPoints``.

Shape pairs: Drake 1.51 answers sphere, box, cylinder, capsule and ellipsoid
objects against the hand's capsules, boxes and meshes (a Mesh or Convex is
queried through its convex hull); a pair Drake rejects (RuntimeError) is
retried with the geometries swapped, then skipped and reported.

Conventions: ``n_W`` is the unit normal INTO the object (the direction the
hand pushes), in W; ``p_WCo`` the witness point on the object surface and
``p_WCh`` the one on the hand, in W [m]; ``distance`` < 0 is penetration.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from pydrake.geometry import Convex, Mesh

from drake_grasp._records import array_equality

__all__ = ["TANGENT_DISTANCE", "PairDistance", "hand_object_distances"]

# |signed distance| [m] below which a mesh's normal is taken from the object's surface instead.
TANGENT_DISTANCE = 5e-5


@array_equality
@dataclass(frozen=True)
class PairDistance:
    """Signed distance of one (hand geometry, object geometry) pair.

    Attributes:
        hand_id: GeometryId of the hand geometry.
        object_id: GeometryId of the object geometry.
        distance: signed distance [m] (negative: penetration).
        p_WCo: (3,) witness point on the object, in W [m].
        p_WCh: (3,) witness point on the hand, in W [m].
        n_W: (3,) unit normal into the object, in W (NaN if Drake gave none).
        object_was_a: whether the object was geometry A of Drake's answer.
    """

    hand_id: object
    object_id: object
    distance: float
    p_WCo: np.ndarray
    p_WCh: np.ndarray
    n_W: np.ndarray
    object_was_a: bool


def _one(query, hand_id, object_id, object_first: bool) -> PairDistance:
    a, b = (object_id, hand_id) if object_first else (hand_id, object_id)
    pair = query.ComputeSignedDistancePairClosestPoints(a, b)
    p_WA = query.GetPoseInWorld(pair.id_A).multiply(pair.p_ACa)
    p_WB = query.GetPoseInWorld(pair.id_B).multiply(pair.p_BCb)
    n = np.asarray(pair.nhat_BA_W, dtype=float)  # from B toward A
    if pair.id_A == object_id:
        out = PairDistance(hand_id, object_id, float(pair.distance), p_WA, p_WB, n, True)
    else:
        out = PairDistance(hand_id, object_id, float(pair.distance), p_WB, p_WA, -n, False)
    tangent_mesh = abs(out.distance) <= TANGENT_DISTANCE and _is_mesh(query, hand_id)
    if not np.all(np.isfinite(out.n_W)) or tangent_mesh:
        # At exact touching some pairs (box-cylinder) give no normal, and a mesh's (GJK's) normal at
        # tangency can be off by tens of degrees (36° for an STL box on a sphere, where 0.2 mm of gap or
        # penetration gives 0.6°): use the object's surface normal at its witness point (minus the
        # gradient of its signed distance) where SceneGraph has one (sphere, box, cylinder, ...).
        n_obj = _object_normal(query, object_id, out.p_WCo)
        if n_obj is not None:
            out = PairDistance(hand_id, object_id, out.distance, out.p_WCo, out.p_WCh, n_obj, out.object_was_a)
    return out


def _is_mesh(query, geometry_id) -> bool:
    try:
        return isinstance(query.inspector().GetShape(geometry_id), (Convex, Mesh))
    except RuntimeError:
        return False


def _object_normal(query, object_id, p_W):
    try:
        for d in query.ComputeSignedDistanceToPoint(p_W, 1e-3):
            if d.id_G == object_id and np.all(np.isfinite(d.grad_W)) and np.linalg.norm(d.grad_W) > 0.5:
                return -np.asarray(d.grad_W, dtype=float) / np.linalg.norm(d.grad_W)
    except RuntimeError:
        return None
    return None


def hand_object_distances(
    query,
    hand_ids: Iterable,
    object_ids: Iterable,
    *,
    max_distance: float = np.inf,
    object_first: bool = False,
) -> tuple[list[PairDistance], list[tuple]]:
    """Signed distances of every (hand, object) geometry pair within ``max_distance``.

    Args:
        query: a QueryObject (``plant.get_geometry_query_input_port().Eval(plant_context)``).
        hand_ids: GeometryIds of hand collision geometries.
        object_ids: GeometryIds of object collision geometries.
        max_distance: pairs farther apart [m] are left out.
        object_first: ask Drake with the object as geometry A (default B); the
            result is the same either way (tested), only Drake's internal order changes.

    Returns:
        ``(pairs, skipped)``: the PairDistance list in the order of ``hand_ids``
        then ``object_ids``, and ``(hand_id, object_id, message)`` for pairs Drake
        could not answer in either order.
    """
    out, skipped = [], []
    object_ids = list(object_ids)
    for h in hand_ids:
        for o in object_ids:
            try:
                pd = _one(query, h, o, object_first)
            except RuntimeError as first:
                try:
                    pd = _one(query, h, o, not object_first)
                except RuntimeError:
                    skipped.append((h, o, str(first).strip().splitlines()[0]))
                    continue
            if pd.distance <= max_distance:
                out.append(pd)
    return out, skipped
