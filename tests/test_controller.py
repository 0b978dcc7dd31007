"""Unit tests of WholeHandGraspController (the LeafSystem alone, fixed input values)."""

import numpy as np
import pytest
from pydrake.systems.framework import PortDataType

from drake_grasp.analysis import optimize_forces
from drake_grasp.controller import DEFAULT_SOLVER_OPTIONS, GraspDiagnostics, WholeHandGraspController
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.example import gravity_wrench
from drake_grasp.scene import make_grasp_scene
from tests.controller_steps import step as _step

MU_SAFETY, MIN_NORMAL = 1.5, 0.5


@pytest.fixture(scope="module")
def scene():
    return make_grasp_scene("paper_hand")


@pytest.fixture(scope="module")
def controller(scene):
    # fast=False: the x-form programs, which equal optimize_forces to solver precision; the default
    # fast path is compared with this one in test_fast_controller_equals_default (within its stated tolerance).
    return WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                    mu_safety=MU_SAFETY, min_normal_force=MIN_NORMAL, fast=False)


@pytest.fixture(scope="module")
def x_nominal(scene):
    return scene.plant.GetPositionsAndVelocities(scene.plant.CreateDefaultContext())


def _gravity_term(scene, x_state):
    plant = scene.plant
    ctx = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(ctx, x_state)
    return -plant.MakeActuationMatrix().T @ plant.CalcGravityGeneralizedForces(ctx)


def test_ports(scene, controller):
    plant = scene.plant
    assert controller.num_input_ports() == 4 and controller.num_output_ports() == 2
    assert controller.GetInputPort("geometry_query").get_data_type() == PortDataType.kAbstractValued
    assert controller.GetInputPort("object_pose").size() == 7
    state = controller.GetInputPort("plant_state")
    assert state.size() == plant.num_positions() + plant.num_velocities() == 29
    assert controller.GetInputPort("external_wrench").size() == 6
    actuation = controller.GetOutputPort("actuation")
    assert actuation.size() == plant.num_actuators() == 8
    assert controller.GetOutputPort("diagnostics").get_data_type() == PortDataType.kAbstractValued
    assert isinstance(controller.GetOutputPort("diagnostics").Allocate().get_value(), GraspDiagnostics)
    assert controller.problem_order == (6, 5) and controller.closure.closed
    assert controller.contact_names[0] == "palm" and controller.num_contacts == 9


