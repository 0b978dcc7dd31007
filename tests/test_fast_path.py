"""The controller's real-time path: active_internal_basis, ObjectFrameBasis, ForceProgram(form="z"),
controller fast=True."""

import numpy as np
import pytest

from drake_grasp import decompose, paper_example
from drake_grasp._bases import ObjectFrameBasis, active_internal_basis
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.example import gravity_wrench
from drake_grasp.programs import ForceProgram
from drake_grasp.scene import make_grasp_scene
from tests.controller_steps import step as _step

X_ATOL = 2e-3  # [N], the fast preset's stated agreement with the default solve (benchmarks/README.md)


@pytest.fixture(scope="module")
def example():
    grasp, w = paper_example(mu=1.0)
    return grasp, w, decompose(grasp)


def test_active_internal_basis_spans_U_AI(example):
    grasp, w, sub = example
    V_AI, x0 = active_internal_basis(grasp.G, grasp.H, w)
    assert V_AI.shape == sub.V_AI.shape
    np.testing.assert_allclose(V_AI.T @ V_AI, np.eye(V_AI.shape[1]), atol=1e-12)
    np.testing.assert_allclose(V_AI @ V_AI.T, sub.V_AI @ sub.V_AI.T, atol=1e-12)
    np.testing.assert_allclose(x0, -np.linalg.pinv(grasp.G) @ w, atol=1e-12)
    V_only, none = active_internal_basis(grasp.G, grasp.H)
    assert none is None and np.allclose(V_only, V_AI)


def test_active_internal_basis_declines_rank_deficient(example):
    grasp, w, _ = example
    H = grasp.H.copy()
    H[3] = 0.0  # an actuator that moves no contact: dim U_AI < q
    assert active_internal_basis(grasp.G, H, w) is None
    G = grasp.G.copy()
    G[5] = G[4]  # rank G = 5
    assert active_internal_basis(G, grasp.H, w) is None


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_object_frame_basis_spans_U_AI_at_any_orientation(example, seed):
    # Take the paper's G as the object-frame map G_O; at orientation R the grasp map is
    # diag(R, R) G_O, and the basis must span that grasp's U_AI with x0 = -G^+ w.
    grasp, w, _ = example
    basis = ObjectFrameBasis(grasp.G, grasp.H)
    R = _rotation(seed) if seed else np.eye(3)
    G = np.kron(np.eye(2), R) @ grasp.G
    rng = np.random.default_rng(seed)
    H = grasp.H + 0.01 * rng.normal(size=grasp.H.shape) * (grasp.H != 0)  # another hand posture
    sub = decompose(type(grasp)(G, H, grasp.mu))
    V, x0 = basis(R, H, w)
    assert V.shape == sub.V_AI.shape
    Q, _ = np.linalg.qr(V)
    np.testing.assert_allclose(Q @ Q.T, sub.V_AI @ sub.V_AI.T, atol=1e-10)  # same span
    np.testing.assert_allclose(x0, -np.linalg.pinv(G) @ w, atol=1e-12)
    np.testing.assert_allclose(G @ (x0 + V @ rng.normal(size=V.shape[1])), -w, atol=1e-12)
    assert 0.5 < np.mean(np.linalg.norm(V, axis=0)) < 2.0  # columns scaled to about unit norm


def test_object_frame_basis_rank_deficient(example):
    grasp, w, _ = example
    basis = ObjectFrameBasis(grasp.G, grasp.H)
    H = grasp.H.copy()
    H[3] = 0.0  # an actuator that moves no contact: dim U_AI < q
    assert basis.full_rank(grasp.H) and not basis.full_rank(H)
    V, _ = basis(np.eye(3), H, w)  # still spans U_AI, with a redundant (zero) column
    Q = np.linalg.svd(V, full_matrices=False)[0][:, :7]
    sub = decompose(type(grasp)(grasp.G, H, grasp.mu))
    assert sub.V_AI.shape[1] == 7
    np.testing.assert_allclose(Q @ Q.T, sub.V_AI @ sub.V_AI.T, atol=1e-10)
    G = grasp.G.copy()
    G[5] = G[4]  # rank 5
    with pytest.raises(ValueError, match="rank 6"):
        ObjectFrameBasis(G)
    with pytest.raises(ValueError, match="shape"):
        ObjectFrameBasis(grasp.G[:5])


