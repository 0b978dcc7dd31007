"""ObjectImpedance: gains with the poles they promise, rotation errors, the restoring wrench."""

import numpy as np
import pytest

from drake_grasp.errors import GraspInputError
from drake_grasp.regulation import (
    REGULATOR_STATE_SIZE,
    ObjectImpedance,
    impedance_gains,
    restore_by_torque,
    rotation_error,
)

M, J, W = 0.5, 5e-4, 100.0


def _state(p=(0.0, 0.0, 0.0), quat=(1.0, 0.0, 0.0, 0.0), w=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0)):
    # a lone floating body: q = [quat; p], v = [w; v]
    return np.array([*quat, *p, *w, *v], dtype=float)


def _impedance(settle=0, integral=True, max_force=100.0):
    gains = impedance_gains(M, J, W, max_force=max_force, max_torque=1.0, integral=integral)
    return ObjectImpedance(gains, 1e-3, 0, 7, settle_steps=settle)


def test_gains_place_the_poles_at_minus_bandwidth():
    g = impedance_gains(M, J, W, max_force=10.0, max_torque=1.0)
    np.testing.assert_allclose(np.roots([M, g.dp, g.kp, g.ki]), [-W] * 3, rtol=1e-4)  # (s + w)^3
    np.testing.assert_allclose(np.roots([J, g.dr, g.kr, g.ki_r]), [-W] * 3, rtol=1e-4)
    pd = impedance_gains(M, J, W, max_force=10.0, max_torque=1.0, integral=False)
    assert pd.ki == pd.ki_r == 0.0
    np.testing.assert_allclose(np.roots([M, pd.dp, pd.kp]), [-W] * 2, rtol=1e-6)  # (s + w)^2


@pytest.mark.parametrize("kwargs", [dict(mass=0.0), dict(mass=float("nan")), dict(inertia=-1.0),
                                    dict(bandwidth="abc"), dict(max_force=0.0)])
def test_bad_gains_are_named(kwargs):
    args = dict(mass=M, inertia=J, bandwidth=W, max_force=1.0, max_torque=1.0) | kwargs
    with pytest.raises(GraspInputError, match="must be a finite number > 0"):
        impedance_gains(args.pop("mass"), args.pop("inertia"), args.pop("bandwidth"), **args)


def test_rotation_error():
    assert np.allclose(rotation_error([1, 0, 0, 0], [1, 0, 0, 0]), 0)
    a = 0.3
    q = [np.cos(a / 2), 0, 0, np.sin(a / 2)]  # about z
    np.testing.assert_allclose(rotation_error(q, [1, 0, 0, 0]), [0, 0, a], atol=1e-12)
    np.testing.assert_allclose(rotation_error(-np.array(q), [1, 0, 0, 0]), [0, 0, a], atol=1e-12)  # -q: same
    np.testing.assert_allclose(rotation_error([1, 0, 0, 0], q), [0, 0, -a], atol=1e-12)


def test_restoring_wrench_opposes_the_error():
    imp = _impedance(integral=False)
    memory = np.zeros(REGULATOR_STATE_SIZE)
    w, memory, e_p, e_a = imp(_state(), memory)  # first call: the desired pose is this one
    assert np.allclose(w, 0) and e_p == e_a == 0.0
    g = imp.gains
    w, memory, e_p, _ = imp(_state(p=(1e-3, 0, 0)), memory)
    np.testing.assert_allclose(w[3:], [-g.kp * 1e-3, 0, 0], rtol=1e-12)
    assert e_p == pytest.approx(1e-3)
    w, _, _, _ = imp(_state(v=(0, 0.01, 0)), memory)
    np.testing.assert_allclose(w[3:], [0, -g.dp * 0.01, 0], rtol=1e-12)
    a = 0.01
    w, _, _, e_a = imp(_state(quat=(np.cos(a / 2), np.sin(a / 2), 0, 0)), memory)
    np.testing.assert_allclose(w[:3], [-g.kr * a, 0, 0], rtol=1e-6)
    assert e_a == pytest.approx(a)


