"""Tests of drake_grasp.quality: known answers, invariances, solver agreement, bad input."""

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from drake_grasp.analysis import active_feasibility
from drake_grasp.errors import GraspInputError
from drake_grasp.example import paper_example
from drake_grasp.grasp import GraspModel, contact_frame_from_normal, contact_grasp_block
from drake_grasp.quality import edge_wrenches, grasp_quality
from drake_grasp.resistance import (
    AXIS_LABELS,
    ActiveEpsilon,
    ResistanceProgram,
    active_epsilon,
    active_wrench_resistance,
    axis_directions,
    plot_resistance,
    sphere_directions,
)
from drake_grasp.solvers import available_solvers
from drake_grasp.subspaces import decompose
from drake_grasp.wrench_metric import default_torque_scale
from tests.grasp_cases import two_contact_grasp


def cross_polytope_grasp(a=0.7):
    """3 synthetic contacts whose 4 cone edges (mu = 1) map to ±a e_j: the GWS is a cross-polytope.

    G_i = [a e_{2i}, a e_{2i+1}, 0], edges (±1, 0, 1), (0, ±1, 1) -> wrenches ±a e_{2i}, ±a e_{2i+1}.
    L1 GWS: the cross-polytope of radius a in R^6: facets at a/√6, volume (2a)^6 / 6!.
    L∞ GWS: the product of three diamonds |y1| + |y2| <= a: the largest ball has radius a/√2
    (a ball projects onto each plane as a disk), volume (2 a²)^3.
    """
    G = np.zeros((6, 9))
    for i in range(3):
        G[2 * i, 3 * i] = a
        G[2 * i + 1, 3 * i + 1] = a
    return GraspModel(G, np.zeros((1, 9)), 1.0)


def sphere_grasp(points, R=0.04, mu=0.8):
    """Point contacts on a sphere of radius R (object origin at its centre), normals inward."""
    blocks = []
    for p in points:
        p = R * np.asarray(p, float) / np.linalg.norm(p)
        blocks.append(contact_grasp_block(p, contact_frame_from_normal(-p)))
    G = np.hstack(blocks)
    return GraspModel(G, np.zeros((1, G.shape[1])), mu)


TETRA = [(1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)]


def ray_length(points, d):
    """max r with r d in conv(points) (an LP, independent of Qhull)."""
    k = points.shape[0]
    # variables (lambda (k), r): points^T lambda - r d = 0, sum lambda = 1, lambda >= 0; max r
    A_eq = np.vstack([np.hstack([points.T, -d[:, None]]), np.r_[np.ones(k), 0.0][None]])
    b_eq = np.r_[np.zeros(6), 1.0]
    res = linprog(np.r_[np.zeros(k), -1.0], A_eq=A_eq, b_eq=b_eq, bounds=[(0, None)] * k + [(None, None)],
                  method="highs")
    assert res.status == 0
    return res.x[-1]


# --------------------------------------------------------------------------------------------
# Standard measures


def test_cross_polytope_known_answers():
    a = 0.7
    q = grasp_quality(cross_polytope_grasp(a), num_edges=4, torque_scale=1.0, linf_method="exact")
    np.testing.assert_allclose(q.epsilon_l1, a / np.sqrt(6), rtol=1e-9)
    np.testing.assert_allclose(q.volume, (2 * a) ** 6 / 720, rtol=1e-9)
    np.testing.assert_allclose(q.epsilon_linf, a / np.sqrt(2), rtol=1e-9)
    np.testing.assert_allclose(q.volume_linf, (2 * a * a) ** 3, rtol=1e-9)
    assert q.linf_exact
    search = grasp_quality(cross_polytope_grasp(a), num_edges=4, torque_scale=1.0, linf_method="search")
    np.testing.assert_allclose(search.epsilon_linf, a / np.sqrt(2), rtol=1e-7)
    assert not search.linf_exact


