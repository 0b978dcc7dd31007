"""Tests of drake_grasp.push_response: the contacts an unknown push opens before the controller reacts."""

import numpy as np
import pytest

from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.push_response import unknown_push_response
from drake_grasp.scene import make_grasp_scene
from drake_grasp.simulation import simulate


@pytest.fixture(scope="module")
def hold():
    """(grasp, SAP compliance, a 0.5 s quiet closed-loop hold of the paper hand)."""
    gs = make_grasp_scene("paper_hand")
    ctx = gs.create_context()
    grasp = gs.grasp(ctx)
    sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0)
    return grasp, sap, simulate("paper_hand", duration=0.5)


def _push(force):
    return np.concatenate([np.zeros(3), force])


def test_an_upward_push_opens_the_palm_a_downward_one_nothing(hold):
    grasp, sap, log = hold
    up = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, _push([0.0, 0.0, 15.0]))
    assert up.opened_names == ("palm",) and not up.keeps_every_contact
    assert up.x.shape == (4, 3 * grasp.num_contacts) and up.times[0] == log.times[-1]
    assert up.min_normal[0] <= 0.0 < up.min_normal[1:].min()
    down = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, _push([0.0, 0.0, -15.0]))
    assert down.keeps_every_contact and down.min_normal.min() > 0
    assert down.x[-1, 2] > down.x[0, 2] + 0.5  # it presses the sphere onto the palm (+0.95 N in 3 ms here)
    none = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, np.zeros(6))
    np.testing.assert_allclose(none.x[-1], none.x[0], atol=0.05)  # no push: the hold goes on


def test_numpy_scalars_are_numbers(hold):
    grasp, sap, log = hold
    push = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -5.0])
    a = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, push, reaction_time=np.float32(3e-3))
    b = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, push, reaction_time=3e-3)
    np.testing.assert_array_equal(a.opened, b.opened)


def test_the_window_length_matters_sideways(hold):
    """A 20 N sideways push opens the palm within three periods of held command, not within two."""
    grasp, sap, log = hold
    push = _push([20.0, 0.0, 0.0])
    short = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, push, reaction_time=2e-3)
    longer = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, push)  # 3 ms
    assert short.keeps_every_contact and longer.opened_names == ("palm",)


@pytest.mark.parametrize("kwargs, match", [
    (dict(times=[0.0]), "times"),
    (dict(times=[0.0, 0.0]), "times"),
    (dict(push=[1.0, 2.0]), "push"),
    (dict(push=[0, 0, 0, 0, 0, np.nan]), "push"),
    (dict(reaction_time=0.0), "reaction_time"),
    (dict(reaction_time=float("inf")), "reaction_time"),
    (dict(step=-1e-3), "step"),
    (dict(actuation=np.zeros((2, 3))), "actuation"),
    (dict(grasp="paper"), "grasp"),
    (dict(compliance=None), "compliance must be a GraspCompliance"),
    (dict(step=1e-12), "at most 100000"),  # 3e9 steps asked: refused, not a 22 GiB allocation
])
def test_bad_inputs_name_the_argument(hold, kwargs, match):
    grasp, sap, log = hold
    args = dict(grasp=grasp, compliance=sap, times=log.times[-2:], actuation=log.tau[-2:], w_ext=log.w_ext[-2:],
                push=np.zeros(6))
    if "times" in kwargs:
        n = len(kwargs["times"])
        args.update(actuation=log.tau[-n:] if n else log.tau[:0], w_ext=log.w_ext[-n:] if n else log.w_ext[:0])
    args.update(kwargs)
    with pytest.raises(GraspInputError, match=match):
        unknown_push_response(args.pop("grasp"), args.pop("compliance"), args.pop("times"), args.pop("actuation"),
                              args.pop("w_ext"), args.pop("push"), **args)


@pytest.mark.slow
def test_the_prediction_names_the_pushes_that_open_a_contact_in_closed_loop(hold):
    """+z 15 N (predicted to open the palm) opens a contact in the simulation; -x 15 N (predicted to
    keep all) keeps every contact at every step."""
    grasp, sap, log = hold
    for force, opens in (([0.0, 0.0, 15.0], True), ([-15.0, 0.0, 0.0], False)):
        pred = unknown_push_response(grasp, sap, log.times, log.tau, log.w_ext, _push(force))
        sim = simulate("paper_hand", duration=1.0, disturbance=dict(force=force, start=0.5), known_disturbance=False)
        after = sim.times >= 0.5
        sim_opened = bool(np.min(sim.num_contacts[after]) < len(sim.contact_names))
        assert (not pred.keeps_every_contact) == opens == sim_opened
        assert sim.summary()["held"] and np.max(sim.drift) < 1e-3