def test_integral_and_saturation():
    imp = _impedance(max_force=5.0)
    memory = imp.initial_memory(_state())
    for _ in range(10):
        w, memory, _, _ = imp(_state(p=(0, 0, -1e-5)), memory)
    np.testing.assert_allclose(memory[8:11], [0, 0, -1e-7], atol=1e-18)  # 10 steps of T e
    assert w[5] > imp.gains.kp * 1e-5  # the integral adds to the proportional push back
    w, memory, _, _ = imp(_state(p=(0.1, 0, 0)), memory)  # 10 cm: saturated
    assert np.linalg.norm(w[3:]) == pytest.approx(5.0)
    assert np.linalg.norm(imp.gains.ki * memory[8:11]) <= 5.0 + 1e-12  # anti-windup


def test_desired_pose_follows_during_the_settle_then_holds():
    imp = _impedance(settle=3, integral=False)
    memory = np.zeros(REGULATOR_STATE_SIZE)
    for k in range(3):  # the object sinks while the contacts take its weight
        w, memory, e_p, _ = imp(_state(p=(0, 0, -1e-6 * (k + 1))), memory)
        assert e_p == 0.0 and np.allclose(w, 0)
    w, memory, e_p, _ = imp(_state(p=(0, 0, -4e-6)), memory)
    assert e_p == pytest.approx(1e-6) and w[5] > 0  # held from the settled pose on


def test_commanded_pose():
    imp = _impedance(integral=False)
    memory = imp.initial_memory(_state())
    desired = np.array([0, 0, 0.01, 1, 0, 0, 0])
    w, memory, e_p, _ = imp(_state(), memory, desired)
    assert e_p == pytest.approx(0.01) and w[5] > 0
    np.testing.assert_array_equal(memory[1:4], desired[:3])


def _restore_reference(x, u, G, H, w, mu, lo, hi):
    """The restoring step written plainly: numpy's lstsq on the torque rows over the contacts' rms
    distance (RESTORE_RCOND), and a halving loop."""
    from drake_grasp.regulation import RESTORE_RCOND

    A = G @ H.T
    L = np.sqrt(np.sum(G[:3] ** 2) / 2 / (np.sum(G[3:] ** 2) / 3))  # |p| rms: ||[p]x R||_F^2 = 2|p|^2, ||R||^2 = 3
    S = np.diag([1 / L] * 3 + [1.0] * 3)
    y = np.linalg.lstsq(S @ A, S @ w, rcond=RESTORE_RCOND)[0]
    x_r = H.T @ y
    a = 1.0
    for _ in range(8):
        xa, ua = x + a * x_r, u + a * (H @ x_r)
        if (mu * xa[2::3] - np.hypot(xa[0::3], xa[1::3])).min() >= 0 and (ua <= hi).all() and (ua >= lo).all():
            return xa, ua, a * (G @ x_r), a
        a *= 0.5
    return x, u, np.zeros(6), 0.0