def test_nominal_matches_optimize_forces(scene, controller, x_nominal):
    u, diag, _ = _step(controller, x_nominal)
    assert diag.status == "ok" and diag.problem == 6 and diag.success and diag.step == 1
    np.testing.assert_allclose(diag.w_ext, gravity_wrench(scene.mass), atol=1e-12)  # unconnected: the weight
    u_g = _gravity_term(scene, x_nominal)
    np.testing.assert_allclose(diag.tau_gravity, u_g, rtol=1e-12, atol=1e-15)
    assert np.all(np.abs(u_g) > 1e-3)  # the fingers have weight: the term matters
    ref = optimize_forces(controller.nominal_grasp, gravity_wrench(scene.mass), problem=6, mu_safety=MU_SAFETY,
                          min_normal_force=MIN_NORMAL, solver_options=DEFAULT_SOLVER_OPTIONS["clarabel"])
    assert ref.success
    np.testing.assert_allclose(u, ref.tau + u_g, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(diag.x, ref.x, rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(diag.cost, ref.cost, rtol=1e-6)
    # against the solver's default (tighter) tolerances: the tuned options cost little accuracy
    ref_default = optimize_forces(controller.nominal_grasp, gravity_wrench(scene.mass), problem=6,
                                  mu_safety=MU_SAFETY, min_normal_force=MIN_NORMAL)
    np.testing.assert_allclose(u, ref_default.tau + u_g, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(sum(diag.parts.values()), diag.x, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(diag.parts["PI"]), 0.0, atol=1e-6)  # Problem 6: x_PI = 0
    assert diag.friction_margin >= -1e-6
    assert diag.kinematics_time > 0 and diag.solve_time > 0 and diag.step_time >= diag.solve_time


def test_connected_wrench_is_used(scene, controller, x_nominal):
    w = gravity_wrench(scene.mass) + np.array([0, 0, 0, 2.0, 0, 0])  # 2 N push along +x
    u, diag, _ = _step(controller, x_nominal, wrench=w)
    ref = optimize_forces(controller.nominal_grasp, w, problem=6, mu_safety=MU_SAFETY, min_normal_force=MIN_NORMAL,
                          solver_options=DEFAULT_SOLVER_OPTIONS["clarabel"])
    np.testing.assert_allclose(u, ref.tau + diag.tau_gravity, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(diag.w_ext, w)


def test_infeasible_holds_last_good(scene, controller, x_nominal):
    u_good, _, ctx = _step(controller, x_nominal)
    huge = np.array([0, 0, 0, 500.0, 0, 0])
    for k in range(3):
        u, diag, ctx = _step(controller, x_nominal, wrench=huge, context=ctx)
        assert diag.status == "held_last" and not diag.success and diag.problem is None
        assert diag.consecutive_failures == k + 1
        assert "P6" in diag.solver_status and "P5" in diag.solver_status
        np.testing.assert_array_equal(u, u_good)
        assert np.all(np.isnan(diag.x))
    u, diag, _ = _step(controller, x_nominal, wrench=gravity_wrench(scene.mass), context=ctx)
    assert diag.status == "ok" and diag.consecutive_failures == 0


def test_named_problem_infeasible_outputs_gravity_compensation_without_history(scene, x_nominal):
    # design mu = 1/1.9 < 0.568: Problem 6 is infeasible with gravity and ±2 N·m limits
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, problem=6,
                                 mu_safety=1.9)
    assert c.problem_order == (6,)
    u, diag, ctx = _step(c, x_nominal)
    assert diag.status == "held_last" and "Infeasible" in diag.solver_status
    # No good command yet: the gravity compensation alone (no contact force), not a limp zero.
    u_g = np.clip(_gravity_term(scene, x_nominal), c.tau_min, c.tau_max)
    assert np.abs(u_g).max() > 0
    np.testing.assert_allclose(u, u_g, atol=1e-12)
    u, diag, _ = _step(c, x_nominal, context=ctx)  # still none: the same
    np.testing.assert_allclose(u, u_g, atol=1e-12)


def test_auto_falls_back_to_problem5(scene, x_nominal):
    # design mu = 1/1.8 = 0.556: still active force closure (> 0.539) but Problem 6 infeasible (< 0.568)
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, mu_safety=1.8)
    assert c.problem_order == (6, 5)
    u, diag, _ = _step(c, x_nominal)
    assert diag.status == "fallback" and diag.problem == 5 and diag.success
    assert np.all(np.abs(u) <= 2.0 + 1e-9)


def test_fallback_hold_skips_problem6_then_retries(scene, x_nominal):
    """After Problem 6 fails, Problem 5 alone runs for fallback_hold_steps steps, then 6 is tried again."""
    make = lambda **kw: WholeHandGraspController(scene.plant, scene.object_body,  # noqa: E731
                                                 scene_graph=scene.scene_graph, mu_safety=1.8, **kw)
    held, every = make(fallback_hold_steps=3), make(fallback_hold_steps=0)
    ctx_h = ctx_e = None
    tried, skips = [], []
    for _ in range(6):
        u_h, d_h, ctx_h = _step(held, x_nominal, context=ctx_h)
        u_e, d_e, ctx_e = _step(every, x_nominal, context=ctx_e)
        tried.append("P6" in d_h.solver_status)
        skips.append(d_h.primary_skips_left)
        assert d_h.status == d_e.status == "fallback" and d_h.problem == d_e.problem == 5
        assert "P6" in d_e.solver_status and d_e.primary_skips_left == 0
        np.testing.assert_allclose(u_h, u_e, atol=1e-9)  # the same Problem 5 solution
    assert tried == [True, False, False, False, True, False]
    assert skips == [3, 2, 1, 0, 3, 2]
    with pytest.raises(GraspInputError, match="fallback_hold_steps must be an integer >= 0"):
        make(fallback_hold_steps=-1)


def test_programs_built_once(scene, controller, x_nominal):
    builds = controller.build_count
    assert builds == 2  # one Problem 6 and one Problem 5 program, from the constructor
    rng = np.random.default_rng(0)
    ctx = controller.CreateDefaultContext()
    for _ in range(40):
        x = x_nominal.copy()
        x[:8] += rng.normal(scale=2e-3, size=8)
        x[12:15] += rng.normal(scale=2e-4, size=3)
        _step(controller, x, wrench=gravity_wrench(scene.mass) + rng.normal(scale=0.5, size=6), context=ctx)
    assert controller.build_count == builds


def test_garbage_inputs_give_finite_bounded_output(scene, controller, x_nominal):
    rng = np.random.default_rng(1)
    ctx = controller.CreateDefaultContext()
    u_good, _, ctx = _step(controller, x_nominal, context=ctx)
    nan_wrench = np.full(6, np.nan)
    u, diag, ctx = _step(controller, x_nominal, wrench=nan_wrench, context=ctx)
    assert diag.status == "invalid_input" and "external_wrench" in diag.solver_status
    np.testing.assert_array_equal(u, u_good)
    nan_state = x_nominal.copy()
    nan_state[3] = np.nan
    u, diag, ctx = _step(controller, nan_state, wrench=gravity_wrench(scene.mass), context=ctx)
    assert diag.status == "invalid_input" and "plant_state" in diag.solver_status
    wrenches = [np.array([np.inf, 0, 0, 0, 0, 0]), np.full(6, 1e9), rng.normal(scale=50.0, size=6)]
    for k in range(30):
        x = x_nominal.copy()
        x[:8] = rng.uniform(-0.5, 1.5, size=8)
        quat = rng.normal(size=4)
        x[8:12] = quat / np.linalg.norm(quat)
        x[12:15] = rng.normal(scale=0.02, size=3)
        x[15:] = rng.normal(scale=5.0, size=14)
        w = wrenches[k % 3] if k % 2 else gravity_wrench(scene.mass) + rng.normal(scale=1.0, size=6)
        u, diag, ctx = _step(controller, x, wrench=w, context=ctx)
        assert np.all(np.isfinite(u)), diag.status
        assert np.all(np.abs(u) <= 2.0 + 1e-12), (u, diag.status)
        assert diag.status in ("ok", "fallback", "held_last", "invalid_input", "grasp_lost", "clipped")


def test_split_forces_sums(controller):
    x = np.random.default_rng(2).normal(size=27)
    parts = controller.split_forces(x)
    np.testing.assert_allclose(sum(parts.values()), x, atol=1e-12)
    sub = controller.nominal_subspaces
    for key in ("AO", "PO", "AI", "PI"):  # same subspaces as decompose() at the nominal grasp
        np.testing.assert_allclose(parts[key], sub.split(x)[key], atol=1e-9)
    with pytest.raises(GraspInputError, match=r"x must have shape \(27,\)"):
        controller.split_forces(np.zeros(5))


def test_constructor_errors(scene):
    with pytest.raises(ModelError, match="needs contacts="):
        WholeHandGraspController(scene.plant, scene.object_body)
    # Raw OverflowError / ValueError / TypeError / AttributeError before (a fuzzer's runs).
    for kwargs, error, match in ((dict(fallback_hold_steps=float("inf")), GraspInputError, "fallback_hold_steps"),
                                 (dict(fallback_hold_steps=float("nan")), GraspInputError, "fallback_hold_steps"),
                                 (dict(regulation_bandwidth=1e300), GraspInputError, r"in \(0, 1e5\]"),
                                 (dict(couplings=5), GraspInputError, "couplings must be a sequence"),
                                 (dict(couplings=[("a",)]), GraspInputError, r"couplings\[0\] must be a Coupling"),
                                 (dict(problem=np.array([4, 5])), GraspInputError, "problem must be"),
                                 (dict(scene_graph="x"), ModelError, "scene_graph must be the plant's SceneGraph")):
        kwargs.setdefault("scene_graph", scene.scene_graph)
        with pytest.raises(error, match=match):
            WholeHandGraspController(scene.plant, scene.object_body, **kwargs)
    # A controller that cannot solve at its own nominal grasp said so only step by step (held_last).
    with pytest.warns(UserWarning, match=r"at the nominal grasp under the weight the controller's step is 'held_last'"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 solver_options={"max_iter": 0})
    # (joint0, joint1, ratio) tuples, as the rest of the API takes them
    coupled = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                       couplings=[("finger1_joint2", "finger1_joint1", 1.0)])
    assert [(c.joint0, c.joint1, c.ratio) for c in coupled.couplings] == [("finger1_joint2", "finger1_joint1", 1.0)]
    with pytest.raises(GraspInputError, match="problem must be"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, problem=3)
    with pytest.raises(GraspInputError, match="period must be"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, period=0.0)
    with pytest.raises(GraspInputError, match="mu_safety must be"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, mu_safety=0.0)
    with pytest.raises(GraspInputError, match="min_normal_force must be"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, min_normal_force=-1)
    with pytest.raises(ModelError, match="not a body"):
        WholeHandGraspController(scene.plant, "no_such_body", scene_graph=scene.scene_graph)
    make = lambda **kw: WholeHandGraspController(scene.plant, scene.object_body,  # noqa: E731
                                                 scene_graph=scene.scene_graph, **kw)
    with pytest.raises(GraspInputError, match=r"torque_limits must be \(tau_min, tau_max\).*shape \(8,\)"):
        make(torque_limits=(np.ones(3), np.ones(3)))
    with pytest.raises(GraspInputError, match="torque_limits need tau_min < tau_max"):
        make(torque_limits=(np.ones(8), np.zeros(8)))
    with pytest.warns(UserWarning, match=r"the windows \[tau_min, tau_max\] of actuators \[0, 1, 2, 3, 4, 5, 6, 7\] "
                      r"exclude 0"):  # ([1, 2] read as two limits: every torque clipped into 1..2 N·m)
        make(torque_limits=[1, 2])
    with pytest.raises(GraspInputError, match="mu must be finite and > 0"):
        make(mu=-1.0)
    with pytest.raises(GraspInputError, match="weights must be"):
        make(weights=(1.0, -1.0))
    with pytest.raises(ValueError, match="solver must be one of"):
        make(solver="mosek")


def test_contacts_from_grasp(scene, controller, x_nominal):
    grasp = scene.grasp()
    c = WholeHandGraspController(scene.plant, scene.object_body, contacts=grasp, fast=False)
    assert c.contact_names == controller.contact_names
    u1, _, _ = _step(c, x_nominal)
    u2, _, _ = _step(controller, x_nominal)
    np.testing.assert_allclose(u1, u2, rtol=1e-9, atol=1e-12)


def test_repeated_steps_are_deterministic(scene, controller, x_nominal):
    """Speed is measured in benchmarks/, not asserted here; repeated steps at one state must agree."""
    ctx = controller.CreateDefaultContext()
    controller.get_plant_state_input_port().FixValue(ctx, x_nominal)
    outputs, steps = [], []
    for _ in range(20):
        controller.step(ctx)
        diag = controller.get_diagnostics_output_port().Eval(ctx)
        outputs.append(controller.get_actuation_output_port().Eval(ctx).copy())
        steps.append(diag.step)
        assert diag.step_time > 0
    np.testing.assert_allclose(np.array(outputs), np.tile(outputs[0], (20, 1)), atol=1e-12)
    assert steps == sorted(steps) and len(set(steps)) == 20


X_ATOL = 2e-3  # [N], the fast preset's stated agreement with the default solve (benchmarks/README.md)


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
    assert diag.status == "held_last" and "P6" in diag.solver_status and "P5" in diag.solver_status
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


def test_two_contexts_keep_their_own_memory(scene, x_nominal):
    """The loop memory lives in each Context: failures in one do not leak into another."""
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, mu_safety=1.8,
                                 fallback_hold_steps=3)
    _, d_a, ctx_a = _step(c, x_nominal)  # Problem 6 fails, Problem 5 solves: 3 skips left in A
    assert d_a.status == "fallback" and d_a.primary_skips_left == 3
    _, d_b, ctx_b = _step(c, x_nominal)  # a fresh Context B starts from nothing
    assert d_b.step == 1 and d_b.primary_skips_left == 3 and "P6" in d_b.solver_status
    _, d_a2, _ = _step(c, x_nominal, context=ctx_a)
    assert d_a2.step == 2 and d_a2.primary_skips_left == 2 and "P6" not in d_a2.solver_status
    _, d_b2, _ = _step(c, x_nominal, context=ctx_b)
    assert d_b2.step == 2 and d_b2.primary_skips_left == 2


