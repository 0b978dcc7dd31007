"""The semantics Drake's MuJoCo parser drops, read with MuJoCo's own compiler.

Per-geom contype/conaffinity, explicit ``<pair>``s and body ``<exclude>``s, the actuators' real
torque limits and the couplings (two-joint fixed tendons held at a constant length,
``<equality><tendon>``, ``<equality><joint>``). Used by :func:`drake_grasp.mjcf.prepare_mjcf`;
:mod:`drake_grasp.hands` turns them into collision filters and coupler constraints.
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.etree import ElementTree

import numpy as np

from drake_grasp.errors import ModelError

__all__ = ["COUPLING_BAND_RAD", "Coupling", "MjcfActuator", "read_semantics", "urdf_mimics"]

# A two-joint fixed tendon whose allowed length band is at most this wide in joint units [rad]
# is a coupling (Shadow's T_FFJ1c: ±0.001 m over coef 0.00705 m/rad, i.e. ±0.14 rad).
COUPLING_BAND_RAD = 0.2


@dataclass(frozen=True)
class Coupling:
    """A joint coupling ``q[joint0] = ratio * q[joint1] + offset`` (Drake's coupler constraint).

    ``joint1`` is the driving (usually actuated) joint. The generalized force a
    coupled pair presents to ``joint1``'s actuator is ``tau1 + ratio * tau0``.
    """

    joint0: str
    joint1: str
    ratio: float
    offset: float = 0.0
    source: str = "user"


@dataclass(frozen=True)
class MjcfActuator:
    """One actuator of the prepared model (a ``<motor>`` on ``joint``)."""

    name: str
    joint: str
    effort_limit: float
    limit_source: str
    original_tag: str



def read_semantics(mujoco, m, torque_limits, source, changes) -> dict:
    """What Drake's parser drops, from MuJoCo's compiled model ``m``: the collision geoms with their
    contype/conaffinity, explicit pairs, body excludes, parents, the motors with their real limits
    (``torque_limits`` by name, forcerange, actuatorfrcrange or a servo's kp span), the couplings and
    the joints (a dict of those; ``changes`` gets a line per decision)."""
    def name(kind, i):
        return mujoco.mj_id2name(m, kind, int(i))

    obj = mujoco.mjtObj
    geoms = {}
    for g in range(m.ngeom):
        if m.geom_contype[g] or m.geom_conaffinity[g]:
            geoms[name(obj.mjOBJ_GEOM, g)] = (
                name(obj.mjOBJ_BODY, m.geom_bodyid[g]) or "world",
                int(m.geom_contype[g]),
                int(m.geom_conaffinity[g]),
            )
    pairs = tuple(
        (name(obj.mjOBJ_GEOM, m.pair_geom1[p]), name(obj.mjOBJ_GEOM, m.pair_geom2[p])) for p in range(m.npair)
    )
    excludes = []
    for e in range(m.nexclude):
        sig = int(m.exclude_signature[e])
        excludes.append((name(obj.mjOBJ_BODY, sig >> 16) or "world", name(obj.mjOBJ_BODY, sig & 0xFFFF) or "world"))
    # MuJoCo filters by weld groups (bodies joined with no joint count as one): a pair within one group, or
    # between a group and its parent's group (not the world's), never collides. ``parent`` maps each body to
    # its weld group's parent group, both named by the group's root body.
    def weld(b):
        return name(obj.mjOBJ_BODY, int(m.body_weldid[b])) or "world"

    parent = {name(obj.mjOBJ_BODY, b): weld(int(m.body_parentid[int(m.body_weldid[b])])) for b in range(1, m.nbody)}
    welds = {name(obj.mjOBJ_BODY, b): weld(b) for b in range(1, m.nbody)}
    hinge_slide = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    joints = tuple(name(obj.mjOBJ_JOINT, j) for j in range(m.njnt) if int(m.jnt_type[j]) in hinge_slide)

    limits = dict(torque_limits or {})
    actuators = []
    all_names = [name(obj.mjOBJ_ACTUATOR, a) for a in range(m.nu)]
    unknown = sorted(set(limits) - set(all_names))
    if unknown:
        raise ModelError(f"torque_limits names {unknown}, not actuators of {source}; actuators: {all_names}")
    for a in range(m.nu):
        aname = all_names[a]
        trn = int(m.actuator_trntype[a])
        if trn != int(mujoco.mjtTrn.mjTRN_JOINT) or int(m.jnt_type[m.actuator_trnid[a, 0]]) not in hinge_slide:
            changes.append(f"dropped actuator '{aname}' (not a hinge/slide joint transmission)")
            continue
        joint = name(obj.mjOBJ_JOINT, m.actuator_trnid[a, 0])
        gear = float(m.actuator_gear[a, 0])
        j = int(m.actuator_trnid[a, 0])
        if aname in limits:
            lim, src = float(limits[aname]), "torque_limits"
            if not lim > 0:
                raise ModelError(f"torque_limits['{aname}'] must be > 0; got {limits[aname]}")
        elif (m.actuator_forcelimited[a] and np.all(np.isfinite(m.actuator_forcerange[a]))) or m.jnt_actfrclimited[j]:
            # MuJoCo clamps both: the actuator's force to forcerange (times gear at the joint), then the
            # joint's total actuator force to actuatorfrcrange; the smaller bound is the torque limit.
            bounds = {}
            if m.actuator_forcelimited[a] and np.all(np.isfinite(m.actuator_forcerange[a])):
                bounds["forcerange"] = np.abs(m.actuator_forcerange[a]) * abs(gear)
            if m.jnt_actfrclimited[j]:
                bounds["actuatorfrcrange"] = np.abs(m.jnt_actfrcrange[j])
            src = min(bounds, key=lambda k: float(np.max(bounds[k])))
            lim = float(np.max(bounds[src]))
            lo_hi = bounds[src]
            if abs(float(lo_hi[0]) - float(lo_hi[1])) > 1e-12 * max(1.0, lim):
                changes.append(f"actuator '{aname}': {src} of {lo_hi[0]:g} / {lo_hi[1]:g} N·m one way / the other "
                               f"made symmetric at {lim:g} (Drake's effort limit is symmetric: pass "
                               "torque_limits= to the controller for the tighter side)")
        elif int(m.actuator_biastype[a]) == 0 and m.actuator_ctrllimited[a]:
            lim = float(np.max(np.abs(m.actuator_ctrlrange[a])) * abs(gear) * abs(m.actuator_gainprm[a, 0]))
            src = "ctrlrange x gain"
        elif m.actuator_ctrllimited[a] and abs(m.actuator_gainprm[a, 0]) > 0:
            # a position servo kp (ctrl - q) with q and ctrl in ctrlrange: at most kp x the span
            lo, hi = (float(v) for v in m.actuator_ctrlrange[a])
            lim, src = float(abs(m.actuator_gainprm[a, 0]) * (hi - lo) * abs(gear)), "kp x ctrlrange span"
        else:
            lim, src = float("inf"), "none (unlimited)"
        kind = ("motor" if int(m.actuator_biastype[a]) == 0 and int(m.actuator_gaintype[a]) == 0
                else "servo")
        actuators.append(MjcfActuator(aname, joint, lim, src, kind))
    servo = [a.name for a in actuators if a.original_tag == "servo"]
    if servo:
        changes.append(f"{len(servo)} servo actuator(s) made torque motors (gear 1): {servo}")
    srcs = sorted({a.limit_source for a in actuators})
    changes.append("torque limits from " + ", ".join(
        f"{s} ({sum(a.limit_source == s for a in actuators)})" for s in srcs))
    couplings = _couplings(mujoco, m, name, obj, changes)
    return dict(geoms=geoms, pairs=pairs, excludes=tuple(excludes), parent=parent, weld=welds, actuators=actuators,
                couplings=couplings, joints=joints)


def _couplings(mujoco, m, name, obj, changes) -> list[Coupling]:
    out = []
    qpos0 = m.qpos0
    eq_tendon = {}
    for e in range(m.neq):
        typ = int(m.eq_type[e])
        if not bool(m.eq_active0[e]):  # active="false": MuJoCo does not enforce it, nor do we
            changes.append(f"inactive equality {e} ({name(obj.mjOBJ_EQUALITY, e) or 'unnamed'}) left out")
            continue
        data = np.asarray(m.eq_data[e][:5], dtype=float)
        if typ == int(mujoco.mjtEq.mjEQ_JOINT) and m.eq_obj1id[e] >= 0 and m.eq_obj2id[e] >= 0:
            j0, j1 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            if np.any(np.abs(data[2:]) > 0):
                raise ModelError(f"<equality><joint> {name(obj.mjOBJ_JOINT, j0)}: only linear polycoef is supported")
            q0ref, q1ref = qpos0[m.jnt_qposadr[j0]], qpos0[m.jnt_qposadr[j1]]
            out.append(Coupling(name(obj.mjOBJ_JOINT, j0), name(obj.mjOBJ_JOINT, j1), float(data[1]),
                                float(q0ref + data[0] - data[1] * q1ref), "equality joint"))
        elif typ == int(mujoco.mjtEq.mjEQ_TENDON) and m.eq_obj2id[e] < 0:
            eq_tendon[int(m.eq_obj1id[e])] = float(data[0])
    for t in range(m.ntendon):
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        if num != 2 or any(int(m.wrap_type[adr + k]) != int(mujoco.mjtWrap.mjWRAP_JOINT) for k in range(2)):
            continue
        ja, jb = int(m.wrap_objid[adr]), int(m.wrap_objid[adr + 1])
        ca, cb = float(m.wrap_prm[adr]), float(m.wrap_prm[adr + 1])
        if t in eq_tendon:
            length = float(m.tendon_length0[t]) + eq_tendon[t]
            why = "equality tendon"
        elif m.tendon_limited[t]:
            lo, hi = (float(v) for v in m.tendon_range[t])
            band = max(abs(lo), abs(hi)) / min(abs(ca), abs(cb))
            if not (lo <= 0.0 <= hi and band <= COUPLING_BAND_RAD and ca * cb < 0):
                continue
            length, why = 0.5 * (lo + hi), "fixed tendon"
        else:
            continue
        # The dependent joint0 is the one with no actuator. A limited tendon over two actuated
        # joints (Adroit's T_FFJ1c) is left out: each joint has its own actuator there.
        actuated = {int(m.actuator_trnid[a, 0]) for a in range(m.nu)
                    if int(m.actuator_trntype[a]) == int(mujoco.mjtTrn.mjTRN_JOINT)}
        if why == "fixed tendon" and (ja in actuated) == (jb in actuated):
            changes.append(f"tendon '{name(obj.mjOBJ_TENDON, t)}' limits two joints that are both "
                           f"{'actuated' if ja in actuated else 'unactuated'}: not made a coupling")
            continue
        if ja in actuated and jb not in actuated:
            ja, jb, ca, cb = jb, ja, cb, ca
        # ca qa + cb qb = length  =>  qa = (-cb/ca) qb + length/ca
        tname = name(obj.mjOBJ_TENDON, t)
        out.append(Coupling(name(obj.mjOBJ_JOINT, ja), name(obj.mjOBJ_JOINT, jb), -cb / ca, length / ca,
                            f"{why} '{tname}'"))
    if out:
        changes.append(f"{len(out)} coupling(s) from the file: "
                       + ", ".join(f"{c.joint0} = {c.ratio:.4g} {c.joint1}" for c in out))
    return out


def urdf_mimics(path) -> tuple:
    """The ``<mimic>`` joints of a URDF file as Couplings ``joint = multiplier * mimicked + offset`` (none if
    the file does not parse: Drake's parser reports it)."""
    try:
        root = ElementTree.parse(path).getroot()
    except (OSError, ElementTree.ParseError):
        return ()
    out = []
    for j in root.iter("joint"):
        m = j.find("mimic")
        if m is not None:
            out.append(Coupling(j.get("name"), m.get("joint"), float(m.get("multiplier", 1.0)),
                                float(m.get("offset", 0.0)), "urdf mimic"))
    return tuple(out)
