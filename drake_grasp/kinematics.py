"""Per-step contact kinematics: :class:`ContactKinematics` (G and H without scene queries).

A controller keeps the contacts found at the start as points and frames fixed on the
object and updates G and H from the plant's kinematics each step. Conventions follow
:mod:`drake_grasp.grasp` (x_i = (t1, t2, n), n into the object; G rows
``[torque; force]`` about Bo in W; ``tau = H x`` in actuator order).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable

from drake_grasp.contacts import Contact
from drake_grasp.errors import ModelError
from drake_grasp.grasp import GraspModel, skew
from drake_grasp.scene import resolve_body

__all__ = ["ContactKinematics"]

_KV = JacobianWrtVariable.kV



def _object_velocity_indices(plant: MultibodyPlant, object_body) -> np.ndarray:
    """Velocities that move the object: its floating base, or the joints of its own model
    instance when that instance owns no actuator (a hand's instance is never the object's)."""
    indices = []
    if object_body.is_floating_base_body():
        start = object_body.floating_velocities_start_in_v()
        indices.extend(range(start, start + 6))
    hand_instances = {plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()}
    instance = object_body.model_instance()
    if instance not in hand_instances:
        for j in plant.GetJointIndices(instance):
            joint = plant.get_joint(j)
            indices.extend(range(joint.velocity_start(), joint.velocity_start() + joint.num_velocities()))
    return np.array(sorted(set(indices)), dtype=int)


class ContactKinematics:
    """Recomputes G and H from a plant context without scene-graph queries.

    Each contact is kept as a point and a contact frame fixed on the OBJECT
    (``p_OC``, ``R_OC``, taken when the contacts were found): per update,
    ``p_WC = X_WO p_OC`` and ``R_WC = R_WO R_OC``; H uses the velocity of the hand
    point coincident with ``p_WC`` on the contact's hand body. It equals
    rediscovery while the true contacts stay fixed on the object (e.g. the flat
    link faces of ``paper_hand`` on a translated sphere); when they slide on the
    object (sphere pads on a shifted cylinder) or roll (finger motion), the error is
    first order in that motion (lever arms off by at most the slide distance). Valid
    while contacts don't roll or slide far: rediscover with :func:`find_contacts`
    (and build a new ContactKinematics) when they do.

    The cost per update is, for each kinematic chain with contacts, one query of its contact
    points' positions in the chain's leaf frame and one translational Jacobian of them,
    expressed in the object frame O (so the contact-frame rotations ``R_OC`` are constants),
    plus three matrix products; palm (world-welded) contacts add nothing. A contact on a link A shares the
    Jacobian call of the outermost contact link L of the same chain (A on the path from the
    world to L): in a tree, the Jacobian column of a velocity v_j at a point is the same for
    every body outboard of that joint, so ``J_A(p) = J_L(p)`` with the columns of the joints
    that do not move A zeroed.

    Args:
        plant: the finalized MultibodyPlant the contacts belong to.
        object_body: the object body or its name.
        contacts: Contacts from :func:`find_contacts` / ``GraspModel.contacts``, in the order of x.
        mu: kept for :meth:`grasp`; default from the contacts (1.0 where unknown).
        actuation: (nu, nv) the map ``E`` from the generalized forces that balance the contacts to
            actuator torques, so ``H = E J^T R``; default ``B^T`` (one actuator per joint). For coupled
            joints use :func:`drake_grasp.couplings.actuation_map` (its ``E``: a J1 actuator row adds
            ``r`` times the J0 column).
    """

    def __init__(self, plant: MultibodyPlant, object_body, contacts: Sequence[Contact], *, mu=None,
                 actuation=None):
        self._plant = plant
        self._object_body = resolve_body(plant, object_body)
        contacts = tuple(contacts)
        if not contacts or not all(isinstance(c, Contact) for c in contacts):
            raise ModelError("ContactKinematics needs a non-empty sequence of Contact (from find_contacts)")
        self.contacts = contacts
        self.contact_names = tuple(c.name for c in contacts)
        n = len(contacts)
        self._n = n
        self._p_OC = np.array([c.p_OC for c in contacts])  # (n, 3)
        self._R_OC = np.array([c.R_OC for c in contacts])  # (n, 3, 3)
        if actuation is None:
            actuation = plant.MakeActuationMatrix().T  # tau_act = B^T tau_v for one actuator per joint
        actuation = np.asarray(actuation, dtype=float)
        if actuation.ndim != 2 or actuation.shape[1] != plant.num_velocities():
            raise ModelError(f"actuation must have shape (rows, nv) with nv = {plant.num_velocities()} "
                             f"(usually rows = nu = {plant.num_actuators()}); got {actuation.shape}")
        self.actuation = actuation
        self._BT = np.ascontiguousarray(actuation)
        self._nu = actuation.shape[0]
        welded = {int(b.index()) for b in plant.GetBodiesWeldedTo(plant.world_body())}
        moving = sorted({c.body_index for c in contacts if c.body_index not in welded})
        # The velocities that move each contact body (its path from the world), then the
        # chains: each body's Jacobian comes from the outermost contact body whose path contains its own.
        nv = plant.num_velocities()
        path = {b: np.zeros(nv, dtype=bool) for b in moving}
        for j in plant.GetJointIndices():
            joint = plant.get_joint(j)
            if joint.num_velocities() == 0:
                continue
            affected = {int(b) for b in plant.GetBodiesKinematicallyAffectedBy([j])}
            for b in moving:
                if b in affected:
                    path[b][joint.velocity_start() : joint.velocity_start() + joint.num_velocities()] = True
        object_dofs = _object_velocity_indices(plant, self._object_body)
        for c in contacts:
            if c.body_index in path and path[c.body_index][object_dofs].any():
                raise ModelError(
                    f"contact '{c.name}': hand body '{c.body_name}' moves with the object's velocities; the "
                    "object must not be kinematically attached to the hand"
                )
        leaves: list[int] = []
        leaf_of = {}
        for b in sorted(moving, key=lambda b: -int(path[b].sum())):
            leaf = next((L for L in leaves if np.all(path[L] | ~path[b])), None)  # path[b] within path[L]
            if leaf is None:
                leaves.append(b)
                leaf = b
            leaf_of[b] = leaf
        self._bodies = [plant.get_body(BodyIndex(b)) for b in leaves]
        self._frames = [b.body_frame() for b in self._bodies]
        self._moving = np.array([i for i, c in enumerate(contacts) if c.body_index not in welded], dtype=int)
        # Per chain: its leaf frame L, its contacts' p_OC (3, m_k) and its rows of the stacked
        # Jacobian (the moving contacts in chain order, 3 rows each).
        chain_of = {b: k for k, b in enumerate(leaves)}
        order = sorted(self._moving, key=lambda i: chain_of[leaf_of[contacts[i].body_index]])
        self._chains = []
        row = 0
        for k, frame in enumerate(self._frames):
            members = [i for i in order if chain_of[leaf_of[contacts[i].body_index]] == k]
            self._chains.append((frame, np.asfortranarray(self._p_OC[members].T), slice(row, row + 3 * len(members))))
            row += 3 * len(members)
        m = len(order)
        self._J = np.zeros((3 * m, nv))  # v_W of the hand points at the contacts, in O, stacked
        # 1 where velocity j moves the contact's own body (the path mask), 0 for the columns of
        # joints between it and the chain's leaf.
        self._mask = np.repeat(np.array([path[contacts[i].body_index] for i in order], dtype=float), 3, axis=0)
        # H^T = R (J ∘ mask) B with R (3n, 3m) the block-sparse map placing contact i's rows,
        # rotated into its contact frame (R_CO_i = R_OC_i^T), at rows 3i..3i+2: H = ((J ∘ mask) B)^T R^T.
        self._RT = np.zeros((3 * m, 3 * n))
        for r, i in enumerate(order):
            self._RT[3 * r : 3 * r + 3, 3 * i : 3 * i + 3] = self._R_OC[i]  # (R_OC_i^T)^T
        self._world = plant.world_frame()
        self._object_frame = self._object_body.body_frame()
        # G = diag(R_WO, R_WO) G_O with G_O the grasp map in O: blocks [p_OC]× R_OC and R_OC
        # (since [R p]× R R_OC = R [p]× R_OC), so G costs one matmul per update.
        G_O = np.zeros((2, 3, 3 * n))
        G_O[0] = np.matmul(skew(self._p_OC), self._R_OC).transpose(1, 0, 2).reshape(3, 3 * n)
        G_O[1] = self._R_OC.transpose(1, 0, 2).reshape(3, 3 * n)
        self._G_O = G_O
        if mu is None:
            mu_all = np.array([1.0 if c.mu is None else c.mu for c in contacts])
            mu = float(mu_all[0]) if np.all(mu_all == mu_all[0]) else mu_all
        self.mu = mu
        limits = np.array(
            [plant.get_joint_actuator(i).effort_limit() for i in plant.GetJointActuatorIndices()]
        )
        # Actuator limits apply to actuator rows; other rows (e.g. zero-torque rows of free joints) get none.
        self.tau_min, self.tau_max = (-limits, limits) if self._nu == limits.size else (None, None)

    @classmethod
    def from_grasp(cls, plant: MultibodyPlant, object_body, grasp: GraspModel, *, actuation=None) -> ContactKinematics:
        """From a GraspModel made by :func:`grasp_from_plant` (uses ``grasp.contacts`` and ``grasp.mu``)."""
        if grasp.contacts is None:
            raise ModelError("grasp.contacts is None: make the grasp with grasp_from_plant")
        return cls(plant, object_body, grasp.contacts, mu=grasp.mu, actuation=actuation)

    @property
    def num_contacts(self) -> int:
        """n, the contacts."""
        return self._n

    @property
    def jacobian_bodies(self) -> tuple[str, ...]:
        """Names of the bodies whose spatial Jacobian each update evaluates (one per chain with contacts)."""
        return tuple(b.name() for b in self._bodies)

    @property
    def G_O(self) -> np.ndarray:
        """(6, 3n) the grasp map in the object frame O, constant: ``G = diag(R_WO, R_WO) G_O``
        (rows ``[torque; force]`` about Bo, columns the contact-frame forces)."""
        return self._G_O.reshape(6, 3 * self._n).copy()

    def update(self, plant_context) -> tuple[np.ndarray, np.ndarray]:
        """G (6×3n) and H (nu×3n) at ``plant_context`` (the plant's own context).

        Returns new arrays; the work buffers are reused between calls.
        """
        X_WO = self._plant.EvalBodyPoseInWorld(plant_context, self._object_body)
        return self.G_at(X_WO.rotation().matrix()), self.update_H(plant_context)

    def G_at(self, R_WO: np.ndarray) -> np.ndarray:
        """G (6, 3n) with the object at orientation ``R_WO`` (3, 3): ``diag(R_WO, R_WO) G_O``."""
        return np.matmul(R_WO, self._G_O).reshape(6, 3 * self._n)

    def update_H(self, plant_context) -> np.ndarray:
        """H (nu, 3n) at ``plant_context`` (new array)."""
        if not self._moving.size:
            return np.zeros((self._nu, 3 * self._n))
        plant, J, frame_O, world = self._plant, self._J, self._object_frame, self._world
        points, jacobian = plant.CalcPointsPositions, plant.CalcJacobianTranslationalVelocity  # bound once
        for frame, p_OC, rows in self._chains:
            # The contact points in the leaf frame L, then the velocity in W of the points of L
            # there, expressed in O.
            J[rows] = jacobian(plant_context, _KV, frame, points(plant_context, frame_O, p_OC, frame), world, frame_O)
        np.multiply(J, self._mask, out=J)
        return np.matmul(self._BT @ J.T, self._RT)

    def grasp(self, plant_context) -> GraspModel:
        """A validated :class:`GraspModel` at ``plant_context`` (slower than :meth:`update`)."""
        G, H = self.update(plant_context)
        return GraspModel(G, H, self.mu, self.tau_min, self.tau_max, self.contact_names, self.contacts)