@pytest.mark.parametrize("rank", [6, 5])
def test_restore_by_torque_matches_the_halving_loop(rank):
    """Same scale as the loop (every candidate a = 1 ... 1/128, and none), forces to rounding; a
    rank-deficient A = G H^T (a passive palm) takes the least-squares path."""
    rng = np.random.default_rng(rank)
    n, nu, scales = 9, 8, set()
    for _ in range(300):
        G = rng.normal(size=(6, 3 * n))
        H = rng.normal(size=(nu, 3 * n))
        if rank < 6:
            G[5] = G[4]  # two rows alike: A A^T singular
        x = np.tile([0.0, 0.0, 1.0], n) + rng.normal(0.0, 0.2, 3 * n) * np.tile([1.0, 1.0, 0.0], n)
        u = rng.uniform(-0.5, 0.5, nu)
        w = rng.normal(size=6) * 10.0 ** rng.uniform(-4, 0)
        mu, lo, hi = np.full(n, 0.8), np.full(nu, -1.0), np.full(nu, 1.0)
        got, ref = restore_by_torque(x, u, G, H, w, mu, lo, hi), _restore_reference(x, u, G, H, w, mu, lo, hi)
        assert got[3] == ref[3]
        scales.add(ref[3])
        for a, b in zip(got[:3], ref[:3], strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert {1.0, 0.0} <= scales and len(scales) >= 5  # the cases were exercised


def test_switch_timer_starts_on_a_fast_object_and_runs_down():
    gains = impedance_gains(M, J, W, max_force=100.0, max_torque=1.0)
    imp = ObjectImpedance(gains, 1e-3, 0, 7, switch_speed=0.01, switch_hold=0.003)  # 3 steps
    mem = imp.initial_memory(_state())
    assert mem.size == REGULATOR_STATE_SIZE and not imp.wrench_mode(mem)
    _, m, _, _ = imp.update(_state(v=(0.0, 0.0, 0.009)), mem.tolist())  # slower than the trigger
    assert not imp.wrench_mode(m)
    _, m, _, _ = imp.update(_state(v=(0.0, 0.008, 0.008)), m)  # 11.3 mm/s: fires
    seen = [imp.wrench_mode(m)]
    for _ in range(4):
        _, m, _, _ = imp.update(_state(), m)
        seen.append(imp.wrench_mode(m))
    assert seen == [True, True, True, False, False]  # the hold's 3 steps, then "torque" again
    plain = _impedance()  # no switch_speed: never in the "wrench" phase
    _, m, _, _ = plain.update(_state(v=(1.0, 0.0, 0.0)), plain.initial_memory(_state()).tolist())
    assert not plain.wrench_mode(m)


def test_a_lost_contact_holds_the_switch_on_while_it_lasts():
    gains = impedance_gains(M, J, W, max_force=100.0, max_torque=1.0)
    imp = ObjectImpedance(gains, 1e-3, 0, 7, switch_speed=0.01, switch_hold=0.003)  # 3 steps
    m = imp.initial_memory(_state()).tolist()
    seen = []
    for lost in (False, True, True, True, True, False, False, False, False):  # an object at rest throughout
        _, m, _, _ = imp.update(_state(), m, contact_lost=lost)
        seen.append(imp.wrench_mode(m))
    assert seen == [False, True, True, True, True, True, True, False, False]  # lost, then the 3-step hold
    plain = _impedance()  # no switch_speed: the flag changes nothing
    _, m, _, _ = plain.update(_state(), plain.initial_memory(_state()).tolist(), contact_lost=True)
    assert not plain.wrench_mode(m)


def test_going_to_wrench_starts_from_what_the_torque_restore_applied():
    """The integrators wound up while "torque" applied a quarter of their request: the switch to
    "wrench" scales them to that quarter (and only at the switch, only after a scaled "torque" step)."""
    gains = impedance_gains(M, J, W, max_force=100.0, max_torque=1.0)
    imp = ObjectImpedance(gains, 1e-3, 0, 7, switch_speed=0.01, switch_hold=0.003)
    off = _state(p=(1e-3, 0.0, 0.0))  # 1 mm off the desired pose: the integrator grows
    results = {}
    for mode, scale in (("torque", 0.25), ("wrench", 0.25), ("torque", 1.0)):
        m = imp.initial_memory(_state()).tolist()
        for _ in range(50):
            _, m, _, _ = imp.update(off, m)
        wound = m[8]
        imp.applied(m, mode, scale)
        _, m, _, _ = imp.update(_state(p=(1e-3, 0.0, 0.0), v=(0.05, 0.0, 0.0)), m)  # fast: "wrench" from now
        assert imp.wrench_mode(m)
        results[(mode, scale)] = (m[8] - 1e-6) / wound  # (this step adds T e_p = 1e-6 after the scaling)
        _, m2, _, _ = imp.update(off, m)  # already in "wrench": no second scaling
        assert m2[8] == pytest.approx(m[8] + 1e-6, rel=1e-12)
    assert wound > 1e-5
    assert results[("torque", 0.25)] == pytest.approx(0.25, rel=1e-9)
    assert results[("wrench", 0.25)] == pytest.approx(1.0, rel=1e-9)
    assert results[("torque", 1.0)] == pytest.approx(1.0, rel=1e-9)


def test_a_known_wrench_jump_keeps_the_switch_off_for_the_hold():
    gains = impedance_gains(M, J, W, max_force=100.0, max_torque=1.0)
    imp = ObjectImpedance(gains, 1e-3, 0, 7, switch_speed=0.01, switch_hold=0.003)  # 3 steps
    weight = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -M * 9.81])
    m = np.zeros(REGULATOR_STATE_SIZE).tolist()  # a fresh Context: the first update settles
    _, m, _, _ = imp.update(_state(), m, w_ext=weight)
    _, m, _, _ = imp.update(_state(), m, w_ext=weight + 0.05)  # a small change (a sinusoid's step): no effect
    pushed = weight + np.array([0.0, 0.0, 0.0, 20.0, 0.0, 0.0])  # a known 20 N step
    fast = _state(v=(0.05, 0.0, 0.0))
    seen = []
    for w in (pushed, pushed, pushed, pushed):
        _, m, _, _ = imp.update(fast, m, w_ext=w)
        seen.append(imp.wrench_mode(m))
    assert seen == [False, False, False, True]  # the jump's 3 quiet steps, then the fast object switches
    _, m2, _, _ = imp.update(fast, m, w_ext=weight)  # the known push ends: quiet again at once
    _, m2, _, _ = imp.update(_state(), m2, w_ext=weight)
    assert imp.wrench_mode(m2)  # the switch already made runs its own hold down


