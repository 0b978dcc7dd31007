"""A quasistatic compliance model of the grasp: predicted contact forces, passive part included.

The model (SynGrasp's quasistatic stiffness model, NOTES §7, in this project's conventions)
is linearized about a grasp configuration (the object pose and the hand joints q0 where
``G``, ``H`` and ``J`` are evaluated). Its unknowns are the small object displacement
``Δu = [δθ; δp]`` (6; a rotation vector and a translation of the object origin, in W, the
order of the wrenches ``[torque; force]``) and the small hand joint displacement ``Δq``
(nv, the hand's generalized velocities' coordinates).

Conventions (as everywhere in drake_grasp): ``x_i = (t1, t2, n)`` [N] is the force the hand
applies ON the object at contact i, in contact frame C_i, ``n`` into the object; wrenches are
``[torque; force]`` about the object origin, in W; ``G x + w_ext = 0``; ``tau = H x``.

Equations (``δ_i`` the displacement of the hand point at contact i relative to the
object point there, in C_i; positive ``δ_n`` is penetration):

    δ   = J Δq − Gᵀ Δu                       (3n)       J: (3n, nv), rows in contact frames
    λ   = λ0 + Kc δ                          (3n)       Kc = blkdiag(k_t, k_t, k_n) per contact
    G λ + w_ext = 0                          (6)        object equilibrium
    Jᵀ λ + Kq Δq = B u + τ_g                 (nv)       hand equilibrium

``Gᵀ Δu`` is the object point's displacement in the contact frames (``G_iᵀ [ω; v] =
R_WCᵀ (v + ω × r)``), ``J Δq`` the hand point's (``J_i = R_WCᵀ J_v,i``), so ``λ`` grows when the
hand moves into the object or the object moves away from the hand's push. ``u`` (nu) is the
actuation in the plant's actuator order, ``B`` (nv, nu) the actuation matrix, ``τ_g`` (nv) the
hand's gravity generalized forces (``MultibodyPlant.CalcGravityGeneralizedForces``; it is the
generalized force gravity applies, so a controller's gravity compensation ``u_g = −Bᵀ τ_g``
cancels it), ``Kq`` (nv, nv) [N·m/rad] the joint stiffness (0 for torque control, Kp of a PD
actuator whose set point stays at q0). ``H = (J B)ᵀ``. Written as one symmetric system in
``y = [Δu; Δq]`` with ``A = [−Gᵀ, J]``:

    (Aᵀ Kc A + blkdiag(0, Kq)) y = [w_ext; B u + τ_g] − Aᵀ λ0.

With ``Kc = k I`` and ``Kq = 0`` the solution lies in ``Im Gᵀ + Im Hᵀ`` and equals
``pinv([G; H]) [−w_ext; H-space torque]``: its U_PI part is zero (NOTES §7). Passive internal
force comes from anisotropy (``k_t ≠ k_n``), joint stiffness, or the preload ``λ0``.

Unilateral contact and friction: an active-set iteration (at most ``max_iterations``
solves). A contact whose elastic trial normal force ``λ0_n + k_n δ_n`` is ``<= 0`` is released
(``λ_i = 0``); a contact whose trial tangential force exceeds ``μ`` times its normal force
slides: ``λ_t = μ λ_n t̂`` with ``t̂`` the trial force's direction (radial return), the normal
still elastic. A sliding contact whose plastic slip would oppose ``t̂`` sticks again; a released
contact whose gap closes engages again. The loop stops when the set (and ``t̂``) no longer
change; ``converged`` says whether it did (False after ``max_iterations`` or when a set repeats:
the iteration is not guaranteed to converge for degenerate grasps, e.g. fingers under zero torque
that can carry load through their joint axes; the last solve is then returned with its residuals).

SAP's contact model (Drake 1.51, ``multibody/contact_solvers/sap/sap_friction_cone_constraint.{h,cc}``,
``multibody/plant/sap_driver.cc``, ``multibody/plant/contact_properties.cc``,
``discrete_update_manager.cc``), which :meth:`GraspCompliance.from_plant` reads:

* the pair stiffness is the series combination ``k = k_A k_B / (k_A + k_B)`` of the two
  geometries' ``point_contact_stiffness``; the dissipation time scale is the SUM of their
  ``relaxation_time`` (default 0.1 s each); ``hunt_crossley_dissipation`` is ignored by SAP;
* normal: ``γ_n/δt = (−k φ − τ_d k v_n)₊`` (a Kelvin–Voigt element, damping ``c_n = τ_d k``),
  unless the contact is near-rigid: ``R_n = max(β²/(4π²) w, 1/(δt k (δt + τ_d)))`` with
  ``β = plant.get_sap_near_rigid_threshold()`` (1.0) and ``w`` the contact's Delassus estimate;
  the static stiffness is then ``k_eff = 1/(δt (δt + τ_d) R_n) <= k``;
* friction is regularized: in stiction ``γ_t = −v_t/R_t`` with ``R_t = σ w``, ``σ = 1e-3``
  (hard-coded in ``sap_driver.cc``): a viscous element of damping ``c_t = 1/(σ w δt)`` [N·s/m]
  and NO tangential spring. A loaded SAP contact therefore creeps at ``v_t = f_t / c_t``; its
  static tangential stiffness is zero. :func:`predict_contact_history` integrates that;
  the static :func:`predict_contact_forces` uses ``k_t`` (an elastic pad, the real-hand case);
* ``w = ‖W_i‖_F / 3``, ``W_i = J_i diag(M + δt D)⁻¹ J_iᵀ`` (``SapModel::CalcDelassusDiagonalApproximation``:
  the inverse of the DIAGONAL of each tree's dynamics matrix, ``D`` the joint damping), ``J_i``
  the relative velocity Jacobian of the pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import GraspModel, friction_cone_ratio
from drake_grasp.subspaces import decompose

__all__ = [
    "SAP_SIGMA",
    "ComplianceHistory",
    "CompliancePrediction",
    "GraspCompliance",
    "predict_contact_forces",
    "predict_contact_history",
    "prediction_map",
]

SAP_SIGMA = 1.0e-3
"""SAP's friction regularization σ (``sap_driver.cc``, not exposed by MultibodyPlant)."""