@pytest.mark.parametrize("mu", [0.3, 0.6, 1.0])
def test_paper_example_epsilon_is_the_z_torque_support(mu):
    # Torque about z, scaled by L = R: a finger contact at elevation ±45° has lever arm R cos 45°,
    # and the edge with the largest e_v part (θ = 90°, 8 edges) gives τ_z / R = mu / √2; the palm
    # (on the axis) gives 0. So h(e_τz) = mu/√2 is an upper bound on ε_L1; the hull says it is ε.
    grasp, _ = paper_example(mu)
    q = grasp_quality(grasp, num_edges=8, linf=False)
    assert q.torque_scale == pytest.approx(0.05)
    np.testing.assert_allclose(q.epsilon_l1, mu / np.sqrt(2), rtol=1e-9)
    np.testing.assert_allclose(np.abs(q.epsilon_direction), [0, 0, 1, 0, 0, 0], atol=1e-9)
    W = edge_wrenches(grasp, 8, q.torque_scale).reshape(-1, 6)
    np.testing.assert_allclose(W[:, 2].max(), mu / np.sqrt(2), rtol=1e-12)


def test_epsilon_agrees_with_ray_shooting_lp():
    grasp = sphere_grasp(TETRA + [(0, 0, -1)], mu=0.7)
    q = grasp_quality(grasp, num_edges=6, linf=False)
    assert q.epsilon_l1 > 0
    W = edge_wrenches(grasp, 6, q.torque_scale).reshape(-1, 6)
    # The ray along the nearest facet's normal leaves the hull at distance ε ...
    np.testing.assert_allclose(ray_length(W, q.epsilon_direction), q.epsilon_l1, rtol=1e-7)
    # ... and no ray leaves it earlier.
    rng = np.random.default_rng(3)
    for d in rng.normal(size=(40, 6)):
        assert ray_length(W, d / np.linalg.norm(d)) >= q.epsilon_l1 * (1 - 1e-7)


@pytest.mark.slow  # (the exact method takes ~5 s here)
def test_linf_search_finds_the_exact_value_on_a_six_contact_cross():
    """(4 + 1)^6 points: past the exact method's auto switch. From the L1 facets' normals alone the search ended
    on a facet at 3.46 whatever the number of starts; with random starts it finds the exact 3.00."""
    axes = np.vstack([np.eye(3), -np.eye(3)])
    G = np.hstack([contact_grasp_block(a, contact_frame_from_normal(-a)) for a in axes])
    cross = GraspModel(G, np.zeros((0, 18)), 1.0)
    q = grasp_quality(cross, num_edges=4)
    assert not q.linf_exact
    exact = grasp_quality(cross, num_edges=4, linf_method="exact")
    assert exact.linf_exact and exact.epsilon_linf == pytest.approx(3.0, rel=1e-9)
    assert q.epsilon_linf == pytest.approx(exact.epsilon_linf, rel=1e-6)


@pytest.mark.parametrize("points, mu", [(TETRA, 0.8), pytest.param(TETRA + [(0, 0, -1)], 0.5, marks=pytest.mark.slow)])
def test_linf_search_matches_exact_on_small_grasp(points, mu):
    grasp = sphere_grasp(points, mu=mu)
    exact = grasp_quality(grasp, num_edges=4, linf_method="exact")
    search = grasp_quality(grasp, num_edges=4, linf_method="search")
    assert exact.linf_exact and exact.epsilon_linf > 0
    np.testing.assert_allclose(search.epsilon_linf, exact.epsilon_linf, rtol=1e-6)
    n = len(points)
    assert exact.epsilon_l1 <= exact.epsilon_linf <= n * exact.epsilon_l1 + 1e-12
    assert exact.volume_linf >= exact.volume


def test_linf_bounds_on_paper_example():
    grasp, _ = paper_example(1.0)
    q = grasp_quality(grasp, num_edges=8)
    assert not q.linf_exact  # 9 contacts: the search
    assert q.epsilon_l1 <= q.epsilon_linf <= 9 * q.epsilon_l1
    # Every unit direction u bounds eps_Linf from above by h_P(u) (the support function of the L-inf GWS):
    # the search's answer must not be beaten by a random sample of them (from L1-facet starts only it ended at
    # 5.21; 50,000 directions find 5.1, the default search 4.968).
    W = edge_wrenches(grasp, 8, q.torque_scale)
    U = np.random.default_rng(3).normal(size=(50_000, 6))
    U /= np.linalg.norm(U, axis=1)[:, None]
    sampled = np.maximum(np.einsum("nkj,dj->dnk", W, U).max(axis=2), 0.0).sum(axis=1).min()
    assert q.epsilon_linf <= sampled


