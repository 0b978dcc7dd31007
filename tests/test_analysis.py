"""Closure, feasibility and Problems 4, 5, 6 on analytic grasps and the paper example."""

import numpy as np
import pytest

from drake_grasp import (
    GraspInputError,
    GraspModel,
    active_feasibility,
    active_force_closure,
    available_solvers,
    decompose,
    force_closure,
    mu_threshold,
    optimize_forces,
)
from drake_grasp.example import paper_example
from tests.grasp_cases import fingertip_grasp, two_contact_grasp

SOLVERS = ["clarabel", "scs", "csdp"]


# Objective agreement per solver (SCS is first order; its default options here are tightened).
COST_TOL = {"clarabel": 1e-6, "scs": 2e-5, "csdp": 1e-6}


def _solver_params():
    have = available_solvers()
    return [pytest.param(s, marks=pytest.mark.skipif(s not in have, reason=f"{s} unavailable")) for s in SOLVERS]


@pytest.mark.parametrize("alpha, offset", [(0.0, 0.05), (0.2, -0.05), (0.2, 0.05), (0.5, -0.05), (0.5, 0.05)])
def test_two_contact_margin_is_mu_minus_tan_alpha(alpha, offset):
    """Nguyen's condition: the joining line lies in both cones iff tan(alpha) < mu; margin = mu - tan(alpha)."""
    mu = np.tan(alpha) + offset
    report = force_closure(two_contact_grasp(alpha, mu))
    np.testing.assert_allclose(report.margin, mu - np.tan(alpha), atol=1e-6)
    assert report.rank_G == 5  # point contacts: no torque about the joining line
    assert not report.closed  # so never force closure in 3D, whatever mu


def test_sphere_grasp_is_force_closure_for_any_positive_mu(example):
    """All normals pass through the centre, so a pure squeeze is strictly internal for every mu > 0."""
    grasp, _, sub = example
    for mu in (0.05, 0.3, 1.0):
        report = force_closure(grasp.with_mu(mu), subspaces=sub)
        assert report.closed and report.margin > 0


def test_fingertip_grasp_problem5_equals_problem6():
    grasp = fingertip_grasp()
    w = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -2.0])
    assert decompose(grasp).dims["PI"] == 0
    p5 = optimize_forces(grasp, w, problem=5)
    p6 = optimize_forces(grasp, w, problem=6)
    assert p5.success and p6.success
    np.testing.assert_allclose(p5.cost, p6.cost, rtol=1e-6)
    np.testing.assert_allclose(p5.x, p6.x, atol=1e-5)


def test_example_active_force_closure_threshold(example):
    grasp, _, sub = example
    threshold = mu_threshold(grasp, "active_closure", tol=1e-4)
    assert 0.5 < threshold < 0.6, threshold  # ~0.539; the paper states no mu
    assert active_force_closure(grasp.with_mu(threshold * 1.01), subspaces=sub).closed
    below = active_force_closure(grasp.with_mu(threshold * 0.99), subspaces=sub)
    assert not below.closed and below.margin < 0
    # Force closure (Prop. 1) holds far below: the passive internal forces make the difference.
    assert force_closure(grasp.with_mu(threshold * 0.5), subspaces=sub).closed


def test_example_active_feasibility_threshold(example):
    grasp, w, sub = example
    threshold = mu_threshold(grasp, "active_feasibility", w, tol=1e-4)
    assert active_feasibility(grasp.with_mu(threshold * 1.01), w, subspaces=sub).feasible
    assert not active_feasibility(grasp.with_mu(threshold * 0.99), w, subspaces=sub).feasible
    # Holding the weight actively needs more friction than an active squeeze alone.
    assert threshold >= mu_threshold(grasp, "active_closure", tol=1e-4) - 1e-4
    # Problem 6 is feasible exactly where Problem 2 is.
    assert optimize_forces(grasp.with_mu(threshold * 1.01), w, problem=6, subspaces=sub).success
    assert not optimize_forces(grasp.with_mu(threshold * 0.99), w, problem=6, subspaces=sub).success