def test_a_return_to_torque_that_fails_doubles_the_wrench_hold():
    """The limit cycle of a sustained unknown push (each return to "torque" re-opened the palm within 3 ms,
    every switch_hold): a trigger within switch_hold of a return doubles the next hold, up to 16x; a return
    that holds for switch_hold resets it."""
    gains = impedance_gains(M, J, W, max_force=100.0, max_torque=1.0)
    imp = ObjectImpedance(gains, 1e-3, 0, 7, switch_speed=0.01, switch_hold=0.004)  # 4 steps
    m = np.zeros(REGULATOR_STATE_SIZE).tolist()
    _, m, _, _ = imp.update(_state(), m)  # settles
    quiet = _state()

    def hold_after_trigger(m):
        """The hold a triggering step (contact lost) arms: the updates until "torque" again."""
        _, m, _, _ = imp.update(quiet, m, contact_lost=True)
        steps = 0
        while imp.wrench_mode(m):
            _, m, _, _ = imp.update(quiet, m)
            steps += 1
        return steps, m

    holds = []
    for _ in range(6):  # each return fails at once (the contact is lost on the next step)
        steps, m = hold_after_trigger(m)
        holds.append(steps)
    assert holds == [4, 8, 16, 32, 64, 64]
    for _ in range(4):  # a return that holds for switch_hold: the next trigger starts from switch_hold again
        _, m, _, _ = imp.update(quiet, m)
    steps, m = hold_after_trigger(m)
    assert steps == 4