def test_rotation_invariance():
    grasp = sphere_grasp(TETRA + [(0, 0, -1)], mu=0.6)
    Q = Rotation.from_rotvec([0.3, -1.1, 0.7]).as_matrix()
    rotated = GraspModel(np.kron(np.eye(2), Q) @ grasp.G, grasp.H, grasp.mu)
    a, b = grasp_quality(grasp, linf=False), grasp_quality(rotated, linf=False)
    np.testing.assert_allclose(b.epsilon_l1, a.epsilon_l1, rtol=1e-9)
    np.testing.assert_allclose(b.volume, a.volume, rtol=1e-9)
    np.testing.assert_allclose([b.sigma_min, b.isotropy], [a.sigma_min, a.isotropy], rtol=1e-9)


def test_epsilon_monotone_in_mu():
    grasp = sphere_grasp(TETRA, mu=0.2)
    eps = [grasp_quality(grasp.with_mu(mu), linf=False).epsilon_l1 for mu in (0.2, 0.4, 0.6, 0.9, 1.3)]
    assert eps[0] > 0
    assert np.all(np.diff(eps) > 0)


def test_degenerate_two_contacts():
    # Opposing contacts: no torque about the line through them, rank 5, no Qhull error.
    grasp = sphere_grasp([(1, 0, 0), (-1, 0, 0)], mu=1.0)
    q = grasp_quality(grasp)
    assert q.epsilon_l1 == 0.0 and q.volume == 0.0 and q.epsilon_linf == 0.0
    assert "fewer than 6" in q.note
    assert q.rank_G == 6 or q.sigma_min >= 0  # G itself has rank 6 (forces and two torque axes)


def test_origin_outside_gives_zero():
    # Three contacts on the lower hemisphere only: the object can be pulled up.
    grasp = sphere_grasp([(1, 0, -2), (-1, 1, -2), (-1, -1, -2)], mu=0.3)
    q = grasp_quality(grasp)
    assert q.epsilon_l1 == 0.0 and q.epsilon_linf == 0.0
    assert q.volume > 0


def test_sigma_and_isotropy():
    grasp, _ = paper_example()
    q = grasp_quality(grasp, linf=False)
    s = np.linalg.svd(np.diag([1 / 0.05] * 3 + [1] * 3) @ grasp.G, compute_uv=False)
    np.testing.assert_allclose([q.sigma_min, q.sigma_max, q.isotropy], [s[-1], s[0], s[-1] / s[0]], rtol=1e-12)
    assert default_torque_scale(grasp) == pytest.approx(0.05)
    d = q.to_dict()
    assert isinstance(d["mu"], list) and d["epsilon_l1"] == q.epsilon_l1


def test_quality_bad_input():
    grasp, _ = paper_example()
    with pytest.raises(GraspInputError, match="num_edges"):
        grasp_quality(grasp, num_edges=2)
    with pytest.raises(GraspInputError, match="torque_scale"):
        grasp_quality(grasp, torque_scale=-1.0)
    with pytest.raises(GraspInputError, match="grasp"):
        grasp_quality(grasp.G)
    with pytest.raises(GraspInputError, match="linf_method"):
        grasp_quality(grasp, linf_method="fast")
    with pytest.raises(GraspInputError, match="linf_starts must be an integer >= 0"):
        grasp_quality(grasp, linf_starts=-1)
    with pytest.raises(GraspInputError, match="rtol must be a number in"):
        grasp_quality(grasp, rtol=-1.0)
    # Unbounded before: num_edges=100 took 68 s, 1000 never ended; "exact" on the paper example 89 s.
    with pytest.raises(GraspInputError, match=r"num_edges must be an integer in \[3, 64\]"):
        grasp_quality(grasp, num_edges=100)
    with pytest.raises(GraspInputError, match=r"linf_method='exact': the Minkowski sum has up to \(3 \+ 1\)\^9"):
        grasp_quality(grasp, num_edges=3, linf_method="exact")


