"""Tests of drake_grasp.figures: the report's PNGs, visible zero angles, the simulation legend outside the axes."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from drake_grasp import figures as fg  # noqa: E402
from drake_grasp import report as rp  # noqa: E402
from drake_grasp.solvers import available_solvers  # noqa: E402

pytestmark = pytest.mark.skipif("clarabel" not in available_solvers(), reason="Clarabel not available")

FIGURES = {"fig5_cost_problems_4_5.png", "fig6_passive_internal_force.png", "fig7_cost_problem_6.png",
           "contact_forces.png", "principal_angles.png"}


@pytest.fixture(scope="module")
def paper():
    return rp.paper_report(1.0, quick=True, simulate=False)


def test_save_figures_writes_pngs(paper, tmp_path):
    paths = fg.save_figures(paper, tmp_path)
    assert {p.split("/")[-1] for p in paths} == FIGURES
    for p in tmp_path.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_save_figures_when_problem6_is_infeasible(tmp_path):
    rep = rp.paper_report(0.5, quick=True, simulate=False)
    names = {p.split("/")[-1] for p in fg.save_figures(rep, tmp_path)}
    assert "fig7_cost_problem_6.png" not in names and "contact_forces.png" in names


def _captions(fig) -> str:
    return " ".join(t.get_text() for t in fig.texts)


def test_principal_angles_zero_bars_are_visible(paper):
    fig = fg.plot_principal_angles(paper.subspaces)
    heights = sorted(p.get_height() for p in fig.axes[0].patches)
    assert heights[:13] == [fg.ZERO_BAR_DEG] * 13 and fg.ZERO_BAR_DEG > 0  # 13 zero angles, drawn, not 0 tall
    assert np.isclose(heights[-1], 90.0)
    assert "Look at" in _captions(fig)
    plt.close(fig)


def test_every_figure_has_a_caption(paper):
    figs = [fg.plot_cost_traces(paper.traces), fg.plot_passive_traces(paper.traces),
            fg.plot_problem6_trace(paper.traces),
            fg.plot_contact_forces(paper.grasp, paper.solutions, paper.subspaces)]
    for fig in figs:
        assert "Look at" in _captions(fig)
        plt.close(fig)


def _fake_log(n=9, N=200):
    t = np.arange(N) * 1e-3
    fn = np.ones((N, n))
    fn[:, 1::2] = 2.0  # two families of equal curves (a symmetric grasp), plus the first contact alone
    fn[:, 0] = 3.0
    x = np.zeros((N, n, 3))
    x[:, :, 2] = fn
    parts = {k: np.full(N, v) for k, v in zip(("AO", "PO", "AI", "PI"), (0.1, 0.0, 0.2, 1.0), strict=True)}
    return SimpleNamespace(times=t, contact_names=tuple(f"contact{i}" for i in range(n)), x_sim=x.reshape(N, -1),
                           x_opt=0.9 * x.reshape(N, -1), cone_ratio=np.full((N, n), 0.5), diff_norms=parts,
                           mu=np.ones(n), mu_design=np.ones(n) / 1.5, disturbance=None, known_disturbance=True,
                           scene="fake")


def test_simulation_legend_outside_and_equal_curves_merged():
    fig = fg.plot_simulation(_fake_log())
    fig.canvas.draw()
    legend = fig.legends[0]
    labels = [t.get_text() for t in legend.get_texts()]
    assert "contact0" in labels and "controller's optimum" in labels and "simulated" in labels
    assert any("contact1" in s and "contact3" in s for s in labels)  # equal curves share one entry
    assert len(fig.axes[0].lines) == 2 * 3  # 3 distinct curves, each solid + dashed
    box = legend.get_window_extent()
    for ax in fig.axes:
        assert box.x0 >= ax.get_window_extent().x1  # right of every axes: no overlap with the curves
    assert "Look at" in _captions(fig)
    plt.close(fig)


def test_plot_simulation_from_a_short_run(tmp_path):
    simulation = pytest.importorskip("drake_grasp.simulation")
    log = simulation.simulate(scene="paper_hand", duration=0.05)
    path = fg.plot_simulation(log, tmp_path / "sim.png")
    assert (tmp_path / "sim.png").stat().st_size > 10_000 and path.endswith("sim.png")
    extras = rp.simulation_extras(log)
    assert extras["min_contacts_after_settle"] >= 1
