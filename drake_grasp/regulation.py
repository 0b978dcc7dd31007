"""Object pose regulation: :class:`ObjectImpedance`, the wrench that brings the object back.

The grasp controller distributes a designed wrench over the contacts (Problem 6 or 5). Without
a pose term that wrench only balances the known external wrench, so an unknown push or a slow
creep of the contacts moves the object and nothing brings it back. This module adds an
impedance with integral action on the object's pose error:

    F_r = -K_p e_p - D_p v_WO - K_i ∫ e_p dt          (force on the object, W) [N]
    T_r = -K_r e_R - D_r w_WO - K_ri ∫ e_R dt         (torque about the object origin, W) [N·m]

with ``e_p = p_WO - p_WO_des`` [m], ``e_R`` the rotation vector of ``R_WO R_WO_des^T`` [rad],
``v_WO``, ``w_WO`` the object's translational and angular velocity in W. The hand is asked to
apply ``[T_r; F_r]`` on top of balancing the external wrench: the programs receive
``w_design = w_ext - [T_r; F_r]`` (equilibrium ``G x + w_design = 0``).

Gains (:func:`impedance_gains`): with a bandwidth ``ω`` [rad/s], the object's mass m and its
rotational inertia about its origin I_O (a scalar, the mean of the principal moments),

    K_p = 3 m ω²,  D_p = 3 m ω,  K_i = m ω³    (and the same with I_O for the rotation),

(``integral=False``: the PD gains ``K = m ω²``, ``D = 2 m ω``, a double pole at ``-ω``),
so the closed loop of a free object pushed by the commanded wrench, ``m s³ + D_p s² + K_p s +
K_i``, is ``m (s + ω)³``: a triple real pole at ``-ω``, critically damped (no overshoot), and
the integral term removes the steady error a constant unknown push or creep would leave. The
argument holds while (a) the loop is fast against ω: the control period T gives a phase lag of
about ``ω T`` rad at the crossover (choose ``ω T`` well below 1), (b) the contact stiffness k_c
is stiff against ω: the contact mode ``sqrt(k_c / m)`` sits well above ω, so the fingers and the
object move as one body at the loop's frequencies, and (c) the fingers add little mass (they
add to m along the directions they move with the object, which only lowers the real
bandwidth). The restoring force and torque are saturated (``max_force``, ``max_torque``, norms)
and the integrators are clamped to the same bounds (anti-windup), so a large error asks for a
bounded, feasible wrench.

The controller's ``regulation_mode`` says how the restoring wrench reaches the hand: "torque" adds
it as finger torque on top of the optimum (keeps the passive contacts loaded over long holds),
"wrench" lets the force programs balance it (keeps more contacts under pushes the controller is not
told of), "switch" (the controller's default) uses "wrench" for ``switch_hold`` after the object
moved faster than ``switch_speed`` or while a contact of the grasp is lost (the torque-made
restoring force counts on the contacts being there; the force programs redistribute over the ones
left), and "torque" otherwise. A return to "torque" that loses a contact (or sets the object moving)
again within ``switch_hold`` doubles the next hold, up to 16 times (:data:`MAX_BACKOFF`): under a
sustained push the torque-made restoring force cannot carry what the integrators hold (the cones let
it apply 1/4 of it on an unknown +z 20 N push), so each return re-opened the palm within 3 ms, every
0.59 s; one that holds for ``switch_hold`` resets it. Going to "wrench", the integrators are scaled
by the fraction of its request the last "torque" step applied (the cones let it apply 1/128–1 of it,
and the integrators wind up meanwhile): the force programs start from the restoring wrench the hand
was exerting, not from a wound-up one they cannot balance (measured on the Shadow hand: a 2 N
unknown push lost without it, held with it). A push sets the object moving at ~0.1 m/s within a
control period, the creep of a quiet hold is ~10 µm/s (at most 0.4 mm/s on the Shadow hand; a 10 N
unknown upward push on the paper hand moves it at 8 mm/s, which the speed trigger misses and the
lost-contact trigger catches once the palm goes); a jump of the known external wrench (an entry by
more than :data:`KNOWN_CHANGE` in a step) suppresses triggers for ``switch_hold``: that push is in
the force programs already, the motion after it is the compliance taking it up
(``benchmarks/holding.py --controller '{"regulation_mode": "switch"}'``).

Poses are read from the plant state of a floating object: ``q = [quat_WO (w, x, y, z); p_WO]``
and ``v = [w_WO; v_WO]`` (Drake's quaternion floating joint, both in W).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from drake_grasp.errors import GraspInputError

__all__ = ["REGULATOR_STATE_SIZE", "ImpedanceGains", "ObjectImpedance", "impedance_gains", "restore_by_torque",
           "rotation_error"]

# The regulator's memory in a controller Context: [updates so far (capped), p_des (3), quat_des (4), ∫e_p (3),
# ∫e_R (3), steps left in the "wrench" restore mode (the "switch" mode's timer), steps left in which a fast
# object does not switch (a known wrench changed), the last known external wrench (6), the scale the last
# step's "torque" restore applied (1 after a "wrench" step; :meth:`ObjectImpedance.applied`), steps left in which
# a new "wrench" phase counts as the last return to "torque" failing, the hold's doublings (the backoff)].
REGULATOR_STATE_SIZE = 25
_P, _Q, _IP, _IR = slice(1, 4), slice(4, 8), slice(8, 11), slice(11, 14)
_SWITCH, _QUIET, _W, _SCALE, _RETURNED, _BACKOFF = 14, 15, slice(16, 22), 22, 23, 24
MAX_BACKOFF = 4  # the "wrench" hold doubles at most this often (16 x switch_hold)
KNOWN_CHANGE = 0.1  # a known external wrench entry changing by more than this in a step [N or N·m]


@dataclass(frozen=True)
class ImpedanceGains:
    """Gains of :class:`ObjectImpedance` (SI units: N/m, N·s/m, N/(m·s); N·m/rad, ...).

    Attributes:
        kp, dp, ki: translational stiffness, damping and integral gain.
        kr, dr, ki_r: rotational stiffness, damping and integral gain.
        max_force: bound on ``||F_r||`` [N]; max_torque: bound on ``||T_r||`` [N·m].
        bandwidth: ω [rad/s] the gains were made from.
    """

    kp: float
    dp: float
    ki: float
    kr: float
    dr: float
    ki_r: float
    max_force: float
    max_torque: float
    bandwidth: float


def impedance_gains(mass: float, inertia: float, bandwidth: float, *, max_force: float,
                    max_torque: float, integral: bool = True) -> ImpedanceGains:
    """Critically damped gains (triple pole at ``-bandwidth``) for a body of ``mass`` [kg] and
    rotational inertia ``inertia`` [kg·m²] about its origin; see the module docstring."""
    values = {"mass": mass, "inertia": inertia, "regulation_bandwidth": bandwidth, "max_force": max_force,
              "max_torque": max_torque}
    for name, value in values.items():
        try:
            ok = math.isfinite(float(value)) and float(value) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise GraspInputError(f"{name} must be a finite number > 0; got {value!r}")
    m, j, w = float(mass), float(inertia), float(bandwidth)
    if not integral:  # PD, critically damped: m s² + D s + K = m (s + ω)²
        return ImpedanceGains(m * w * w, 2 * m * w, 0.0, j * w * w, 2 * j * w, 0.0, float(max_force),
                              float(max_torque), w)
    return ImpedanceGains(3 * m * w * w, 3 * m * w, m * w ** 3, 3 * j * w * w, 3 * j * w, j * w ** 3,
                          float(max_force), float(max_torque), w)


def rotation_error(quat, quat_des) -> np.ndarray:
    """The rotation vector [rad] (3,) of ``R(quat) R(quat_des)^T``, in W (quaternions (w, x, y, z))."""
    return np.array(_rotation_error(*(float(v) for v in quat), *(float(v) for v in quat_des)))


def _rotation_error(qw, qx, qy, qz, dw, dx, dy, dz) -> tuple[float, float, float]:
    """:func:`rotation_error` on floats (the per-step path: no array temporaries)."""
    nq = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    nd = math.sqrt(dw * dw + dx * dx + dy * dy + dz * dz)
    qw, qx, qy, qz = qw / nq, qx / nq, qy / nq, qz / nq
    dw, dx, dy, dz = dw / nd, dx / nd, dy / nd, dz / nd
    # q ⊗ conj(d): w = q·d, v = dw q_v - qw d_v - q_v × d_v
    w = qw * dw + qx * dx + qy * dy + qz * dz
    vx = dw * qx - qw * dx - (qy * dz - qz * dy)
    vy = dw * qy - qw * dy - (qz * dx - qx * dz)
    vz = dw * qz - qw * dz - (qx * dy - qy * dx)
    if w < 0:
        w, vx, vy, vz = -w, -vx, -vy, -vz
    s = math.sqrt(vx * vx + vy * vy + vz * vz)
    k = 2.0 if s < 1e-12 else 2.0 * math.atan2(s, w) / s
    return k * vx, k * vy, k * vz


class ObjectImpedance:
    """The restoring wrench of the object's pose error (see the module docstring).

    Args:
        gains: :class:`ImpedanceGains`.
        period: the control period T [s] (the integrators' step).
        q_start, v_start: where the object's quaternion and velocities start in the plant state ``[q; v]``
            (``v_start`` counts the nq positions).
        settle_steps: updates at the grasp's start during which the desired pose follows the object.
        switch_speed: the controller's ``regulation_mode="switch"`` trigger, the object's speed [m/s]
            (None: no switching); switch_hold: how long [s] a trigger (and a jump of the known
            wrench, which suppresses triggers) lasts. :meth:`wrench_mode` reads the result.

    Call ``impedance(x_state, memory, desired=None)`` with the plant state ``[q; v]``, the
    regulator memory (:data:`REGULATOR_STATE_SIZE`,) read from a Context and an optional desired
    pose ``[p_WO; quat_WO]`` (7,); it returns ``(w_restore (6,) [torque; force], new memory,
    position error [m], angle error [rad])``. For the first ``settle_steps`` updates after an
    uninitialized memory (first entry 0: it counts the updates) the desired pose is the current
    one and the integrators stay at zero: the grasp's start is where the object settles once the
    contacts have taken its weight (it starts at exact tangency, with no contact force), not
    the pose at t = 0 that the contact compliance cannot keep (holding that pose would lift the
    object off a passive palm).
    """

    def __init__(self, gains: ImpedanceGains, period: float, q_start: int, v_start: int, settle_steps: int = 0,
                 switch_speed: float | None = None, switch_hold: float = 0.5, integral_deadband=(0.0, 0.0)):
        self.gains = gains
        # (position [m], angle [rad]) errors below which the integrators hold (the controller's always-
        # "wrench" mode: the restoring wrench goes into the force problems, the object pressed against
        # its passive contacts does not move, and the µm offset their compliance leaves wound them up).
        self.deadband_p, self.deadband_r = (float(v) for v in integral_deadband)
        self.period = float(period)
        self.settle_steps = int(settle_steps)
        # The "switch" restore mode: "wrench" for switch_hold [s] after the object moved faster than
        # switch_speed [m/s] (a push; creep is orders of magnitude slower), "torque" otherwise; not
        # for switch_hold after the known external wrench jumped (that push is in the force problems
        # already: the motion after it is the compliance taking it up).
        self.switch_speed = None if switch_speed is None else float(switch_speed)
        self.switch_steps = max(1, int(round(float(switch_hold) / self.period)))
        self._q = slice(q_start, q_start + 4)
        self._p = slice(q_start + 4, q_start + 7)
        self._w = slice(v_start, v_start + 3)
        self._v = slice(v_start + 3, v_start + 6)
        self._nq = None

    def pose(self, x_state) -> tuple[np.ndarray, np.ndarray]:
        """(p_WO (3,), quat_WO (4,)) from a plant state."""
        return x_state[self._p], x_state[self._q]

    def initial_memory(self, x_state) -> np.ndarray:
        """A memory holding the pose of ``x_state`` as the desired one, integrators at zero."""
        memory = np.zeros(REGULATOR_STATE_SIZE)
        memory[0] = self.settle_steps + 1.0
        memory[_P], memory[_Q] = self.pose(x_state)
        memory[_SCALE] = 1.0
        return memory

    @staticmethod
    def wrench_mode(memory) -> bool:
        """Whether the "switch" restore mode is in its "wrench" phase in this memory (list or array)."""
        return memory[_SWITCH] > 0.0

    @staticmethod
    def applied(memory: list, mode: str, scale: float) -> None:
        """Records in ``memory`` (in place) the scale the step's restore applied: ``scale`` after a
        "torque" step, 1 otherwise (read when the "switch" mode next goes to "wrench")."""
        memory[_SCALE] = float(scale) if mode == "torque" else 1.0

    def restore_mode(self, memory) -> str | None:
        """The "switch" mode's choice in this memory ("wrench" or "torque"), None when not switching."""
        if self.switch_speed is None:
            return None
        return "wrench" if self.wrench_mode(memory) else "torque"

    def errors(self, x_state, memory) -> tuple[float, float]:
        """(position error [m], angle error [rad]) from the desired pose of ``memory``."""
        p, quat = self.pose(x_state)
        return float(np.linalg.norm(p - memory[_P])), float(np.linalg.norm(rotation_error(quat, memory[_Q])))


    def __call__(self, x_state, memory, desired=None):
        w_restore, m, e_p, e_a = self.update(x_state, memory.tolist(), desired)
        return w_restore, np.array(m), e_p, e_a

    def update(self, x_state, memory: list, desired=None, w_ext=None, contact_lost: bool = False):
        """As calling it, with the memory a list of floats in and out (the controller's path: its
        memory vector is read and written as one list): ``(w_restore (6,), new memory (list),
        position error [m], angle error [rad])``; ``memory`` itself is not changed. ``w_ext``:
        the known external wrench (6,) of this step, or None (the "switch" mode watches it).
        ``contact_lost``: a contact of the grasp is missing this step (the "switch" mode's
        second trigger, as a fast object)."""
        # Floats throughout (the per-step path: no array temporaries, the norm bounds written
        # out); the pose is x_state[q_start : q_start + 7] = [quat; p], the velocities
        # [w; v] are contiguous too.
        g = self.gains
        m = list(memory)
        q0 = self._q.start
        qw, qx, qy, qz, px, py, pz = x_state[q0 : q0 + 7].tolist()
        settling = m[0] == 0.0 or m[0] < self.settle_steps
        if settling:  # the grasp's start: the desired pose follows
            m = [m[0] + 1.0, px, py, pz, qw, qx, qy, qz, *m[8:]]
            m[8:16] = [0.0] * 8  # integrators and timers as initial_memory (the last known wrench kept)
            m[_SCALE] = 1.0
        if desired is not None:
            m[1:8] = desired[:7].tolist()
        i_v = self._w.start
        w0, w1, w2, v0, v1, v2 = x_state[i_v : i_v + 6].tolist()
        if self.switch_speed is not None:
            quiet = max(m[_QUIET] - 1.0, 0.0)
            if w_ext is not None:
                w_list = w_ext.tolist()
                if not settling and max(abs(a - b) for a, b in zip(w_list, m[_W], strict=True)) > KNOWN_CHANGE:
                    quiet = float(self.switch_steps)
                m[_W] = w_list
            m[_QUIET] = quiet
            fast = contact_lost or v0 * v0 + v1 * v1 + v2 * v2 > self.switch_speed * self.switch_speed
            was = m[_SWITCH] > 0.0
            trigger = fast and not settling and quiet == 0.0
            if trigger and not was:  # into "wrench": the last return to "torque" failing within a hold doubles it
                m[_BACKOFF] = min(m[_BACKOFF] + 1.0, MAX_BACKOFF) if m[_RETURNED] > 0.0 else 0.0
            m[_SWITCH] = float(self.switch_steps << int(m[_BACKOFF])) if trigger else max(m[_SWITCH] - 1.0, 0.0)
            if m[_SWITCH] == 0.0:  # "torque": a return from "wrench" starts the window in which it may fail
                m[_RETURNED] = float(self.switch_steps) if was else max(m[_RETURNED] - 1.0, 0.0)
            scale = m[_SCALE]
            if m[_SWITCH] > 0.0 and not was and 0.0 <= scale < 1.0:
                # Into "wrench": the integrators wound up while "torque" applied only `scale` of their
                # request (the cones); the force programs start from what the hand was applying.
                m[8:14] = [v * scale for v in m[8:14]]
        e0, e1, e2 = px - m[1], py - m[2], pz - m[3]
        r0, r1, r2 = _rotation_error(qw, qx, qy, qz, m[4], m[5], m[6], m[7])
        T = self.period
        kp, dp, ki, kr, dr, ki_r = g.kp, g.dp, g.ki, g.kr, g.dr, g.ki_r
        if ki > 0 and e0 * e0 + e1 * e1 + e2 * e2 > self.deadband_p * self.deadband_p:
            # the integrators, clamped to the bound their term can use (anti-windup)
            a, b, c = m[8] + T * e0, m[9] + T * e1, m[10] + T * e2
            n, bound = math.sqrt(a * a + b * b + c * c), g.max_force / ki
            m[8:11] = (a, b, c) if n <= bound else (a * (bound / n), b * (bound / n), c * (bound / n))
        if ki_r > 0 and r0 * r0 + r1 * r1 + r2 * r2 > self.deadband_r * self.deadband_r:
            a, b, c = m[11] + T * r0, m[12] + T * r1, m[13] + T * r2
            n, bound = math.sqrt(a * a + b * b + c * c), g.max_torque / ki_r
            m[11:14] = (a, b, c) if n <= bound else (a * (bound / n), b * (bound / n), c * (bound / n))
        fx, fy, fz = -kp * e0 - dp * v0 - ki * m[8], -kp * e1 - dp * v1 - ki * m[9], -kp * e2 - dp * v2 - ki * m[10]
        n, bound = math.sqrt(fx * fx + fy * fy + fz * fz), g.max_force
        if n > bound:
            fx, fy, fz = fx * (bound / n), fy * (bound / n), fz * (bound / n)
        tx, ty, tz = (-kr * r0 - dr * w0 - ki_r * m[11], -kr * r1 - dr * w1 - ki_r * m[12],
                      -kr * r2 - dr * w2 - ki_r * m[13])
        n, bound = math.sqrt(tx * tx + ty * ty + tz * tz), g.max_torque
        if n > bound:
            tx, ty, tz = tx * (bound / n), ty * (bound / n), tz * (bound / n)
        return np.array((tx, ty, tz, fx, fy, fz)), m, math.sqrt(e0 ** 2 + e1 ** 2 + e2 ** 2), \
            math.sqrt(r0 ** 2 + r1 ** 2 + r2 ** 2)


RESTORE_RCOND = 1e-3  # restore_by_torque: wrench directions the fingers make this much worse than the best are not made
_HALVINGS = 2.0 ** -np.arange(8)  # the scales a = 1, 1/2, ..., 1/128 tried by restore_by_torque
_HALVINGS_COL = _HALVINGS[:, None]
_GELSD_WORK: dict = {}  # (rows, cols) -> dgelsd's work sizes


def _least_squares(A: np.ndarray, b: np.ndarray, rcond: float) -> np.ndarray:
    """``np.linalg.lstsq(A, b, rcond)[0]`` through LAPACK's dgelsd directly (the same routine,
    without numpy's wrapper: ~10 µs instead of ~18 µs at 6 x 20)."""
    m, n = A.shape
    work = _GELSD_WORK.get((m, n))
    if work is None:
        lwork, iwork, info = lapack.dgelsd_lwork(m, n, 1, rcond)
        work = _GELSD_WORK[(m, n)] = (int(lwork), int(iwork)) if info == 0 else None
    if work is None or not np.isfinite(A).all():
        return np.linalg.lstsq(A, b, rcond=rcond)[0]
    rhs = np.zeros(max(m, n))
    rhs[:m] = b
    x, _, _, info = lapack.dgelsd(A, rhs, work[0], work[1], rcond)
    if info != 0:  # the SVD did not converge: numpy's own path (and its error)
        return np.linalg.lstsq(A, b, rcond=rcond)[0]
    return x[:n]


def _scaled_wrench_map(G, H):
    """``(A, L)``: ``A = G H^T`` (6, q) with its torque rows over L, the contacts' rms distance from O [m]
    (from G's blocks: ``||[p]x R||_F^2 = 2|p|^2``, ``||R||_F^2 = 3``; unscaled when L is 0)."""
    F = G[3:]
    length = math.sqrt(1.5 * float(np.vdot(G[:3], G[:3])) / max(float(np.vdot(F, F)), 1e-300))
    A = G @ H.T
    if length > 0:
        A[:3] /= length
    return A, length


def torque_unreachable(G, H) -> np.ndarray:
    """(6, k) orthonormal wrench directions (torque rows over the contacts' rms distance) that finger
    torques make at most :data:`RESTORE_RCOND` as well as the best one, at the configuration of G and H:
    a plan's, taken out of every step's restoring wrench by :func:`restore_by_torque` (rotated with the
    object), so that the slight turn that makes them barely reachable is never amplified (the paper hand's
    torque about z: sigma/sigma_max grows as 0.8 x the yaw [rad], and a hard cut only moved the cliff)."""
    A, _ = _scaled_wrench_map(G, H)
    U, sv, _ = np.linalg.svd(A)
    keep = sv > RESTORE_RCOND * sv[0] if sv.size and sv[0] > 0 else np.zeros(sv.size, dtype=bool)
    return np.ascontiguousarray(U[:, np.concatenate([~keep, np.ones(6 - sv.size, dtype=bool)])])


def restore_by_torque(x, u, G, H, w_restore, mu, lo, hi, unreachable=None):
    """The regulator's restoring wrench added as finger torque (the controller's "torque" mode).

    ``x_r = H^T y`` with ``G H^T y = w_restore`` (least norm, ``A = G H^T`` by SVD with its torque rows
    over the contacts' rms distance L from O, singular values below :data:`RESTORE_RCOND` of the
    largest dropped: least squares in the directions no torque makes well, e.g. a passive palm's or
    one the grasp makes only through a slight tilt), scaled by the largest
    ``a`` of 1, 1/2, ..., 1/128 that keeps ``x + a x_r`` in the cones ``mu n >= |f_t|`` and
    ``u + a H x_r`` within ``[lo, hi]``.

    Args:
        x: (3n,) contact forces [N] (hand on object, contact frames); u: (nu,) command [N·m].
        G: (6, 3n) grasp map; H: (nu, 3n); w_restore: (6,) ``[torque; force]`` in W.
        mu: friction coefficient(s) of the cones (scalar or (n,)); lo, hi: (nu,) finite limits [N·m].
        unreachable: (6, k) of :func:`torque_unreachable` at a nominal grasp, rotated to W (or None):
            directions taken out of ``w_restore`` first.

    Returns:
        ``(x + a x_r, u + a H x_r, a G x_r, a)``, or ``(x, u, 0, 0.0)`` when no scale fits (or the
        inputs are not finite).
    """
    HT = H.T
    # Least norm by SVD, the torque rows over the contacts' rms distance from O (N·m -> N: then the
    # directions the fingers make well have singular values of one size), directions below RESTORE_RCOND
    # of the largest dropped: a wrench direction the fingers make only by the grasp's tilt (the paper
    # hand's torque about z under 2e-5 rad of orientation noise) took a squeeze of 46 N instead of 11
    # through its 1/sigma, and torques to 98 % of their limits, at "ok" steps (a helper's runs).
    As, length = _scaled_wrench_map(G, H)  # (6, q): the wrench finger torques make, torque rows over L
    ws = np.array(w_restore, dtype=float)
    if length > 0:
        ws[:3] /= length
    if unreachable is not None and unreachable.shape[1]:  # the plan's unreachable directions (in W) left out
        ws -= unreachable @ (unreachable.T @ ws)
    if not (np.isfinite(As).all() and np.isfinite(ws).all()):  # (LAPACK raises on them)
        return x, u, np.zeros(6), 0.0
    y = _least_squares(As, ws, RESTORE_RCOND)
    x_r = HT @ y
    du = H @ x_r
    # The eight scales a = 1, 1/2, ..., 1/128 at once (most steps need a < 1: one vectorized check
    # of all eight costs less than a = 1 alone and then the other seven): the same products and
    # sums as one at a time (1.0 * v == v exactly), so the first that fits is the one a halving
    # loop would choose.
    xa = x + _HALVINGS_COL * x_r
    ua = u + _HALVINGS_COL * du
    fits = np.logical_and.reduce(mu * xa[:, 2::3] >= np.hypot(xa[:, 0::3], xa[:, 1::3]), axis=1)
    fits &= np.logical_and.reduce((ua <= hi) & (ua >= lo), axis=1)
    k = int(fits.argmax())
    if not fits[k]:  # none fits
        return x, u, np.zeros(6), 0.0
    if k == 0:
        return xa[0], ua[0], G @ x_r, 1.0
    a = float(_HALVINGS[k])
    return xa[k], ua[k], a * (G @ x_r), a
