"""SolveSkipper on the paper hand's per-step Problem 6 data (the controller's own coefficients)."""

from collections import Counter
from types import SimpleNamespace

import numpy as np
import pytest

from drake_grasp._certificate import feasible
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError
from drake_grasp.programs import ReducedForceProgram
from drake_grasp.scene import make_grasp_scene, object_weight_wrench
from drake_grasp.skipping import SkippingProgram, SolveSkipper

NUM_STEPS, JUMP_AT = 240, 150
JUMP_N = np.array([1.0, -0.5, 0.5])  # [N] added to the disturbance force at JUMP_AT
TOL_N, TOL_NM = 0.05, 0.005
SOLVER_SLACK_N = 2e-3  # the reference is itself an interior-point answer (run.py's X_ATOL)


def _trajectory(ctrl, scene, num_steps=NUM_STEPS, jump_at=JUMP_AT, seed=0):
    """States near the grasp (joints ±1 mrad, object ±0.2 mm, smooth) and a smooth wrench with a
    jump; the controller steps through them and its Problem 6 coefficients are read each step."""
    plant = scene.plant
    c = ctrl.CreateDefaultContext()
    out = c.Clone()
    q0 = np.array(scene.q0)
    nv = plant.num_velocities()
    ctx0 = plant.CreateDefaultContext()
    plant.SetPositions(ctx0, q0)
    weight = object_weight_wrench(plant, ctx0, scene.object_body)
    rng = np.random.default_rng(seed)
    joints = [plant.get_joint(j) for j in plant.GetJointIndices() if plant.get_joint(j).num_positions() == 1]
    phase = rng.uniform(0, 2 * np.pi, len(joints) + 6)
    start = scene.object_body.floating_positions_start()
    data = []
    for k in range(num_steps):
        t = 1e-3 * k
        q = q0.copy()
        for i, joint in enumerate(joints):
            q[joint.position_start()] += 1e-3 * np.sin(4 * np.pi * t + phase[i])
        q[start + 4 : start + 7] += 2e-4 * np.sin(3 * np.pi * t + phase[-3:])
        dist = np.concatenate([0.01 * np.sin(2 * np.pi * t + phase[:3]), 0.5 * np.sin(4 * np.pi * t + phase[3:6])])
        if k >= jump_at:
            dist[3:] += JUMP_N
        ctrl.get_plant_state_input_port().FixValue(c, np.concatenate([q, np.zeros(nv)]))
        ctrl.get_external_wrench_input_port().FixValue(c, weight + dist)
        ctrl.calc_update(c, out.get_mutable_state())
        diag = ctrl.get_diagnostics_output_port().Eval(out)
        assert diag.problem == 6 and diag.success
        coef = ctrl.programs[6].coefficients()
        data.append(dict(coef, x=np.array(diag.x), tau=coef["H"] @ diag.x))
    return data


def _program_like(ctrl):
    """A program with the controller's Problem 6 settings (the controller's own stays untouched)."""
    fp = ctrl.programs[6]
    return ReducedForceProgram(fp.n, fp.q, solver_options=ctrl.solver_options, mu=fp.mu_design * fp.mu_safety,
                               mu_safety=fp.mu_safety, min_normal_force=fp.min_normal_force,
                               num_passive_internal=fp.r, fast=True, num_active_internal=fp.d)


@pytest.fixture(scope="module")
def hand():
    scene = make_grasp_scene("paper_hand")
    ctrl = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    assert ctrl.programs[6].form == "z"
    data = _trajectory(ctrl, scene)
    return ctrl, data