@pytest.mark.parametrize("problem", [4, 5, 6])
def test_reference_solutions_are_admissible(reference, example, problem):
    grasp, w, _ = example
    sol = reference[problem]
    assert sol.success, sol.status
    assert sol.residual < 1e-7
    assert sol.cone_margin > -1e-7  # inside every friction cone
    assert np.all(sol.tau <= grasp.tau_max + 1e-7) and np.all(sol.tau >= grasp.tau_min - 1e-7)
    np.testing.assert_allclose(sum(sol.parts.values()), sol.x, atol=1e-10)
    # The object part is fixed by the wrench: x_AO + x_PO = -G^+ w.
    np.testing.assert_allclose(sol.parts["AO"] + sol.parts["PO"], grasp.object_force(w), atol=1e-6)


def test_paper_claims_on_problems_4_5_6(reference):
    p4, p5, p6 = reference[4], reference[5], reference[6]
    # Problem 4 holds the sphere with (almost) no torque, using large passive internal forces.
    assert p4.cost < 1e-6
    assert p4.passive_internal_norm > 1.0
    # Problem 5 drives the passive internal force to ~0, and its active part is Problem 6's optimum.
    assert p5.passive_internal_norm < 1e-6
    np.testing.assert_allclose(p5.cost, p6.cost, rtol=1e-6)
    np.testing.assert_allclose(p5.parts["AI"], p6.parts["AI"], atol=1e-5)
    np.testing.assert_allclose(p5.tau, p6.tau, atol=1e-6)
    assert p6.passive_internal_norm < 1e-8  # by construction


@pytest.mark.parametrize("solver", _solver_params())
@pytest.mark.parametrize("cone", ["lorentz", "lmi"])
@pytest.mark.parametrize("problem", [4, 5, 6])
def test_solvers_and_cone_forms_agree(example, reference, solver, cone, problem):
    grasp, w, sub = example
    sol = optimize_forces(grasp, w, problem=problem, solver=solver, cone=cone, subspaces=sub)
    assert sol.success, sol.status
    assert sol.solver == solver and sol.cone == cone
    np.testing.assert_allclose(sol.cost, reference[problem].cost, atol=COST_TOL[solver])
    if problem != 4:  # Problem 4's optimum set is not unique
        np.testing.assert_allclose(sol.tau, reference[problem].tau, atol=50 * COST_TOL[solver])
    if solver != "csdp":
        assert sol.iterations is not None and sol.iterations > 0


def test_infeasible_problem_reports_status_without_raising(example):
    grasp, w, sub = example
    sol = optimize_forces(grasp.with_mu(0.3), w, problem=6, subspaces=sub)
    assert not sol.success
    assert "Infeasible" in sol.status
    assert np.all(np.isnan(sol.x)) and np.isnan(sol.cost)
    # Too heavy for the torque limits: Problem 2 says infeasible, too.
    heavy = np.array([0, 0, 0, 0, 0, -500.0])
    assert not active_feasibility(grasp, heavy, subspaces=sub).feasible


def test_min_normal_force_and_mu_safety_are_respected(example):
    grasp, w, sub = example
    sol = optimize_forces(grasp, w, problem=6, min_normal_force=0.5, mu_safety=1.5, subspaces=sub)
    assert sol.success, sol.status
    xt = sol.x.reshape(-1, 3)
    assert np.all(xt[:, 2] >= 0.5 - 1e-7)
    assert np.all(np.linalg.norm(xt[:, :2], axis=1) <= xt[:, 2] / 1.5 + 1e-7)
    assert sol.cost >= optimize_forces(grasp, w, problem=6, subspaces=sub).cost - 1e-9


@pytest.mark.parametrize(
    "kwargs, exc, match",
    [
        (dict(problem=3), ValueError, r"problem must be one of \(4, 5, 6\)"),
        (dict(solver="mosek"), ValueError, r"solver must be one of"),
        (dict(cone="soc"), ValueError, r"cone must be one of \('lorentz', 'lmi'\)"),
        (dict(mu_safety=0.0), GraspInputError, r"mu_safety must be finite and > 0"),
        (dict(min_normal_force=-1.0), GraspInputError, r"min_normal_force must be finite and >= 0"),
        (dict(weights=(1.0, -1.0)), GraspInputError, r"weights must be"),
        (dict(w_ext=np.zeros(3)), GraspInputError, r"w_ext must have shape \(6,\)"),
        (dict(w_ext=[0, 0, 0, 0, 0, np.nan]), GraspInputError, r"w_ext has non-finite entries"),
    ],
)
def test_optimize_forces_errors(example, kwargs, exc, match):
    grasp, w, sub = example
    args = dict(w_ext=w)
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        optimize_forces(grasp, subspaces=sub, **args)


