"""Meshcat views (drake_grasp.views): geometry helpers, the visualizer's scene, a replay in Chromium."""

import io
import math
import shutil
import subprocess

import numpy as np
import pytest
from matplotlib.colors import rgb_to_hsv
from pydrake.geometry import Meshcat, MeshcatVisualizer, StartMeshcat
from pydrake.math import RollPitchYaw, RotationMatrix
from pydrake.systems.analysis import Simulator

from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError
from drake_grasp.scene import make_grasp_scene
from drake_grasp.views import (
    COLORS,
    GraspForceVisualizer,
    add_grasp_views,
    arrow_pose,
    cone_pose,
    friction_cone_shape,
    nice_scale,
    wait_for_user,
)


# ---- geometry helpers (pure) ------------------------------------------------------------------
@pytest.mark.parametrize(("value", "nearest", "down", "up"), [
    # "nearest" in log scale: the switch from 2 to 5 is at sqrt(10) = 3.16, from 5 to 10 at sqrt(50) = 7.07.
    (51.4, 50.0, 50.0, 100.0), (1.0, 1.0, 1.0, 1.0), (3.1, 2.0, 2.0, 5.0), (3.2, 5.0, 2.0, 5.0),
    (0.0070, 0.005, 0.005, 0.01), (0.0071, 0.01, 0.005, 0.01), (700.0, 500.0, 500.0, 1000.0),
])
def test_nice_scale(value, nearest, down, up):
    assert nice_scale(value) == pytest.approx(nearest)
    assert nice_scale(value, rounding="down") == pytest.approx(down)
    assert nice_scale(value, rounding="up") == pytest.approx(up)


def test_nice_scale_rejects_bad_input():
    with pytest.raises(GraspInputError, match="finite value > 0"):
        nice_scale(0.0)
    with pytest.raises(GraspInputError, match="rounding"):
        nice_scale(1.0, rounding="sideways")


def test_arrow_pose_tip_at_point_tail_against_force():
    p = np.array([0.1, -0.2, 0.3])
    f = np.array([3.0, -4.0, 12.0])  # |f| = 13 N
    X_WA, length = arrow_pose(p, f, newtons_per_meter=52.0)
    assert length == pytest.approx(13.0 / 52.0)
    np.testing.assert_allclose(X_WA.translation(), p, atol=1e-15)  # the tip
    z_A = X_WA.rotation().matrix()[:, 2]
    np.testing.assert_allclose(z_A, -f / 13.0, atol=1e-12)  # +z from the tip toward the tail
    np.testing.assert_allclose(X_WA @ np.array([0, 0, length]), p - f / 52.0, atol=1e-12)  # the tail
    assert np.linalg.det(X_WA.rotation().matrix()) == pytest.approx(1.0)
    X0, zero = arrow_pose(p, np.zeros(3), 10.0)
    assert zero == 0.0
    np.testing.assert_allclose(X0.translation(), p)


@pytest.mark.parametrize("mu", [0.3, 2 / 3, 1.0, 1.7])
def test_friction_cone_apex_axis_and_half_angle(mu):
    R_OC = RotationMatrix(RollPitchYaw(0.3, -0.7, 1.1)).matrix()  # columns t1, t2, n (into the object)
    p_OC = np.array([0.02, -0.01, 0.04])
    X_OK = cone_pose(p_OC, R_OC)
    np.testing.assert_allclose(X_OK.translation(), p_OC)  # apex at the contact
    R_OK = X_OK.rotation().matrix()
    np.testing.assert_allclose(R_OK[:, 2], -R_OC[:, 2], atol=1e-12)  # opens outward, along -n
    assert np.linalg.det(R_OK) == pytest.approx(1.0)
    cone = friction_cone_shape(mu, 0.025)
    assert cone.height() == pytest.approx(0.025)
    assert math.atan2(cone.a(), cone.height()) == pytest.approx(math.atan(mu))
    assert cone.a() == pytest.approx(cone.b())
    # A push on the cone's boundary (|f_t| = mu f_n, hand on object), drawn as an arrow ending
    # at the contact, runs along the cone's surface: its tail is at the cone's rim height.
    f_C = np.array([mu, 0.0, 1.0])
    X_WA, length = arrow_pose(p_OC, R_OC @ f_C, newtons_per_meter=1.0)
    tail_K = X_OK.inverse() @ (X_WA @ np.array([0, 0, length]))
    assert math.hypot(tail_K[0], tail_K[1]) == pytest.approx(mu * tail_K[2])
    with pytest.raises(GraspInputError, match="mu"):
        friction_cone_shape(0.0, 0.1)