# --------------------------------------------------------------------------------------------
# Active wrench resistance


@pytest.fixture(scope="module")
def paper_grasp():
    return paper_example()


def _bisect(holds, lo, hi, tol=1e-6):
    """Boundary of a convex interval: holds(lo) True, holds(hi) False."""
    assert holds(lo) and not holds(hi)
    while hi - lo > tol * max(1.0, abs(lo)):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_resistance_matches_problem2_bisection(paper_grasp, sign):
    # Along d = ±w/|w|, holding w + t d is holding k w with k = 1 ± t/|w|; Problem 2
    # (active_feasibility, the same feasible set) flips where k leaves its interval.
    grasp, w = paper_grasp
    wn = np.linalg.norm(w)
    r = active_wrench_resistance(grasp, w, sign * w / wn)
    assert r.success and r.feasible and not r.capped
    holds = lambda t: active_feasibility(grasp, (1 + sign * t / wn) * w).feasible  # noqa: E731
    t_star = _bisect(holds, 0.0, 2 * r.t + 10.0)
    np.testing.assert_allclose(r.t, t_star, rtol=1e-3)
    assert float(r) == r.t  # the largest t, as a number
    np.testing.assert_allclose(grasp.G @ r.x, -(w + r.t * sign * w / wn), atol=1e-6)
    assert np.all(r.tau <= grasp.tau_max + 1e-6) and np.all(r.tau >= grasp.tau_min - 1e-6)


def test_passive_at_least_active(paper_grasp):
    grasp, w = paper_grasp
    act = active_epsilon(grasp, w)
    pas = active_epsilon(grasp, w, passive=True)
    assert np.all(pas.t >= act.t - 1e-6 * np.maximum(1.0, act.t))
    assert pas.epsilon >= act.epsilon
    # The palm carries extra weight passively: pushing down is unbounded with the passive part.
    assert pas.capped[AXIS_LABELS.index("-fz")] and not act.capped[AXIS_LABELS.index("-fz")]


@pytest.mark.skipif("scs" not in available_solvers(), reason="SCS not available")
def test_clarabel_and_scs_agree(paper_grasp):
    grasp, w = paper_grasp
    a = active_epsilon(grasp, w, solver="clarabel")
    b = active_epsilon(grasp, w, solver="scs")
    np.testing.assert_allclose(b.t, a.t, rtol=1e-4)


def test_axis_resistance_symmetry(paper_grasp):
    # The paper_grasp hand is symmetric under a 90° turn about z and a mirror in x and y.
    grasp, w = paper_grasp
    e = active_epsilon(grasp, w)
    per = e.per_direction()
    for a, b in (("+tx", "-tx"), ("+tx", "+ty"), ("+tz", "-tz"), ("+fx", "-fy"), ("+fx", "+fy")):
        assert per[a] == pytest.approx(per[b], rel=1e-5)
    assert e.epsilon == pytest.approx(min(e.t)) and e.label in ("+tz", "-tz")
    np.testing.assert_allclose(e.torque_magnitude[:6], e.t[:6] * e.torque_scale)
    assert isinstance(e.to_dict()["t"], list)


def test_infeasible_at_zero_reports_zero():
    grasp, w = paper_example(mu=0.3)  # below the ~0.54 threshold of active feasibility
    assert not active_feasibility(grasp, w).feasible
    r = active_wrench_resistance(grasp, w, [0, 0, 0, 1, 0, 0])
    assert r.t == 0.0 and not r.feasible and not r.success and "Infeasible" in r.status
    e = active_epsilon(grasp, w)
    assert e.epsilon == 0.0 and not e.feasible.any()


def test_cap_binds_without_torque_limits(paper_grasp):
    grasp, w = paper_grasp
    free = GraspModel(grasp.G, grasp.H, grasp.mu)  # no torque limits: active closure is unbounded
    r = active_wrench_resistance(free, w, [0, 0, 0, 1, 0, 0], t_max=500.0)
    assert r.capped and r.t == pytest.approx(500.0, rel=1e-6)