def test_z_form_min_normal_force_guard_rows(example):
    # fast=True leaves the n >= f_min rows out of the first solve; when the optimum found
    # violates them the program re-solves with them in and matches the default solve.
    grasp, w, sub = example
    kw = dict(problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1], min_normal_force=1.0)
    ref, z = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=True, form="z", **kw)
    free = ForceProgram(9, 8, **dict(kw, min_normal_force=0.0))
    for fp in (ref, z, free):
        fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    x_free, ok_free, _, _ = free.solve()
    assert ok_free and x_free[2::3].min() < 1.0  # the bound binds here
    x0, ok0, _, _ = ref.solve()
    x1, ok1, _, _ = z.solve()
    assert ok0 and ok1 and z.fallback_count == 1
    assert x1[2::3].min() >= 1.0 - 1e-6
    np.testing.assert_allclose(x1, x0, atol=X_ATOL)
    assert z.rows_hold == ForceProgram.GUARD_ROWS_HOLD  # kept in for the next solves
    x2, ok2, _, _ = z.solve()
    assert ok2 and z.fallback_count == 1 and z.rows_hold == ForceProgram.GUARD_ROWS_HOLD - 1
    np.testing.assert_allclose(x2, x0, atol=X_ATOL)


@pytest.mark.parametrize("fast", [False, True])
@pytest.mark.parametrize("min_normal_force", [0.0, 0.5])
def test_z_form_equals_x_form(example, fast, min_normal_force):
    grasp, w, sub = example
    kw = dict(problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1], min_normal_force=min_normal_force)
    ref, z = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=fast, form="z", **kw)
    assert z.d == sub.V_AI.shape[1]
    rng = np.random.default_rng(3)
    for k in range(5):
        w_k = w + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1, 1, 3)])
        ref.update(grasp.G, grasp.H, w_k, sub.V_PI, grasp.tau_min, grasp.tau_max)
        if k % 2:  # bases given, or computed by the program
            z.update(grasp.G, grasp.H, w_k, sub.V_PI, grasp.tau_min, grasp.tau_max, V_AI=sub.V_AI,
                     x0=-np.linalg.pinv(grasp.G) @ w_k)
        else:
            z.update(grasp.G, grasp.H, w_k, sub.V_PI, grasp.tau_min, grasp.tau_max)
        x0, ok0, _, _ = ref.solve()
        x1, ok1, _, _ = z.solve()
        assert ok0 and ok1
        np.testing.assert_allclose(x1, x0, atol=X_ATOL if fast else 1e-4)
        assert abs(z.cost_at(x1) - ref.cost_at(x0)) <= 1e-5 * ref.cost_at(x0)
        assert np.max(np.abs(grasp.G @ x1 + w_k)) < 1e-9  # equilibrium holds by construction
        assert np.max(np.abs(sub.V_PI.T @ x1)) < 1e-9  # no passive internal part
        assert np.min(x1[2::3]) >= min_normal_force - 1e-6
    assert z.build_count == 1


def test_z_form_torque_limit_fallback(example):
    grasp, w, sub = example
    kw = dict(problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1])
    ref, z = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=True, form="z", **kw)
    offset = np.zeros(8)
    offset[2] = 1.97  # as in test_force_program_fast: the torque-free optimum violates this limit
    for fp in (ref, z):
        fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max, tau_offset=offset)
    x0, ok0, _, _ = ref.solve()
    x1, ok1, _, _ = z.solve()
    assert ok0 == ok1 and z.fallback_count == 1
    if ok0:
        assert np.all(grasp.H @ x1 + offset <= grasp.tau_max + 1e-6)
        np.testing.assert_allclose(z.cost_at(x1), ref.cost_at(x0), rtol=1e-5)