_DEFAULT_RELAXATION_TIME = 0.1  # [s] per geometry, discrete_update_manager.cc


def _vector(name: str, value, size: int, *, allow_zero: bool = True) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be numeric; got {value!r}") from exc
    if v.ndim == 0:
        v = np.full(size, float(v))
    v = v.reshape(-1)
    if v.shape != (size,):
        raise GraspInputError(f"{name} must be a scalar or have shape ({size},); got shape {np.shape(value)}")
    if not np.all(np.isfinite(v)) or np.any(v < 0) or (not allow_zero and np.any(v == 0)):
        bound = ">= 0" if allow_zero else "> 0"
        raise GraspInputError(f"{name} must be finite and {bound}; got {v.tolist()}")
    return v


def _joint_stiffness(value, nv: int) -> np.ndarray:
    if value is None:
        return np.zeros((nv, nv))
    K = np.asarray(value, dtype=float)
    if K.ndim == 0 or K.ndim == 1:
        K = np.diag(_vector("joint_stiffness", K, nv))
    if K.shape != (nv, nv) or not np.all(np.isfinite(K)):
        raise GraspInputError(
            f"joint_stiffness must be a scalar, ({nv},) or ({nv}, {nv}) [N·m/rad]; got shape {K.shape}"
        )
    if np.linalg.eigvalsh(0.5 * (K + K.T)).min() < -1e-9 * max(1.0, np.abs(K).max()):
        raise GraspInputError("joint_stiffness must be positive semidefinite")
    return K