def test_the_wrench_modes_integrators_hold_within_their_deadband():
    """Always-"wrench": the µm offset of a pressed contact's compliance no longer integrates (it wound
    the paper hand's restoring force from 0.02 to 30.9 N in a 2 s quiet hold)."""
    from drake_grasp.controller_setup import WRENCH_INTEGRAL_DEADBAND, switch_settings

    gains = impedance_gains(M, J, W, max_force=100.0, max_torque=1.0)
    band = ObjectImpedance(gains, 1e-3, 0, 7, integral_deadband=WRENCH_INTEGRAL_DEADBAND)
    plain = ObjectImpedance(gains, 1e-3, 0, 7)
    for imp in (band, plain):
        m = imp.initial_memory(_state())
        for _ in range(100):
            _, m, _, _ = imp(_state(p=(5e-6, 0.0, 0.0)), m)  # 5 µm off: inside the 10 µm band
        imp.inside = float(np.abs(m[8:11]).max())
        for _ in range(10):
            _, m, _, _ = imp(_state(p=(5e-5, 0.0, 0.0)), m)  # 50 µm off: integrates
        imp.outside = float(np.abs(m[8:11]).max())
    assert band.inside == 0.0 and plain.inside > 4e-7 and band.outside > 4e-7
    assert switch_settings("wrench", 0.01, 0.5)[2] == WRENCH_INTEGRAL_DEADBAND
    assert switch_settings("switch", 0.01, 0.5)[2] == switch_settings("torque", 0.01, 0.5)[2] == (0.0, 0.0)


def test_position_integrator_is_clamped_to_what_max_force_can_use():
    """M26: anti-windup: ||∫e_p|| never exceeds max_force / ki, however long the error lasts."""
    gains = impedance_gains(1.0, 0.01, 10.0, max_force=1.0, max_torque=1.0)  # ki = 1000: bound 1e-3 m·s
    reg = ObjectImpedance(gains, period=0.01, q_start=0, v_start=7)
    x0 = np.zeros(13)
    x0[0] = 1.0
    memory = reg.initial_memory(x0)
    moved = x0.copy()
    moved[4] = 0.1  # 0.1 m off: T e = 1e-3 per step
    for _ in range(20):
        w, memory, e_p, _ = reg(moved, memory)
    bound = gains.max_force / gains.ki
    assert np.linalg.norm(memory[8:11]) <= bound * (1 + 1e-12)
    assert np.linalg.norm(w[3:]) <= gains.max_force * (1 + 1e-12)


def test_rotation_error_is_the_rotation_vector_of_R_Rdes_T_for_general_quaternions():
    """M25: e_R = rotvec(R(q) R(q_des)^T) with both rotations about different axes (the cross term
    q_v x d_v of the quaternion product vanishes for parallel axes, the only ones the suite used)."""
    from scipy.spatial.transform import Rotation

    from drake_grasp.regulation import rotation_error

    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        qa, qb = np.roll(a.as_quat(), 1), np.roll(b.as_quat(), 1)  # scipy (x, y, z, w) -> (w, x, y, z)
        b_small = Rotation.from_rotvec(0.3 * rng.normal(size=3)) * a  # near a: |angle| < pi
        qs = np.roll(b_small.as_quat(), 1)
        expected = (b_small * a.inv()).as_rotvec()
        np.testing.assert_allclose(rotation_error(qs, qa), expected, atol=1e-12)
        expected = (a * b.inv()).as_rotvec()
        np.testing.assert_allclose(rotation_error(qa, qb), expected, atol=1e-9)


def _paper_kinematics():
    """(scene, plant, the controller's ContactKinematics, a plant context at q0) of the paper hand."""
    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand")
    ctrl = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                    grasp_positions=scene.q0)
    pc = scene.plant.CreateDefaultContext()
    scene.plant.SetPositions(pc, scene.q0)
    return scene, scene.plant, ctrl.kinematics, pc


