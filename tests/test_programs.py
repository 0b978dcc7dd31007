"""Built-once programs: ForceProgram and ReducedForceProgram, fast and default, guard rows."""

import numpy as np
import pytest

from drake_grasp import decompose, optimize_forces
from drake_grasp._bases import ObjectFrameBasis
from drake_grasp.programs import ForceProgram

X_ATOL = 2e-3  # [N], the fast preset's stated agreement with the default solve (benchmarks/README.md)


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
    offset[2] = 1.97  # as in test_fast_falls_back_when_a_torque_limit_binds: the free optimum violates it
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


@pytest.mark.parametrize("problem", [4, 5, 6])
@pytest.mark.parametrize("min_normal_force", [0.0, 0.5])
def test_fast_equals_default(example, problem, min_normal_force):
    grasp, w, sub = example
    kw = dict(problem=problem, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1],
              min_normal_force=min_normal_force)
    ref, fast = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=True, **kw)
    rng = np.random.default_rng(1)
    for _ in range(5):
        w_k = w + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1, 1, 3)])
        for fp in (ref, fast):
            fp.update(grasp.G, grasp.H, w_k, sub.V_PI, grasp.tau_min, grasp.tau_max)
        x0, ok0, _, _ = ref.solve()
        x1, ok1, _, _ = fast.solve()
        assert ok0 and ok1
        c0, c1 = ref.cost_at(x0), fast.cost_at(x1)
        assert abs(c1 - c0) <= 1e-5 * c0 + 1e-6  # Problem 4's optimum is ~0 N·m
        if problem != 4:  # Problem 4's optimum is not unique (passive internal force)
            np.testing.assert_allclose(x1, x0, atol=2e-3)
        assert np.max(np.abs(grasp.G @ x1 + w_k)) < 1e-6
        assert np.min(x1[2::3]) >= min_normal_force - 1e-6  # a guard row, applied when violated
    assert fast.build_count == 1
    if problem != 4 and min_normal_force == 0:  # Problem 4 (degenerate optimum) may need the
        assert fast.fallback_count == 0  # default-settings retry; n >= 0.5 binds here: re-solves


def test_fast_falls_back_when_a_torque_limit_binds(example):
    grasp, w, sub = example
    kw = dict(problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1])
    ref, fast = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=True, **kw)
    offset = np.zeros(8)
    offset[2] = 1.97  # 0.03 N·m of headroom on one joint: the torque-free optimum (0.098 N·m) violates it
    for fp in (ref, fast):
        fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max, tau_offset=offset)
    x0, ok0, _, _ = ref.solve()
    x1, ok1, _, _ = fast.solve()
    assert ok0 == ok1
    assert fast.fallback_count == 1  # found only by re-solving with the torque rows
    if ok0:
        assert np.all(grasp.H @ x1 + offset <= grasp.tau_max + 1e-6)
        np.testing.assert_allclose(fast.cost_at(x1), ref.cost_at(x0), rtol=1e-5)
    # The rows stay in for GUARD_ROWS_HOLD solves (one solve a step at the limits), then go out;
    # either way the unconstrained step's answer is the default one.
    fast.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    ref.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    x_ref, _, _, _ = ref.solve()
    for k in range(ForceProgram.GUARD_ROWS_HOLD + 2):
        assert fast.rows_hold == max(ForceProgram.GUARD_ROWS_HOLD - k, 0)
        x2, ok2, _, _ = fast.solve()
        assert ok2 and fast.fallback_count == 1
        np.testing.assert_allclose(fast.cost_at(x2), ref.cost_at(x_ref), rtol=1e-5)


def test_force_program_update_equals_fresh_solve(example):
    """Built once, coefficients updated: same answer as building for each wrench."""
    grasp, w, sub = example
    fp = ForceProgram(9, 8, problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1])
    rng = np.random.default_rng(4)
    for _ in range(5):
        w_k = w + np.concatenate([rng.normal(size=3) * 0.01, rng.normal(size=3) * 0.5])
        fp.update(grasp.G, grasp.H, w_k, sub.V_PI, grasp.tau_min, grasp.tau_max)
        x, ok, info, _ = fp.solve()
        fresh = optimize_forces(grasp, w_k, problem=6, subspaces=sub)
        assert ok == fresh.success
        if ok:
            np.testing.assert_allclose(x, fresh.x, atol=1e-6)
    assert fp.build_count == 1


def test_force_program_tau_offset_shifts_limits(example):
    grasp, w, sub = example
    fp = ForceProgram(9, 8, problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1])
    offset = np.full(8, 1.9)  # leaves only 0.1 N·m of headroom upwards
    fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max, tau_offset=offset)
    x, ok, _, _ = fp.solve()
    assert ok
    assert np.all(grasp.H @ x + offset <= grasp.tau_max + 1e-7)


def test_programs_name_bad_sizes_and_weights():
    from drake_grasp.errors import GraspInputError, ModelError
    from drake_grasp.programs import ForceProgram

    with pytest.raises(ModelError, match="at least one actuator"):
        ForceProgram(9, 0, problem=6)
    with pytest.raises(ModelError, match="at least one contact"):
        ForceProgram(0, 2, problem=6)
    with pytest.raises(GraspInputError, match="weights must be a pair"):
        ForceProgram(9, 8, problem=5, weights=(1,))
    with pytest.raises(GraspInputError, match="weights must be a pair"):
        ForceProgram(9, 8, problem=5, weights="ab")


def test_check_options():
    from drake_grasp.programs import ForceProgram

    assert ForceProgram(9, 8, problem=6).check_options() is None
    bad = ForceProgram(9, 8, problem=6, solver_options={"no_such_option": 1.0})
    assert "SolverException" in bad.check_options() and "no_such_option" in bad.check_options()


def test_non_finite_coefficients_are_refused_before_drake(example):
    """ForceProgram.update with a NaN w_ext ended the process (Drake's DRAKE_DEMAND in UpdateCoefficients)."""
    from drake_grasp.errors import GraspInputError

    grasp, w, _ = example
    sub = decompose(grasp)
    full = ForceProgram(grasp.num_contacts, grasp.num_actuators, problem=6, num_passive_internal=sub.V_PI.shape[1])
    with pytest.raises(GraspInputError, match="w_ext has non-finite entries"):
        full.update(grasp.G, grasp.H, np.full(6, np.nan), sub.V_PI)
    reduced = ForceProgram(grasp.num_contacts, grasp.num_actuators, problem=6, form="z")
    x0 = -np.linalg.pinv(grasp.G) @ w
    with pytest.raises(GraspInputError, match="x0 has non-finite entries"):
        reduced.update_reduced(grasp.H, sub.V_AI, np.where(np.arange(x0.size) == 3, np.inf, x0))
    reduced.update_reduced(grasp.H, sub.V_AI, x0)  # finite: fine
    assert reduced.solve()[1]
