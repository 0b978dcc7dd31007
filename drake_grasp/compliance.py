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

With ``Kc = k I`` (one k at every contact) and ``Kq = 0`` the solution lies in ``Im Gᵀ + Im Hᵀ``
and equals ``pinv([G; H]) [−w_ext; H-space torque]``: its U_PI part is zero (NOTES §7). Passive
internal force comes from anisotropy (``k_t ≠ k_n``), contacts of different stiffness, or the
preload ``λ0``; joint stiffness with ``Kc = k I`` makes none but moves the active internal part.

Unilateral contact and friction: an active-set iteration (at most ``max_iterations``
solves). A contact whose elastic trial normal force ``λ0_n + k_n δ_n`` is ``<= 0`` is released
(``λ_i = 0``); a contact whose trial tangential force exceeds ``μ`` times its normal force
slides: ``λ_t = μ λ_n t̂`` with ``t̂`` the trial force's direction (radial return), the normal
still elastic. A sliding contact whose plastic slip would oppose ``t̂`` sticks again; a released
contact whose gap closes engages again. The loop stops when the set (and ``t̂``) no longer
change; ``converged`` says whether it did (False after ``max_iterations`` or when a set repeats:
the iteration is not guaranteed to converge for degenerate grasps, e.g. fingers under zero torque
that can carry load through their joint axes; the last solve is then returned with its residuals).

Joint couplings (``q_j0 = r q_j1 + offset``, e.g. the Shadow hand's J0–J1 tendons, which the
plant enforces with coupler constraints): the hand moves in the coupled subspace
``Δq = T Δq_ind`` (``T`` of :func:`~drake_grasp.couplings.actuation_map`, restricted to the hand's
velocities), and the hand equilibrium is the one of the independent coordinates, the rows above
projected with ``Tᵀ``. :meth:`GraspCompliance.from_plant` with ``couplings=`` then stores the
coupled quantities under the same names: ``J ← J T``, ``B ← Tᵀ B``, ``Kq ← Tᵀ Kq T``,
``τ_g ← Tᵀ τ_g``, ``Δq`` is ``Δq_ind`` (``coupling_map`` is ``T``: ``T Δq_ind`` gives every hand
joint), and ``H`` is the coupled H, ``H_A = (Tᵀ B)_A⁺ (Tᵀ Jᵀ)_A`` on the actuated independent
coordinates A (an actuator with no contact on the links it moves has a zero row; nothing divides
by a row of H). An independent coordinate with no actuator is a free joint: its row of the hand
equilibrium says ``(J T)ᵀ λ = Tᵀ τ_g`` (no actuator torque), as the plant does.

SAP's contact parameters, as :meth:`GraspCompliance.from_plant` reads them from a plant, are in
:mod:`drake_grasp.sap_contact`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError, ModelError, check_flag
from drake_grasp.grasp import GraspModel, float_array, nonnegative_vector
from drake_grasp.model_checks import check_plant
from drake_grasp.sap_contact import (
    SAP_SIGMA,
    actuator_joint_stiffness,
    geometry_parameters,
    hand_jacobians,
    joint_damping_vector,
    sap_parameters,
)
from drake_grasp.scene import plant_context_of

__all__ = ["SAP_SIGMA", "GraspCompliance"]


def _joint_stiffness(value, nv: int) -> np.ndarray:
    if value is None:
        return np.zeros((nv, nv))
    K = float_array("joint_stiffness", value)
    if K.ndim == 0 or K.ndim == 1:
        K = np.diag(nonnegative_vector("joint_stiffness", K, nv))
    if K.shape != (nv, nv) or not np.all(np.isfinite(K)):
        raise GraspInputError(
            f"joint_stiffness must be a scalar, ({nv},) or ({nv}, {nv}) [N·m/rad]; got shape {K.shape}"
        )
    if np.abs(K - K.T).max() > 1e-9 * max(1.0, np.abs(K).max()):
        raise GraspInputError("joint_stiffness must be symmetric (a stiffness matrix); got a non-symmetric matrix")
    if np.linalg.eigvalsh(0.5 * (K + K.T)).min() < -1e-9 * max(1.0, np.abs(K).max()):
        raise GraspInputError("joint_stiffness must be positive semidefinite")
    return K