def test_rejected_solver_options_are_a_constructor_error(scene):
    """An option the solver rejects is named at construction, not found out in the loop."""
    with pytest.raises(GraspInputError, match="solver_options rejected.*no_such_option"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 solver_options={"no_such_option": 1.0})


def test_a_solver_exception_is_a_failed_step(scene, x_nominal, monkeypatch):
    """A solver raising inside Solve (safe_solve turns it into a failed solve, test_solvers checks
    that part) is a failed step: the update reports "solver_error" and holds, nothing escapes."""
    import drake_grasp.program_base as programs  # where the programs call safe_solve
    from drake_grasp.solvers import SolveInfo

    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    u_good, _, ctx = _step(c, x_nominal)
    monkeypatch.setattr(programs, "safe_solve",
                        lambda *a, **k: (None, SolveInfo(False, "SolverException (clarabel: injected)", None, None)))
    for _ in range(3):
        u, diag, ctx = _step(c, x_nominal, context=ctx)
        assert diag.status == "solver_error" and not diag.success
        assert "SolverException" in diag.solver_status
        np.testing.assert_array_equal(u, u_good)


# ---------------------------------------------------------------------------------------------
# Holding for real: regulation, tracking, honest statuses, fault cases (issue 13).
from drake_grasp.diagnostics import STATUSES  # noqa: E402


