"""A third-party hand closed on its object and analysed: what ``drake-grasp analyze shadow_hand`` prints.

:func:`analyze_hand` closes a :class:`~drake_grasp.hands.HandScene` onto its object
(:func:`~drake_grasp.closing.close_hand`), finds the touching and near hand–object pairs on the
scene itself (:func:`~drake_grasp.hands.find_hand_contacts`), builds G and the coupled H
(:func:`~drake_grasp.couplings.coupled_grasp`: a coupled pair's actuated generalized force is
``tau1 + ratio tau0``), and puts the coupled and uncoupled verdicts side by side
(:func:`~drake_grasp.couplings.compare_verdicts`: active closure margin, mu threshold, heaviest
object held). It also runs :func:`~drake_grasp.report.analyze_grasp` (closure, Problems 6 and 5
against the weight) on the coupled grasp.

Conventions of :mod:`drake_grasp.grasp`: ``x_i = (t1, t2, n)`` the force the hand applies on the
object in contact frame C_i, ``n`` into the object; wrenches ``[torque; force]`` in W about the
object origin; ``G x + w_ext = 0``; ``tau = H x`` in the plant's actuator order.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.closing import ClosedGrasp, close_hand
from drake_grasp.couplings import CoupledGrasp, compare_verdicts, coupled_grasp
from drake_grasp.errors import ModelError
from drake_grasp.export import to_jsonable
from drake_grasp.hand_contacts import TOUCHING_DISTANCE, ContactReport, find_hand_contacts
from drake_grasp.hands import HandScene
from drake_grasp.report import GraspAnalysis, analyze_grasp

__all__ = ["HandAnalysis", "analyze_hand", "closing_summary", "contact_summary", "coupled_actuators", "hand_grasp"]


def coupled_actuators(plant, couplings) -> tuple:
    """The actuators that drive a coupled pair: ``({"actuator", "joint", "coupled_joint", "ratio"}, ...)``.

    For a coupling ``q_joint0 = ratio q_joint1 + offset`` the actuator on ``joint1`` drives both
    joints; its row of H is the joint1 row plus ``ratio`` times the joint0 row.
    """
    by_joint = {}
    for i in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(i)
        by_joint.setdefault(actuator.joint().name(), []).append(actuator.name())
    return tuple({"actuator": a, "joint": c.joint1, "coupled_joint": c.joint0, "ratio": float(c.ratio)}
                 for c in couplings for a in by_joint.get(c.joint1, ()))


def _verdict_block(grasp, verdict: dict) -> dict:
    return {"G_shape": list(grasp.G.shape), "G_rank": int(np.linalg.matrix_rank(grasp.G)),
            "H_shape": list(grasp.H.shape), "H_rank": int(np.linalg.matrix_rank(grasp.H)), **verdict}


def _contact_rows(contacts) -> list:
    return [{"name": c.name, "body": c.body_name, "distance_m": float(c.distance)} for c in contacts]


def closing_summary(closed: ClosedGrasp) -> dict:
    """JSON-friendly numbers of a :class:`~drake_grasp.closing.ClosedGrasp` (times [s], penetrations [m])."""
    c = closed
    return to_jsonable({"object": c.object, "time_s": c.time_s, "iterations": c.iterations, "converged": c.converged,
                        "cut_short": c.cut_short, "power_grasp": c.is_power_grasp(),
                        "power_grasp_misses": list(c.power_grasp_misses()), "palm_touching": c.palm_touching,
                        "fingers_touching": list(c.fingers_touching), "num_fingers": c.num_fingers,
                        "max_penetration_m": c.max_penetration,
                        "hand_hand_penetration_m": c.hand_hand_penetration})


def contact_summary(report: ContactReport) -> dict:
    """``{"touching": [{"name", "body", "distance_m"}], "near": [...], "max_penetration_m"}`` of a ContactReport
    (distance < 0: penetration [m])."""
    return to_jsonable({"touching": _contact_rows(report.touching), "near": _contact_rows(report.near),
                        "max_penetration_m": report.max_penetration})


@array_equality
@dataclass(frozen=True)
class HandAnalysis:
    """What :func:`analyze_hand` computed.

    Attributes:
        scene: the HandScene (its ``q0`` is the closed grasp when it was closed here).
        closed: the :class:`~drake_grasp.closing.ClosedGrasp`.
        contacts: the :class:`~drake_grasp.hands.ContactReport` at the closed grasp (touching and near).
        coupled: the :class:`~drake_grasp.couplings.CoupledGrasp` (coupled H, zero rows, uncoupled grasp).
        verdicts: ``{"coupled": {...}, "uncoupled": {...}}``: G/H shapes and ranks, the four dims,
            active closure margin, mu threshold, heaviest object held [kg].
        coupled_actuators: see :func:`coupled_actuators`.
        analysis: :func:`~drake_grasp.report.analyze_grasp` of the coupled grasp (zero-torque rows
            of unactuated, uncoupled joints included) against the object's weight.
    """

    scene: HandScene
    closed: ClosedGrasp
    contacts: ContactReport
    coupled: CoupledGrasp
    verdicts: dict
    coupled_actuators: tuple
    analysis: GraspAnalysis

    @property
    def idle_actuators(self) -> tuple:
        """Actuators whose H row is zero (no contact on any link they move)."""
        return self.coupled.idle_actuators

    def to_dict(self, *, matrices: bool = False) -> dict:
        """JSON-friendly: model, object, wrist, closing, contacts, actuators (the rows of H), idle and coupled
        actuators, verdicts, analysis (``matrices``: G, H and the bases in it)."""
        s, c = self.scene, self.closed
        wrist = "fixed" if s.fixed_joints else ("free" if s.wrist_joints else "none")
        return to_jsonable({
            "model": s.model, "object": c.object, "object_body": s.object_body.name(), "mass_kg": s.mass,
            "wrist": wrist, "wrist_joints": list(s.wrist_joints), "import_changes": list(s.changes),
            "closing": closing_summary(c), "contacts": contact_summary(self.contacts),
            "actuators": [s.plant.get_joint_actuator(i).name() for i in s.plant.GetJointActuatorIndices()],
            "idle_actuators": list(self.coupled.idle_actuators),
            "coupled_actuators": list(self.coupled_actuators),
            "free_joints": list(self.coupled.free_joints),
            "verdicts": self.verdicts,
            "analysis": self.analysis.to_dict(matrices=matrices),
        })


def _coupled_at_q0(scene, context, mu, contact_tol, near_distance):
    """(ContactReport, CoupledGrasp) of ``scene`` at the configuration of ``context``."""
    report = find_hand_contacts(scene.plant, context, scene.object_body, distance_tol=contact_tol,
                                near_distance=near_distance)
    if not report.touching:
        raise ModelError(f"no hand contact within {contact_tol} m of '{scene.object_body.name()}' at the closed grasp")
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings, contacts=report.touching,
                       mu=mu)
    return report, cg


def hand_grasp(scene: HandScene, *, mu: float | None = None, contact_tol: float = TOUCHING_DISTANCE):
    """The coupled grasp of a (closed) third-party hand at ``scene.q0`` and the object's weight.

    The grasp :func:`analyze_hand` analyses, without its verdicts: G and the coupled H of the
    touching pairs, with a zero-torque row (limits 0) per unactuated, uncoupled joint
    (:func:`~drake_grasp.couplings.coupled_grasp`). Close the hand first (``close_hand(scene)``
    sets ``scene.q0``).

    Args:
        scene: a :class:`~drake_grasp.hands.HandScene`.
        mu: friction coefficient (default: from the geometries). contact_tol: a pair at distance
            <= this [m] is a contact.

    Returns:
        ``(GraspModel, w_ext)``: w_ext (6,) ``[torque; force]`` in W about the object origin, the
        object's weight [N·m, N].

    Raises:
        ModelError: not a HandScene, a bad mu, or no contact at ``scene.q0``.
    """
    if not isinstance(scene, HandScene):
        raise ModelError("scene must be a HandScene (make_grasp_scene('shadow_hand', ...)); "
                         f"got {type(scene).__name__}")
    if mu is not None and not (isinstance(mu, int | float) and mu > 0 and np.isfinite(mu)):
        raise ModelError(f"mu must be a positive number; got {mu!r}")
    context = scene.create_context()
    _, cg = _coupled_at_q0(scene, context, mu, contact_tol, contact_tol)
    return (cg.grasp_with_zero_rows if cg.zero_rows.shape[0] else cg.grasp), scene.object_weight(context)


def analyze_hand(scene: HandScene, closed: ClosedGrasp | None = None, *, mu: float | None = None,
                 solver: str = "clarabel", contact_tol: float = TOUCHING_DISTANCE,
                 near_distance: float = 5e-3) -> HandAnalysis:
    """Closes the hand onto its object (unless ``closed`` is given) and analyses the grasp, coupled and uncoupled.

    Args:
        scene: a :class:`~drake_grasp.hands.HandScene` (e.g. ``make_grasp_scene("shadow_hand", object="box")``).
        closed: a :class:`~drake_grasp.closing.ClosedGrasp` of this scene already applied to it
            (``close_hand(scene)``); default: close it here (sets ``scene.q0``).
        mu: friction coefficient of the analysis (default: from the geometries).
        solver: solver of the closure, threshold and heaviest-object bisections.
        contact_tol: a pair at distance <= this [m] is a contact (default 2 µm: the contacts the controller
            keeps at its first step). near_distance: also list pairs up to this [m].

    Returns:
        A :class:`HandAnalysis`.

    Raises:
        ModelError: not a HandScene, a ``closed`` grasp of another object, or no contact after closing.
    """
    if not isinstance(scene, HandScene):
        raise ModelError("scene must be a HandScene (make_grasp_scene('shadow_hand', ...)); "
                         f"got {type(scene).__name__}")
    if mu is not None and not (isinstance(mu, int | float) and mu > 0 and np.isfinite(mu)):
        raise ModelError(f"mu must be a positive number; got {mu!r}")
    if closed is None:
        closed = close_hand(scene, contact_tol=contact_tol, near_distance=near_distance)
    elif not isinstance(closed, ClosedGrasp) or not np.array_equal(closed.q, scene.q0):
        raise ModelError("closed must be the ClosedGrasp applied to this scene "
                         "(close_hand(scene) sets scene.q0 = closed.q)")
    context = scene.create_context()
    report, cg = _coupled_at_q0(scene, context, mu, contact_tol, near_distance)
    raw = compare_verdicts(cg, solver=solver)
    coupled = cg.grasp_with_zero_rows if cg.zero_rows.shape[0] else cg.grasp
    verdicts = {"coupled": _verdict_block(cg.grasp, raw["coupled"]),
                "uncoupled": _verdict_block(cg.uncoupled, raw["uncoupled"])}
    verdicts["coupled"]["zero_torque_rows"] = int(cg.zero_rows.shape[0])
    analysis = analyze_grasp(coupled, scene.object_weight(context),
                             name=f"{scene.model} / {scene.object_body.name()} (coupled H)")
    return HandAnalysis(scene=scene, closed=closed, contacts=report, coupled=cg, verdicts=verdicts,
                        coupled_actuators=coupled_actuators(scene.plant, scene.couplings), analysis=analysis)