# ---- wait_for_user: never hangs without a terminal --------------------------------------------
class _FakeMeshcat:
    def web_url(self):
        return "http://localhost:7999"


def test_wait_for_user_returns_at_once_without_a_terminal():
    out = io.StringIO()
    assert wait_for_user(_FakeMeshcat(), stdin=io.StringIO(""), out=out) == "not_interactive"
    assert "http://localhost:7999" in out.getvalue()
    assert wait_for_user(_FakeMeshcat(), prompt=False, stdin=io.StringIO(""), out=out) == "not_interactive"


def test_wait_for_user_times_out():
    out = io.StringIO()
    assert wait_for_user(_FakeMeshcat(), timeout_s=0.05, stdin=io.StringIO(""), out=out) == "timeout"
    assert "0.05 s" in out.getvalue()
    for bad in (-1.0, float("nan"), "soon"):
        with pytest.raises(GraspInputError, match="timeout_s"):
            wait_for_user(_FakeMeshcat(), timeout_s=bad, stdin=io.StringIO(""), out=out)


# ---- the visualizer in a diagram ---------------------------------------------------------------
def _paper_hand_diagram(meshcat, **views_options):
    scene = make_grasp_scene("paper_hand")
    plant = scene.plant
    ctrl = scene.builder.AddSystem(WholeHandGraspController(plant, scene.object_body, scene_graph=scene.scene_graph))
    scene.builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
    scene.builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    visualizer, views = add_grasp_views(scene.builder, scene, ctrl, meshcat, **views_options)
    return scene, ctrl, visualizer, views


@pytest.fixture(scope="module")
def meshcat():
    return StartMeshcat()  # localhost only


def test_views_scene_tree_and_scale(meshcat):
    scene, ctrl, visualizer, views = _paper_hand_diagram(meshcat, show="optimizer")
    assert isinstance(visualizer, MeshcatVisualizer)
    # The largest optimizer force at the nominal grasp is 5.14 N on a 0.1 m sphere: 51.4 N/m,
    # rounded to 50 N/m (the largest arrow is then 1.03 object sizes).
    assert views.size == pytest.approx(0.1)
    assert views.newtons_per_meter == 50.0
    assert "50 N per m" in views.forces_path
    diagram = scene.build()
    context = diagram.CreateDefaultContext()
    diagram.ForcedPublish(context)
    for group in ("optimizer active (AO+AI)", "optimizer passive (PO+PI)", "simulated"):
        for name in ctrl.contact_names:
            assert meshcat.HasPath(f"{views.forces_path}/{group}/{name}/head")
    assert meshcat.HasPath("/grasp/object/friction cones design mu/palm mu 0.667")
    assert meshcat.HasPath("/grasp/object/friction cones true mu/palm mu 1")
    assert meshcat.HasPath(f"/grasp/legend/scale bar {views.scale_bar_newtons:g} N")
    text = "\n".join(views.legend_text())
    assert "50 N per m" in text and "design mu 0.667" in text and "true mu 1" in text
    assert '<div id="grasp-legend"' in views.static_html()


def test_views_reject_bad_arguments(meshcat):
    scene = make_grasp_scene("paper_hand")
    ctrl = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    with pytest.raises(GraspInputError, match="show"):
        GraspForceVisualizer(meshcat, scene.plant, ctrl, show="neither")
    with pytest.raises(GraspInputError, match="newtons_per_meter"):
        GraspForceVisualizer(meshcat, scene.plant, ctrl, newtons_per_meter=-1.0)
    with pytest.raises(GraspInputError, match="controller"):
        GraspForceVisualizer(meshcat, scene.plant, object(), show="both")
    with pytest.raises(GraspInputError, match="meshcat"):
        add_grasp_views(scene.builder, scene, ctrl, "http://localhost:7000")
    with pytest.raises(GraspInputError, match="controller"):
        add_grasp_views(scene.builder, scene, "grasp_controller", meshcat)
    assert not any(isinstance(s, MeshcatVisualizer) for s in scene.builder.GetSystems())  # nothing added


