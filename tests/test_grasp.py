"""GraspModel validation, the contact-frame helpers and the paper example's matrices."""

import numpy as np
import pytest

from drake_grasp import (
    GraspInputError,
    GraspModel,
    contact_frame_from_normal,
    contact_grasp_block,
    friction_cone_ratio,
    paper_example,
    paper_geometry,
)
from drake_grasp.grasp import cone_residual, skew, weight_wrench

G_OK = np.hstack([np.eye(6)[:, :3]] * 2)  # 6×6, two contacts
H_OK = np.eye(2, 6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(G=np.zeros((5, 6))), r"G must have shape \(6, 3n\).*\(5, 6\)"),
        (dict(G=np.zeros((6, 7))), r"G must have shape \(6, 3n\).*\(6, 7\)"),
        (dict(G=np.zeros(6)), r"G must be a 2-D"),
        (dict(H=np.zeros((2, 9))), r"H must have as many columns as G \(3n = 6\).*\(2, 9\)"),
        (dict(G=np.full((6, 6), np.nan)), r"G has non-finite entries"),
        (dict(H=np.full((2, 6), np.inf)), r"H has non-finite entries"),
        (dict(mu=0.0), r"mu must be finite and > 0"),
        (dict(mu=-0.5), r"mu must be finite and > 0"),
        (dict(mu=np.nan), r"mu must be finite and > 0"),
        (dict(mu=[0.5, 0.5, 0.5]), r"mu must be a scalar or have shape \(2,\)"),
        (dict(tau_min=[1.0, 0.0], tau_max=[0.5, 1.0]), r"tau_min must be < tau_max.*index \[0\]"),
        (dict(tau_min=[0.0, 0.0, 0.0]), r"tau_min must have shape \(2,\)"),
        (dict(tau_max=[np.nan, 1.0]), r"tau_max has NaN"),
        (dict(contact_names=["a"]), r"contact_names must be 2 distinct names .one per contact.; got \('a',\)"),
        (dict(contact_names=["a", "a"]), r"contact_names must be 2 distinct names"),  # (they key lost_contacts)
        (dict(contact_names="ab"), r"contact_names must be a sequence of 2 names, not one string"),
        (dict(mu="0.5"), r"mu must hold real numbers"),  # numpy would take it as 0.5
        (dict(mu=True), r"mu must hold real numbers"),
        (dict(G=G_OK.astype(complex)), r"G must hold real numbers"),  # numpy would drop the imaginary part
        (dict(tau_max=["1", "1"]), r"tau_max must hold real numbers"),
    ],
)
def test_grasp_model_rejects_bad_input(kwargs, match):
    args = dict(G=G_OK, H=H_OK, mu=0.5)
    args.update(kwargs)
    with pytest.raises(GraspInputError, match=match):
        GraspModel(**args)


def test_grasp_model_is_a_value_error_and_defaults():
    assert issubclass(GraspInputError, ValueError)
    g = GraspModel(G_OK, H_OK, 0.5)
    assert g.num_contacts == 2 and g.num_forces == 6 and g.num_actuators == 2
    assert g.contact_names == ("c0", "c1")
    assert not g.has_torque_limits
    np.testing.assert_array_equal(g.mu, [0.5, 0.5])
    with pytest.raises(ValueError):
        g.G[0, 0] = 1.0  # read-only
    # The model copies: the caller's arrays stay writable, and writing to them (or to the buffer a view
    # comes from) does not change it (it froze and shared them before: a user's find).
    G, H, tau = G_OK.astype(float), H_OK.astype(float), np.ones(2)
    buf = np.zeros((6, 12))
    buf[:, :6] = G
    g2 = GraspModel(buf[:, :6], H, 0.5, -tau, tau)
    G[0, 0] = H[0, 0] = tau[0] = 7.0
    buf[:] = 0.0
    np.testing.assert_array_equal(g2.G, G_OK)
    np.testing.assert_array_equal(g2.tau_max, [1.0, 1.0])
    np.testing.assert_array_equal(g2.H, H_OK)
    # Equality compares the arrays (a save/load round trip is ==); unhashable, as its arrays are.
    assert g == GraspModel(G_OK.copy(), H_OK.copy(), 0.5) and g != g.with_mu(0.6) and g != "grasp"
    with pytest.raises(TypeError):
        hash(g)