@dataclass(frozen=True)
class GraspCompliance:
    """Contact and joint compliance of a grasp, with the Jacobians the model needs.

    Attributes (n contacts, nv hand velocities, nu actuators):
        k_normal: (n,) normal contact stiffness [N/m].
        k_tangential: (n,) tangential contact stiffness [N/m] (both tangent axes).
        Kq: (nv, nv) joint stiffness [N·m/rad] on the hand's generalized coordinates.
        J: (3n, nv) hand-point Jacobian, rows in the contact frames (t1, t2, n) [m/rad].
        G: (6, 3n) grasp map ([torque; force] about the object origin, in W).
        H: (nu, 3n) ``(J B)ᵀ``.
        B: (nv, nu) actuation matrix on the hand velocities.
        tau_gravity: (nv,) the hand's gravity generalized forces [N·m] (0 if not from a plant).
        c_normal: (n,) normal damping [N·s/m] (SAP: ``τ_d k``), used by :func:`predict_contact_history`.
        c_tangential: (n,) tangential damping [N·s/m] (SAP's regularized stiction ``1/(σ w δt)``;
            0: none), used by :func:`predict_contact_history`.
        velocity_names: nv names of the hand velocities (for reports).
        info: how the values were obtained (per-contact geometry values, SAP regime, ...).
    """

    k_normal: np.ndarray
    k_tangential: np.ndarray
    Kq: np.ndarray
    J: np.ndarray
    G: np.ndarray
    H: np.ndarray
    B: np.ndarray
    tau_gravity: np.ndarray
    c_normal: np.ndarray
    c_tangential: np.ndarray
    velocity_names: tuple = ()
    info: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        G = np.asarray(self.G, dtype=float)
        if G.ndim != 2 or G.shape[0] != 6 or G.shape[1] % 3 or G.shape[1] == 0:
            raise GraspInputError(f"G must have shape (6, 3n); got {G.shape}")
        n = G.shape[1] // 3
        J = np.asarray(self.J, dtype=float)
        if J.ndim != 2 or J.shape[0] != 3 * n:
            raise GraspInputError(f"J must have shape ({3 * n}, nv); got {J.shape}")
        nv = J.shape[1]
        B = np.asarray(self.B, dtype=float)
        if B.ndim != 2 or B.shape[0] != nv:
            raise GraspInputError(f"B must have shape ({nv}, nu); got {B.shape}")
        H = np.asarray(self.H, dtype=float)
        if H.shape != (B.shape[1], 3 * n):
            raise GraspInputError(f"H must have shape ({B.shape[1]}, {3 * n}); got {H.shape}")
        values = dict(
            G=G, J=J, B=B, H=H,
            k_normal=_vector("k_normal", self.k_normal, n, allow_zero=False),
            k_tangential=_vector("k_tangential", self.k_tangential, n),
            c_normal=_vector("c_normal", self.c_normal, n),
            c_tangential=_vector("c_tangential", self.c_tangential, n),
            Kq=_joint_stiffness(self.Kq, nv),
            tau_gravity=np.asarray(self.tau_gravity, dtype=float).reshape(-1),
        )
        if values["tau_gravity"].shape != (nv,) or not np.all(np.isfinite(values["tau_gravity"])):
            raise GraspInputError(
                f"tau_gravity must be a finite ({nv},) vector; got shape {np.shape(self.tau_gravity)}"
            )
        for key, v in values.items():
            if not np.all(np.isfinite(v)):
                raise GraspInputError(f"{key} has non-finite entries")
            v.setflags(write=False)
            object.__setattr__(self, key, v)
        object.__setattr__(self, "velocity_names", tuple(self.velocity_names))

    # ------------------------------------------------------------------------------------
    @property
    def num_contacts(self) -> int:
        return self.G.shape[1] // 3

    @property
    def num_velocities(self) -> int:
        """nv, the hand velocities the model's Δq lives in."""
        return self.J.shape[1]

    @property
    def Kc(self) -> np.ndarray:
        """(3n, 3n) contact stiffness ``blkdiag(k_t, k_t, k_n)`` [N/m]."""
        return np.diag(np.column_stack([self.k_tangential, self.k_tangential, self.k_normal]).reshape(-1))

    @property
    def Cc(self) -> np.ndarray:
        """(3n, 3n) contact damping ``blkdiag(c_t, c_t, c_n)`` [N·s/m]."""
        return np.diag(np.column_stack([self.c_tangential, self.c_tangential, self.c_normal]).reshape(-1))

    @property
    def is_isotropic(self) -> bool:
        """True if ``k_t == k_n`` at every contact (no U_PI from anisotropy)."""
        return bool(np.allclose(self.k_tangential, self.k_normal, rtol=1e-12, atol=0.0))

    def with_stiffness(self, *, k_normal=None, k_tangential=None, joint_stiffness=None) -> GraspCompliance:
        """A copy with other stiffness values (None keeps the current ones)."""
        return GraspCompliance(
            self.k_normal if k_normal is None else k_normal,
            self.k_tangential if k_tangential is None else k_tangential,
            self.Kq if joint_stiffness is None else joint_stiffness,
            self.J, self.G, self.H, self.B, self.tau_gravity, self.c_normal, self.c_tangential,
            self.velocity_names, dict(self.info),
        )

    def with_grasp(self, grasp: GraspModel, J=None) -> GraspCompliance:
        """A copy at another configuration: ``G``, ``H`` from ``grasp``; ``J`` given, or ``Hᵀ``
        when ``B`` is the identity (matrix-only models)."""
        if J is None:
            if self.B.shape[0] != self.B.shape[1] or not np.array_equal(self.B, np.eye(self.B.shape[0])):
                raise GraspInputError("J is required when B is not the identity (a plant-made compliance)")
            J = grasp.H.T
        return GraspCompliance(self.k_normal, self.k_tangential, self.Kq, J, grasp.G, grasp.H, self.B,
                               self.tau_gravity, self.c_normal, self.c_tangential, self.velocity_names,
                               dict(self.info))

    # ------------------------------------------------------------------------------------
    @classmethod
    def from_grasp(cls, grasp: GraspModel, *, k_normal, k_tangential=None, tangential_ratio: float | None = None,
                   joint_stiffness=None, c_normal=0.0, c_tangential=0.0) -> GraspCompliance:
        """A compliance from matrices alone: ``J = Hᵀ``, ``B = I`` (nv = nu), no finger gravity.

        Args:
            grasp: the grasp (G, H).
            k_normal: normal stiffness [N/m], scalar or (n,).
            k_tangential: tangential stiffness [N/m], scalar or (n,); or give ``tangential_ratio``
                (``k_t = ratio · k_n``); neither: isotropic (ratio 1).
            joint_stiffness: Kq [N·m/rad]: None/0 (torque control), a scalar, (nu,) or (nu, nu).
            c_normal, c_tangential: damping [N·s/m] for :func:`predict_contact_history`.
        """
        if not isinstance(grasp, GraspModel):
            raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
        n, nu = grasp.num_contacts, grasp.num_actuators
        kn = _vector("k_normal", k_normal, n, allow_zero=False)
        kt = _tangential(kn, k_tangential, tangential_ratio)
        return cls(kn, kt, _joint_stiffness(joint_stiffness, nu), grasp.H.T, grasp.G, grasp.H, np.eye(nu),
                   np.zeros(nu), c_normal, c_tangential, tuple(f"u{j}" for j in range(nu)),
                   dict(source="matrices"))

    @classmethod
    def from_plant(cls, plant, plant_context, grasp: GraspModel, *, joint_stiffness=None,
                   tangential_ratio: float | None = None, k_normal=None, k_tangential=None, scene_graph=None,
                   object_body=None, gravity: bool = True, sigma: float = SAP_SIGMA) -> GraspCompliance:
        """The compliance of a plant's grasp, from the plant's own contact parameters.

        Contact stiffness per contact (pair of ``hand_geometry``, ``object_geometry`` of
        ``grasp.contacts``): ``k = k_A k_B/(k_A + k_B)`` of the geometries'
        ``point_contact_stiffness``; for a discrete SAP plant, SAP's effective static normal
        stiffness (near-rigid regime included), ``c_n = τ_d k`` (``τ_d`` the sum of the two
        ``relaxation_time``) and the regularized-stiction damping ``c_t = 1/(σ w δt)`` (see the
        module docstring). Joint stiffness: for PD-controlled actuators
        ``get_controller_gains().p`` on their joint, 0 for plain torque actuators (pure torque
        control), unless ``joint_stiffness`` is given.

        Args:
            plant: the finalized MultibodyPlant of the grasp.
            plant_context: the plant's context at the grasp configuration, or the root context of
                a diagram that contains it (then the geometry port gives the proximity properties).
            grasp: the GraspModel from :func:`~drake_grasp.contacts.grasp_from_plant` at that
                configuration (``grasp.contacts`` needed).
            joint_stiffness: None (from the actuators, as above), a scalar, (nv,) or (nv, nv)
                [N·m/rad] on the hand velocities.
            tangential_ratio: ``k_t = ratio · k_n``; None: 1.0 (an isotropic elastic contact; SAP's
                own static tangential stiffness is 0, which ``tangential_ratio=0`` gives).
            k_normal, k_tangential: explicit stiffness [N/m] (scalar or (n,)); required for contacts
                without geometries (declared contacts) or a plant whose geometries have no
                ``point_contact_stiffness``.
            scene_graph: the plant's SceneGraph, when ``plant_context`` is a bare plant context.
            object_body: the object's body (or name) for SAP's Delassus estimate; default: the body
                of the contacts' object geometry. Without either, the object's share of ``w`` is
                left out (and ``c_t = 0`` where nothing remains, e.g. a declared palm contact).
            gravity: include the hand's gravity generalized forces ``τ_g``.
            sigma: SAP's friction regularization (1e-3 in Drake 1.51).

        Raises:
            ModelError: no contacts in ``grasp``, declared contacts or missing properties with no
                explicit stiffness, a context of another plant.
        """
        from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable

        if not isinstance(grasp, GraspModel):
            raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
        contacts = grasp.contacts
        n = grasp.num_contacts
        if contacts is None or any(not hasattr(c, "p_BC") for c in contacts):
            raise ModelError("grasp.contacts must hold Contact objects (make the grasp with grasp_from_plant)")
        context = _plant_context(plant, plant_context)
        inspector = None
        port = plant.get_geometry_query_input_port()
        if port.HasValue(context):
            inspector = port.Eval(context).inspector()
        elif scene_graph is not None:
            inspector = scene_graph.model_inspector()
        # Hand velocities: those of the joints of model instances that own an actuator.
        instances = {plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()}
        v_idx, v_names = [], []
        for instance in sorted(instances, key=int):
            for j in plant.GetJointIndices(instance):
                joint = plant.get_joint(j)
                for k in range(joint.num_velocities()):
                    v_idx.append(joint.velocity_start() + k)
                    v_names.append(joint.name() if joint.num_velocities() == 1 else f"{joint.name()}[{k}]")
        order = np.argsort(v_idx)
        v_idx = np.array(v_idx, dtype=int)[order]
        v_names = tuple(np.array(v_names, dtype=object)[order])
        nv = v_idx.size
        B_full = plant.MakeActuationMatrix()
        B = B_full[v_idx]
        world = plant.world_frame()
        J = np.zeros((3 * n, nv))
        J_rel = []  # (3, nv_plant) relative velocity Jacobians in W (object point minus hand point's sign irrelevant)
        if isinstance(object_body, str):
            if not plant.HasBodyNamed(object_body):
                raise ModelError(f"object_body '{object_body}' is not a body of the plant")
            object_body = plant.GetBodyByName(object_body)
        for i, c in enumerate(contacts):
            body = plant.get_body(BodyIndex(c.body_index))
            Jv = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, body.body_frame(), c.p_BC,
                                                         world, world)
            J[3 * i: 3 * i + 3] = c.R_WC.T @ Jv[:, v_idx]
            J_rel.append(Jv)
            if inspector is not None and c.object_geometry is not None and object_body is None:
                object_body = plant.GetBodyFromFrameId(inspector.GetFrameId(c.object_geometry))
        if object_body is not None:
            X_WO = plant.EvalBodyPoseInWorld(context, object_body)
            for i, c in enumerate(contacts):
                p_OC = X_WO.inverse().multiply(c.p_WC)
                Jo = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV,
                                                             object_body.body_frame(), p_OC, world, world)
                J_rel[i] = J_rel[i] - Jo
        # Contact parameters.
        info: dict[str, Any] = dict(source="plant", contacts=[])
        k_geom = np.full(n, np.nan)
        tau_d = np.full(n, np.nan)
        for i, c in enumerate(contacts):
            entry = dict(name=c.name)
            if inspector is not None and c.hand_geometry is not None and c.object_geometry is not None:
                ks, taus = [], []
                for gid in (c.hand_geometry, c.object_geometry):
                    props = inspector.GetProximityProperties(gid)
                    k_g = None
                    if props is not None and props.HasProperty("material", "point_contact_stiffness"):
                        k_g = float(props.GetProperty("material", "point_contact_stiffness"))
                    ks.append(k_g)
                    t_g = _DEFAULT_RELAXATION_TIME
                    if props is not None and props.HasProperty("material", "relaxation_time"):
                        t_g = float(props.GetProperty("material", "relaxation_time"))
                    taus.append(t_g)
                    entry.setdefault("hunt_crossley_dissipation", []).append(
                        float(props.GetProperty("material", "hunt_crossley_dissipation"))
                        if props is not None and props.HasProperty("material", "hunt_crossley_dissipation") else None)
                entry.update(point_contact_stiffness=ks, relaxation_time=taus)
                if all(k is not None for k in ks):
                    k_geom[i] = _series(*ks)
                tau_d[i] = sum(taus)
            info["contacts"].append(entry)
        if k_normal is not None:
            kn = _vector("k_normal", k_normal, n, allow_zero=False)
        else:
            missing = [c.name for i, c in enumerate(contacts) if not np.isfinite(k_geom[i])]
            if missing:
                why = ("declared contacts (no GeometryId)" if any(c.hand_geometry is None for c in contacts)
                       else "geometries without point_contact_stiffness" if inspector is not None
                       else "no SceneGraph to read proximity properties from (pass a root context or scene_graph=)")
                raise ModelError(
                    f"contacts {missing} have no contact stiffness ({why}): pass k_normal= (and k_tangential= "
                    "or tangential_ratio=) explicitly [N/m]"
                )
            kn = k_geom.copy()
        # SAP: near-rigid regime, normal damping, regularized stiction.
        time_step = float(plant.time_step())
        c_n = np.zeros(n)
        c_t = np.zeros(n)
        sap = time_step > 0 and "Sap" in str(plant.get_discrete_contact_approximation())
        info.update(time_step=time_step, sap=bool(sap), sigma=float(sigma))
        if sap:
            M = plant.CalcMassMatrix(context)
            damping = np.zeros(plant.num_velocities())
            for j in plant.GetJointIndices():
                joint = plant.get_joint(j)
                if joint.num_velocities():
                    damping[joint.velocity_start(): joint.velocity_start() + joint.num_velocities()] = \
                        joint.GetDampingVector(context)
            A_inv = 1.0 / (np.diag(M) + time_step * damping)
            beta = float(plant.get_sap_near_rigid_threshold())
            w = np.array([np.linalg.norm((Jr * A_inv) @ Jr.T) / 3.0 for Jr in J_rel])
            taud = np.where(np.isfinite(tau_d), tau_d, 2 * _DEFAULT_RELAXATION_TIME)
            Rn_compliant = 1.0 / (time_step * kn * (time_step + taud))
            Rn_rigid = beta**2 / (4 * np.pi**2) * w
            near_rigid = Rn_rigid > Rn_compliant
            k_eff = 1.0 / (time_step * (time_step + taud) * np.maximum(Rn_rigid, Rn_compliant))
            if k_normal is None:
                kn = k_eff
            c_n = taud * kn
            with np.errstate(divide="ignore"):
                c_t = np.where(w > 0, 1.0 / (float(sigma) * w * time_step), 0.0)
            info.update(delassus=w.tolist(), near_rigid=near_rigid.tolist(), k_geometry=k_geom.tolist(),
                        dissipation_time_scale=taud.tolist(), near_rigid_threshold=beta,
                        creep_velocity_per_newton=(1.0 / c_t).tolist())
        kt = _tangential(kn, k_tangential, tangential_ratio)
        if joint_stiffness is None:
            Kq = np.zeros((nv, nv))
            pos = {int(v): k for k, v in enumerate(v_idx)}
            for a in plant.GetJointActuatorIndices():
                act = plant.get_joint_actuator(a)
                if act.has_controller():
                    joint = act.joint()
                    for k in range(joint.num_velocities()):
                        r = pos[joint.velocity_start() + k]
                        Kq[r, r] += float(act.get_controller_gains().p)
            info["joint_stiffness"] = "PD gains" if np.any(Kq) else "torque control (0)"
        else:
            Kq = _joint_stiffness(joint_stiffness, nv)
            info["joint_stiffness"] = "user"
        tau_g = plant.CalcGravityGeneralizedForces(context)[v_idx] if gravity else np.zeros(nv)
        H = (J @ B).T
        if H.shape == grasp.H.shape and not np.allclose(H, grasp.H, atol=1e-9 * max(1.0, np.abs(grasp.H).max())):
            raise ModelError("grasp.H does not match the plant's Jacobians at plant_context: evaluate the grasp "
                             "at the same configuration")
        return cls(kn, kt, Kq, J, grasp.G, grasp.H, B, tau_g, c_n, c_t, v_names, info)