# ---- a recorded replay rendered in headless Chromium ------------------------------------------
def _screenshot(chromium, html_path, png_path, user_dir):
    """Renders a local page (no network) in headless Chromium; two retries with a fresh profile.

    A failure names what Chromium said (its exit code and the end of its stderr): a crash of the
    browser (e.g. its shared memory under a loaded machine) is not a failure of the replay."""
    said = []
    for attempt in range(3):
        # --enable-unsafe-swiftshader: software WebGL (no GPU here), which newer Chromium no longer
        # falls back to by itself; --disable-dev-shm-usage: /tmp instead of a small /dev/shm.
        cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
               "--disable-dev-shm-usage", "--disable-quic", "--no-first-run", "--disable-background-networking",
               "--disable-component-update", "--disable-sync", f"--user-data-dir={user_dir}{attempt}",
               "--window-size=800,600", "--virtual-time-budget=5000", f"--screenshot={png_path}",
               f"file://{html_path}"]
        try:
            run = subprocess.run(cmd, capture_output=True, timeout=90, check=False, text=True)
            said.append(f"attempt {attempt}: exit {run.returncode}: {run.stderr[-300:]!r}")
        except subprocess.TimeoutExpired:
            said.append(f"attempt {attempt}: timed out after 90 s")
            continue
        if png_path.exists():
            break
    assert png_path.exists(), f"chromium wrote no screenshot: {' '.join(cmd)}\n" + "\n".join(said)
    import matplotlib.image

    return matplotlib.image.imread(png_path)[:, :, :3]  # (600, 800, 3) floats in [0, 1]


def _fraction(mask):
    return float(np.count_nonzero(mask)) / mask.size


@pytest.mark.slow
def test_recorded_replay_shows_the_hand_in_chromium(tmp_path):
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("Debian's `chromium` is not on PATH (.ci/run installs it: apt-get install chromium)")
    meshcat = Meshcat()  # its own server: the hidden-scene render below changes its tree
    scene, ctrl, visualizer, views = _paper_hand_diagram(meshcat)
    simulator = Simulator(scene.build())
    scene.plant.SetPositions(scene.plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), scene.q0)
    visualizer.StartRecording()
    simulator.AdvanceTo(0.2)
    visualizer.StopRecording()
    visualizer.PublishRecording()
    # Hide the simulated arrows in the live scene only: if the recording did not animate them
    # (per-arrow "visible", pose and length are recorded), the replay would show none of them.
    for name in ctrl.contact_names:
        meshcat.SetProperty(f"{views.forces_path}/simulated/{name}", "visible", False)
    replay = tmp_path / "replay.html"
    replay.write_text(views.static_html(), encoding="utf-8")
    image = _screenshot(chromium, replay, tmp_path / "replay.png", tmp_path / "chromium_profile")
    # The same page with the hand, the object and the views hidden: the background (Meshcat's
    # gradient, the grid, the legend), to tell the hand from it.
    meshcat.SetProperty("/drake/visualizer", "visible", False)
    meshcat.SetProperty("/grasp", "visible", False)
    empty = tmp_path / "empty.html"
    empty.write_text(views.static_html(), encoding="utf-8")
    background = _screenshot(chromium, empty, tmp_path / "empty.png", tmp_path / "chromium_profile2")

    assert image.shape == (600, 800, 3)
    assert image.std() > 0.05, "the screenshot is blank"
    foreground = np.abs(image - background).max(axis=2) > 0.08
    fraction = _fraction(foreground)
    assert fraction > 0.05, f"the hand covers {fraction:.1%} of the image (a blob, or nothing)"
    assert fraction < 0.6, f"the hand covers {fraction:.1%} of the image (the camera is inside it?)"
    rows, cols = np.nonzero(foreground)
    centre = np.array([rows.mean() / 600, cols.mean() / 800])
    assert np.all(np.abs(centre - 0.5) < 0.15), f"the hand's centroid is at {centre} of the image (not framed)"
    height = (np.percentile(rows, 98) - np.percentile(rows, 2)) / 600
    assert height > 0.25, f"the hand spans {height:.0%} of the image height"

    # The arrows' colours, by hue (shading changes brightness, not hue): the hand's orange links
    # (30 deg), blue links (215 deg) and the red object (350 deg) lie outside these bands.
    hsv = rgb_to_hsv(image)
    hue, vivid = hsv[..., 0] * 360, foreground & (hsv[..., 1] > 0.5) & (hsv[..., 2] > 0.4)
    for key, min_share in (("active", 0.003), ("simulated", 0.0005)):  # Problem 6: no passive part
        # (simulated: shown only if the recording played, see above)
        h = rgb_to_hsv(np.array(COLORS[key][:3]))[0] * 360
        share = _fraction(vivid & (np.abs(hue - h) < 10))
        assert share > min_share, f"the {key} arrows' hue {h:.0f} deg covers only {share:.3%} of the image"