def test_other_errors(example):
    grasp, w, _ = example
    with pytest.raises(GraspInputError, match="grasp must be a GraspModel"):
        optimize_forces(grasp.G, w)
    with pytest.raises(GraspInputError, match="test must be"):
        mu_threshold(grasp, "bogus")
    with pytest.raises(GraspInputError, match="w_ext is required"):
        mu_threshold(grasp, "active_feasibility")
    with pytest.raises(GraspInputError, match="margin_cap must be finite and > 0"):
        active_feasibility(grasp, w, margin_cap=-1)
    # A tol <= 0 (or below float spacing) never ended the bisection; a negative closure tol called
    # a non-closure grasp closed; NaN silently answered "no".
    for tol in (0.0, -1.0, float("nan")):
        with pytest.raises(GraspInputError, match="tol must be finite and > 0"):
            mu_threshold(grasp, tol=tol)
    for fn in (force_closure, active_force_closure):
        with pytest.raises(GraspInputError, match="tol must be finite and >= 0"):
            fn(grasp, tol=-1.0)
    with pytest.raises(GraspInputError, match="tol must be finite and >= 0"):
        active_feasibility(grasp, w, tol=float("nan"))
    with pytest.raises(GraspInputError, match="solver must be one of"):
        optimize_forces(grasp, w, solver="gurobi")
    with pytest.raises(GraspInputError, match="cone must be one of"):
        optimize_forces(grasp, w, cone="psd")
    with pytest.raises(GraspInputError, match="solver_options must be a dict"):
        optimize_forces(grasp, w, solver_options="fast")


def test_mu_threshold_with_a_tol_at_float_spacing_ends(example):
    grasp, _, _ = example
    assert mu_threshold(grasp, tol=1e-300) == pytest.approx(mu_threshold(grasp, tol=1e-6), abs=1e-6)


def test_an_inaccurate_solve_beyond_the_torque_limits_is_not_a_success(example, monkeypatch):
    """SCS stopped early (50 iterations, "solved inaccurate") with limits of +-0.1 N·m that Problem 6 needs
    0.098 of: its duality gap already says it is no optimum; and its answer breaks the limits by ~1e-4 N·m,
    which the residual check reports by itself (the gap check off)."""
    import drake_grasp.solvers as solvers

    grasp, w, _ = example
    tight = GraspModel(grasp.G, grasp.H, grasp.mu, -0.1 * np.ones(grasp.num_actuators),
                       0.1 * np.ones(grasp.num_actuators))
    loose = optimize_forces(tight, w, solver="scs", solver_options={"max_iters": 50})
    assert not loose.success and "duality gap" in loose.status
    monkeypatch.setattr(solvers, "INACCURATE_GAP_RTOL", float("inf"))
    loose = optimize_forces(tight, w, solver="scs", solver_options={"max_iters": 50})
    over = float(np.max(np.abs(tight.H @ loose.x))) - 0.1
    assert over > 1e-5 and not loose.success and "torque limits" in loose.status
    exact = optimize_forces(tight, w)  # Clarabel to its default tolerances: within the limits, a success
    assert exact.success and np.max(np.abs(exact.tau)) <= 0.1 + 1e-9