@pytest.fixture(scope="module")
def held(scene):
    """A controller whose desired pose is the first state's (no settle), no tracking."""
    return WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                    regulation_settle_time=0.0)


@pytest.fixture(scope="module")
def tracked():
    """(scene, controller, diagram) with the controller's geometry_query connected; tracking every step."""
    return _make_tracked()


def _make_tracked():
    s = make_grasp_scene("paper_hand")
    c = s.builder.AddSystem(WholeHandGraspController(s.plant, s.object_body, scene_graph=s.scene_graph,
                                                     regulation_settle_time=0.0, tracking_period=1e-3))
    s.builder.Connect(s.plant.get_state_output_port(), c.get_plant_state_input_port())
    s.builder.Connect(s.scene_graph.get_query_output_port(), c.get_geometry_query_input_port())
    return s, c, s.build()


def _tracked_step(setup, q, context=None):
    s, c, diagram = setup
    context = diagram.CreateDefaultContext() if context is None else context
    s.plant.SetPositions(s.plant.GetMyMutableContextFromRoot(context), q)
    cc = c.GetMyMutableContextFromRoot(context)
    diag = c.step(cc)
    return c.get_actuation_output_port().Eval(cc).copy(), diag, context


def _within_limits(u, c):
    return np.all(np.isfinite(u)) and np.all(u <= c.tau_max + 1e-12) and np.all(u >= c.tau_min - 1e-12)


def test_default_regulation_switches_to_wrench_when_the_object_moves(scene, held, x_nominal):
    assert held.regulation_mode == "switch"
    _, d0, ctx = _step(held, x_nominal)
    assert d0.restore_mode == "torque"  # at rest: the restoring wrench as finger torque
    x = x_nominal.copy()
    v_obj = scene.plant.num_positions() + scene.object_body.floating_velocities_start_in_v() + 3  # v_WO
    x[v_obj] = 0.02  # 2 cm/s along +x, above the 1 cm/s trigger
    _, d1, ctx = _step(held, x, context=ctx)
    assert d1.restore_mode == "wrench" and d1.success
    _, d2, ctx = _step(held, x_nominal, context=ctx)  # at rest again: still "wrench" for the hold time
    assert d2.restore_mode == "wrench"


