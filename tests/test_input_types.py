"""Numbers must be numbers: booleans, strings and complex values are refused where a user could
pass them by mistake (float(True) is 1.0: force_closure(tol=True) flipped the verdict, a
time_step=True built a plant with a 1 s step)."""

import numpy as np
import pytest

import drake_grasp as dg
from drake_grasp.controller_setup import switch_settings
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.example import paper_example
from drake_grasp.hands import _validate_options
from drake_grasp.prediction import prediction_map


@pytest.fixture(scope="module")
def example():
    return paper_example()


@pytest.mark.parametrize("call, name", [
    (lambda g, w: dg.force_closure(g, tol=True), "tol"),
    (lambda g, w: dg.optimize_forces(g, [True] * 6), "w_ext"),
    (lambda g, w: dg.optimize_forces(g, ["1"] * 6), "w_ext"),
    (lambda g, w: dg.optimize_forces(g, np.ones(6) * 1j), "w_ext"),
    (lambda g, w: dg.optimize_forces(g, w, min_normal_force=True), "min_normal_force"),
    (lambda g, w: dg.optimize_forces(g, w, mu_safety="2"), "mu_safety"),
    (lambda g, w: g.check_force("abc"), "x"),
    (lambda g, w: dg.active_wrench_resistance(g, w, [True, False, False, False, False, False]), "direction"),
])
def test_analysis_refuses_non_numbers(example, call, name):
    g, w = example
    with pytest.raises(GraspInputError, match=name):
        call(g, w)


@pytest.mark.parametrize("time_step", [True, "1e-3"])
def test_scene_time_step_must_be_a_number(time_step):
    with pytest.raises(ModelError, match="time_step"):
        dg.make_grasp_scene("paper_hand", time_step=time_step)


@pytest.mark.parametrize("bad", [dict(object_mass=True), dict(time_step=True), dict(object_size="x"),
                                 dict(object_size=[np.nan])])
def test_hand_scene_options_must_be_numbers(bad):
    options = dict(object_mass=0.1, object_size=None, time_step=1e-3)
    options.update(bad)
    with pytest.raises(ModelError, match=next(iter(bad))):
        _validate_options("sphere", **options)


def test_compliance_of_a_foreign_grasp_and_a_bad_sigma_are_named():
    scene = dg.make_grasp_scene("paper_hand")
    other = dg.make_grasp_scene("paper_hand").grasp()
    with pytest.raises(ModelError, match="not in this plant's SceneGraph"):
        dg.GraspCompliance.from_plant(scene.plant, scene.create_context(), other)
    with pytest.raises(GraspInputError, match="sigma"):
        dg.GraspCompliance.from_plant(scene.plant, scene.create_context(), scene.grasp(), sigma=0)


def test_plant_queries_name_their_arguments():
    scene = dg.make_grasp_scene("paper_hand")
    ctx = scene.create_context()
    with pytest.raises(ModelError, match="object_body must be a body of this plant"):
        dg.grasp_from_plant(scene.plant, ctx, 5)
    with pytest.raises(ModelError, match="context is neither"):
        dg.grasp_from_plant(scene.plant, None, scene.object_body)
    with pytest.raises(GraspInputError, match="distance_tol"):
        dg.grasp_from_plant(scene.plant, ctx, scene.object_body, distance_tol="a")
    with pytest.raises(ModelError, match="contacts must be a sequence"):
        dg.grasp_from_plant(scene.plant, ctx, scene.object_body, contacts=5)
    bad = dg.DeclaredContact("finger1_link1", [np.nan, 0, 0], [0, 0, 1])
    with pytest.raises(ModelError, match=r"contacts\[0\]"):
        dg.grasp_from_plant(scene.plant, ctx, scene.object_body, contacts=[bad])


def test_example_arguments_are_named():
    with pytest.raises(GraspInputError, match="tau_limit"):
        paper_example(tau_limit=-1)
    with pytest.raises(GraspInputError, match="lo must be a number"):
        dg.mu_threshold(paper_example()[0], lo=True)
    with pytest.raises(GraspInputError, match="radius"):
        dg.paper_geometry("a")


