"""Which contacts a push the controller does not know of opens before the controller can react.

A controller that is not told of a push learns of it from the object's motion: it sees the
motion at its next update, and its restoring force then builds up over a few periods (the pose
regulation's bandwidth), so for the first milliseconds the hand holds about its last command
while the push acts. What happens to the contacts in that window is the compliance's business,
not the controller's:
:func:`unknown_push_response` runs the compliance model
(:func:`~drake_grasp.prediction.predict_contact_history`, SAP's contact law, the hand's and the
object's inertia) through a hold's history (the commanded actuation and the known wrench, e.g. a
:class:`~drake_grasp.log.SimulationLog`'s ``tau`` and ``w_ext``: the model's creep state at the
push is that of the hold), then for ``reaction_time`` with the push added and the last command
held, and reports the contacts whose force is released in that window.

That is "the analysis with that push" for an unknown push: Problem 5 says whether the grasp can
hold the push once the controller knows it; this says whether every contact survives until then.
The window is a measured choice, not a derivation: on the paper hand
(``benchmarks/unknown_push_prediction.py``: the holding grid's 30 unknown pushes at four squeezes,
against the closed-loop SAP simulation) a window of 3 control periods (the default) to 6 names
exactly the pushes that open a contact in the simulation; 2 periods miss some. On the Shadow
hand's lightly loaded power grasp it does not predict the simulation (whose contacts flicker in a
quiet hold already): treat it as checked on the paper hand only.

Conventions of :mod:`drake_grasp.grasp`: ``x_i = (t1, t2, n)``, the hand's force on the object in
contact frame C_i, ``n`` into the object; wrenches ``[torque; force]`` about the object origin, in W.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel
from drake_grasp.prediction import predict_contact_history

__all__ = ["PushResponse", "unknown_push_response"]

MAX_WINDOW_STEPS = 100_000  # the model steps after the onset a call may take (step=1e-12 asked for 3e9)


@array_equality
@dataclass(frozen=True)
class PushResponse:
    """What :func:`unknown_push_response` predicts (n contacts, K steps of the reaction window).

    Attributes:
        times: (K + 1,) [s]: the push's onset (the history's last time), then the window's steps.
        x: (K + 1, 3n) predicted contact forces [N] (hand on object, contact frames).
        opened: (n,) bool: the contact pushes at the onset and its force is released at some step
            of the window (a contact already released at the onset is not counted).
        min_normal: (n,) the smallest predicted normal force over the window [N].
        contact_names: the grasp's contact names (or indices as strings).
    """

    times: np.ndarray
    x: np.ndarray
    opened: np.ndarray
    min_normal: np.ndarray
    contact_names: tuple

    @property
    def keeps_every_contact(self) -> bool:
        """True when the model releases no contact in the window."""
        return not bool(self.opened.any())

    @property
    def opened_names(self) -> tuple:
        """The names of the contacts the model releases (tuple)."""
        return tuple(nm for nm, o in zip(self.contact_names, self.opened, strict=True) if o)


def unknown_push_response(grasp: GraspModel, compliance: GraspCompliance, times, actuation, w_ext, push, *,
                          reaction_time: float = 3e-3, step: float | None = None) -> PushResponse:
    """The contacts an unknown push opens while the hand holds its last command.

    Args:
        grasp: the grasp the model is linearized at (e.g. the controller's nominal grasp).
        compliance: a :class:`~drake_grasp.compliance.GraspCompliance` with inertia and joint
            damping (:meth:`~drake_grasp.compliance.GraspCompliance.from_plant`, SAP's parameters:
            ``tangential_ratio=0``).
        times: (N,) increasing times of the hold before the push [s] (N >= 2; the push starts at
            ``times[-1]``).
        actuation: (N, nu) the actuation applied over the hold [N·m] (a log's ``tau``).
        w_ext: (N, 6) the known external wrench over the hold (weight included) [N·m; N].
        push: (6,) the push ``[torque; force]`` [N·m; N], added from ``times[-1]`` on.
        reaction_time: how long the last command is held after the onset [s] (default three
            control periods of 1 ms; see the module docstring).
        step: the model's time step in the window [s] (default the hold's last spacing).

    Returns:
        :class:`PushResponse`.

    Raises:
        GraspInputError: bad shapes, non-finite values, a compliance that is not a GraspCompliance, a
            reaction_time or step that is not > 0, or more than :data:`MAX_WINDOW_STEPS` steps in the window.
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if not isinstance(compliance, GraspCompliance):
        raise GraspInputError(f"compliance must be a GraspCompliance (GraspCompliance.from_plant); got "
                              f"{type(compliance).__name__}")
    t = np.asarray(times, dtype=float).reshape(-1)
    if t.size < 2 or not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise GraspInputError("times must hold at least 2 finite, strictly increasing values [s]")
    U = np.asarray(actuation, dtype=float)
    W = np.asarray(w_ext, dtype=float)
    nu = compliance.B.shape[1]
    if U.shape != (t.size, nu) or W.shape != (t.size, 6):
        raise GraspInputError(f"actuation must be (N, {nu}) and w_ext (N, 6) with N = {t.size}; got {U.shape} "
                              f"and {W.shape}")
    d = np.asarray(push, dtype=float).reshape(-1)
    if d.shape != (6,):
        raise GraspInputError(f"push must be a (6,) [torque; force]; got shape {np.shape(push)}")
    for name, a in (("actuation", U), ("w_ext", W), ("push", d)):
        if not np.all(np.isfinite(a)):
            raise GraspInputError(f"{name} has non-finite entries")
    h = float(t[-1] - t[-2]) if step is None else step
    for name, v in (("reaction_time", reaction_time), ("step", h)):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(v) or v <= 0:
            raise GraspInputError(f"{name} must be a finite number > 0 [s]; got {v!r}")
    k = max(1, int(math.ceil(float(reaction_time) / float(h) - 1e-9)))
    if k > MAX_WINDOW_STEPS:
        raise GraspInputError(f"reaction_time / step = {k} model steps (reaction_time {reaction_time!r} s, step "
                              f"{h!r} s); at most {MAX_WINDOW_STEPS}: take a larger step")
    window = t[-1] + h * np.arange(1, k + 1)
    all_t = np.concatenate([t, window])
    all_U = np.vstack([U, np.repeat(U[-1:], k, axis=0)])
    all_W = np.vstack([W, np.repeat(W[-1:] + d, k, axis=0)])
    hist = predict_contact_history(grasp, all_t, all_U, all_W, compliance, dynamics=True, contact_law="sap")
    x = hist.x[t.size - 1:]
    normals = x[1:, 2::3]
    loaded = ~hist.released[t.size - 1] & (x[0, 2::3] > 0.0)
    opened = loaded & (hist.released[t.size:].any(axis=0) | (normals.min(axis=0) <= 0.0))
    names = tuple(grasp.contact_names) if getattr(grasp, "contact_names", None) else \
        tuple(str(i) for i in range(grasp.num_contacts))
    return PushResponse(times=np.concatenate([t[-1:], window]), x=x, opened=opened, min_normal=normals.min(axis=0),
                        contact_names=names)