def _series(k1: float, k2: float) -> float:
    if np.isinf(k1):
        return k2
    if np.isinf(k2):
        return k1
    return k1 * k2 / (k1 + k2)


def _tangential(kn: np.ndarray, k_tangential, tangential_ratio) -> np.ndarray:
    if k_tangential is not None and tangential_ratio is not None:
        raise GraspInputError("give k_tangential or tangential_ratio, not both")
    if k_tangential is not None:
        return _vector("k_tangential", k_tangential, kn.size)
    ratio = 1.0 if tangential_ratio is None else tangential_ratio
    return kn * _vector("tangential_ratio", ratio, kn.size)


def _plant_context(plant, context):
    try:
        plant.ValidateContext(context)
        return context
    except RuntimeError:
        pass
    try:
        return plant.GetMyContextFromRoot(context)
    except (RuntimeError, ValueError) as exc:
        raise ModelError("plant_context is neither a context of this plant nor a root context containing it") from exc


# ------------------------------------------------------------------------------------------
# The static prediction


@dataclass(frozen=True)
class CompliancePrediction:
    """What :func:`predict_contact_forces` predicts (n contacts, nv hand velocities).

    Attributes:
        x: (3n,) contact forces, hand on object, contact frames (t1, t2, n) [N].
        parts: dict "AO", "PO", "AI", "PI" → (3n,), the four-subspace split of ``x``.
        delta_u: (6,) object displacement ``[δθ; δp]`` (rotation vector [rad], translation [m], in W).
        delta_q: (nv,) hand joint displacement [rad or m].
        released: (n,) contacts released (would pull); sliding: (n,) contacts on their cone.
        iterations: active-set solves used; converged: the set stopped changing.
        residual: max |G x + w_ext| and max |Jᵀ x + Kq Δq − (B u + τ_g)| (object, hand) [N, N·m].
        cone_ratio: (n,) ``|f_t| / f_n``.
    """

    x: np.ndarray
    parts: dict
    delta_u: np.ndarray
    delta_q: np.ndarray
    released: np.ndarray
    sliding: np.ndarray
    iterations: int
    converged: bool
    residual: tuple
    cone_ratio: np.ndarray

    @property
    def part_norms(self) -> dict:
        return {k: float(np.linalg.norm(v)) for k, v in self.parts.items()}