def test_restore_by_torque_ignores_a_direction_made_only_by_a_tilt():
    """The paper hand's fingers make no torque about z (every finger in a vertical plane through the
    centre): G H^T is exactly rank 5. A 2e-5 rad turn of the object moves the contact points off those
    planes, and the least-norm restore of a 2.5 mN·m torque about z took a 46 N squeeze (1/sigma), torques
    to 98 % of their limits at "ok" steps under orientation noise (a helper's runs): now the direction is
    dropped, and what the fingers do make is restored exactly."""
    from pydrake.math import RollPitchYaw, RotationMatrix

    scene, plant, kin, pc = _paper_kinematics()
    X = plant.GetFreeBodyPose(pc, scene.object_body)
    X.set_rotation(RotationMatrix(RollPitchYaw(0.0, 0.0, 2e-5)).multiply(X.rotation()))  # (old path: 1605 N)
    plant.SetFreeBodyPose(pc, scene.object_body, X)
    H = kin.update_H(pc)
    G = kin.G_at(X.rotation().matrix())
    s = np.linalg.svd(G @ H.T, compute_uv=False)
    assert 0 < s[-1] / s[0] < 1e-4  # the tilt makes the sixth direction, barely
    n, nu = G.shape[1] // 3, H.shape[0]
    x, u = np.tile([0.0, 0.0, 5.0], n), np.zeros(nu)
    lo, hi = np.full(nu, -2.0), np.full(nu, 2.0)
    x_new, u_new, w_applied, a = restore_by_torque(x, u, G, H, np.array([0, 0, 2.5e-3, 0, 0, 0.0]), 1.0, lo, hi)
    assert a == 1.0 and np.linalg.norm(x_new - x) < 1e-4 and np.abs(u_new).max() < 1e-4  # nothing to make
    w = np.array([0.01, -0.02, 2.5e-3, 0.3, -0.2, 0.1])  # and a wrench the fingers do make, with the z torque
    x_new, u_new, w_applied, a = restore_by_torque(x, u, G, H, w, 1.0, lo, hi)
    assert a == 1.0 and np.linalg.norm(x_new - x) < 1.0
    np.testing.assert_allclose(w_applied[[0, 1, 3, 4, 5]], w[[0, 1, 3, 4, 5]], atol=1e-5)



def test_restore_by_torque_leaves_the_plans_unreachable_directions_out_at_any_turn():
    """The hard cut alone moved the cliff: past a 1.26 mrad turn the torque about z passed it, came back
    with its 1/sigma, and a mixed restoring wrench (1.4 N of force with 50 mN·m about z) was scaled to
    1/128 (a reviewer's find). The plan's unreachable directions, rotated with the object, are taken out
    first: the force is applied whole at every turn. Non-finite inputs return "no scale fits"."""
    from pydrake.math import RigidTransform, RollPitchYaw, RotationMatrix

    from drake_grasp.regulation import torque_unreachable

    scene, plant, kin, pc = _paper_kinematics()
    X0 = plant.GetFreeBodyPose(pc, scene.object_body)
    N_O = torque_unreachable(kin.G_O, kin.update_H(pc))
    np.testing.assert_allclose(np.abs(N_O[:, 0]), [0, 0, 1, 0, 0, 0], atol=1e-9)  # the torque about z, only
    w = np.array([0, 0, -0.05, 1.0, 0.0, 1.0])
    for yaw in (2e-5, 1.5e-3, 3e-3, 3e-2):
        X = RigidTransform(RotationMatrix(RollPitchYaw(0.0, 0.0, yaw)).multiply(X0.rotation()), X0.translation())
        plant.SetFreeBodyPose(pc, scene.object_body, X)
        H, R = kin.update_H(pc), X.rotation().matrix()
        G = kin.G_at(R)
        N = np.vstack([R @ N_O[:3], R @ N_O[3:]])
        n, nu = G.shape[1] // 3, H.shape[0]
        x, u = np.tile([0.0, 0.0, 5.0], n), np.zeros(nu)
        _, u_new, applied, a = restore_by_torque(x, u, G, H, w, 1.0, np.full(nu, -2.0), np.full(nu, 2.0), N)
        assert a == 1.0 and np.abs(u_new).max() < 0.1, yaw
        np.testing.assert_allclose(applied[3:], w[3:], atol=1e-9)
    bad = G.copy()
    bad[0, 0] = np.nan
    assert restore_by_torque(x, u, bad, H, w, 1.0, np.full(nu, -2.0), np.full(nu, 2.0))[3] == 0.0