def test_regulation_pushes_the_object_back(scene, held, x_nominal):
    _, d0, ctx = _step(held, x_nominal)
    assert d0.status == "ok" and d0.position_error == 0.0 and np.allclose(d0.w_restore, 0)
    x = x_nominal.copy()
    x[12] += 1e-3  # 1 mm along +x
    _, d1, ctx = _step(held, x, context=ctx)
    assert d1.position_error == pytest.approx(1e-3) and d1.success
    assert d1.w_restore[3] < 0 and abs(d1.w_restore[3]) > 10 * np.abs(d1.w_restore[4:]).max()
    assert 0 < d1.restore_scale <= 1
    # the command carries it: G x = -w_ext + w_restore (x from Problem 6 plus the torque increment)
    G = held.kinematics.update(_plant_context(scene, x))[0]
    np.testing.assert_allclose(G @ d1.x, -d1.w_ext + d1.w_restore, atol=1e-5)
    assert d1.restore_mode == "torque"
    np.testing.assert_array_equal(d1.w_design, d1.w_ext)  # "torque": the programs balanced w_ext, as documented


def _plant_context(scene, x_state):
    ctx = scene.plant.CreateDefaultContext()
    scene.plant.SetPositionsAndVelocities(ctx, x_state)
    return ctx


def test_desired_pose_lives_in_the_context(held, x_nominal):
    x = x_nominal.copy()
    x[14] += 1e-3
    _, _, ctx_a = _step(held, x_nominal)  # A starts at the grasp
    _, _, ctx_b = _step(held, x)  # B starts 1 mm higher
    _, d_a, _ = _step(held, x_nominal, context=ctx_a)
    _, d_b, _ = _step(held, x_nominal, context=ctx_b)
    assert d_a.position_error == 0.0 and d_b.position_error == pytest.approx(1e-3)


def test_commanded_object_pose(held, x_nominal):
    ctx = held.CreateDefaultContext()
    desired = np.concatenate([x_nominal[12:15] + [0.0, 0.0, 2e-3], x_nominal[8:12]])
    held.get_object_pose_input_port().FixValue(ctx, desired)
    _, diag, _ = _step(held, x_nominal, context=ctx)
    assert diag.position_error == pytest.approx(2e-3) and diag.w_restore[5] > 0
    held.get_object_pose_input_port().FixValue(ctx, np.full(7, np.nan))
    _, diag, _ = _step(held, x_nominal, context=ctx)
    assert diag.status == "invalid_input" and "object_pose" in diag.solver_status
    # A finite but absurd position overflowed in the regulator (a raw OverflowError out of the update).
    held.get_object_pose_input_port().FixValue(ctx, np.concatenate([[1e300, 0.0, 0.0], x_nominal[8:12]]))
    u, diag, _ = _step(held, x_nominal, context=ctx)
    assert diag.status == "invalid_input" and "within 1e+06 m" in diag.solver_status and np.all(np.isfinite(u))


@pytest.mark.parametrize("offset", [0.05, 1.0])
def test_teleported_object_untracked_commands_no_contact_force(scene, held, x_nominal, offset):
    _, _, ctx = _step(held, x_nominal)
    x = x_nominal.copy()
    x[12] += offset
    u, diag, _ = _step(held, x, context=ctx)
    assert diag.status == "grasp_lost" and diag.grasp_lost and "desired pose" in diag.grasp_lost_reason
    assert not diag.success and _within_limits(u, held)
    np.testing.assert_allclose(u, np.clip(_gravity_term(scene, x), held.tau_min, held.tau_max), atol=1e-12)


@pytest.mark.parametrize("offset", [0.05, 1.0])
def test_object_starting_away_from_the_grasp_untracked_is_lost(scene, held, x_nominal, offset):
    """The desired pose follows the object at the start, so it says nothing about an object that starts
    elsewhere: untracked, the object's place in the grasp does (before: "fallback", forces at contacts that
    were not there)."""
    x = x_nominal.copy()
    x[12] += offset
    u, diag, ctx = _step(held, x)  # the very first step, in a fresh Context
    assert diag.status == "grasp_lost" and "from its place in the grasp" in diag.grasp_lost_reason
    assert diag.position_error == 0.0 and _within_limits(u, held)
    np.testing.assert_allclose(u, np.clip(_gravity_term(scene, x), held.tau_min, held.tau_max), atol=1e-12)
    for _ in range(80):  # past the settle window, the desired pose now there: still lost
        u, diag, ctx = _step(held, x, context=ctx)
    assert diag.status == "grasp_lost"
    _, diag, _ = _step(held, x_nominal)  # at its place: no such report
    assert not diag.grasp_lost


def test_a_commanded_pose_far_from_the_grasp_is_not_lost(held, x_nominal):
    """The placement check is for an object that starts elsewhere, not for a pose the user commands: an object
    walked 30 mm up with its commanded pose stays held (it went grasp_lost at 21 mm and let go)."""
    ctx = held.CreateDefaultContext()
    x = x_nominal.copy()
    for k in range(1, 11):
        x[14] = x_nominal[14] + 3e-3 * k
        held.get_object_pose_input_port().FixValue(ctx, np.concatenate([x[12:15], x[8:12]]))
        _, diag, ctx = _step(held, x, context=ctx)
    assert not diag.grasp_lost and diag.position_error < 1e-9