@pytest.mark.parametrize("call, error, name", [
    (lambda g, w: dg.GraspModel(g.G, g.H, contact_names=5), GraspInputError, "contact_names"),
    (lambda g, w: dg.GraspModel(g.G, g.H, contacts=5), GraspInputError, "contacts"),
    (lambda g, w: dg.friction_cone_ratio(np.ones(27), floor="a"), GraspInputError, "floor"),
    (lambda g, w: dg.decompose(g).split("abc"), GraspInputError, "x"),
    (lambda g, w: dg.squeeze_limit(g, w, tau_offset="abc"), GraspInputError, "tau_offset"),
    (lambda g, w: dg.active_epsilon(g, w, holds_w_ext=True), GraspInputError, "holds_w_ext"),
    (lambda g, w: dg.active_epsilon(g, w, program=5), GraspInputError, "program"),
    (lambda g, w: dg.evaluate_grasps([g], metrics=None, progress=False), GraspInputError, "metrics"),
    (lambda g, w: dg.evaluate_grasps([g], w_ext="abcdef", progress=False), GraspInputError, "w_ext"),
    (lambda g, w: dg.make_grasp_scene(5), ModelError, "model"),
    (lambda g, w: dg.make_grasp_scene("paper_hand", q0="abc"), ModelError, "q0"),
])
def test_raw_python_errors_became_named_ones(example, call, error, name):
    g, w = example
    with pytest.raises(error, match=name):
        call(g, w)


def test_compliance_and_prediction_inputs_are_named(example):
    g, w = example
    c = dg.GraspCompliance.from_grasp(g, k_normal=1e5)
    with pytest.raises(GraspInputError, match="joint_stiffness"):
        dg.GraspCompliance.from_grasp(g, k_normal=1e5, joint_stiffness="abc")
    with pytest.raises(GraspInputError, match="grasp must be a GraspModel"):
        c.with_grasp(None)
    with pytest.raises(GraspInputError, match="compliance must be a GraspCompliance"):
        dg.predict_contact_history(g, [0.0, 1e-3], np.zeros(8), w, None)
    with pytest.raises(GraspInputError, match="w_ext"):
        dg.predict_contact_history(g, [0.0, 1e-3], np.zeros(8), np.zeros(5), c)
    with pytest.raises(GraspInputError, match="stick"):
        prediction_map(g, c, stick=[True] * 3)


def test_plant_helpers_take_what_their_siblings_take():
    scene = dg.make_grasp_scene("paper_hand")
    root = scene.create_context()
    w = dg.object_weight_wrench(scene.plant, root, "sphere")  # a root context, as grasp_from_plant takes
    np.testing.assert_allclose(w, [0, 0, 0, 0, 0, -0.5 * 9.81], atol=1e-12)
    with pytest.raises(ModelError, match="object_body"):
        dg.object_weight_wrench(scene.plant, root, 5)


def test_numpy_scalars_generators_and_integral_floats_are_taken():
    """The stricter number checks must not refuse what worked: 0-d arrays, generators of contacts,
    num_fingers=4.0, a zero contact tolerance."""
    scene = dg.make_grasp_scene("paper_hand")
    ctx = scene.create_context()
    contacts = dg.grasp_from_plant(scene.plant, ctx, scene.object_body).contacts
    assert dg.grasp_from_plant(scene.plant, ctx, scene.object_body,
                               contacts=(c for c in contacts)).num_contacts == len(contacts)
    assert dg.grasp_from_plant(scene.plant, ctx, scene.object_body,
                               distance_tol=np.array(1e-3)).num_contacts == len(contacts)
    assert dg.paper_geometry(num_fingers=4.0).p_WC.shape == (9, 3)
    with pytest.raises(GraspInputError, match="num_fingers"):
        dg.paper_geometry(num_fingers=4.5)
    _validate_options("sphere", np.float32(0.1), None, np.array(1e-3))