@pytest.mark.parametrize("w, match", [(np.zeros(5), r"shape \(6,\)"), ([0, 0, 0, 0, 0, np.inf], "non-finite")])
def test_check_wrench_errors(w, match):
    g = GraspModel(G_OK, H_OK, 0.5)
    with pytest.raises(GraspInputError, match=match):
        g.check_wrench(w)


def test_contact_frame_is_right_handed_with_normal_third():
    rng = np.random.default_rng(1)
    for _ in range(20):
        n = rng.normal(size=3)
        R = contact_frame_from_normal(n)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
        np.testing.assert_allclose(R[:, 2], n / np.linalg.norm(n), atol=1e-14)
    with pytest.raises(GraspInputError, match="n_W must be a finite nonzero"):
        contact_frame_from_normal([0, 0, 0])


def test_grasp_block_is_rigid_body_wrench():
    rng = np.random.default_rng(2)
    p, R = rng.normal(size=3), contact_frame_from_normal(rng.normal(size=3))
    f_C = rng.normal(size=3)
    w = contact_grasp_block(p, R) @ f_C
    f_W = R @ f_C
    np.testing.assert_allclose(w, np.concatenate([np.cross(p, f_W), f_W]), atol=1e-14)


@pytest.mark.parametrize("call, match", [
    (lambda: cone_residual([1.0, 2.0], 1.0), r"x must be a \(3n,\) stack"),
    (lambda: cone_residual(np.zeros(6), [1.0, 2.0, 3.0]), r"mu must be a scalar or \(2,\)"),
    (lambda: friction_cone_ratio([1.0, 2.0]), r"x must be a \(3n,\) stack"),
    (lambda: contact_grasp_block([1.0, 2.0], np.eye(3)), r"p_BoC_W must be a \(3,\) point"),
    (lambda: weight_wrench(np.eye(3), [0.0, 0.0], [0.0, 0.0, -1.0]), r"p_BoBcm_B must be a \(3,\) point"),
    (lambda: skew("abc"), r"v must hold real numbers"),
    (lambda: GraspModel([[1.0, 2.0], [3.0]], np.zeros((1, 3)), 1.0), r"G must be a rectangular array"),
])
def test_helpers_name_their_bad_argument(call, match):
    with pytest.raises(GraspInputError, match=match):
        call()


def test_friction_cone_ratio():
    x = np.array([0.3, 0.4, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0])
    np.testing.assert_allclose(friction_cone_ratio(x), [0.5, 0.0, np.inf])
    # A solver's noise at an unloaded contact (1e-12 N tangential, -4e-11 N normal) is no force under a floor,
    # while a real pull (1 N) stays outside every cone.
    np.testing.assert_allclose(cone_residual(x, [0.5]), cone_residual(x, 0.5))  # a (1,) mu broadcasts
    noisy = np.array([0.3, 0.4, 1.0, 1e-12, 0.0, -4e-11, 1.0, 0.0, -1.0])
    assert friction_cone_ratio(noisy)[1] == np.inf
    np.testing.assert_allclose(friction_cone_ratio(noisy, floor=1e-7), [0.5, 0.0, np.inf])


def test_paper_example_shapes_ranks_and_gravity():
    grasp, w = paper_example()
    assert grasp.G.shape == (6, 27) and grasp.H.shape == (8, 27)
    assert np.linalg.matrix_rank(grasp.G) == 6 and np.linalg.matrix_rank(grasp.H) == 8
    np.testing.assert_allclose(w, [0, 0, 0, 0, 0, -0.5 * 9.81])
    assert grasp.contact_names[0] == "palm"
    np.testing.assert_array_equal(grasp.H[:, :3], 0.0)  # palm forces cause no torque
    for finger in range(4):  # link-1 contact of finger i has no entry for joint 2
        c1 = 1 + 2 * finger
        np.testing.assert_array_equal(grasp.H[2 * finger + 1, 3 * c1 : 3 * c1 + 3], 0.0)