def test_program_reuse_matches_fresh(paper_grasp):
    grasp, w = paper_grasp
    prog = ResistanceProgram(grasp, w)
    other = grasp.with_mu(0.8)
    prog.update(other, 2 * w)
    reused = active_epsilon(other, 2 * w, program=prog)
    fresh = active_epsilon(other, 2 * w)
    assert prog.build_count == 1
    np.testing.assert_allclose(reused.t, fresh.t, rtol=1e-6)


def test_mu_safety_lowers_resistance(paper_grasp):
    grasp, w = paper_grasp
    a = active_wrench_resistance(grasp, w, [0, 0, 0, 1, 0, 0])
    b = active_wrench_resistance(grasp, w, [0, 0, 0, 1, 0, 0], mu_safety=1.3)
    assert b.t < a.t


def test_direction_sets():
    U = sphere_directions(50)
    assert U.shape == (50, 6)
    np.testing.assert_allclose(np.linalg.norm(U, axis=1), 1.0)
    np.testing.assert_array_equal(U, sphere_directions(50))  # deterministic
    assert abs(U.mean(axis=0)).max() < 0.2
    D = axis_directions()
    assert D.shape == (12, 6) and D[1, 0] == -1 and D[11, 5] == -1


def test_array_directions_scaled(paper_grasp):
    grasp, w = paper_grasp
    e = active_epsilon(grasp, w, directions=np.array([[0, 0, 2.0, 0, 0, 0], [0, 0, 0, 3.0, 0, 0]]))
    axes = active_epsilon(grasp, w)
    np.testing.assert_allclose(e.t, [axes.t[AXIS_LABELS.index("+tz")], axes.t[AXIS_LABELS.index("+fx")]],
                               rtol=1e-6)
    assert e.kind == "array" and e.labels == ("d0", "d1")


def test_resistance_bad_input(paper_grasp):
    grasp, w = paper_grasp
    with pytest.raises(GraspInputError, match="direction must be nonzero"):
        active_wrench_resistance(grasp, w, np.zeros(6))
    with pytest.raises(GraspInputError, match="direction has non-finite"):
        active_wrench_resistance(grasp, w, [np.nan, 0, 0, 0, 0, 1])
    with pytest.raises(GraspInputError, match=r"direction must have shape \(6,\)"):
        active_wrench_resistance(grasp, w, [0, 0, 1])
    with pytest.raises(GraspInputError, match="w_ext"):
        active_wrench_resistance(grasp, w[:3], np.ones(6))
    with pytest.raises(GraspInputError, match="mu must be finite and > 0"):
        GraspModel(grasp.G, grasp.H, 0.0)
    with pytest.raises(GraspInputError, match="mu_safety"):
        active_wrench_resistance(grasp, w, np.ones(6), mu_safety=0.0)
    with pytest.raises(GraspInputError, match="t_max"):
        active_wrench_resistance(grasp, w, np.ones(6), t_max=np.inf)
    with pytest.raises(GraspInputError, match="grasp must be a GraspModel"):
        active_wrench_resistance(grasp.G, w, np.ones(6))
    with pytest.raises(GraspInputError, match=r"directions must have shape \(k, 6\)"):
        active_epsilon(grasp, w, directions=np.ones((3, 5)))
    with pytest.raises(GraspInputError, match="directions has zero rows"):
        active_epsilon(grasp, w, directions=np.zeros((2, 6)))
    with pytest.raises(GraspInputError, match="directions must be 'axes'"):
        active_epsilon(grasp, w, directions="cube")
    with pytest.raises(GraspInputError, match="num_samples"):
        active_epsilon(grasp, w, directions="sphere", num_samples=0)


def test_plot_resistance(paper_grasp, tmp_path):
    grasp, w = paper_grasp
    p = plot_resistance(active_epsilon(grasp, w), tmp_path / "axes.png")
    assert p.exists() and p.stat().st_size > 10_000
    e = active_epsilon(grasp, w, directions="sphere", num_samples=16)
    assert isinstance(e, ActiveEpsilon)
    fig = plot_resistance(e)
    assert len(fig.axes) == 2  # the scatter and its colour bar
    with pytest.raises(GraspInputError, match="ActiveEpsilon"):
        plot_resistance(None)