@pytest.mark.parametrize("call, name", [
    (lambda: dg.contact_frame_from_normal([0, 0, 1], [np.nan, 1, 0]), "t1_hint_W"),
    (lambda: dg.skew([np.nan, 0, 0]), "v"),
    (lambda: dg.weight_wrench(np.eye(3), [0, 0, np.inf], [0, 0, -1]), "p_BoBcm_B"),
    (lambda: dg.contact_grasp_block([np.nan, 0, 0], np.eye(3)), "p_BoC_W"),
    (lambda: dg.cone_residual(np.ones(3), -1.0), "mu"),
    (lambda: dg.gravity_wrench(1.0, p_BoBcm_W=[np.nan, 0, 0]), "p_BoBcm_W"),  # (its own name now)
    (lambda: dg.gravity_wrench(True), "mass"),
    (lambda: dg.grasp_quality(paper_example()[0], linf="no"), "linf"),
    (lambda: dg.grasp_quality(paper_example()[0], linf=False, linf_method="bogus"), "linf_method"),
    (lambda: dg.GraspCompliance.from_grasp(paper_example()[0], k_normal=1e5, joint_stiffness=np.triu(np.ones((8, 8)))),
     "symmetric"),
])
def test_helpers_refuse_nan_and_nonsense(call, name):
    with pytest.raises(GraspInputError, match=name):
        call()


def test_flags_are_bools_not_truthy_strings():
    """bool("no") is True: fix_wrist="no" welded the wrist, known_disturbance="no" fed the push (a fuzzer's runs)."""
    import drake_grasp as dg

    grasp, w = dg.paper_example()
    scene = dg.make_grasp_scene("paper_hand")
    for call, name in ((lambda: dg.simulate("paper_hand", 0.01, known_disturbance="no"), "known_disturbance"),
                       (lambda: dg.simulate("paper_hand", 0.01, track_contacts="x"), "track_contacts"),
                       (lambda: dg.active_wrench_resistance(grasp, w, [0, 0, 0, 1, 0, 0], passive="no"), "passive"),
                       (lambda: dg.WholeHandGraspController(scene.plant, scene.object_body,
                                                            scene_graph=scene.scene_graph, fast="no"), "fast")):
        with pytest.raises(dg.GraspInputError, match=rf"{name} must be True or False"):
            call()
    assert dg.active_wrench_resistance(grasp, w, [0, 0, 0, 1, 0, 0], passive=np.True_).passive is True


@pytest.mark.parametrize("call, hint", [
    (lambda: switch_settings("TORQUE", 0.01, 0.5),
     "regulation_mode must be one of ('torque', 'wrench', 'switch'); got 'TORQUE' (did you mean 'torque'?"),
    (lambda: dg.Disturbance(profile="Step"),
     "disturbance profile must be one of ('step', 'ramp', 'sinusoid'); got 'Step' (did you mean 'step'?"),
])
def test_case_variants_of_an_option_are_named(call, hint):
    """Options are case-sensitive (solver names are not); a case variant gets the right spelling in the error."""
    with pytest.raises(GraspInputError) as info:
        call()
    assert hint in str(info.value)


def test_check_choice():
    from drake_grasp.errors import check_choice

    assert check_choice("x", "a", ("a", "b")) == "a"
    for bad in (None, 1, ["a"], "c"):
        with pytest.raises(GraspInputError, match=r"x must be one of \('a', 'b'\); got") as info:
            check_choice("x", bad, ("a", "b"))
        assert "did you mean" not in str(info.value)
    with pytest.raises(ModelError, match="did you mean 'b'"):
        check_choice("x", "B", ("a", "b"), error=ModelError)


@pytest.mark.parametrize("path, words", [
    ("a\0b.npz", "must be a file path"), (None, "must be a file path"), (3, "must be a file path"),
    (b"x.npz", "must be a file path"), ("~nosuchuser_dg/x.npz", "Could not determine home directory"),
    ("newname/", "ends with a separator"),
])
def test_odd_output_paths_are_named(path, words):
    """A fuzzer's inputs: raw TypeError / ValueError, or a trailing slash taken as a file name."""
    from drake_grasp.errors import check_output_path

    with pytest.raises(GraspInputError, match=words):
        check_output_path(path, "out")


