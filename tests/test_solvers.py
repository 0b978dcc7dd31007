"""Solver names, presets, the quiet log, the guard-row policy and exception-safe solves."""

import logging

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram

from drake_grasp.solvers import (
    GuardPolicy,
    SolveInfo,
    available_solvers,
    fast_options,
    make_solver,
    quiet_solver_log,
    safe_solve,
    solver_preset,
)


def test_presets_nest_and_are_copies():
    default, controller, fast = (solver_preset("clarabel", p) for p in ("default", "controller", "fast"))
    assert default == {}
    assert controller.items() <= fast.items()  # fast = the controller's settings plus more
    assert fast == fast_options("clarabel")
    fast["tol_feas"] = 1.0
    assert solver_preset("clarabel", "fast")["tol_feas"] == 1e-7
    assert solver_preset("scs", "fast") == {}


def test_unknown_names_are_errors():
    with pytest.raises(ValueError, match="solver must be one of"):
        solver_preset("gurobi")
    with pytest.raises(ValueError, match="preset must be one of"):
        solver_preset("clarabel", "turbo")
    with pytest.raises(ValueError, match="solver must be one of"):
        make_solver("mosek")
    assert "clarabel" in available_solvers()


def _lp():
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(1)
    prog.AddLinearCost([1.0], 0.0, x)
    prog.AddBoundingBoxConstraint(1.0, 2.0, x)
    return prog


def test_safe_solve_turns_an_exception_into_a_failed_solve():
    solver, options = make_solver("clarabel", {"no_such_option": 1})
    result, info = safe_solve(solver, _lp(), options, "clarabel")
    assert result is None and not info.success and "SolverException" in info.status
    solver, options = make_solver("clarabel")
    result, info = safe_solve(solver, _lp(), options, "clarabel")
    assert info is None and result.is_success()


def test_quiet_solver_log_drops_only_inside(caplog):
    logger = logging.getLogger("drake")
    with caplog.at_level(logging.INFO, logger="drake"):
        with quiet_solver_log():
            logger.info("Clarabel returns InsufficientProgress")
            logger.info("something else")
        logger.info("Clarabel returns NumericalError")
        with quiet_solver_log(active=False):
            logger.info("Clarabel returns MaxIterations")
    messages = [r.getMessage() for r in caplog.records]
    assert messages == ["something else", "Clarabel returns NumericalError", "Clarabel returns MaxIterations"]


def test_guard_policy_holds_the_rows_after_a_violation():
    ok = SolveInfo(True, "kSolutionFound", None, None)
    calls = []
    free = lambda: (calls.append("free") or np.array([-1.0]), ok)  # noqa: E731
    guarded = lambda: (calls.append("guarded") or np.array([1.0]), ok)  # noqa: E731
    violates = lambda x: x[0] < 0  # noqa: E731
    policy = GuardPolicy(hold_solves=2)
    x, _, hold, resolved = policy.solve(free, guarded, violates, 0)
    assert x[0] == 1.0 and hold == 2 and resolved and calls == ["free", "guarded"]
    calls.clear()
    for expect in (1, 0):
        x, _, hold, resolved = policy.solve(free, guarded, violates, hold)
        assert hold == expect and not resolved
    assert calls == ["guarded", "guarded"]
    calls.clear()
    x, _, hold, resolved = policy.solve(lambda: (np.array([0.5]), ok), guarded, violates, 0)
    assert x[0] == 0.5 and hold == 0 and not resolved and calls == []


def test_an_early_stopped_scs_is_not_an_optimum():
    """SCS capped by max_iters says 'solved inaccurate' (kSolutionFound); its answer was feasible but
    0.275 against the optimum 0.208 and was reported success=True."""
    from drake_grasp.analysis import optimize_forces
    from drake_grasp.example import paper_example

    g, w = paper_example()
    capped = optimize_forces(g, w, problem=6, solver="scs", solver_options={"max_iters": 100})
    assert not capped.success and "duality gap" in capped.status and "scs_status=2" in capped.status
    full = optimize_forces(g, w, problem=6, solver="SCS")  # any case: the same solver, its report kept
    assert full.success and full.iterations is not None and "scs_status=1" in full.status


def test_a_clarabel_almost_solved_says_so_and_is_re_solved():
    """Clarabel's "AlmostSolved" (reduced, partly absolute tolerances; Drake reports kSolutionFound): with
    G, H x 1e-6 a Problem 6 cost came out 3.6 % high (a user's find). safe_solve re-solves it with the
    equilibration toggled (the optimum there); what stays AlmostSolved is marked in the status."""
    from types import SimpleNamespace

    from pydrake.solvers import SolutionResult

    from drake_grasp.solvers import solve_info

    def result(status):
        details = SimpleNamespace(iterations=12, solve_time=1e-4, status=status)
        return SimpleNamespace(get_solution_result=lambda: SolutionResult.kSolutionFound,
                               get_solver_details=lambda: details)

    almost = solve_info("Clarabel", result("AlmostSolved"))
    assert almost.success and "AlmostSolved" in almost.status and "optimality not shown" in almost.status
    solved = solve_info("clarabel", result("Solved"))
    assert solved.success and solved.status == "kSolutionFound (Solved)" and solved.iterations == 12
    from drake_grasp.analysis import optimize_forces
    from drake_grasp.example import paper_example
    from drake_grasp.grasp import GraspModel

    g, w = paper_example()  # forces of ~1e5 N: Problem 5 stopped AlmostSolved at cost 0.338 (the optimum 0.208)
    scaled = optimize_forces(GraspModel(g.G * 1e-5, g.H * 1e-5, g.mu, g.tau_min, g.tau_max), w, problem=5)
    assert scaled.success and "AlmostSolved" not in scaled.status  # re-solved: 0.216 (the units still matter)
    # The name in any case takes the same path ("Clarabel" skipped the re-solve: 0.338, a solver user's find).
    typed = optimize_forces(GraspModel(g.G * 1e-5, g.H * 1e-5, g.mu, g.tau_min, g.tau_max), w, problem=5,
                            solver="Clarabel")
    assert typed.success and typed.cost == pytest.approx(scaled.cost, rel=1e-9) and typed.solver == "clarabel"