def _run(ctrl, data, **kwargs):
    sp = SkippingProgram(_program_like(ctrl), V_nominal=data[0]["V"], tolerance_N=TOL_N, tolerance_Nm=TOL_NM, **kwargs)
    xs, taus = [], []
    for d in data:
        x, tau, _ = sp.solve(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        xs.append(x)
        taus.append(tau)
    return sp, np.array(xs), np.array(taus)


@pytest.mark.parametrize("carry", ["z", "x"])
def test_within_tolerance_of_solving_every_step(hand, carry):
    ctrl, data = hand
    sp, xs, taus = _run(ctrl, data, carry=carry)
    x_ref, tau_ref = np.array([d["x"] for d in data]), np.array([d["tau"] for d in data])
    dx = np.linalg.norm(xs - x_ref, axis=1)
    dtau = np.linalg.norm(taus - tau_ref, axis=1)
    assert dx.max() <= TOL_N + SOLVER_SLACK_N
    assert dtau.max() <= TOL_NM + SOLVER_SLACK_N
    kept = np.array([s.kept for s in sp.stats])
    assert kept.mean() > 0.5, Counter(s.reason for s in sp.stats)  # it does skip: not a vacuous test
    # The certified bounds hold against the reference (up to the reference's own solver error).
    for s, e in zip(sp.stats, dx, strict=True):
        if s.kept:
            assert e <= s.force_bound_N + SOLVER_SLACK_N


def test_kept_answers_are_feasible_equilibria(hand):
    ctrl, data = hand
    sp, xs, taus = _run(ctrl, data)
    fp = ctrl.programs[6]
    G_nominal = ctrl.nominal_grasp.G
    for s, x, tau, d in zip(sp.stats, xs, taus, data, strict=True):
        if not s.kept:
            continue
        X = x.reshape(-1, 3)
        assert np.all(np.hypot(X[:, 0], X[:, 1]) <= fp.mu_design * X[:, 2] + 1e-8)
        assert np.all(X[:, 2] >= fp.min_normal_force - 1e-8)
        assert np.all(tau >= d["lo"] - 1e-8) and np.all(tau <= d["hi"] + 1e-8)
        np.testing.assert_allclose(tau, d["H"] @ x, atol=1e-12)
        # x - x0 lies in span V (no passive internal part, equilibrium by construction).
        z = np.linalg.lstsq(d["V"], x - d["x0"], rcond=None)[0]
        np.testing.assert_allclose(d["x0"] + d["V"] @ z, x, atol=1e-9)
    assert G_nominal.shape == (6, 3 * fp.n)


def test_resolves_on_wrench_jump_and_every_k_steps(hand):
    ctrl, data = hand
    k = 7
    sp, _, _ = _run(ctrl, data, max_skip_steps=k)
    jump = sp.stats[JUMP_AT]
    assert not jump.kept and jump.reason == "jump"
    assert sp.stats[0].reason == "first"
    run = 0
    for s in sp.stats:
        run = run + 1 if s.kept else 0
        assert run <= k
        assert s.kept_in_row == run
    assert any(s.reason == "max_skip_steps" for s in sp.stats)


def test_jump_without_jump_rule_is_still_certified_or_solved(hand):
    ctrl, data = hand
    sp, xs, _ = _run(ctrl, data, max_x0_change_N=np.inf)
    x_ref = np.array([d["x"] for d in data])
    s = sp.stats[JUMP_AT]
    if s.kept:  # the previous active set was still right: then the certificate holds
        assert np.linalg.norm(xs[JUMP_AT] - x_ref[JUMP_AT]) <= s.force_bound_N + SOLVER_SLACK_N
    assert np.linalg.norm(xs - x_ref, axis=1).max() <= TOL_N + SOLVER_SLACK_N


def test_no_refinement_keeps_the_previous_optimum_only_when_certified(hand):
    ctrl, data = hand
    # With the data changing every step a raw previous optimum is rarely certified; whatever is
    # kept still meets the tolerance, and a constant step is kept (zero gap).
    sp, xs, _ = _run(ctrl, data, refine_iterations=0)
    x_ref = np.array([d["x"] for d in data])
    assert np.linalg.norm(xs - x_ref, axis=1).max() <= TOL_N + SOLVER_SLACK_N
    fp = _program_like(ctrl)
    sk = SolveSkipper(fp, refine_iterations=0, V_nominal=data[0]["V"])
    d = data[3]
    mem = sk.initial_memory()
    x1, _, mem, s1 = sk.step(mem, d["H"], d["V"], d["x0"], d["lo"], d["hi"])
    x2, _, mem, s2 = sk.step(mem, d["H"], d["V"], d["x0"], d["lo"], d["hi"])
    assert not s1.kept and s2.kept and s2.reason == "kept"
    assert s2.gap_bound <= 1e-6 and s2.torque_bound_Nm <= 1e-3
    np.testing.assert_allclose(x2, x1, atol=1e-9)


def test_memory_is_the_only_state(hand):
    ctrl, data = hand
    fp = _program_like(ctrl)
    sk = SolveSkipper(fp, V_nominal=data[0]["V"])
    m0 = sk.initial_memory()
    assert m0.shape == (sk.memory_size,)
    d0, d1 = data[10], data[11]
    _, _, m1, _ = sk.step(m0, d0["H"], d0["V"], d0["x0"], d0["lo"], d0["hi"])
    xa, _, ma, sa = sk.step(m1, d1["H"], d1["V"], d1["x0"], d1["lo"], d1["hi"])
    # Another memory in between (as another Context would) does not change the answer.
    sk.step(m0, data[100]["H"], data[100]["V"], data[100]["x0"], data[100]["lo"], data[100]["hi"])
    xb, _, mb, sb = sk.step(m1, d1["H"], d1["V"], d1["x0"], d1["lo"], d1["hi"])
    assert sa.kept and sb.kept
    np.testing.assert_allclose(xa, xb, atol=1e-12)
    np.testing.assert_allclose(ma, mb, atol=1e-12)


def test_bad_arguments_name_themselves(hand):
    ctrl, _ = hand
    fp = ctrl.programs[6]
    with pytest.raises(GraspInputError, match="program"):
        SolveSkipper("not a program")
    with pytest.raises(GraspInputError, match="tolerance_N"):
        SolveSkipper(fp, tolerance_N=-1)
    with pytest.raises(GraspInputError, match="max_skip_steps"):
        SolveSkipper(fp, max_skip_steps=1.5)
    with pytest.raises(GraspInputError, match="carry"):
        SolveSkipper(fp, carry="y")
    with pytest.raises(GraspInputError, match="V_nominal"):
        SolveSkipper(fp, V_nominal=np.zeros((3, 3)))
    with pytest.raises(GraspInputError, match="max_skip_steps"):  # (int(inf) raised OverflowError)
        SolveSkipper(fp, max_skip_steps=float("inf"))
    with pytest.raises(GraspInputError, match="feasibility_tol_N must be finite"):  # (it switched the check off)
        SolveSkipper(fp, feasibility_tol_N=float("inf"))
    with pytest.raises(GraspInputError, match="V_nominal must be a finite"):  # (squeezing was silently off)
        SolveSkipper(fp, V_nominal=np.full((3 * fp.n, fp.d), np.nan))


def test_invalidate_forces_a_solve(hand):
    ctrl, data = hand
    sk = SolveSkipper(_program_like(ctrl), V_nominal=data[0]["V"])
    d0, d1 = data[20], data[21]
    _, _, m, _ = sk.step(sk.initial_memory(), d0["H"], d0["V"], d0["x0"], d0["lo"], d0["hi"])
    _, _, _, s = sk.step(sk.invalidate(m), d1["H"], d1["V"], d1["x0"], d1["lo"], d1["hi"])
    assert not s.kept and s.reason == "first"


def test_idle_rows_are_left_out_of_the_certificate(hand):
    """An actuator with no contact (a zero row of H, as the Shadow hand's idle joints) makes M = H V
    non-square; with ``rows`` the certificate works on the others and skips as without it."""
    ctrl, data = hand
    fp = ctrl.programs[6]
    q = fp.q
    padded = [dict(d, H=np.vstack([d["H"], np.zeros((1, d["H"].shape[1]))]), lo=np.r_[d["lo"], -1.0],
                   hi=np.r_[d["hi"], 1.0]) for d in data]
    program = ReducedForceProgram(fp.n, q + 1, solver_options=ctrl.solver_options, mu=fp.mu_design * fp.mu_safety,
                                  mu_safety=fp.mu_safety, min_normal_force=fp.min_normal_force,
                                  num_passive_internal=fp.r, fast=True, num_active_internal=fp.d)
    without = SkippingProgram(program, V_nominal=data[0]["V"], tolerance_N=TOL_N, tolerance_Nm=TOL_NM)
    with_rows = SkippingProgram(program, V_nominal=data[0]["V"], tolerance_N=TOL_N, tolerance_Nm=TOL_NM,
                                rows=np.arange(q))
    ref, _, _ = _run(ctrl, data)
    for d in padded:
        without.solve(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        x, tau, st = with_rows.solve(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        assert tau.shape == (q + 1,) and tau[q] == 0.0
        np.testing.assert_allclose(tau, d["H"] @ x, atol=1e-9)
    assert without.kept_fraction == 0.0  # M = H V is (q + 1) x q: no certificate, every step solves
    assert {s.reason for s in without.stats} <= {"first", "singular", "jump"}
    assert with_rows.kept_fraction == ref.kept_fraction > 0.5
    # an idle actuator whose limits exclude zero torque: nothing may be kept
    bad = SkippingProgram(program, V_nominal=data[0]["V"], rows=np.arange(q))
    for d in padded[:20]:
        bad.solve(d["H"], d["V"], d["x0"], np.r_[d["lo"][:q], 0.1], np.r_[d["hi"][:q], 1.0])
    assert bad.kept_fraction == 0.0


@pytest.mark.parametrize("rows", [[], [0, 0], [-1], [99], [0.5]])
def test_bad_rows(hand, rows):
    ctrl, _ = hand
    with pytest.raises(GraspInputError, match="rows"):
        SolveSkipper(_program_like(ctrl), rows=np.array(rows))


def test_certificate_feasibility_includes_the_min_normal_force():
    """M28: a candidate with a normal force below min_normal_force is not feasible (cones and torques fine)."""
    sk = SimpleNamespace(n=2, q=1, mu=np.array([1.0, 1.0]), f_min=0.5, feasibility_tol_N=1e-9)
    lo, hi = np.array([-1.0]), np.array([1.0])
    assert feasible(sk, np.array([0, 0, 0.6, 0, 0, 1.0]), np.zeros(1), lo, hi)
    assert not feasible(sk, np.array([0, 0, 0.2, 0, 0, 1.0]), np.zeros(1), lo, hi)


def test_kept_answers_meet_the_force_tolerance_when_the_torque_one_is_loose(hand):  # noqa: F811
    """M29: with the torque tolerance out of the way, the certified force bound decides alone."""
    ctrl, data = hand
    tol_n = 0.05  # refine_iterations=0: the previous optimum's certified force bound is above it every step
    from drake_grasp.skipping import SkippingProgram
    from tests.test_skipping import _program_like

    sp = SkippingProgram(_program_like(ctrl), V_nominal=data[0]["V"], tolerance_N=tol_n, tolerance_Nm=1e3,
                         refine_iterations=0)
    for d in data:
        sp.solve(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
    kept = [s for s in sp.stats if s.kept]
    assert any(s.reason == "force_bound" for s in sp.stats)  # the rule is exercised
    assert all(s.force_bound_N <= tol_n for s in kept)


def test_certified_force_bound_carries_the_torque_to_force_gain(hand):  # noqa: F811
    """N06: x_c - x* = V M^{-1} (tau_c - tau*), so the force bound is at least sigma_max(V M^{-1}) times the
    torque bound (the certificate uses ||V M^{-1}||_F); without the factor it is no bound on the force error."""
    from drake_grasp.skipping import SkippingProgram
    from tests.test_skipping import _program_like

    ctrl, data = hand
    sp = SkippingProgram(_program_like(ctrl), V_nominal=data[0]["V"], tolerance_N=1e3, tolerance_Nm=1e3,
                         refine_iterations=0)
    checked = 0
    for d in data:
        *_, s = sp.solve(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        if s.kept and s.torque_bound_Nm > 0:
            gain = np.linalg.norm(d["V"] @ np.linalg.inv(d["H"] @ d["V"]), 2)
            assert s.force_bound_N >= gain * s.torque_bound_Nm * (1 - 1e-9)
            checked += 1
    assert checked > 10