@array_equality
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
        (With couplings, nv is the number of independent hand coordinates and J, B, Kq,
        tau_gravity are the coupled ones; see the module docstring.)
        c_normal: (n,) normal damping [N·s/m] (SAP: ``τ_d k``), used by :func:`predict_contact_history`.
        c_tangential: (n,) tangential damping [N·s/m] (SAP's regularized stiction ``1/(σ w δt)``;
            0: none), used by :func:`predict_contact_history`.
        velocity_names: nv names of the hand velocities (for reports; with couplings, the
            independent coordinates' joints).
        info: how the values were obtained (per-contact geometry values, SAP regime, ...).
        coupling_map: None (no couplings), or (nv_hand, nv) ``T``: the hand joints' displacement
            is ``T Δq`` (rows in the plant's velocity order of the hand joints,
            ``info["hand_velocity_names"]``).
        inertia: None, or (6 + nv, 6 + nv) the mass matrix on ``y = [Δu; Δq]``: the object's
            spatial inertia about its origin in W (``[δθ; δp]`` order) and the hand's mass
            matrix (``Tᵀ M T`` with couplings); object–hand blocks 0. Used by
            :func:`~drake_grasp.prediction.predict_contact_history` with ``dynamics=True``.
        joint_damping: None, or (nv, nv) the hand's joint damping [N·m·s/rad] (``Tᵀ D T``), idem.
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
    coupling_map: np.ndarray | None = field(default=None, compare=False)
    inertia: np.ndarray | None = field(default=None, compare=False)
    joint_damping: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        G = float_array("G", self.G)
        if G.ndim != 2 or G.shape[0] != 6 or G.shape[1] % 3 or G.shape[1] == 0:
            raise GraspInputError(f"G must have shape (6, 3n); got {G.shape}")
        n = G.shape[1] // 3
        J = float_array("J", self.J)
        if J.ndim != 2 or J.shape[0] != 3 * n:
            raise GraspInputError(f"J must have shape ({3 * n}, nv); got {J.shape}")
        nv = J.shape[1]
        B = float_array("B", self.B)
        if B.ndim != 2 or B.shape[0] != nv:
            raise GraspInputError(f"B must have shape ({nv}, nu); got {B.shape}")
        H = float_array("H", self.H)
        if H.shape != (B.shape[1], 3 * n):
            raise GraspInputError(f"H must have shape ({B.shape[1]}, {3 * n}); got {H.shape}")
        values = dict(
            G=G, J=J, B=B, H=H,
            k_normal=nonnegative_vector("k_normal", self.k_normal, n, allow_zero=False),
            k_tangential=nonnegative_vector("k_tangential", self.k_tangential, n),
            c_normal=nonnegative_vector("c_normal", self.c_normal, n),
            c_tangential=nonnegative_vector("c_tangential", self.c_tangential, n),
            Kq=_joint_stiffness(self.Kq, nv),
            tau_gravity=float_array("tau_gravity", self.tau_gravity).reshape(-1),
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
        if self.coupling_map is not None:
            T = np.array(self.coupling_map, dtype=float)
            if T.ndim != 2 or T.shape[1] != nv or not np.all(np.isfinite(T)):
                raise GraspInputError(f"coupling_map must be a finite (nv_hand, {nv}) matrix; got shape {T.shape}")
            T.setflags(write=False)
            object.__setattr__(self, "coupling_map", T)
        for key, shape in (("inertia", (6 + nv, 6 + nv)), ("joint_damping", (nv, nv))):
            if getattr(self, key) is not None:
                v = np.array(getattr(self, key), dtype=float)
                if v.shape != shape or not np.all(np.isfinite(v)):
                    raise GraspInputError(f"{key} must be a finite {shape} matrix; got shape {v.shape}")
                v.setflags(write=False)
                object.__setattr__(self, key, v)

    # ------------------------------------------------------------------------------------
    def __repr__(self) -> str:
        """A summary (sizes and stiffness ranges), not the matrices."""
        kq = "none" if not np.any(self.Kq) else f"{np.min(np.diag(self.Kq)):g}..{np.max(np.diag(self.Kq)):g} N·m/rad"
        return (f"GraspCompliance({self.num_contacts} contacts, {self.num_velocities} hand velocities, k_normal "
                f"{self.k_normal.min():g}..{self.k_normal.max():g} N/m, k_tangential {self.k_tangential.min():g}.."
                f"{self.k_tangential.max():g} N/m, joint stiffness {kq})")

    @property
    def num_contacts(self) -> int:
        """n, the contacts."""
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
        """True if ``k_t == k_n`` at every contact (no U_PI from anisotropy). The identities of an
        isotropic contact (no U_PI at all, the prediction of Problem 6's torques = its force) need
        more: the same k at every contact (:attr:`is_uniform`)."""
        return bool(np.allclose(self.k_tangential, self.k_normal, rtol=1e-12, atol=0.0))

    @property
    def is_uniform(self) -> bool:
        """True if ``Kc = k I``: isotropic with one stiffness at every contact."""
        return self.is_isotropic and bool(np.allclose(self.k_normal, self.k_normal[0], rtol=1e-12, atol=0.0))

    def with_stiffness(self, *, k_normal=None, k_tangential=None, joint_stiffness=None) -> GraspCompliance:
        """A copy with other stiffness values (None keeps the current ones)."""
        return GraspCompliance(
            self.k_normal if k_normal is None else k_normal,
            self.k_tangential if k_tangential is None else k_tangential,
            self.Kq if joint_stiffness is None else joint_stiffness,
            self.J, self.G, self.H, self.B, self.tau_gravity, self.c_normal, self.c_tangential,
            self.velocity_names, dict(self.info), self.coupling_map, self.inertia, self.joint_damping,
        )

    def with_grasp(self, grasp: GraspModel, J=None) -> GraspCompliance:
        """A copy at another configuration: ``G``, ``H`` from ``grasp``; ``J`` given, or ``Hᵀ``
        when ``B`` is the identity (matrix-only models)."""
        if not isinstance(grasp, GraspModel):
            raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
        if J is None:
            if self.B.shape[0] != self.B.shape[1] or not np.array_equal(self.B, np.eye(self.B.shape[0])):
                raise GraspInputError("J is required when B is not the identity (a plant-made compliance)")
            J = grasp.H.T
        return GraspCompliance(self.k_normal, self.k_tangential, self.Kq, J, grasp.G, grasp.H, self.B,
                               self.tau_gravity, self.c_normal, self.c_tangential, self.velocity_names,
                               dict(self.info), self.coupling_map, self.inertia, self.joint_damping)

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
        kn = nonnegative_vector("k_normal", k_normal, n, allow_zero=False)
        kt = _tangential(kn, k_tangential, tangential_ratio)
        return cls(kn, kt, _joint_stiffness(joint_stiffness, nu), grasp.H.T, grasp.G, grasp.H, np.eye(nu),
                   np.zeros(nu), c_normal, c_tangential, tuple(f"u{j}" for j in range(nu)),
                   dict(source="matrices"))

    @classmethod
    def from_plant(cls, plant, plant_context, grasp: GraspModel, *, joint_stiffness=None,
                   tangential_ratio: float | None = None, k_normal=None, k_tangential=None, scene_graph=None,
                   object_body=None, gravity: bool = True, sigma: float = SAP_SIGMA,
                   couplings=()) -> GraspCompliance:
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
            couplings: joint couplings the plant enforces (``HandScene.couplings``, Coupling objects
                or ``(joint0, joint1, ratio[, offset])``); default none. With couplings the model
                lives in the coupled subspace (module docstring), ``grasp.H`` must be the coupled
                H (:func:`~drake_grasp.couplings.coupled_grasp` ``(...).grasp`` or the controller's
                ``nominal_grasp``) and ``joint_stiffness`` is given on the hand velocities (nv_hand)
                before the projection.

        Raises:
            ModelError: no contacts in ``grasp``, declared contacts or missing properties with no
                explicit stiffness, a context of another plant, a ``grasp.H`` that is not the plant's
                (coupled) H at ``plant_context``, a coupling naming a joint the plant does not have.
        """
        check_plant(plant)
        if not isinstance(grasp, GraspModel):
            raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
        contacts = grasp.contacts
        if contacts is None or any(not hasattr(c, "p_BC") for c in contacts):
            raise ModelError("grasp.contacts must hold Contact objects (make the grasp with grasp_from_plant)")
        context = plant_context_of(plant, plant_context)
        hj = hand_jacobians(plant, context, contacts, object_body=object_body, scene_graph=scene_graph)
        k_geom, tau_d, info = geometry_parameters(hj.inspector, contacts)
        n = grasp.num_contacts
        if k_normal is not None:
            kn = nonnegative_vector("k_normal", k_normal, n, allow_zero=False)
        else:
            missing = [c.name for i, c in enumerate(contacts) if not np.isfinite(k_geom[i])]
            if missing:
                why = ("declared contacts (no GeometryId)" if any(c.hand_geometry is None for c in contacts)
                       else "geometries without point_contact_stiffness" if hj.inspector is not None
                       else "no SceneGraph to read proximity properties from (pass a root context or scene_graph=)")
                raise ModelError(
                    f"contacts {missing} have no contact stiffness ({why}): pass k_normal= (and k_tangential= "
                    "or tangential_ratio=) explicitly [N/m]"
                )
            kn = k_geom.copy()
        sap = sap_parameters(plant, context, kn, tau_d, hj.J_rel, sigma=sigma)
        info.update(sap.info)
        if not sap.info["sap"]:  # (TAMSI's, Lagged's forces were 0.73 and 0.42 off the prediction, unwarned)
            solver = "a continuous plant" if plant.time_step() == 0 else \
                f"the {str(plant.get_discrete_contact_approximation()).split('.')[-1][1:]} contact approximation"
            warnings.warn(f"GraspCompliance.from_plant: {solver}, not SAP: the model takes the geometry's stiffness "
                          "without SAP's near-rigid regime, damping or creep; its predictions (predict_forces, "
                          "robust=True, unknown_push_response) are validated under SAP only", UserWarning, stacklevel=2)
        if sap.k_effective is not None and k_normal is None:
            kn = sap.k_effective
        c_n = np.zeros(n) if sap.k_effective is None else sap.tau_d * kn
        kt = _tangential(kn, k_tangential, tangential_ratio)
        if joint_stiffness is None:
            Kq = actuator_joint_stiffness(plant, hj.v_idx)
            info["joint_stiffness"] = "PD gains" if np.any(Kq) else "torque control (0)"
        else:
            Kq = _joint_stiffness(joint_stiffness, hj.v_idx.size)
            info["joint_stiffness"] = "user"
        nv = hj.v_idx.size
        gravity = check_flag("gravity", gravity)  # ("no" read as true before)
        tau_g = plant.CalcGravityGeneralizedForces(context)[hj.v_idx] if gravity else np.zeros(nv)
        if couplings is None or len(couplings) == 0:
            H = (hj.J @ hj.B).T
            if H.shape == grasp.H.shape and not np.allclose(H, grasp.H, atol=1e-9 * max(1.0, np.abs(grasp.H).max())):
                raise ModelError("grasp.H does not match the plant's Jacobians at plant_context: evaluate the grasp "
                                 "at the same configuration")
            return cls(kn, kt, Kq, hj.J, grasp.G, grasp.H, hj.B, tau_g, c_n, sap.c_t, hj.v_names, info, None,
                       *_dynamics(plant, context, hj, np.eye(nv)))
        T, names, chosen = _hand_coupling_map(plant, hj, couplings)
        J, B = hj.J @ T, T.T @ hj.B
        H = _coupled_H(J, B)
        atol = 1e-9 * max(1.0, np.abs(grasp.H).max())
        if H.shape == grasp.H.shape and not np.allclose(H, grasp.H, atol=atol):
            H_free = (hj.J @ hj.B).T
            uncoupled = H_free.shape == grasp.H.shape and np.allclose(H_free, grasp.H, atol=atol)
            hint = (" (it is the uncoupled H (J B)ᵀ: use coupled_grasp(...).grasp or the controller's nominal_grasp)"
                    if uncoupled else ": evaluate the grasp at the same configuration and couplings")
            raise ModelError(f"grasp.H does not match the plant's coupled H at plant_context{hint}")
        info.update(couplings=[(c.joint0, c.joint1, c.ratio) for c in chosen], hand_velocity_names=list(hj.v_names))
        return cls(kn, kt, T.T @ Kq @ T, J, grasp.G, grasp.H, B, T.T @ tau_g, c_n, sap.c_t, names, info, T,
                   *_dynamics(plant, context, hj, T))


def _dynamics(plant, context, hj, T):
    """(inertia (6 + n, 6 + n), joint damping (n, n)) on ``[Δu; Δq_ind]``, ``Δq = T Δq_ind``; the object's
    block is its spatial inertia about its origin in W (zeros without an object body)."""
    n = T.shape[1]
    inertia = np.zeros((6 + n, 6 + n))
    if hj.object_body is not None:
        R_WB = plant.EvalBodyPoseInWorld(context, hj.object_body).rotation()
        M_BBo_W = hj.object_body.CalcSpatialInertiaInBodyFrame(context).ReExpress(R_WB)
        inertia[:6, :6] = M_BBo_W.CopyToFullMatrix6()  # [ω; v] order about Bo, in W
    M = plant.CalcMassMatrix(context)[np.ix_(hj.v_idx, hj.v_idx)]
    inertia[6:, 6:] = T.T @ M @ T
    damping = joint_damping_vector(plant, context)
    D = T.T @ np.diag(damping[hj.v_idx]) @ T
    return inertia, D


def _hand_coupling_map(plant, hj, couplings):
    """``T`` (nv_hand, n_ind) of :func:`~drake_grasp.couplings.actuation_map` on the hand's velocities, the
    independent coordinates' names and the couplings."""
    from drake_grasp.couplings import actuation_map  # couplings builds on the analysis and the scenes

    amap = actuation_map(plant, couplings)
    dependent = {plant.GetJointByName(c.joint0).velocity_start() for c in amap.couplings}
    independent = [i for i in range(plant.num_velocities()) if i not in dependent]  # actuation_map's columns
    pos = {int(v): k for k, v in enumerate(hj.v_idx)}
    cols = [k for k, i in enumerate(independent) if i in pos]
    others = np.setdiff1d(np.arange(plant.num_velocities()), hj.v_idx)
    if np.any(amap.T[np.ix_(others, cols)]) or np.any(amap.T[np.ix_(hj.v_idx, [k for k in range(len(independent))
                                                                              if k not in set(cols)])]):
        raise ModelError("couplings must couple hand joints (joints of the model instances with actuators) only")
    T = amap.T[np.ix_(hj.v_idx, cols)]
    names = tuple(hj.v_names[pos[independent[k]]] for k in cols)
    return T, names, amap.couplings


def _coupled_H(J: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(nu, 3n) the coupled H of coupled ``J`` (3n, n_ind) and ``B`` (n_ind, nu): ``B_A⁺ (Jᵀ)_A`` on the
    actuated coordinates A (rows of B not zero), as :func:`~drake_grasp.couplings.actuation_map`'s E."""
    act = np.flatnonzero(np.any(B != 0.0, axis=1))
    return np.linalg.pinv(B[act]) @ J.T[act]


def _tangential(kn: np.ndarray, k_tangential, tangential_ratio) -> np.ndarray:
    if k_tangential is not None and tangential_ratio is not None:
        raise GraspInputError("give k_tangential or tangential_ratio, not both")
    if k_tangential is not None:
        return nonnegative_vector("k_tangential", k_tangential, kn.size)
    ratio = 1.0 if tangential_ratio is None else tangential_ratio
    return kn * nonnegative_vector("tangential_ratio", ratio, kn.size)