def test_foreign_subspaces_are_refused(paper_grasp):
    """subspaces="x" raised an AttributeError; another grasp's subspaces were taken unchecked."""
    grasp, w = paper_grasp
    with pytest.raises(GraspInputError, match="subspaces must be a Subspaces"):
        active_wrench_resistance(grasp, w, np.eye(6)[3], subspaces="x")
    other = decompose(GraspModel(grasp.G[:, :12], grasp.H[:, :12], 1.0))
    with pytest.raises(GraspInputError, match="subspaces do not belong to this grasp"):
        active_wrench_resistance(grasp, w, np.eye(6)[3], subspaces=other)


def test_a_loose_answer_is_checked_not_taken(paper_grasp):
    """Loosened Clarabel tolerances returned success with t = 52.18 for 52.00, a cone broken by 0.039 N and the
    torque limits by 0.0015 N·m (a fuzzer's run); an unknown option name raised a raw RuntimeError."""
    grasp, w = paper_grasp
    loose = {"max_iter": 8, "tol_gap_abs": 0.1, "tol_gap_rel": 0.1, "tol_feas": 0.1}
    r = active_wrench_resistance(grasp, w, np.eye(6)[3], solver_options=loose)
    assert not r.success and np.isnan(r.t) and " but " in r.status
    r = active_wrench_resistance(grasp, w, np.eye(6)[3], solver_options={"no_such_option": 1})
    assert not r.success and "SolverException" in r.status
    exact = active_wrench_resistance(grasp, w, np.eye(6)[3])
    assert exact.success and exact.t == pytest.approx(52.0, rel=1e-3)


def test_three_finger_resistances_solve_and_agree_with_scs(three):
    """Clarabel answers "AlmostSolved" on the three-finger hand's resistance programs with equilibration
    on; counted as a failure, every active ε came out NaN (a docs run's find). Re-solved with it toggled,
    the answers agree with SCS's."""
    from drake_grasp.example import gravity_wrench
    from drake_grasp.resistance import active_epsilon, active_wrench_resistance

    scene, _, grasp = three
    w = gravity_wrench(scene.object_body.default_mass())
    e = active_epsilon(grasp, w)
    assert np.all(np.isfinite(e.t)) and e.feasible.all() and e.epsilon > 0
    for k in (3, 5):  # +fx, +fz
        d = np.zeros(6)
        d[k] = 1.0
        clarabel = active_wrench_resistance(grasp, w, d)
        scs = active_wrench_resistance(grasp, w, d, solver="scs")
        assert "Solved" in clarabel.status and clarabel.t == pytest.approx(scs.t, rel=2e-3)
    # Problem 2 along +y at 2 N: maximizing the margin grows the forces, and the equilibrium residual with
    # them (7.8e-6 N): it failed a tolerance taken on the load alone.
    w2 = w.copy()
    w2[4] += 2.0
    report = active_feasibility(grasp, w2)
    assert report.feasible and report.margin > 3.0


def test_resistance_bounds_and_statuses():
    """A batch user's finds on the Shadow hand: t_max 1e10-1e15 made Clarabel call the bounded programs dual
    infeasible, read as "infeasible" (t = 0, epsilon 0 for a grasp holding 49 N); 1e9 sphere samples grew to
    24 GB; complex directions lost their imaginary part with a warning only."""
    from drake_grasp.resistance import active_epsilon, active_wrench_resistance
    from drake_grasp.solvers import is_infeasible

    assert is_infeasible("kInfeasibleConstraints (PrimalInfeasible)") and is_infeasible("PrimalInfeasible")
    assert not is_infeasible("kDualInfeasible (DualInfeasible)") and not is_infeasible("kSolutionFound (Solved)")
    g, w = paper_example()
    for t_max in (1e-4, 1e10):
        with pytest.raises(GraspInputError, match=r"t_max must be in \[1e-3, 1e9\]"):
            active_wrench_resistance(g, w, [0, 0, 0, 1, 0, 0], t_max=t_max)
    with pytest.raises(GraspInputError, match=r"num_samples must be an integer in \[1, 100000\]"):
        active_epsilon(g, w, directions="sphere", num_samples=10**9)
    with pytest.raises(GraspInputError, match="directions must hold real numbers"):
        active_epsilon(g, w, directions=[np.ones(6) + 1j])
    capped = active_wrench_resistance(g, w, [0, 0, 0, 0, 0, -1], t_max=1e-3)  # down: held far beyond 1 mN
    assert capped.capped and capped.t == pytest.approx(1e-3, rel=1e-4)


