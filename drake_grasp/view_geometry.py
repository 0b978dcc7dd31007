"""Geometry of the Meshcat grasp views: arrow and cone poses, sizes, the camera, a round scale.

Pure helpers of :mod:`drake_grasp.views` (re-exported there). Conventions: forces are the force
the HAND applies ON the OBJECT in W [N]; an arrow's TIP is at the contact point and it points
along the force; a cone's apex is at the contact point and it opens outward along ``-n``
(``R_OC`` columns (t1, t2, n), n into the object); lengths in m.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.geometry import Meshcat, MeshcatCone
from pydrake.math import RigidTransform, RotationMatrix

from drake_grasp.errors import GraspInputError

__all__ = ["arrow_pose", "beside_offset", "cone_pose", "friction_cone_shape", "frame_camera", "nice_scale",
           "object_size", "scale_bar_pose", "simulated_forces"]


def nice_scale(value: float, *, rounding: str = "nearest") -> float:
    """A round number 1, 2 or 5 × 10^k near ``value`` (> 0).

    Args:
        rounding: "nearest" (in log scale: within a factor 1.6 of ``value``), "down"
            (the largest one <= value) or "up" (the smallest one >= value).
    """
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise GraspInputError(f"nice_scale needs a finite value > 0; got {value!r}")
    if rounding not in ("nearest", "down", "up"):
        raise GraspInputError(f"rounding must be 'nearest', 'down' or 'up'; got {rounding!r}")
    k = math.floor(math.log10(value))
    candidates = [m * 10.0**e for e in (k - 1, k, k + 1) for m in (1.0, 2.0, 5.0)]
    tol = 1e-12 * value
    if rounding == "down":
        return max(c for c in candidates if c <= value + tol)
    if rounding == "up":
        return min(c for c in candidates if c >= value - tol)
    return min(candidates, key=lambda c: abs(math.log(c / value)))


def arrow_pose(p_W, f_W, newtons_per_meter: float) -> tuple[RigidTransform, float]:
    """Pose ``X_WA`` and length [m] of the arrow of force ``f_W`` [N] pushing at point ``p_W`` [m].

    Frame A: origin at the arrow's tip (the contact point), +z from the tip toward the tail,
    i.e. ``-f / |f|``; the tail is at ``p_W - f_W / newtons_per_meter``. A zero force gives
    the identity rotation and length 0.
    """
    p_W, f_W = np.asarray(p_W, dtype=float).reshape(3), np.asarray(f_W, dtype=float).reshape(3)
    norm = float(np.linalg.norm(f_W))
    if not norm > 0:
        return RigidTransform(p_W), 0.0
    return RigidTransform(RotationMatrix.MakeFromOneVector(-f_W / norm, 2), p_W), norm / newtons_per_meter


def cone_pose(p_OC, R_OC) -> RigidTransform:
    """Pose ``X_OK`` of a friction cone drawn at contact C: apex at ``p_OC``, +z along ``-n``.

    ``R_OC`` has columns (t1, t2, n) in the object frame O, ``n`` into the object; the cone
    frame K keeps t1 and flips t2 and n (a proper rotation), so a Meshcat cone (apex at the
    origin, opening along +z) opens outward, around the forces the hand may push with.
    """
    R = np.asarray(R_OC, dtype=float) @ np.diag([1.0, -1.0, -1.0])
    return RigidTransform(RotationMatrix(R), np.asarray(p_OC, dtype=float).reshape(3))


def friction_cone_shape(mu: float, height: float) -> MeshcatCone:
    """A cone of half-angle ``atan(mu)`` and the given height [m] (base radius ``mu * height``)."""
    if not (math.isfinite(mu) and mu > 0):
        raise GraspInputError(f"mu must be finite and > 0; got {mu!r}")
    return MeshcatCone(height, mu * height, mu * height)


_SHAPE_SIZES = {  # largest extent [m] of a primitive shape
    "Sphere": lambda g: 2 * g.radius(), "Box": lambda g: float(np.linalg.norm(g.size())),
    "Cylinder": lambda g: math.hypot(2 * g.radius(), g.length()),
    "Capsule": lambda g: 2 * g.radius() + g.length(), "Ellipsoid": lambda g: 2 * max(g.a(), g.b(), g.c()),
}


def object_size(plant, object_body, *, scene_graph=None, contacts=None) -> float:
    """A characteristic size [m] of the object (its diameter for a sphere).

    The largest extent of its collision shapes (with ``scene_graph``), else twice the largest
    distance of a contact point from the object origin (``contacts``: objects with ``p_OC``),
    else ``2 sqrt(5/2)`` times its radius of gyration (a solid sphere's diameter).
    """
    if scene_graph is not None:
        inspector = scene_graph.model_inspector()
        shapes = [inspector.GetShape(g) for g in plant.GetCollisionGeometriesForBody(object_body)]
        sizes = [_SHAPE_SIZES[type(g).__name__](g) for g in shapes if type(g).__name__ in _SHAPE_SIZES]
        if sizes:
            return float(max(sizes))
    if contacts:
        return float(2 * max(np.linalg.norm(c.p_OC) for c in contacts))
    ctx = plant.CreateDefaultContext()
    mass = object_body.get_mass(ctx)
    inertia = object_body.CalcSpatialInertiaInBodyFrame(ctx).CalcRotationalInertia()
    trace = float(np.trace(inertia.CopyToFullMatrix3()))
    radius_of_gyration = math.sqrt(trace / (3 * mass)) if mass > 0 and trace > 0 else 0.05
    return 2 * math.sqrt(5 / 2) * radius_of_gyration


def frame_camera(meshcat: Meshcat, plant, plant_context, object_body, *, size: float | None = None,
                 scene_graph=None, distance_factor: float = 2.5, azimuth_deg: float = -55.0,
                 elevation_deg: float = 35.0) -> tuple[np.ndarray, np.ndarray]:
    """Points the Meshcat camera at the object from an oblique view.

    The camera sits ``distance_factor`` object sizes (:func:`object_size`) from the object
    origin, at the given azimuth (from +Wx toward +Wy) and elevation above the Wx-Wy plane,
    looking at the origin, with +Wz up.

    Returns:
        (p_W_camera, p_W_target) [m], both (3,).
    """
    if size is None:
        size = object_size(plant, object_body, scene_graph=scene_graph)
    p_WO = plant.EvalBodyPoseInWorld(plant_context, object_body).translation()
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    direction = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    camera = p_WO + distance_factor * size * direction
    meshcat.SetCameraPose(camera, p_WO)
    return camera, np.array(p_WO)


def beside_offset(p_W, f_W, view_point, size: float) -> np.ndarray:
    """The shift [m] (3,) that draws an arrow of force ``f_W`` at ``p_W`` beside a coincident one.

    About one shaft width (``0.034 size``, size [m]) across the line of sight from
    ``view_point`` (3,) in W; zero without a view point or when the force points at it.
    """
    if view_point is None:
        return np.zeros(3)
    across = np.cross(f_W, view_point - p_W)
    norm = np.linalg.norm(across)
    return np.zeros(3) if not norm > 0 else (0.034 * size / norm) * across


def scale_bar_pose(p_WO, view_point, size: float) -> RigidTransform:
    """Pose (relative to the object origin's position, axes of W) of a level scale bar below-right of the object.

    Frame: x along the bar (screen-right seen along the line of sight from ``view_point``, or a
    default oblique view), origin at its middle, ``1.2 size`` right of and ``0.9 size`` below
    the object origin ``p_WO`` (3,) [m].
    """
    sight = p_WO - view_point if view_point is not None else np.array([-0.57, 0.82, -0.57])
    right = np.cross(sight, [0.0, 0.0, 1.0])  # screen-right, seen along the line of sight
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 0 else np.array([1.0, 0.0, 0.0])
    return RigidTransform(RotationMatrix.MakeZRotation(math.atan2(right[1], right[0])),
                          (1.2 * right - np.array([0.0, 0.0, 0.9])) * size)


def simulated_forces(results, p_WC, object_index: int, bodies) -> tuple[np.ndarray, np.ndarray]:
    """Per controller contact, the simulated force on the object [N] and its point [m], both (n, 3) in W.

    Each point-pair contact of ``results`` (a ContactResults) between the object (body index
    ``object_index``) and a hand body is matched to the nearest controller contact on that body
    (``bodies`` (n,) body indices, ``p_WC`` (n, 3) [m] their points); forces add up, points are
    force-weighted means (``p_WC`` where nothing matched). A hydroelastic contact is not read.
    """
    n = len(p_WC)
    f_W, weighted, weight = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    for k in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(k)
        a, b = int(info.bodyA_index()), int(info.bodyB_index())
        if object_index not in (a, b):
            continue
        hand, f = (a, np.asarray(info.contact_force())) if b == object_index else \
            (b, -np.asarray(info.contact_force()))  # contact_force acts on B
        candidates = np.flatnonzero(bodies == hand)
        if candidates.size == 0:
            continue
        point = np.asarray(info.contact_point())
        i = candidates[np.argmin(np.linalg.norm(p_WC[candidates] - point, axis=1))]
        w = float(np.linalg.norm(f))
        f_W[i], weighted[i], weight[i] = f_W[i] + f, weighted[i] + w * point, weight[i] + w
    points = np.where(weight[:, None] > 0, weighted / np.maximum(weight, 1e-300)[:, None], p_WC)
    return f_W, points