@pytest.mark.parametrize("offset", [0.2, 1.0])
def test_teleported_object_tracked_every_contact_lost(tracked, offset):
    s, c, _ = tracked
    _, d0, context = _tracked_step(tracked, s.q0)
    assert d0.status == "ok" and d0.contact_names == c.contact_names and d0.rebuilds == 0
    q = np.array(s.q0)
    q[14] += offset  # up, out of the hand
    u, diag, _ = _tracked_step(tracked, q, context)
    assert diag.status == "grasp_lost" and set(diag.lost_contacts) == set(c.contact_names)
    assert diag.contact_names == () and diag.rebuilds == 1 and _within_limits(u, c)


def test_lifted_off_the_palm_is_not_force_closure(tracked):
    s, c, _ = tracked
    _, _, context = _tracked_step(tracked, s.q0)
    q = np.array(s.q0)
    q[14] += 1e-4  # 0.1 mm up: only the four link-2 pads, all above the equator, touch
    u, diag, _ = _tracked_step(tracked, q, context)
    assert diag.status == "grasp_lost" and "force closure" in diag.grasp_lost_reason
    assert len(diag.contact_names) == 4 and _within_limits(u, c)


def test_tracking_drops_and_restores_contacts(tracked):
    s, c, _ = tracked
    _, d0, context = _tracked_step(tracked, s.q0)
    q = np.array(s.q0)
    q[12] += 3e-4  # 0.3 mm along +x: finger 3 (at azimuth 180°) separates
    builds = c.build_count
    u, d1, context = _tracked_step(tracked, q, context)
    assert d1.status == "contact_lost" and set(d1.lost_contacts) == {"finger3_link1", "finger3_link2"}
    assert d1.rebuilds == 1 and not d1.grasp_lost
    assert "finger3_link1" not in d1.contact_names and d1.x.size == 3 * 7  # no force where there is no contact
    assert c.build_count > builds and _within_limits(u, c)
    _, d2, context = _tracked_step(tracked, s.q0, context)
    assert set(d2.contact_names) == set(c.contact_names) and d2.rebuilds == 2 and not d2.lost_contacts
    assert d2.status in ("ok", "fallback")
    builds = c.build_count
    _, d3, context = _tracked_step(tracked, q, context)  # the same smaller set again: its programs exist
    assert d3.rebuilds == 3 and c.build_count == builds


def test_a_lost_contacts_plan_does_not_depend_on_which_context_met_it_first():
    """A set of nominal contacts (finger 3 lost) is planned at the grasp: a Context that meets it after another
    Context met it elsewhere (0.5 mm off, not 0.3) steps bitwise as on a fresh controller (a Shadow user's
    Monte Carlo ended 0.86 µm and 3.2e-3 N·m apart when the plan was made where the set first appeared)."""
    q = np.array(make_grasp_scene("paper_hand").q0)
    here, elsewhere = q.copy(), q.copy()
    here[12] += 3e-4
    elsewhere[12] += 5e-4
    used, fresh = _make_tracked(), _make_tracked()
    _tracked_step(used, q)
    _, other, _ = _tracked_step(used, elsewhere, _tracked_step(used, q)[2])  # another Context meets the set there
    assert set(other.lost_contacts) == {"finger3_link1", "finger3_link2"}
    results = []
    for setup in (used, fresh):
        _, _, context = _tracked_step(setup, q)
        u, diag, _ = _tracked_step(setup, here, context)
        results.append((u, diag))
    assert set(results[0][1].lost_contacts) == {"finger3_link1", "finger3_link2"}
    np.testing.assert_array_equal(results[0][0], results[1][0])
    np.testing.assert_array_equal(results[0][1].x, results[1][1].x)


@pytest.mark.parametrize("what", ["zero_quaternion", "tiny_quaternion", "huge_position", "inf_velocity",
                                  "nan_position"])
def test_absurd_states_are_invalid_input(scene, held, x_nominal, what):
    u_good, _, ctx = _step(held, x_nominal)
    x = x_nominal.copy()
    if what == "zero_quaternion":
        x[8:12] = 0.0
    elif what == "tiny_quaternion":
        x[8:12] = [1e-300, 0, 0, 0]
    elif what == "huge_position":
        x[12] = 1e154
    elif what == "inf_velocity":
        x[20] = np.inf
    else:
        x[13] = np.nan
    u, diag, _ = _step(held, x, context=ctx)
    assert diag.status == "invalid_input" and "plant_state" in diag.solver_status
    np.testing.assert_array_equal(u, u_good)


@pytest.mark.parametrize("norm", [0.0, 3.0])
def test_a_bad_quaternion_is_invalid_input_without_the_regulation_too(scene, x_nominal, norm):
    """The quaternion was checked only with the regulation on: off, norm 3 was "ok" and norm 0 raised
    ZeroDivisionError out of the update (an audit's find)."""
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 regulation_bandwidth=None)
    u_good, _, ctx = _step(c, x_nominal)
    x = x_nominal.copy()
    x[8:12] *= norm
    u, diag, _ = _step(c, x, context=ctx)
    assert diag.status == "invalid_input" and "quaternion has norm" in diag.solver_status
    np.testing.assert_array_equal(u, u_good)


