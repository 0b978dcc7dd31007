"""analyze_hand: a third-party hand closed on its object, coupled vs uncoupled verdicts (the hands extra)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.hand_cases import R_J0, require_hands_extra

require_hands_extra()

from drake_grasp.closing import close_hand  # noqa: E402
from drake_grasp.errors import ModelError  # noqa: E402
from drake_grasp.hand_analysis import analyze_hand, coupled_actuators, hand_grasp  # noqa: E402
from drake_grasp.hands import make_hand_scene  # noqa: E402


@pytest.fixture(scope="module")
def sphere(tmp_path_factory):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=tmp_path_factory.mktemp("cache"))
    closed = close_hand(scene)
    return scene, closed, analyze_hand(scene, closed)


def test_contacts_and_verdicts(sphere):
    scene, closed, h = sphere
    n = len(h.contacts.touching)
    assert [c.name for c in h.contacts.touching] == [c.name for c in closed.contacts]  # same pairs, own diagram
    for label in ("coupled", "uncoupled"):
        v = h.verdicts[label]
        assert v["G_shape"] == [6, 3 * n] and v["G_rank"] == 6 and sum(v["dims"].values()) == 3 * n
    assert h.verdicts["coupled"]["active_closure_margin"] > 0 and h.verdicts["coupled"]["active_closure"]
    for v in h.verdicts.values():  # the heaviest held is below the bisection's 50 kg cap, and says whether it hit it
        assert v["heaviest_held_capped"] == (v["heaviest_held_kg"] >= 50.0)
    # the coupled H differs from the uncoupled one exactly on the rows of the coupled actuators' fingers
    names = [scene.plant.get_joint_actuator(i).name() for i in scene.plant.GetJointActuatorIndices()]
    changed = {names[k] for k in np.flatnonzero(np.any(h.coupled.grasp.H != h.coupled.uncoupled.H, axis=1))}
    assert changed <= {c["actuator"] for c in h.coupled_actuators}
    for name in h.idle_actuators:
        assert not np.any(h.coupled.grasp.H[names.index(name)])


def test_coupled_actuators_name_the_tendons(sphere):
    scene, _, h = sphere
    pairs = {c["actuator"]: c for c in coupled_actuators(scene.plant, scene.couplings)}
    assert pairs == {c["actuator"]: c for c in h.coupled_actuators}
    assert pairs["robot0:A_MFJ1"] == {"actuator": "robot0:A_MFJ1", "joint": "robot0:MFJ1",
                                      "coupled_joint": "robot0:MFJ0", "ratio": pytest.approx(R_J0, rel=1e-6)}
    assert coupled_actuators(scene.plant, ()) == ()


def test_to_dict_is_json(sphere):
    _, closed, h = sphere
    d = json.loads(json.dumps(h.to_dict()))
    assert d["closing"]["iterations"] == closed.iterations and d["object"] == "sphere"
    assert d["verdicts"]["coupled"]["dims"] == d["analysis"]["subspaces"]["dims"]
    assert "matrices" not in d["analysis"] and "matrices" in h.to_dict(matrices=True)["analysis"]


def test_mu_is_the_analysis_friction(sphere):
    scene, closed, h = sphere
    low = analyze_hand(scene, closed, mu=0.6)
    assert set(low.analysis["mu"]) == {0.6}
    assert low.verdicts["coupled"]["active_closure_margin"] < h.verdicts["coupled"]["active_closure_margin"]


def test_bad_input(sphere, paper_scene):
    scene, _, _ = sphere
    with pytest.raises(ModelError, match="scene must be a HandScene"):
        analyze_hand(paper_scene)
    with pytest.raises(ModelError, match="closed must be the ClosedGrasp applied to this scene"):
        analyze_hand(scene, close_hand(scene, object="box"))  # closed on a box, not applied to the sphere scene
    with pytest.raises(ModelError, match="mu must be a positive number"):
        analyze_hand(scene, mu=-1.0)


def test_hand_grasp_is_the_analysed_grasp(sphere, paper_scene):
    """hand_grasp gives the grasp analyze_hand analyses (coupled H, zero-torque rows) and the weight it holds."""
    scene, _, h = sphere
    grasp, w = hand_grasp(scene)
    assert grasp == h.analysis.grasp
    np.testing.assert_allclose(w, scene.object_weight(scene.create_context()))
    assert w[5] == pytest.approx(-9.81 * scene.mass, rel=1e-3)
    low, _ = hand_grasp(scene, mu=0.6)
    assert set(np.asarray(low.mu).tolist()) == {0.6}
    with pytest.raises(ModelError, match="scene must be a HandScene"):
        hand_grasp(paper_scene)
    with pytest.raises(ModelError, match="mu must be a positive number"):
        hand_grasp(scene, mu=0.0)
