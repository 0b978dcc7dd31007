"""ContactKinematics: the per-step G and H from body-fixed contacts, against rediscovery."""

import numpy as np
from pydrake.multibody.tree import BodyIndex

from drake_grasp.contacts import DeclaredContact, grasp_from_plant
from drake_grasp.kinematics import ContactKinematics
from tests.plant_cases import KIN_TOL, actuated_position_indices, moved_context


def _assert_same(G, H, grasp, atol):
    np.testing.assert_allclose(G, grasp.G, atol=atol)
    np.testing.assert_allclose(H, grasp.H, atol=atol)


def test_contact_kinematics_at_nominal(any_hand):
    scene, context, grasp = any_hand
    kin = ContactKinematics.from_grasp(scene.plant, scene.object_body, grasp)
    G, H = kin.update(scene.plant_context(context))
    _assert_same(G, H, grasp, 1e-12)
    assert kin.grasp(scene.plant_context(context)).contact_names == grasp.contact_names
    # One Jacobian per finger (the outermost contact link), shared by the links inboard of it.
    fingers = {name.split("_")[0] for name in kin.jacobian_bodies}
    assert len(kin.jacobian_bodies) == len(fingers) < len({c.body_name for c in grasp.contacts}) - 1


def test_contact_kinematics_after_object_translation(paper, three):
    # Flat link faces on the sphere: a translated sphere keeps its contact points object-fixed, so
    # the update equals rediscovery.
    scene, _, grasp = paper
    context = moved_context(scene, (1e-4, -5e-5, 2e-5))
    G, H = ContactKinematics.from_grasp(scene.plant, scene.object_body, grasp).update(
        scene.plant_context(context)
    )
    _assert_same(G, H, grasp_from_plant(scene.plant, context, scene.object_body), KIN_TOL)
    # Sphere pads on a cylinder shifted along its axis: the real contacts stay on the pads (they
    # slide by dp on the object) while the update keeps them object-fixed; normals agree exactly,
    # lever arms (torque rows of G, entries of H) differ by at most |dp|.
    scene, _, grasp = three
    dp = 3e-4
    context = moved_context(scene, (0.0, 0.0, dp))
    G, H = ContactKinematics.from_grasp(scene.plant, scene.object_body, grasp).update(
        scene.plant_context(context)
    )
    fresh = grasp_from_plant(scene.plant, context, scene.object_body)
    np.testing.assert_allclose(G[3:], fresh.G[3:], atol=1e-12)
    assert np.abs(G[:3] - fresh.G[:3]).max() <= dp * (1 + 1e-6)
    assert np.abs(H - fresh.H).max() <= dp * (1 + 1e-6)
    assert np.abs(H - fresh.H).max() > 0.1 * dp  # the difference is real: contacts slid


def test_contact_kinematics_after_finger_motion(any_hand):
    scene, _, grasp = any_hand
    plant = scene.plant
    iq = actuated_position_indices(plant)
    dq = {iq[k]: 2e-3 * (-1) ** k for k in range(len(iq))}
    context = moved_context(scene, (2e-5, 1e-5, -1e-5), dq)
    pc = scene.plant_context(context)
    kin = ContactKinematics.from_grasp(plant, scene.object_body, grasp)
    G, H = kin.update(pc)
    # Exactly the straightforward evaluation of the same object-fixed points and frames ...
    X_WO = plant.EvalBodyPoseInWorld(pc, scene.object_body)
    declared = []
    for c in grasp.contacts:
        X_WB = plant.EvalBodyPoseInWorld(pc, plant.get_body(BodyIndex(c.body_index)))
        p_WC = X_WO.multiply(c.p_OC)
        n_W = X_WO.rotation().matrix() @ c.R_OC[:, 2]
        declared.append(
            DeclaredContact(c.body_name, X_WB.inverse().multiply(p_WC), X_WB.rotation().inverse() @ n_W)
        )
    _assert_same(G, H, grasp_from_plant(plant, pc, scene.object_body, contacts=declared), 1e-12)
    # ... and within first order of rediscovery (links rotated by up to 4 mrad roll the contacts).
    fresh = grasp_from_plant(plant, context, scene.object_body)
    assert fresh.contact_names == grasp.contact_names
    scale = max(np.abs(grasp.G).max(), np.abs(grasp.H).max())
    assert np.abs(G - fresh.G).max() < 1e-2 * scale
    assert np.abs(H - fresh.H).max() < 1e-2 * scale