def test_an_overflowing_state_is_invalid_input_under_warnings_as_errors(held, x_nominal):
    """The absurd-state check's dot product overflowed with a RuntimeWarning, an exception out of the
    update under -W error (a framework user's find)."""
    import warnings

    _, _, ctx = _step(held, x_nominal)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, diag, _ = _step(held, np.full_like(x_nominal, 1e300), context=ctx)
    assert diag.status == "invalid_input" and "beyond" in diag.solver_status


def test_a_query_object_of_no_scene_graph_does_not_end_the_process(scene, x_nominal):
    """A default QueryObject on geometry_query: every pair query fails, and naming them in the warning
    hit a Drake assertion (SystemExit) from the initialization event (a framework user's find)."""
    from pydrake.geometry import QueryObject

    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    ctx = c.CreateDefaultContext()
    c.get_plant_state_input_port().FixValue(ctx, x_nominal)
    c.get_geometry_query_input_port().FixValue(ctx, QueryObject())
    with pytest.warns(UserWarning, match="contact tracking got no answer from geometry_query"):
        c.ExecuteInitializationEvents(ctx)  # (said, not silent: the reviewer's find)
    u = c.get_actuation_output_port().Eval(ctx)
    diag = c.get_diagnostics_output_port().Eval(ctx)
    assert np.all(np.isfinite(u)) and diag.step == 1
    # Not "ok": no contact can be known (a Shadow user's controller wired to another scene's query said "ok"
    # at 601 of 601 steps); every step says so, the tracking steps and those between, until it answers.
    assert diag.status == "invalid_input" and "geometry_query gave no answer" in diag.solver_status
    for _ in range(3):
        assert c.step(ctx).status == "invalid_input"
    c.get_geometry_query_input_port().FixValue(ctx, _scene_query(scene))
    for _ in range(c._track_every):  # (the next tracking step answers)
        diag = c.step(ctx)
    assert diag.status != "invalid_input" and diag.status in ("ok", "fallback")
    # The grasp's set is the first answered tracking step's (the nominal set, which may hold a contact that
    # was never touching, would have been reported lost from then on: the review).
    assert not diag.lost_contacts and set(diag.contact_names) == set(c.contact_names)


def _scene_query(scene):
    """A QueryObject of ``scene``'s own SceneGraph at its default positions (a built diagram's, kept alive)."""
    diagram = scene.build() if scene.diagram is None else scene.diagram
    context = diagram.CreateDefaultContext()
    _scene_query.keep = (diagram, context)
    return scene.scene_graph.get_query_output_port().Eval(scene.scene_graph.GetMyContextFromRoot(context))


def test_untracked_a_hand_far_from_its_grasp_is_grasp_lost(scene, x_nominal):
    """A controller made for another grasp (a Shadow user's cylinder controller on a sphere plant, joints
    0.60 rad away) read "ok" untracked; a hand position beyond HAND_AWAY from grasp_positions is grasp_lost."""
    from drake_grasp.controller_setup import HAND_AWAY

    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    assert _step(c, x_nominal)[1].status == "ok"
    x = x_nominal.copy()
    x[0] += 1.5 * HAND_AWAY  # a finger joint
    _, diag, _ = _step(c, x)
    assert diag.status == "grasp_lost" and "hand position 0 is 0.45 from grasp_positions" in diag.grasp_lost_reason
    x[0] = x_nominal[0] + 0.5 * HAND_AWAY
    assert "hand position" not in _step(c, x)[1].grasp_lost_reason


def test_step_with_a_plant_context_is_an_error_not_an_abort(scene, controller):
    """ctrl.step(plant_context) ended the interpreter from C++ (a Shadow user's find)."""
    with pytest.raises(ModelError, match="step needs a context of this controller"):
        controller.step(scene.plant.CreateDefaultContext())


def test_infeasible_wrench_holds_within_limits(scene, held, x_nominal):
    u_good, _, ctx = _step(held, x_nominal)
    u, diag, _ = _step(held, x_nominal, wrench=gravity_wrench(scene.mass) + [0, 0, 0, 1e4, 0, 0], context=ctx)
    assert diag.status == "held_last" and not diag.success and "P5" in diag.solver_status
    np.testing.assert_array_equal(u, u_good)


def test_random_states_near_the_grasp(scene, x_nominal):
    """1,000 states near the grasp (fingers ±0.02 rad, object ±1 mm / ±0.02 rad, velocities) and
    wrenches near the weight: no exception, finite, within the limits, a known status."""
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 regulation_settle_time=0.0)
    rng = np.random.default_rng(13)
    ctx = c.CreateDefaultContext()
    counts = {}
    _step(c, x_nominal, context=ctx)
    for _ in range(1000):
        x = x_nominal.copy()
        x[:8] += rng.uniform(-0.02, 0.02, 8)
        quat = x[8:12] + rng.uniform(-0.01, 0.01, 4)
        x[8:12] = quat / np.linalg.norm(quat)
        x[12:15] += rng.uniform(-1e-3, 1e-3, 3)
        x[15:] = rng.normal(scale=0.05, size=14)
        w = gravity_wrench(scene.mass) + np.concatenate([rng.normal(scale=0.05, size=3), rng.normal(scale=2.0, size=3)])
        u, diag, ctx = _step(c, x, wrench=w, context=ctx)
        assert _within_limits(u, c), diag.status
        assert diag.status in STATUSES
        counts[diag.status] = counts.get(diag.status, 0) + 1
    print("statuses of 1,000 random states:", counts)
    assert counts.get("ok", 0) + counts.get("fallback", 0) > 900