def _check_inputs(grasp, actuation, w_ext, compliance, preload):
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if not isinstance(compliance, GraspCompliance):
        raise GraspInputError(f"compliance must be a GraspCompliance; got {type(compliance).__name__}")
    if compliance.J.shape[0] != grasp.num_forces:
        raise GraspInputError(f"compliance has {compliance.num_contacts} contacts, grasp {grasp.num_contacts}")
    nu = compliance.B.shape[1]
    try:
        u = np.asarray(actuation, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"actuation must be a numeric ({nu},) vector [N·m]; got {actuation!r}") from exc
    if u.shape != (nu,):
        raise GraspInputError(f"actuation must be a finite ({nu},) vector (actuator order) [N·m]; got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise GraspInputError(f"actuation has non-finite entries: {u.tolist()}")
    w = grasp.check_wrench(w_ext)
    lam0 = np.zeros(grasp.num_forces) if preload is None else grasp.check_force(preload, "preload")
    return u, w, lam0


def _contact_law(state, t_hat, k_t, k_n, mu, lam0):
    """(c, M) with λ = c + M δ for the contact states (0 stick, 1 slide, 2 released)."""
    n = state.size
    M = np.zeros((3 * n, 3 * n))
    c = np.zeros(3 * n)
    for i in range(n):
        s = slice(3 * i, 3 * i + 3)
        if state[i] == 0:
            M[s, s] = np.diag([k_t[i], k_t[i], k_n[i]])
            c[s] = lam0[s]
        elif state[i] == 1:
            row = np.zeros(3)
            row[2] = k_n[i]
            M[3 * i + 2, s] = row
            M[3 * i: 3 * i + 2, s] = mu[i] * np.outer(t_hat[i], row)
            c[3 * i + 2] = lam0[3 * i + 2]
            c[3 * i: 3 * i + 2] = mu[i] * t_hat[i] * lam0[3 * i + 2]
    return c, M


def _solve(A, M, c, Kq, f):
    K = A.T @ M @ A
    K[6:, 6:] += Kq
    return np.linalg.lstsq(K, f - A.T @ c, rcond=1e-12)[0]


def predict_contact_forces(grasp: GraspModel, actuation, w_ext, compliance: GraspCompliance, *, preload=None,
                           mu=None, max_iterations: int = 50, unilateral: bool = True,
                           friction: bool = True) -> CompliancePrediction:
    """Contact forces of the grasp under an actuation and an external wrench (quasistatic, linearized).

    Solves the model of the module docstring: ``λ = λ0 + Kc (J Δq − Gᵀ Δu)``, ``G λ + w_ext = 0``,
    ``Jᵀ λ + Kq Δq = B u + τ_g``, with contacts that would pull released and contacts beyond
    their friction cone sliding (active-set iteration, at most ``max_iterations`` solves).

    Args:
        grasp: the grasp (G, H, mu) at the linearization configuration; ``grasp.G`` is used
            (``compliance.J`` gives the hand side).
        actuation: (nu,) actuation u [N·m], the plant's actuator order (what the plant's
            actuation port receives; a gravity-compensation part cancels ``τ_g``).
        w_ext: (6,) external wrench on the object, ``[torque; force]`` about its origin, in W,
            weight included.
        compliance: a :class:`GraspCompliance`.
        preload: (3n,) contact forces ``λ0`` at the configuration (before Δu, Δq) [N];
            default 0 (contacts at exact tangency).
        mu: true friction coefficient(s) for the sliding test; default ``grasp.mu``.
        max_iterations: bound on the active-set solves.
        unilateral, friction: turn the release / sliding tests off (a plain linear solve).

    Returns:
        :class:`CompliancePrediction`.
    """
    u, w, lam0 = _check_inputs(grasp, actuation, w_ext, compliance, preload)
    if isinstance(max_iterations, bool) or int(max_iterations) < 1:
        raise GraspInputError(f"max_iterations must be an integer >= 1; got {max_iterations!r}")
    n = grasp.num_contacts
    mu = grasp.mu if mu is None else _vector("mu", mu, n, allow_zero=False)
    A = np.hstack([-grasp.G.T, compliance.J])
    f = np.concatenate([w, compliance.B @ u + compliance.tau_gravity])
    kt, kn = compliance.k_tangential, compliance.k_normal
    state = np.zeros(n, dtype=int)
    t_hat = np.zeros((n, 2))
    converged = False
    iterations = 0
    seen = set()
    while iterations < int(max_iterations):
        iterations += 1
        c, M = _contact_law(state, t_hat, kt, kn, mu, lam0)
        y = _solve(A, M, c, compliance.Kq, f)
        delta = A @ y
        lam = c + M @ delta
        trial = lam0 + compliance.Kc @ delta
        new_state = state.copy()
        new_t = t_hat.copy()
        tol = 1e-9 * max(1e-3, float(np.max(np.abs(trial))))  # [N]: zero-force contacts are released
        for i in range(n):
            tn = trial[3 * i + 2]
            tt = trial[3 * i: 3 * i + 2]
            if unilateral and tn <= tol:
                new_state[i] = 2
                continue
            if not friction:
                new_state[i] = 0
                continue
            ft = np.linalg.norm(tt)
            if state[i] == 1:
                # Plastic slip along t_hat must be >= 0, else stick again.
                slip = delta[3 * i: 3 * i + 2] - (lam[3 * i: 3 * i + 2] - lam0[3 * i: 3 * i + 2]) / max(kt[i], 1e-300)
                if kt[i] > 0 and slip @ t_hat[i] < 0:
                    new_state[i] = 0
                    continue
                new_state[i] = 1
                if ft > 0:  # relaxed fixed point t̂ = dir(trial(t̂)): plain substitution can oscillate
                    mid = t_hat[i] + tt / ft
                    new_t[i] = mid / np.linalg.norm(mid) if np.linalg.norm(mid) > 1e-12 else tt / ft
            elif ft > mu[i] * tn + tol:
                new_state[i] = 1
                new_t[i] = tt / ft
            else:
                new_state[i] = 0
        if np.array_equal(new_state, state) and np.allclose(new_t, t_hat, atol=1e-7):
            converged = True
            break
        key = (new_state.tobytes(), np.round(new_t, 9).tobytes())
        if key in seen:  # the active set cycles (a degenerate grasp, e.g. fingers with no torque)
            break
        seen.add(key)
        state, t_hat = new_state, new_t
    x = lam
    obj_res = float(np.max(np.abs(grasp.G @ x + w)))
    hand_res = float(np.max(np.abs(compliance.J.T @ x + compliance.Kq @ y[6:] - f[6:]))) if y.size > 6 else 0.0
    parts = decompose(grasp).split(x)
    return CompliancePrediction(x=x, parts=parts, delta_u=y[:6], delta_q=y[6:], released=state == 2,
                                sliding=state == 1, iterations=iterations, converged=converged,
                                residual=(obj_res, hand_res), cone_ratio=friction_cone_ratio(x, n))


def prediction_map(grasp: GraspModel, compliance: GraspCompliance, *, preload=None, stick=None):
    """The affine map of the all-stick (or given contact-state) prediction:
    ``x_pred = L_u u + L_w w_ext + l0``.

    With every contact sticking (no release, no sliding) the prediction is linear in the
    actuation and the wrench; this is what a controller puts in its cone constraints
    (:class:`~drake_grasp.robust.RobustProblem6`). ``stick`` (n,) bool: contacts to keep
    (others are treated as released); default all.

    Returns:
        ``(L_u (3n, nu), L_w (3n, 6), l0 (3n,))``; ``l0`` holds the preload and finger gravity.
    """
    n = grasp.num_contacts
    lam0 = np.zeros(grasp.num_forces) if preload is None else grasp.check_force(preload, "preload")
    state = np.zeros(n, dtype=int) if stick is None else np.where(np.asarray(stick, dtype=bool), 0, 2)
    c, M = _contact_law(state, np.zeros((n, 2)), compliance.k_tangential, compliance.k_normal, np.ones(n), lam0)
    A = np.hstack([-grasp.G.T, compliance.J])
    K = A.T @ M @ A
    K[6:, 6:] += compliance.Kq
    P = M @ A @ np.linalg.pinv(K, rcond=1e-12)  # (3n, 6 + nv)
    L_w = P[:, :6]
    L_u = P[:, 6:] @ compliance.B
    l0 = c + P[:, 6:] @ compliance.tau_gravity - P @ (A.T @ c)
    return L_u, L_w, l0


# ------------------------------------------------------------------------------------------
# SAP's creep: the quasistatic model with dampers, integrated in time


@dataclass(frozen=True)
class ComplianceHistory:
    """What :func:`predict_contact_history` predicts at each time (N times).

    Attributes:
        times: (N,) [s]; x: (N, 3n) contact forces [N]; delta_u: (N, 6); delta_q: (N, nv);
        slip_velocity: (N, n) tangential relative speed at each contact [m/s];
        sliding, released: (N, n) contact states.
    """

    times: np.ndarray
    x: np.ndarray
    delta_u: np.ndarray
    delta_q: np.ndarray
    slip_velocity: np.ndarray
    sliding: np.ndarray
    released: np.ndarray


def predict_contact_history(grasp: GraspModel, times, actuation, w_ext, compliance: GraspCompliance, *,
                            preload=None, mu=None, max_iterations: int = 20) -> ComplianceHistory:
    """The quasistatic model with the contact dampers, integrated over time (implicit Euler).

    Per contact ``λ = λ0 + Kc δ + Cc δ̇`` (``Cc = blkdiag(c_t, c_t, c_n)``): with SAP's
    parameters (:meth:`GraspCompliance.from_plant`, ``tangential_ratio=0``) the tangential
    element is SAP's regularized stiction, a pure damper, so a loaded contact creeps; the
    normal is SAP's Kelvin–Voigt element. Equilibrium as in :func:`predict_contact_forces`
    at every time; each step solves
    ``(Aᵀ (Kc + Cc/h) A + Kq̃) y_k = f_k − Aᵀ λ0 + Aᵀ (Cc/h) A y_{k−1}``,
    then the same release/sliding tests on that step's force (a sliding contact's
    tangential force is ``μ λ_n`` along its trial direction). Inertia is neglected.

    Args:
        grasp: the grasp at the linearization configuration (G and mu used).
        times: (N,) increasing times [s]; the state starts at rest (``y = 0``) at ``times[0]``.
        actuation: (N, nu) or (nu,) actuation at each time [N·m].
        w_ext: (N, 6) or (6,) external wrench at each time.
        compliance: a :class:`GraspCompliance` (damping from ``c_normal``, ``c_tangential``).
        preload: (3n,) ``λ0`` [N] (default 0). mu: true friction (default ``grasp.mu``).
        max_iterations: active-set solves per step.

    Returns:
        :class:`ComplianceHistory`.
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise GraspInputError("times must hold at least 2 strictly increasing values [s]")
    nu = compliance.B.shape[1]
    U = np.broadcast_to(np.asarray(actuation, dtype=float), (t.size, nu)) if np.ndim(actuation) <= 1 \
        else np.asarray(actuation, dtype=float)
    W = np.broadcast_to(np.asarray(w_ext, dtype=float), (t.size, 6)) if np.ndim(w_ext) <= 1 \
        else np.asarray(w_ext, dtype=float)
    if U.shape != (t.size, nu) or W.shape != (t.size, 6):
        raise GraspInputError(f"actuation must be (N, {nu}) and w_ext (N, 6) with N = {t.size}; got "
                              f"{U.shape} and {W.shape}")
    _, _, lam0 = _check_inputs(grasp, U[0], W[0], compliance, preload)
    n = grasp.num_contacts
    mu = grasp.mu if mu is None else _vector("mu", mu, n, allow_zero=False)
    A = np.hstack([-grasp.G.T, compliance.J])
    kt, kn, ct, cn = compliance.k_tangential, compliance.k_normal, compliance.c_tangential, compliance.c_normal
    nv = compliance.num_velocities
    y = np.zeros(6 + nv)
    out_x = np.zeros((t.size, 3 * n))
    out_y = np.zeros((t.size, 6 + nv))
    slip = np.zeros((t.size, n))
    sliding = np.zeros((t.size, n), dtype=bool)
    released = np.zeros((t.size, n), dtype=bool)
    state = np.zeros(n, dtype=int)
    t_hat = np.zeros((n, 2))
    out_x[0] = lam0
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        f = np.concatenate([W[k], compliance.B @ U[k] + compliance.tau_gravity])
        delta_prev = A @ y
        k_stick_t = kt + ct / h  # the damper's implicit-Euler stiffness
        k_stick_n = kn + cn / h
        for _ in range(max(1, int(max_iterations))):
            # λ = λ0 + K δ + C (δ − δ_prev)/h = c' + M δ with c' = λ0 − (C/h) δ_prev (stick).
            lam0_eff = lam0 - np.column_stack([ct / h, ct / h, cn / h]).reshape(-1) * delta_prev
            c, M = _contact_law(state, t_hat, k_stick_t, k_stick_n, mu, lam0_eff)
            y_new = _solve(A, M, c, compliance.Kq, f)
            delta = A @ y_new
            lam = c + M @ delta
            trial = lam0_eff + np.diag(np.column_stack([k_stick_t, k_stick_t, k_stick_n]).reshape(-1)) @ delta
            new_state = state.copy()
            new_t = t_hat.copy()
            tol = 1e-9 * max(1e-3, float(np.max(np.abs(trial))))
            for i in range(n):
                tn, tt = trial[3 * i + 2], trial[3 * i: 3 * i + 2]
                ft = np.linalg.norm(tt)
                if tn <= tol:
                    new_state[i] = 2
                elif ft > mu[i] * tn + tol:
                    new_state[i] = 1
                    new_t[i] = tt / ft
                else:
                    new_state[i] = 0
            if np.array_equal(new_state, state) and np.allclose(new_t, t_hat, atol=1e-9):
                break
            state, t_hat = new_state, new_t
        y = y_new
        out_x[k] = lam
        out_y[k] = y
        dv = (delta - delta_prev).reshape(n, 3)[:, :2] / h
        slip[k] = np.linalg.norm(dv, axis=1)
        sliding[k] = state == 1
        released[k] = state == 2
    return ComplianceHistory(times=t, x=out_x, delta_u=out_y[:, :6], delta_q=out_y[:, 6:], slip_velocity=slip,
                             sliding=sliding, released=released)