def test_squared_norms_in_problem5_do_not_zero_the_passive_part(example, reference):
    """Why Problem 5 uses norms: with W1||tau||^2 + W2||x_PI||^2 the penalty is not exact."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    grasp, w, sub = example
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(27)
    prog.AddLinearEqualityConstraint(grasp.G, -w, x)
    cone = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])  # mu = 1
    for i in range(9):
        prog.AddLorentzConeConstraint(cone, np.zeros(3), x[3 * i : 3 * i + 3])
    prog.AddLinearConstraint(grasp.H, grasp.tau_min, grasp.tau_max, x)
    Q = 2 * (grasp.H.T @ grasp.H + 10.0 * sub.V_PI @ sub.V_PI.T)
    prog.AddQuadraticCost(Q, np.zeros(27), x, is_convex=True)
    result = ClarabelSolver().Solve(prog)
    assert result.is_success()
    x_sq = result.GetSolution(x)
    assert np.linalg.norm(sub.V_PI.T @ x_sq) > 1e-3  # ~0.012 N: traded against torque
    assert np.linalg.norm(grasp.H @ x_sq) < reference[6].cost - 1e-3  # less torque than Problem 6
    assert reference[5].passive_internal_norm < 1e-6  # the norm form is exact


def test_problem2_tolerance_is_relative_to_the_cones():
    """At mu = 1e-9 Problem 6 is infeasible; Problem 2 must not call it feasible (an absolute
    tolerance did: its margin is -1.8e-9 N, inside 1e-7 N)."""
    from drake_grasp.analysis import active_feasibility, optimize_forces
    from drake_grasp.example import paper_example

    g, w = paper_example(mu=1e-9)
    assert not optimize_forces(g, w, problem=6).success
    assert not active_feasibility(g, w).feasible
    g, w = paper_example(mu=1.0)
    assert active_feasibility(g, w).feasible


def test_subspaces_of_another_grasp_are_named(example, three):
    from drake_grasp.analysis import active_feasibility, active_force_closure, optimize_forces
    from drake_grasp.errors import GraspInputError
    from drake_grasp.grasp import GraspModel

    grasp, w, _ = example
    other = decompose(three[2])
    for call in (lambda: optimize_forces(grasp, w, subspaces=other),
                 lambda: active_force_closure(grasp, subspaces=other),
                 lambda: active_feasibility(grasp, w, subspaces=other)):
        with pytest.raises(GraspInputError, match="subspaces do not belong to this grasp"):
            call()
    same_shape = decompose(GraspModel(grasp.G, np.roll(grasp.H, 3, axis=1), 1.0))  # another H, same shapes
    with pytest.raises(GraspInputError, match="V_PI is not in"):
        optimize_forces(grasp, w, subspaces=same_shape)


def test_inaccurate_scs_is_checked(example):
    """SCS stopped early may report "solved"; optimize_forces checks the residuals itself."""
    from drake_grasp.residuals import RESIDUAL_TOLERANCE

    grasp, w, sub = example
    for iters in (10, 30, 100):
        sol = optimize_forces(grasp, w, problem=5, solver="scs", subspaces=sub,
                              solver_options={"max_iters": iters, "eps_abs": 1e-2, "eps_rel": 1e-2})
        if sol.success:
            scale = max(1.0, np.linalg.norm(w), np.abs(sol.x[2::3]).sum())
            assert sol.residual <= RESIDUAL_TOLERANCE * scale and sol.cone_margin >= -RESIDUAL_TOLERANCE * scale
        else:
            assert sol.status


# --- squeeze_limit: the largest min normal force a problem admits ----------------------------------


def _limited_two_contacts(T: float = 2.0):
    """Two opposed fingertips (alpha = 0), tau = x (H = I), |tau| <= T: squeezing with n >= f
    needs tau_n = n >= f, so the largest squeeze without load is exactly T."""
    g = two_contact_grasp(0.0, 0.5)
    return g.with_limits(-T * np.ones(6), T * np.ones(6))


@pytest.mark.parametrize("problem", [4, 5, 6])
def test_squeeze_limit_is_the_torque_limit_on_the_two_contact_grasp(problem):
    from drake_grasp import squeeze_limit

    grasp = _limited_two_contacts(2.0)
    f = squeeze_limit(grasp, np.zeros(6), problem, rtol=1e-4)
    assert f == pytest.approx(2.0, rel=2e-4)
    # A torque offset on the normal rows (e.g. gravity compensation) takes its share of the range.
    offset = np.zeros(6)
    offset[[2, 5]] = 0.5
    assert squeeze_limit(grasp, np.zeros(6), problem, tau_offset=offset, rtol=1e-4) == pytest.approx(1.5, rel=2e-4)


def test_squeeze_limit_bounds_feasibility_on_the_paper_example(example):
    from drake_grasp import squeeze_limit

    grasp, w, sub = example
    grasp = grasp.with_limits(-0.5 * np.ones(grasp.num_actuators), 0.5 * np.ones(grasp.num_actuators))
    f = squeeze_limit(grasp, w, 6, mu_safety=1.5, subspaces=sub)
    assert 0 < f < np.inf
    assert optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=0.99 * f, subspaces=sub).success
    assert not optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=1.01 * f, subspaces=sub).success


def test_squeeze_limit_unbounded_and_infeasible_cases():
    from drake_grasp import squeeze_limit

    assert squeeze_limit(two_contact_grasp(0.0, 0.5), np.zeros(6), 4) == np.inf  # no torque limits
    # A torque about the line joining the two contacts: no contact force resists it, whatever the squeeze.
    w = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    assert squeeze_limit(_limited_two_contacts(), w, 4) == -np.inf
    from drake_grasp.example import paper_example

    # A failed solve is not an infeasible one (a NumericalError at tau_offset = 1e300 returned -inf).
    grasp, w = paper_example()
    assert np.isnan(squeeze_limit(grasp, w, tau_offset=np.full(grasp.num_actuators, 1e300)))


@pytest.mark.parametrize("kwargs, match", [
    (dict(problem=7), "problem"),
    (dict(rtol=0.0), "rtol"),
    (dict(max_solves=1), "max_solves"),
    (dict(tau_offset=np.zeros(3)), "tau_offset"),
    (dict(tau_offset=np.full(6, np.nan)), "tau_offset"),
])
def test_squeeze_limit_rejects_bad_arguments(kwargs, match):
    from drake_grasp import squeeze_limit

    with pytest.raises(GraspInputError, match=match):
        squeeze_limit(_limited_two_contacts(), np.zeros(6), **kwargs)


def test_a_solver_exception_in_the_closure_tests_fails_over(example, monkeypatch):
    """CSDP's 'fatal exception' (mu = 1e300, the last fallback) escaped force_closure as a RuntimeError."""
    import drake_grasp.analysis as analysis

    grasp, _, _ = example
    real = analysis.make_solver

    class Raising:
        def Solve(self, *args):
            raise RuntimeError("ClarabelSolver: a fatal exception")

    monkeypatch.setattr(analysis, "make_solver", lambda name, options=None: (Raising(), None) if name == "clarabel"
                        else real(name, options))
    report = active_force_closure(grasp)
    assert report.closed and report.solver == "scs" and "SolverException" in report.status
    with pytest.raises(GraspInputError, match=r"mu must be finite and > 0, at most 1e\+06"):
        grasp.with_mu(1e300)
    with pytest.raises(GraspInputError, match=r"hi <= 1e\+06"):
        mu_threshold(grasp, lo=1e-300, hi=1e300)