def test_every_csdp_answer_has_its_duality_gap_checked():
    """CSDP said return_code 0 ("solved") on a resistance at 3.6e-4 of its optimum (its primal objective
    5.4e-11, dual 2.6e-3: the torque limits 1e-4 above the least that holds the weight); and with a loose
    objtol on a Problem 6 at 19 times its cost. Both are failures now, with the gap in the status."""
    from drake_grasp.analysis import optimize_forces
    from drake_grasp.example import paper_example
    from drake_grasp.resistance import active_wrench_resistance

    g0, w = paper_example()
    T = 0.0981 * (1 + 1e-4)
    g = g0.with_limits(np.full(8, -T), np.full(8, T))
    r = active_wrench_resistance(g, w, np.eye(6)[3], solver="csdp")
    ref = active_wrench_resistance(g, w, np.eye(6)[3])
    assert ref.success and ref.t == pytest.approx(3.5e-4, rel=0.05)
    assert not r.success or r.t == pytest.approx(ref.t, rel=1e-3), (r.t, r.status)
    loose = optimize_forces(g0, w, problem=6, solver="csdp", solver_options={"objtol": 1.0})
    assert not loose.success and "relative duality gap" in loose.status
    exact = optimize_forces(g0, w, problem=6, solver="csdp")
    assert exact.success and exact.cost == pytest.approx(0.2081015, rel=1e-5)


def test_solver_comparison_names():
    from drake_grasp.comparison import solver_comparison
    from drake_grasp.errors import GraspInputError

    with pytest.raises(GraspInputError, match="mosek"):
        solver_comparison(solvers=["mosek"])
    with pytest.raises(GraspInputError, match="solvers must be a solver name or a list of them"):
        solver_comparison(solvers=3)


def test_an_unknown_csdp_option_is_an_error():
    """CSDP ignores a parameter name it does not know ("param.csdp line missing =") and solves on: a typo in
    solver_options went unnoticed, where Clarabel and SCS fail. Its own names (any case) and Drake's pass."""
    from drake_grasp.errors import GraspInputError

    with pytest.raises(GraspInputError, match=r"solver_options \['max_iter'\] are not CSDP parameters"):
        make_solver("csdp", {"max_iter": 50})
    make_solver("csdp", {"maxiter": 50, "OBJTOL": 1e-8, "drake::RemoveFreeVariableMethod": 2})


def test_solver_comparison_flags_a_disagreement_on_feasibility():
    """Torque limits 1e-6 below the least that holds the weight: Clarabel says infeasible, SCS 'solved' within
    its tolerance. The summary said only 'max deviation P6 -'; it names the disagreement now."""
    from drake_grasp.comparison import solver_comparison
    from drake_grasp.example import paper_example
    from drake_grasp.text import format_solver_comparison

    g0, w = paper_example()
    T = 0.0981 * (1 - 1e-6)
    tight = g0.with_limits(np.full(8, -T), np.full(8, T))
    cmp = solver_comparison(tight, w, problems=(6,), solvers=["clarabel", "scs"], cones=("lorentz",))
    assert cmp.disagreements == {"6": {"clarabel/lorentz": "infeasible", "scs/lorentz": "solved"}}
    text = format_solver_comparison(cmp)
    assert "the solvers DISAGREE on P6: clarabel/lorentz infeasible, scs/lorentz solved" in text
    agree = solver_comparison(g0, w, problems=(6,), solvers=["clarabel", "scs"], cones=("lorentz",))
    assert agree.disagreements == {} and "DISAGREE" not in format_solver_comparison(agree)


def test_option_values_the_binding_rejects_name_the_option():
    """{"max_iter": None}, {1: 2} and solver_options="x" raised raw TypeError / ValueError (a fuzzer's runs)."""
    import drake_grasp as dg

    grasp, w = dg.paper_example()
    for options in ({"max_iter": None}, {1: 2}, {"max_iter": [5]}):
        with pytest.raises(dg.GraspInputError, match=r"solver_options\[.*option names are strings"):
            dg.optimize_forces(grasp, w, solver_options=options)
    scene = dg.make_grasp_scene("paper_hand")
    with pytest.raises(dg.GraspInputError, match="solver_options must be a dict"):
        dg.WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, solver_options="x")
