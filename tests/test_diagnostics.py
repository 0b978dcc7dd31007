"""GraspDiagnostics: immutable, so the controller's abstract state may share it."""

import numpy as np
import pytest

from drake_grasp.diagnostics import GraspDiagnostics


def test_diagnostics_are_immutable():
    # Drake copies abstract state each update; GraspDiagnostics may return itself from a copy
    # only because nothing in it can change.
    import copy

    d = GraspDiagnostics(time=0.5, status="ok", problem=6, success=True, cost=1.25, x=np.arange(27.0),
                         parts={"AO": np.zeros(27)}, mu_design=np.full(9, 0.5), tau=np.ones(8))
    for a in (d.x, d.tau, d.mu_design, d.parts["AO"]):
        assert not a.flags.writeable
    with pytest.raises(TypeError):
        d.parts["PI"] = np.zeros(27)
    with pytest.raises(AttributeError):
        d.status = "held_last"
    assert copy.deepcopy(d) is d
    assert d.friction_margin == pytest.approx(float((0.5 * np.arange(27.0)[2::3]
                                                     - np.hypot(np.arange(27.0)[0::3], np.arange(27.0)[1::3])).min()))



def test_status_precedence():
    from drake_grasp.diagnostics import STATUSES, status_of

    assert status_of("ok", clipped=False, lost_contacts=(), grasp_lost=False) == "ok"
    assert status_of("ok", clipped=True, lost_contacts=(), grasp_lost=False) == "clipped"
    assert status_of("fallback", clipped=True, lost_contacts=("a",), grasp_lost=False) == "contact_lost"
    assert status_of("held_last", clipped=False, lost_contacts=(), grasp_lost=False) == "held_last"
    assert status_of("solver_error", clipped=False, lost_contacts=("a",), grasp_lost=True) == "grasp_lost"
    assert status_of("invalid_input", clipped=True, lost_contacts=("a",), grasp_lost=True) == "invalid_input"
    assert {"clipped", "solver_error", "contact_lost", "grasp_lost", "held_last"} <= set(STATUSES)
