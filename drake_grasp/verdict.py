"""A closed-loop run's verdict: held or lost, and its friction use after the contact-onset transient.

Computed from a :class:`~drake_grasp.simulation.SimulationLog`'s public arrays (nothing here runs a
simulation). ``drake-grasp simulate`` prints it and exits non-zero when the grasp was lost;
:mod:`drake_grasp.report` re-exports these names.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.export import to_jsonable

__all__ = ["SimulationVerdict", "simulation_extras", "simulation_verdict"]



@array_equality
@dataclass(frozen=True)
class SimulationVerdict:
    """Whether a closed-loop run held the object, and its friction use after the contact-onset transient.

    Computed from a :class:`~drake_grasp.simulation.SimulationLog`'s public arrays by :func:`simulation_verdict`.

    Attributes:
        held: the object stayed in the hand: every state finite, max drift < ``drift_limit_m``, max
            rotation < ``rotation_limit_rad`` and the controller not reporting ``grasp_lost`` or
            ``invalid_input`` (a state it cannot use) at the last step; else the grasp is "lost".
        all_contacts_kept: every contact pushing (f_n > 0) at every row from ``settle_time_s`` on.
            The verdict is "held" with it, "held, contacts opened" without it (some contacts stopped
            pushing for a while, ``lost_contacts`` names them, while the object stayed), else "lost".
        max_drift_m, drift_limit_m: the object origin's largest distance from its start, and the limit [m].
        max_rotation_rad, rotation_limit_rad: the object's largest rotation from its start, and the limit.
        final_status: the controller's status at the last step (None: the log has none).
        settle_time_s: rows before it are left out of the contact check (the run starts at exact tangency,
            with no contact force yet) [s].
        num_contacts, min_contacts: the controller's contacts, and the fewest pushing at once after settling.
        final_contacts: the contacts pushing at the last row.
        lost_contacts: names of the contacts that stopped pushing at some row after settling (not
            necessarily at the same time: ``min_contacts`` is the fewest at once).
        onset_s: the contact-onset transient is the window ``t < onset_s`` [s]: the fingers close on the
            object and the friction forces build up, touching the cone's edge (|f_t|/f_n up to 1 = mu).
        max_cone_ratio_onset: the largest |f_t|/f_n within the onset window.
        max_cone_ratio_after: the largest |f_t|/f_n after it (NaN for a run shorter than ``onset_s``),
            ``max_cone_ratio_after_time_s`` when, ``cone_ratio_after`` per contact.
        max_cone_ratio_final: the largest |f_t|/f_n at the last row (where the run ends up).
        mu, mu_design: the true friction and the one the controller designs with (mu / safety factor).
        over_design: contacts whose ratio after the onset exceeds the design mu (they use the safety margin).
        slipping: contacts whose ratio after the onset reaches the true mu (sliding).
    """

    held: bool
    all_contacts_kept: bool
    max_drift_m: float
    drift_limit_m: float
    max_rotation_rad: float
    rotation_limit_rad: float
    final_status: str | None
    settle_time_s: float
    num_contacts: int
    min_contacts: int
    final_contacts: int
    lost_contacts: tuple
    onset_s: float
    max_cone_ratio_onset: float
    max_cone_ratio_after: float
    max_cone_ratio_after_time_s: float
    cone_ratio_after: dict
    max_cone_ratio_final: float
    mu: float
    mu_design: float
    over_design: tuple
    slipping: tuple

    @property
    def verdict(self) -> str:
        """"held" (every contact kept), "held, contacts opened" or "lost"."""
        if not self.held:
            return "lost"
        return "held" if self.all_contacts_kept else "held, contacts opened"

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["verdict"] = self.verdict
        return to_jsonable(out)


def simulation_verdict(log, *, drift_limit: float = 1e-3, settle_time: float = 0.05,
                       onset: float = 0.1, rotation_limit: float = 0.1) -> SimulationVerdict:
    """Held (drift < ``drift_limit`` [m], rotation < ``rotation_limit`` [rad], no ``grasp_lost`` or
    ``invalid_input`` at the end), with or without every contact
    kept after ``settle_time`` [s], or lost; and the friction-cone ratios after the contact-onset window
    ``t < onset`` [s] (see :class:`SimulationVerdict`)."""
    t = np.asarray(log.times)
    names = tuple(log.contact_names)
    n = len(names)
    fn = np.asarray(log.x_sim).reshape(len(t), n, 3)[:, :, 2]
    pushing = fn > 1e-6
    ratio = np.where(pushing, np.asarray(log.cone_ratio), 0.0)
    settled = t >= min(settle_time, t[-1])
    lost = tuple(name for i, name in enumerate(names) if not np.all(pushing[settled, i]))
    drift = np.linalg.norm(np.asarray(log.p_WO) - np.asarray(log.p_WO)[0], axis=1)
    finite = bool(np.all(np.isfinite(log.p_WO)) and np.all(np.isfinite(log.x_sim)) and np.all(np.isfinite(log.tau)))
    max_drift = float(np.max(drift)) if finite else float("inf")
    quat = getattr(log, "quat_WO", None)  # (a hand-made log may have none: NaN, not checked)
    if quat is None:
        max_rotation = float("nan")
    elif finite and np.all(np.isfinite(quat)) and np.all(np.linalg.norm(quat, axis=1) > 0):
        quat = np.asarray(quat, dtype=float) / np.linalg.norm(quat, axis=1, keepdims=True)
        max_rotation = float(np.max(2 * np.arccos(np.clip(np.abs(quat @ quat[0]), 0, 1))))
    else:
        max_rotation = float("inf")
    mu, mu_design = float(np.min(log.mu)), float(np.min(log.mu_design))
    during, after = t < onset, t >= onset
    per_contact = {name: float(np.max(ratio[after, i])) for i, name in enumerate(names)} if after.any() else {}
    if after.any():
        k = int(np.argmax(np.max(ratio[after], axis=1)))
        max_after, when = float(np.max(ratio[after])), float(t[after][k])
    else:
        max_after, when = float("nan"), float("nan")
    status = getattr(log, "status", None)  # the controller's per-step status, when the log has it
    final_status = str(np.asarray(status)[-1]) if status is not None and len(status) > 0 else None
    lost_at_end = final_status in ("grasp_lost", "invalid_input")
    return SimulationVerdict(
        held=finite and max_drift < drift_limit and not max_rotation >= rotation_limit and not lost_at_end,
        all_contacts_kept=not lost, max_drift_m=max_drift, drift_limit_m=drift_limit,
        max_rotation_rad=max_rotation, rotation_limit_rad=rotation_limit, final_status=final_status,
        settle_time_s=settle_time, num_contacts=n, min_contacts=int(np.min(np.sum(pushing[settled], axis=1))),
        final_contacts=int(np.sum(pushing[-1])) if n else 0, lost_contacts=lost, onset_s=onset,
        max_cone_ratio_onset=float(np.max(ratio[during])) if during.any() else float("nan"),
        max_cone_ratio_after=max_after, max_cone_ratio_after_time_s=when, cone_ratio_after=per_contact,
        max_cone_ratio_final=float(np.max(ratio[-1])) if n else 0.0,
        mu=mu, mu_design=mu_design,
        over_design=tuple(k for k, v in per_contact.items() if v > mu_design),
        slipping=tuple(k for k, v in per_contact.items() if v >= mu * (1 - 1e-3)))


def simulation_extras(log, *, settle_time: float = 0.01) -> dict:
    """Numbers the summary leaves out: contact count after the first ``settle_time`` s (at t = 0 the
    discrete contact results are still empty) and the final passive-internal part of x_sim - x_opt."""
    t = np.asarray(log.times)
    after = t >= settle_time
    pi = log.diff_norms["PI"]
    return to_jsonable({
        "settle_time_s": settle_time,
        "min_contacts_after_settle": int(np.min(log.num_contacts[after])) if after.any() else None,
        "final_passive_internal_diff_N": float(pi[-1]),
        "max_passive_internal_diff_N": float(np.nanmax(pi)) if np.isfinite(pi).any() else None,  # (all NaN: no solve)
    })