def test_solve_details_and_tau(example):
    # solve(details=False) skips the solver details after a success only; .tau is H x.
    grasp, w, sub = example
    z = ForceProgram(9, 8, problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1], fast=True, form="z")
    z.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    x, ok, info, _ = z.solve()
    assert ok and info.iterations > 0 and info.status.startswith("kSolutionFound (")
    np.testing.assert_allclose(z.tau, grasp.H @ x, atol=1e-12)
    x2, ok2, info2, _ = z.solve(details=False)
    assert ok2 and info2.status == "kSolutionFound" and info2.iterations is None
    np.testing.assert_allclose(x2, x, atol=1e-12)
    np.testing.assert_allclose(z.tau, grasp.H @ x2, atol=1e-12)
    z.update(grasp.G, grasp.H, np.array([0, 0, 0, 500.0, 0, 0]), sub.V_PI, grasp.tau_min, grasp.tau_max)
    x3, ok3, info3, _ = z.solve(details=False)  # a failure reports the solver's status anyway
    assert not ok3 and "(" in info3.status and info3.iterations is not None
    assert np.all(np.isnan(x3)) and np.all(np.isnan(z.tau))


def test_z_form_arguments():
    with pytest.raises(ValueError, match="form must be one of"):
        ForceProgram(9, 8, form="y")
    with pytest.raises(ValueError, match="form='z' is for Problem 6"):
        ForceProgram(9, 8, problem=5, form="z")
    with pytest.raises(ValueError, match="form='z' is for Problem 6"):
        ForceProgram(9, 8, problem=6, cone="lmi", form="z")


# ---------------------------------------------------------------------------------- controller


@pytest.fixture(scope="module")
def scene():
    return make_grasp_scene("paper_hand")


@pytest.fixture(scope="module")
def controllers(scene):
    make = lambda **kw: WholeHandGraspController(scene.plant, scene.object_body,  # noqa: E731
                                                 scene_graph=scene.scene_graph, **kw)
    return make(fast=True), make(solver_options={}, fast=False)  # fast, and Clarabel's defaults (the reference)


def test_fast_controller_equals_default(scene, controllers):
    fast, ref = controllers
    assert fast.fast and fast.programs[6].form == "z" and ref.programs[6].form == "x"
    x_nom = np.concatenate([scene.q0, np.zeros(scene.plant.num_velocities())])
    rng = np.random.default_rng(4)
    ctx_f, ctx_r = fast.CreateDefaultContext(), ref.CreateDefaultContext()
    builds = fast.build_count
    for _ in range(15):
        x = x_nom.copy()
        x[:8] += rng.uniform(-2e-3, 2e-3, 8)
        x[12:15] += rng.uniform(-2e-4, 2e-4, 3)
        w = gravity_wrench(scene.mass) + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1, 1, 3)])
        u_f, d_f, ctx_f = _step(fast, x, w, ctx_f)
        u_r, d_r, ctx_r = _step(ref, x, w, ctx_r)
        assert d_f.status == "ok" and d_f.problem == 6
        np.testing.assert_allclose(d_f.x, d_r.x, atol=X_ATOL)
        assert abs(d_f.cost - d_r.cost) <= 1e-5 * d_r.cost
        # the lazily computed parts: orthogonal split of x, no passive internal part
        np.testing.assert_allclose(sum(d_f.parts.values()), d_f.x, atol=1e-9)
        assert np.linalg.norm(d_f.parts["PI"]) < 1e-6
        assert set(d_f.parts) == {"AO", "PO", "AI", "PI"} and not d_f.parts["AI"].flags.writeable
        plant_ctx = scene.plant.CreateDefaultContext()
        scene.plant.SetPositionsAndVelocities(plant_ctx, x)
        split = fast.split_forces(d_f.x, plant_ctx)
        for key in split:
            np.testing.assert_allclose(d_f.parts[key], split[key], atol=1e-9)
        assert np.all(np.isfinite(u_f)) and np.all(np.abs(u_f) <= 2.0 + 1e-12)
        assert d_f.friction_margin >= -1e-6
    assert fast.build_count == builds