def test_a_grasp_with_no_actuators_is_a_grasp_input_error():
    """H with 0 rows: the force problems raised a ModelError (documented: GraspInputError); its closure
    question still has an answer (every force passive)."""
    g, w = paper_example()
    bare = GraspModel(g.G, np.zeros((0, g.num_forces)), g.mu)
    for problem in (4, 5, 6):
        with pytest.raises(GraspInputError, match="no actuators"):
            optimize_forces(bare, w, problem=problem)
    assert force_closure(bare).closed


def test_closure_tol_is_relative_to_mu(example):
    """M09: the verdict is margin > tol * min(mu). The sphere grasp's margin is mu (a pure squeeze), so with
    tol = 0.5 it is closed at mu = 0.05 (0.05 > 0.025); an absolute tolerance (0.05 > 0.5) says open."""
    grasp, _, sub = example
    report = force_closure(grasp.with_mu(0.05), tol=0.5, subspaces=sub)
    assert 0.025 < report.margin < 0.05  # ~0.0435
    assert report.closed


def test_active_feasibility_refuses_an_answer_with_a_passive_part(example, monkeypatch):
    """M10: an answer that passes every residual but has a passive internal part is not 'feasible'."""
    import drake_grasp.analysis as analysis

    grasp, w, sub = example
    real = analysis._solve_with_fallback
    v = sub.V_PI[:, 0]

    class Shifted:
        def __init__(self, result, x):
            self._r, self._x = result, x

        def GetSolution(self, var):
            val = self._r.GetSolution(var)
            return val + 1e-2 * v if np.size(val) == grasp.num_forces else val

    def fake(prog, solver, *a, **k):
        name, result, info, tried = real(prog, solver, *a, **k)
        return name, Shifted(result, None), info, tried

    monkeypatch.setattr(analysis, "_solve_with_fallback", fake)
    rep = active_feasibility(grasp, w, subspaces=sub)
    assert np.max(np.abs(sub.V_PI.T @ rep.x)) > 5e-3  # the passive part is there
    assert not rep.feasible and "passive internal part" in rep.status