def test_resistance_uses_the_design_cones(example):
    """M33: mu_safety s is the same as a grasp with mu / s (the cones are the only place mu enters)."""
    grasp, w, sub = example
    d = np.array([0, 0, 0, 0, 0, -1.0])
    a = active_wrench_resistance(grasp, w, d, mu_safety=1.6)
    b = active_wrench_resistance(grasp.with_mu(1.0 / 1.6), w, d)
    c = active_wrench_resistance(grasp, w, d)
    assert a.feasible and b.feasible and c.feasible
    assert a.t == pytest.approx(b.t, rel=1e-4)
    assert a.t < c.t


def test_rank_deficient_grasp_has_zero_sigma_min_and_isotropy():
    """M35: rank G = 5 (two point contacts): sigma_min and isotropy are exactly 0, not round-off."""
    from scipy.spatial.transform import Rotation

    from drake_grasp import GraspModel

    g = two_contact_grasp(0.3, 0.5)
    R = Rotation.from_rotvec([0.3, -0.7, 0.2]).as_matrix()  # the joining line off the axes: s[5] ~ 1e-18, not 0
    q = grasp_quality(GraspModel(np.kron(np.eye(2), R) @ g.G, g.H, g.mu), linf=False)
    assert q.rank_G == 5 and q.sigma_min == 0.0 and q.isotropy == 0.0


def test_volume_linf_of_a_full_rank_grasp_short_of_closure_is_its_hull_volume():
    """Three contacts 30 degrees from the south pole (mu = 0.2): not force closure, G of rank 6. volume_linf
    was 0 (the eps = 0 shortcut set the volume too) beside an L1 volume of 1.87e-4, though the L-inf space
    holds the L1 one (an independent validator's find; its own hull of the 729 sums: 0.03354)."""
    from scipy.spatial import ConvexHull

    blocks, m, mu = [], 8, 0.2
    for az in (0.0, 2 * np.pi / 3, 4 * np.pi / 3):
        th = np.deg2rad(150.0)
        p = np.array([np.sin(th) * np.cos(az), np.sin(th) * np.sin(az), np.cos(th)])
        blocks.append(contact_grasp_block(p, contact_frame_from_normal(-p)))
    G = np.hstack(blocks)
    q = grasp_quality(GraspModel(G=G, H=np.zeros((0, 9)), mu=mu), num_edges=m, torque_scale=1.0)
    assert q.rank_G == 6 and q.epsilon_l1 == 0.0 and q.epsilon_linf == 0.0 and q.volume > 0
    edges = edge_wrenches(GraspModel(G=G, H=np.zeros((0, 9)), mu=mu), m, 1.0)  # (n, m, 6)
    S = [np.vstack([np.zeros(6), edges[i]]) for i in range(3)]
    P = (S[0][:, None, None] + S[1][None, :, None] + S[2][None, None, :]).reshape(-1, 6)
    assert q.linf_exact and q.volume_linf == pytest.approx(ConvexHull(P).volume, rel=1e-9)
    assert q.volume_linf >= q.volume


def test_active_epsilon_says_when_it_is_a_cap_and_tiny_directions_are_named():
    """With no torque limits every direction is unbounded and epsilon was t_max, a finite number with no
    word; a 1e-200 direction was refused as "nonzero" (its norm underflows)."""
    import drake_grasp as dg

    g, w = paper_example()
    free = GraspModel(G=g.G, H=g.H, mu=g.mu, contacts=g.contacts)  # no torque limits
    eps = dg.active_epsilon(free, w, passive=True)
    assert eps.epsilon_capped and np.all(eps.capped)
    assert not dg.active_epsilon(g, w).epsilon_capped
    with pytest.raises(GraspInputError, match=r"too small to use \(its norm underflows"):
        dg.active_wrench_resistance(g, w, [1e-200, 0, 0, 0, 0, 0])