def test_fast_controller_failures_hold(scene, controllers):
    fast, _ = controllers
    x_nom = np.concatenate([scene.q0, np.zeros(scene.plant.num_velocities())])
    u_good, _, ctx = _step(fast, x_nom)
    u, diag, ctx = _step(fast, x_nom, wrench=np.array([0, 0, 0, 500.0, 0, 0]), context=ctx)
    assert diag.status == "hold_last" and "P6" in diag.solver_status and "P5" in diag.solver_status
    np.testing.assert_array_equal(u, u_good)
    assert np.all(np.isnan(diag.x)) and np.all(np.isnan(diag.parts["PI"]))
    bad = x_nom.copy()
    bad[2] = np.nan
    u, diag, ctx = _step(fast, bad, wrench=gravity_wrench(scene.mass), context=ctx)
    assert diag.status == "invalid_input"
    np.testing.assert_array_equal(u, u_good)
    u, diag, ctx = _step(fast, x_nom, wrench=gravity_wrench(scene.mass), context=ctx)
    assert diag.status == "ok" and diag.consecutive_failures == 0


def test_fast_controller_problem5_fallback(scene):
    # design mu = 1/1.8: active force closure, but Problem 6 infeasible (see test_controller)
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, mu_safety=1.8,
                                 fast=True)
    x_nom = np.concatenate([scene.q0, np.zeros(scene.plant.num_velocities())])
    u, diag, _ = _step(c, x_nom)
    assert diag.status == "fallback" and diag.problem == 5 and diag.success
    assert np.all(np.abs(u) <= 2.0 + 1e-9)


@pytest.mark.parametrize("joint", [0, 3])
@pytest.mark.parametrize("min_normal_force", [0.0, 0.5])
def test_z_form_with_dependent_basis_columns(example, joint, min_normal_force):
    # Where H loses rank on Ker G, V = s P H^T has dependent columns; Problem 6 over z is then
    # the same problem with a redundant variable: the default x-form's answer, feasible or not.
    grasp, w, _ = example
    H = grasp.H.copy()
    H[joint] = 0.0  # this joint moves no contact: dim U_AI = 7 < q = 8
    sub = decompose(type(grasp)(grasp.G, H, grasp.mu))
    assert sub.V_AI.shape[1] == 7
    V, x0 = ObjectFrameBasis(grasp.G, grasp.H)(np.eye(3), H, w)
    kw = dict(problem=6, mu=grasp.mu, min_normal_force=min_normal_force)
    ref = ForceProgram(9, 8, num_passive_internal=sub.V_PI.shape[1], **kw)
    z = ForceProgram(9, 8, fast=True, form="z", num_active_internal=8, **kw)
    ref.update(grasp.G, H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    z.update(grasp.G, H, w, None, grasp.tau_min, grasp.tau_max, V_AI=V, x0=x0)
    x_ref, ok0, info0, _ = ref.solve()
    x1, ok1, info1, _ = z.solve()
    assert ok0 == ok1, (info0.status, info1.status)
    # joint 3 (a distal joint) at 0.5 N: infeasible in both; joint 0 and f_min = 0: solved in both
    assert ok0 == (joint == 0 or min_normal_force == 0.0)
    if ok0:
        np.testing.assert_allclose(x1, x_ref, atol=X_ATOL)
        assert np.max(np.abs(sub.V_PI.T @ x1)) < 1e-9