def test_paper_example_matches_the_papers_printed_G_after_conversion():
    """The paper prints G_i in [force; torque] order, outward normal and t2 = -e_v."""
    grasp, _ = paper_example()
    geo = paper_geometry()
    R = 0.05
    for i, (u, v) in enumerate(geo.contact_uv):
        su, cu, sv, cv = np.sin(u), np.cos(u), np.sin(v), np.cos(v)
        paper = np.array(
            [
                [-su * cv, sv, cu * cv],
                [-su * sv, -cv, cu * sv],
                [cu, 0, su],
                [R * sv, R * su * cv, 0],
                [-R * cv, R * su * sv, 0],
                [0, -R * cu, 0],
            ]
        )
        ours = grasp.G[:, 3 * i : 3 * i + 3]
        converted = np.vstack([paper[3:], paper[:3]]) @ np.diag([1.0, -1.0, -1.0])
        np.testing.assert_allclose(ours, converted, atol=1e-15)


def test_paper_example_H_is_the_finger_jacobian_transpose():
    """H against a finite difference of contact-point positions over joint angles (rotation about the axes)."""
    grasp, _ = paper_example()
    geo = paper_geometry()
    eps = 1e-7

    def rotate(p, axis, origin, angle):
        k = axis / np.linalg.norm(axis)
        r = p - origin
        return origin + r * np.cos(angle) + np.cross(k, r) * np.sin(angle) + k * (k @ r) * (1 - np.cos(angle))

    for f in range(4):
        for j in range(2):
            for link in range(2):
                c = 1 + 2 * f + link
                p = geo.p_WC[c]
                moved = rotate(p, geo.axis_W[f], geo.p_WJ[f, j], eps) if link >= j else p
                dp_C = geo.R_WC[c].T @ (moved - p) / eps
                np.testing.assert_allclose(grasp.H[2 * f + j, 3 * c : 3 * c + 3], dp_C, atol=1e-8)


def test_copies_with_other_limits_and_mu_and_force_check():
    grasp, _ = paper_example()
    g2 = grasp.with_limits(tau_min=-np.ones(8), tau_max=np.ones(8))
    np.testing.assert_array_equal(g2.tau_max, np.ones(8))
    np.testing.assert_array_equal(g2.G, grasp.G)
    assert grasp.with_mu(0.3).mu[0] == 0.3 and grasp.mu[0] == 1.0
    with pytest.raises(GraspInputError, match="tau_min must be < tau_max"):
        grasp.with_limits(tau_min=np.ones(8), tau_max=np.zeros(8))
    with pytest.raises(GraspInputError, match=r"x must have shape \(27,\)"):
        grasp.check_force(np.zeros(3))
    with pytest.raises(GraspInputError, match="x has non-finite entries"):
        grasp.check_force(np.full(27, np.nan))


def test_weight_wrench_map_equals_cross_product():
    from drake_grasp.grasp import weight_wrench, weight_wrench_map

    rng = np.random.default_rng(0)
    for _ in range(5):
        R, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        p, f = rng.normal(size=3), rng.normal(size=3)
        A, c = weight_wrench_map(p, f)
        np.testing.assert_allclose(A @ R.ravel() + c, weight_wrench(R, p, f), atol=1e-14)
        np.testing.assert_allclose(weight_wrench(R, p, f)[:3], np.cross(R @ p, f), atol=1e-14)


def test_a_huge_tangent_hint_gives_the_same_frame():
    """A hint of (1e300, 1e300, 0) overflowed in the norm and gave a frame with zero columns (a fuzzer's run)."""
    from drake_grasp.grasp import contact_frame_from_normal

    R = contact_frame_from_normal([0, 0, 1], [1e300, 1e300, 0])
    np.testing.assert_allclose(R, contact_frame_from_normal([0, 0, 1], [1, 1, 0]), atol=1e-15)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-15)