def test_optimize_forces_cone_margin_is_against_the_design_cones(example):
    """M11: ForceSolution.cone_margin is min(mu/mu_safety * n - |f_t|); the residual check uses the design cones."""
    grasp, w, sub = example
    sol = optimize_forces(grasp, w, problem=6, mu_safety=1.5, subspaces=sub)
    assert sol.success
    X = sol.x.reshape(-1, 3)
    design = float(np.min(grasp.mu / 1.5 * X[:, 2] - np.hypot(X[:, 0], X[:, 1])))
    assert sol.cone_margin == pytest.approx(design, abs=1e-6)


def test_squeeze_limit_itself_is_feasible(example):
    """M12: the returned limit is the feasible end of the bracket (the largest squeeze still feasible)."""
    from drake_grasp import squeeze_limit

    grasp, w, sub = example
    grasp = grasp.with_limits(-0.5 * np.ones(grasp.num_actuators), 0.5 * np.ones(grasp.num_actuators))
    f = squeeze_limit(grasp, w, 6, mu_safety=1.5, subspaces=sub, rtol=1e-2)
    assert optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=f, subspaces=sub).success


def test_problem5_minimizer_depends_only_on_the_weight_ratio(example):
    """M13: Problem 5 minimizes W1 ||tau|| + W2 ||x_PI||; scaling both weights scales the optimum, same x.
    (100, 1) and (1, 0.01): ||x_PI|| ~ 0.43 N at both; dropping W1 solves (1, 1) instead (x_PI = 0)."""
    grasp, w, sub = example
    a = optimize_forces(grasp, w, problem=5, weights=(1.0, 0.01), subspaces=sub)
    b = optimize_forces(grasp, w, problem=5, weights=(100.0, 1.0), subspaces=sub)
    assert a.success and b.success
    assert b.cost == pytest.approx(100.0 * a.cost, rel=1e-4)
    assert b.passive_internal_norm == pytest.approx(a.passive_internal_norm, rel=1e-3)


def test_lmi_and_lorentz_cones_agree_at_mu_not_one(example):
    """M15: eq. (3)'s LMI must carry mu (the suite's cone-form comparisons all run at mu = 1)."""
    grasp, w, _ = example
    g = grasp.with_mu(0.8)
    sub = None
    for problem in (6,):
        a = optimize_forces(g, w, problem=problem, cone="lorentz", subspaces=sub)
        b = optimize_forces(g, w, problem=problem, cone="lmi", subspaces=sub)
        assert a.success and b.success
        assert b.cost == pytest.approx(a.cost, rel=1e-5, abs=1e-7)
    assert force_closure(g, cone="lmi").margin == pytest.approx(force_closure(g).margin, abs=1e-6)


def test_check_residuals_reports_a_broken_normal_bound(example, reference):
    """M18: an answer meeting equilibrium and the cones but with a normal force below min_normal_force is refused."""
    from drake_grasp.residuals import check_residuals

    grasp, w, _ = example
    x = reference[6].x
    n_min = float(np.min(x[2::3]))
    assert check_residuals(grasp, w, x, grasp.mu, n_min)[0] is None
    problem = check_residuals(grasp, w, x, grasp.mu, n_min + 0.1)[0]
    assert problem is not None and "normal bound" in problem


def test_heaviest_held_checks_its_bisection_arguments():
    """heaviest_held(tol=0) never returned and tol=nan returned 0.0 (an API reviewer's fuzz)."""
    from drake_grasp.couplings import heaviest_held
    from drake_grasp.errors import GraspInputError
    from drake_grasp.example import paper_example

    g, _ = paper_example()
    for kwargs in ({"tol": 0.0}, {"tol": -1.0}, {"tol": float("nan")}, {"m_hi": 0.0}):
        with pytest.raises(GraspInputError, match=f"{next(iter(kwargs))} must be finite and > 0"):
            heaviest_held(g, **kwargs)
    from drake_grasp.example import gravity_wrench

    m = heaviest_held(g)  # the bisection's answer is held, 1 % more is not
    assert isinstance(m, float) and active_feasibility(g, gravity_wrench(m)).feasible
    assert not active_feasibility(g, gravity_wrench(1.01 * m)).feasible