def test_inaccurate_answers_are_checked(scene, x_nominal):
    """SCS stopped after a few iterations may say "solved": the controller checks the residuals."""
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, solver="scs",
                                 fast=False, solver_options={"max_iters": 25, "eps_abs": 1e-2, "eps_rel": 1e-2},
                                 regulation_bandwidth=None)
    u, diag, _ = _step(c, x_nominal)
    assert _within_limits(u, c)
    if diag.success:  # whatever SCS said, an applied answer meets the tolerance
        G, _ = c.kinematics.update(_plant_context(scene, x_nominal))
        xt = diag.x.reshape(-1, 3)
        scale = max(1.0, np.linalg.norm(diag.w_ext), xt[:, 2].sum())
        assert np.abs(G @ diag.x + diag.w_ext).max() <= 1e-4 * scale
        assert (diag.mu_design * xt[:, 2] - np.hypot(xt[:, 0], xt[:, 1])).min() >= -1e-4 * scale
    else:
        assert "residual" in diag.solver_status or "P5" in diag.solver_status
    print("SCS, 25 iterations:", diag.status, diag.solver_status)


def test_new_arguments_are_checked(scene):
    kw = dict(scene_graph=scene.scene_graph)
    for bad, match in [(dict(lost_tolerance=(0.0, 1.0)), "lost_tolerance"),
                       (dict(tracking_period=-1.0), "tracking_period"),
                       (dict(tracking_distances=(1e-3, 1e-4)), "add_distance"),
                       (dict(regulation_bandwidth=-5.0), "regulation_bandwidth"),
                       (dict(regulation_limits=(1.0,)), "regulation_limits"),
                       (dict(regulation_mode="x"), "regulation_mode"),
                       (dict(regulation_mode=["switch"]), "regulation_mode"),
                       (dict(regulation_mode="switch", regulation_switch_speed=0.0), "regulation_switch_speed"),
                       (dict(regulation_switch_hold=float("nan")), "regulation_switch_hold"),
                       (dict(residual_tolerance=0.0), "residual_tolerance")]:
        with pytest.raises(GraspInputError, match=match):
            WholeHandGraspController(scene.plant, scene.object_body, **kw, **bad)


def test_split_forces_names_a_foreign_context(controller):
    other = make_grasp_scene("three_finger_hand")
    with pytest.raises(ModelError, match="plant_context"):
        controller.split_forces(np.zeros(27), other.plant.CreateDefaultContext())


def test_auto_squeeze_is_a_fraction_of_the_primary_problems_limit(scene, x_nominal):
    """min_normal_force="auto": AUTO_SQUEEZE_FRACTION of squeeze_limit at the nominal grasp (weight,
    torque limits, gravity offset); the step holds every normal force at it, and a squeeze past the
    limit leaves Problem 6 infeasible (the step falls back to Problem 5)."""
    from drake_grasp.analysis import squeeze_limit
    from drake_grasp.controller import AUTO_SQUEEZE_FRACTION

    make = lambda f: WholeHandGraspController(scene.plant, scene.object_body,  # noqa: E731
                                              scene_graph=scene.scene_graph, mu_safety=MU_SAFETY, min_normal_force=f)
    c = make("auto")
    assert 1.0 < c.squeeze_limit < 50.0
    assert c.min_normal_force == pytest.approx(AUTO_SQUEEZE_FRACTION * c.squeeze_limit)
    grasp = c.nominal_grasp.with_limits(c.tau_min, c.tau_max)
    f = squeeze_limit(grasp, scene.object_weight(), 6, mu_safety=MU_SAFETY, tau_offset=_gravity_term(scene, x_nominal))
    assert c.squeeze_limit == pytest.approx(f, rel=2e-3)
    _, diag, _ = _step(c, x_nominal)
    assert diag.status == "ok" and diag.problem == 6
    assert diag.x[2::3].min() >= c.min_normal_force * (1 - 1e-4)
    assert diag.x[2::3].min() > 5 * MIN_NORMAL  # the default squeeze is far below
    _, beyond, _ = _step(make(1.02 * c.squeeze_limit), x_nominal)
    assert beyond.status == "fallback" and beyond.problem == 5
    _, below, _ = _step(make(0.98 * c.squeeze_limit), x_nominal)
    assert below.status == "ok" and below.problem == 6


def test_auto_squeeze_errors(scene):
    make = lambda **kw: WholeHandGraspController(scene.plant, scene.object_body,  # noqa: E731
                                                 scene_graph=scene.scene_graph, **kw)
    with pytest.raises(GraspInputError, match="min_normal_force must be a number"):
        make(min_normal_force="automatic")
    with pytest.raises(GraspInputError, match="needs torque limits"):
        make(min_normal_force="auto", torque_limits=(-np.inf, np.inf))