def test_odd_arguments_of_todays_functions_are_named(tmp_path):
    """A fuzzer's finds: raw numpy/pybind TypeErrors, and one name split into its letters."""
    from drake_grasp.batch import evaluate_grasps, read_table
    from drake_grasp.comparison import solver_comparison
    from drake_grasp.perturbation import evaluate_perturbations

    with pytest.raises(GraspInputError, match="sigma_position must be finite"):
        evaluate_perturbations(3, out=tmp_path / "p.npz", sigma_position="0.1")
    with pytest.raises(GraspInputError, match="progress must be True or False"):
        evaluate_perturbations(3, out=tmp_path / "p.npz", progress="no")
    with pytest.raises(GraspInputError, match="figure_path 'f.txt': a figure file ends in"):
        evaluate_perturbations(3, out=tmp_path / "p.npz", figure_path="f.txt")
    assert not (tmp_path / "p.npz").exists()  # refused before any work
    for solvers in (b"scs", []):
        with pytest.raises(GraspInputError, match="solvers must be a solver name or a list"):
            solver_comparison(solvers=solvers)
    g, w = paper_example()
    out = tmp_path / "t.npz"
    evaluate_grasps([g], w_ext=w, metrics=("closure",), out=out, progress=False)
    assert set(read_table(out, columns="closure_margin")) == {"index", "closure_margin"}  # one name, not letters
    with pytest.raises(GraspInputError, match=r"has no column\(s\) \['nope'\]; its columns"):
        read_table(out, columns=["nope"])


def test_more_arguments_checked_by_name(tmp_path):
    """An API reviewer's fuzz: a negative distance_tol, a record path that is not HTML, a negative
    visualize_period, a progress that is not a flag and a missing model file read as 'object_body is required'."""
    import drake_grasp as dg
    from drake_grasp.errors import ModelError

    scene = dg.make_grasp_scene("paper_hand")
    with pytest.raises(dg.GraspInputError, match="distance_tol must be a finite number >= 0"):
        dg.find_contacts(scene.plant, scene.create_context(), scene.object_body, distance_tol=-1.0)
    with pytest.raises(dg.GraspInputError, match=r"record must be an \.html path"):
        dg.simulate("paper_hand", duration=0.01, record=tmp_path / "x.txt")
    with pytest.raises(dg.GraspInputError, match="visualize_period must be finite and >= 0.0001"):
        dg.simulate("paper_hand", duration=0.01, visualize_period=-1)
    g, w = dg.paper_example()
    with pytest.raises(dg.GraspInputError, match="progress must be"):
        dg.evaluate_grasps([g], w_ext=w, progress="x")
    with pytest.raises(ModelError, match="model file not found: .*nonexistent.urdf"):
        dg.make_grasp_scene(tmp_path / "nonexistent.urdf")
    assert not list(tmp_path.iterdir())


def test_a_plant_or_grasp_that_is_not_one_is_named():
    """Raw AttributeErrors from deep inside for a string given as the plant or None as the grasp (an API
    reviewer's fuzz), and a centre-of-mass error that named another argument in another frame."""
    import drake_grasp as dg
    from drake_grasp.errors import ModelError

    g, w = dg.paper_example()
    for call in (lambda: dg.GraspCompliance.from_plant("x", None, g), lambda: dg.ObjectWrenchSource("x", None),
                 lambda: dg.actuation_map("x")):
        with pytest.raises(ModelError, match="plant must be a finalized MultibodyPlant; got str"):
            call()
    with pytest.raises(dg.GraspInputError, match="grasp must be a GraspModel; got NoneType"):
        dg.analyze_grasp(None, w)
    with pytest.raises(dg.GraspInputError, match=r"p_BoBcm_W must be a finite \(3,\) point"):
        dg.gravity_wrench(1.0, p_BoBcm_W=[0.0, 0.0])


def test_object_wrench_source_checks_its_plant_with_a_lead_too():
    import drake_grasp as dg
    from drake_grasp.errors import ModelError

    with pytest.raises(ModelError, match="plant must be a finalized MultibodyPlant; got str"):
        dg.ObjectWrenchSource("not a plant", None, lead=0.0)
    from pydrake.multibody.plant import MultibodyPlant

    with pytest.raises(ModelError, match=r"plant is not finalized: call plant.Finalize\(\) first"):
        dg.actuation_map(MultibodyPlant(1e-3))
