"""Writes the hand and object model files of ``drake_grasp_models``.

The files in this folder are generated; edit the numbers here and re-run

    python models/generate_hands.py [output_dir]

so that every derived quantity (joint placement, pad offsets for exact
tangency, inertias) stays consistent. Lengths in m, masses in kg, angles in rad.

paper_hand.urdf + sphere_object.sdf
    The design of ``drake_grasp.example.paper_geometry`` (R = 0.05 m): palm top
    surface at z = -R, four fingers at azimuth 0/90/180/270 deg, two links each,
    both joint axes e_r × e_z. At q = 0 the inner face of link 1 lies in the
    plane tangent to the sphere at elevation -45 deg, link 2 at +45 deg.

three_finger_hand.urdf + cylinder_object.sdf
    Three fingers at azimuth 0/120/240 deg, three links each, grasping a vertical
    cylinder standing on a palm pad. Collision geometry is small sphere pads (one
    per link and one on the palm), each tangent to the cylinder in the nominal
    configuration ``THREE_FINGER_Q0`` (not q = 0: at q = 0 the fingers are straight
    and open outward by ``ALPHA0``).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

# The nominal (joint1, joint2, joint3) of every three-finger-hand finger: written once, in the loader.
from drake_grasp.scene import THREE_FINGER_Q0

XMLNS = 'xmlns:drake="http://drake.mit.edu"'

# Contact parameters. Drake combines two geometries as: stiffness in series
# k = ka kb / (ka + kb), mu = 2 mua mub / (mua + mub), so identical values give k / 2 and mu.
HAND_CONTACT = dict(mu=1.0, stiffness=2.0e5, hunt_crossley=1.0, relaxation_time=0.005)
OBJECT_CONTACT = dict(mu=1.0, stiffness=2.0e5, hunt_crossley=1.0, relaxation_time=0.005)

EFFORT_LIMIT = 2.0  # [N·m]
VELOCITY_LIMIT = 10.0  # [rad/s]
DAMPING = 0.005  # [N·m·s/rad]

# paper hand
PAPER_R = 0.05
PAPER_LINK_WIDTH = 0.02
PAPER_LINK_THICKNESS = 0.01
PAPER_LINK2_LENGTH = 0.06  # contact sits R from joint 2; 1 cm beyond it
PAPER_LINK_MASS = (0.03, 0.025)
PAPER_SPHERE_MASS = 0.5

# three-finger hand
TF_AZIMUTHS_DEG = (0.0, 120.0, 240.0)
TF_CYL_RADIUS = 0.03
TF_CYL_LENGTH = 0.14
TF_CYL_MASS = 0.3
TF_PALM_PAD_RADIUS = 0.01  # centred on the palm top surface (z = 0 in the palm frame)
TF_PAD_RADIUS = 0.007
TF_JOINT1_RADIAL = 0.043
TF_JOINT1_HEIGHT = 0.012
ALPHA0 = 0.3  # at q = 0 the straight finger leans outward by this angle
TF_LINK_LENGTHS = (0.04, 0.035, 0.03)
TF_LINK_MASS = (0.03, 0.025, 0.02)
TF_LINK_WIDTH = 0.016
TF_LINK_THICKNESS = 0.012


def _f(x: float) -> str:
    return f"{x:.15g}" if abs(x) > 1e-15 else "0"


def _vec(v) -> str:
    return " ".join(_f(float(x)) for x in v)


# Drake's proximity properties: (tag, key of the contact dict), in the order written.
_PROXIMITY = (("mu_dynamic", "mu"), ("mu_static", "mu"), ("point_contact_stiffness", "stiffness"),
              ("hunt_crossley_dissipation", "hunt_crossley"), ("relaxation_time", "relaxation_time"))


def _proximity(p: dict, indent: str, sdf: bool) -> str:
    """<drake:proximity_properties> from a contact dict: URDF takes each value as an attribute,
    SDF as the element's text."""
    rows = [f"{indent}<drake:proximity_properties>\n"]
    for tag, key in _PROXIMITY:
        v = _f(p[key])
        rows.append(f"{indent}  <drake:{tag}>{v}</drake:{tag}>\n" if sdf else f'{indent}  <drake:{tag} value="{v}"/>\n')
    rows.append(f"{indent}</drake:proximity_properties>\n")
    return "".join(rows)


def _box_inertia(m, lx, ly, lz):
    return (m * (ly**2 + lz**2) / 12, m * (lx**2 + lz**2) / 12, m * (lx**2 + ly**2) / 12)


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _inertial(mass, xyz, rpy_pitch, size) -> str:
    # Inertia written in the link frame (rotated here, not through <origin rpy>).
    ixx, iyy, izz = _box_inertia(mass, *size)
    R = _rot_y(rpy_pitch)
    Ilink = R @ np.diag([ixx, iyy, izz]) @ R.T
    return (
        "    <inertial>\n"
        f'      <origin xyz="{_vec(xyz)}" rpy="0 0 0"/>\n'
        f'      <mass value="{_f(mass)}"/>\n'
        f'      <inertia ixx="{_f(Ilink[0, 0])}" ixy="{_f(Ilink[0, 1])}" ixz="{_f(Ilink[0, 2])}" '
        f'iyy="{_f(Ilink[1, 1])}" iyz="{_f(Ilink[1, 2])}" izz="{_f(Ilink[2, 2])}"/>\n'
        "    </inertial>\n"
    )


def _joint(name, parent, child, xyz, rpy, lower, upper) -> str:
    return (
        f'  <joint name="{name}" type="revolute">\n'
        f'    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n'
        f'    <origin xyz="{_vec(xyz)}" rpy="{_vec(rpy)}"/>\n'
        '    <axis xyz="0 -1 0"/>\n'
        f'    <limit lower="{_f(lower)}" upper="{_f(upper)}" effort="{_f(EFFORT_LIMIT)}" '
        f'velocity="{_f(VELOCITY_LIMIT)}"/>\n'
        f'    <dynamics damping="{_f(DAMPING)}" friction="0"/>\n'
        "  </joint>\n"
    )


def _transmissions(joint_names) -> str:
    out = []
    for j in joint_names:
        out.append(
            f'  <transmission name="{j}_transmission">\n'
            "    <type>transmission_interface/SimpleTransmission</type>\n"
            f'    <joint name="{j}">\n'
            "      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>\n"
            "    </joint>\n"
            f'    <actuator name="{j}"/>\n'
            "  </transmission>\n"
        )
    return "".join(out)


def _materials() -> str:
    return (
        '  <material name="palm_grey"><color rgba="0.35 0.35 0.4 1"/></material>\n'
        '  <material name="link1_blue"><color rgba="0.2 0.45 0.8 1"/></material>\n'
        '  <material name="link2_orange"><color rgba="0.95 0.55 0.15 1"/></material>\n'
        '  <material name="link3_green"><color rgba="0.3 0.7 0.35 1"/></material>\n'
        '  <material name="pad_black"><color rgba="0.1 0.1 0.1 1"/></material>\n'
        '  <material name="knuckle_grey"><color rgba="0.6 0.6 0.6 1"/></material>\n'
    )


_LINK_MATERIALS = ("link1_blue", "link2_orange", "link3_green")


def _robot_head(name: str, comment: str, palm_z: float) -> list:
    """XML prologue, the comment, materials and the palm welded to the world at height palm_z."""
    return [
        '<?xml version="1.0"?>\n',
        comment,
        f'<robot name="{name}" {XMLNS}>\n',
        _materials(),
        '  <link name="world"/>\n',
        '  <joint name="palm_weld" type="fixed">\n'
        '    <parent link="world"/>\n'
        '    <child link="palm"/>\n'
        f'    <origin xyz="0 0 {_f(palm_z)}" rpy="0 0 0"/>\n'
        "  </joint>\n",
    ]


def _palm_box_visual(palm) -> str:
    return (
        "    <visual>\n"
        f'      <origin xyz="0 0 {_f(-palm[2] / 2)}"/>\n'
        f'      <geometry><box size="{_vec(palm)}"/></geometry>\n'
        '      <material name="palm_grey"/>\n'
        "    </visual>\n"
    )


def _urdf_collision(name: str, geometry: str, xyz: str | None = None, rpy: str | None = None) -> str:
    """A link's <collision> with the hand's contact properties; ``geometry`` is the inner element."""
    origin = ""
    if xyz is not None:
        origin = f'      <origin xyz="{xyz}"' + (f' rpy="{rpy}"' if rpy is not None else "") + "/>\n"
    return (
        f'    <collision name="{name}">\n'
        + origin
        + f"      <geometry>{geometry}</geometry>\n"
        + _proximity(HAND_CONTACT, "      ", sdf=False)
        + "    </collision>\n"
    )


def _palm_box_collision(palm) -> str:
    return _urdf_collision("palm_collision", f'<box size="{_vec(palm)}"/>', f"0 0 {_f(-palm[2] / 2)}")


def paper_hand_urdf() -> str:
    R = PAPER_R
    w, t = PAPER_LINK_WIDTH, PAPER_LINK_THICKNESS
    L1 = math.sqrt(2) * R  # joint 1 to joint 2 along the -45 deg tangent
    L2 = PAPER_LINK2_LENGTH
    s2 = 1 / math.sqrt(2)
    out = _robot_head(
        "paper_hand",
        "<!-- Generated by generate_hands.py; do not edit by hand.\n"
        "     The paper's Section VI hand (design in drake_grasp.example.paper_geometry):\n"
        f"     sphere radius R = {R} m centred at the world origin at the nominal grasp (q = 0);\n"
        "     palm top surface z = -R; finger i at azimuth v_i = 0, 90, 180, 270 deg; joint axes\n"
        "     e_r x e_z (positive angle curls inward); joint 1 at radial (sqrt2 - 1) R, z = -R;\n"
        "     joint 2 at radial sqrt2 R, z = 0. Link inner faces lie in the planes tangent to\n"
        "     the sphere at elevation -45 deg (link 1) and +45 deg (link 2).\n"
        "     Actuators (transmissions) in H's row order: finger1_joint1, finger1_joint2, ... -->\n",
        -R,
    )
    palm = (0.09, 0.09, 0.01)
    out.append(
        '  <link name="palm">\n'
        + _inertial(0.2, (0, 0, -palm[2] / 2), 0.0, palm)
        + _palm_box_visual(palm)
        + _palm_box_collision(palm)
        + "  </link>\n"
    )
    joints = []
    for i, v_deg in enumerate((0.0, 90.0, 180.0, 270.0)):
        v = math.radians(v_deg)
        f = f"finger{i + 1}"
        p_PJ1 = ((math.sqrt(2) - 1) * R * math.cos(v), (math.sqrt(2) - 1) * R * math.sin(v), 0.0)
        # Link frames equal the joint frames at q = 0: x radial outward, z up, y = -axis.
        # Box of link 1 along (1, 0, 1)/sqrt2, inner face (towards the sphere) normal (-1, 0, 1)/sqrt2.
        boxes = (
            (L1, -math.pi / 4, ((L1 / 2 + t / 2) * s2, 0.0, (L1 / 2 - t / 2) * s2)),
            (L2, -3 * math.pi / 4, ((-L2 / 2 + t / 2) * s2, 0.0, (L2 / 2 + t / 2) * s2)),
        )
        for j, (L, pitch, c) in enumerate(boxes):
            link = f"{f}_link{j + 1}"
            jname = f"{f}_joint{j + 1}"
            joints.append(jname)
            parent = "palm" if j == 0 else f"{f}_link1"
            xyz = p_PJ1 if j == 0 else (R, 0.0, R)
            rpy = (0.0, 0.0, v) if j == 0 else (0.0, 0.0, 0.0)
            out.append(_joint(jname, parent, link, xyz, rpy, -0.5, 1.5))
            size = (L, w, t)
            out.append(
                f'  <link name="{link}">\n' + _inertial(PAPER_LINK_MASS[j], c, pitch, size) + "    <visual>\n"
                f'      <origin xyz="{_vec(c)}" rpy="0 {_f(pitch)} 0"/>\n'
                f'      <geometry><box size="{_vec(size)}"/></geometry>\n'
                f'      <material name="{_LINK_MATERIALS[j]}"/>\n'
                "    </visual>\n"
                "    <visual>\n"
                f'      <origin xyz="0 0 0" rpy="{_f(math.pi / 2)} 0 0"/>\n'
                f'      <geometry><cylinder radius="0.005" length="{_f(w + 0.004)}"/></geometry>\n'
                '      <material name="knuckle_grey"/>\n'
                "    </visual>\n"
                + _urdf_collision(f"{link}_collision", f'<box size="{_vec(size)}"/>', _vec(c), f"0 {_f(pitch)} 0")
                + "  </link>\n"
            )
    out.append(_transmissions(joints))
    out.append("</robot>\n")
    return "".join(out)


def _object_sdf(model, link, comment, mass, inertia, shape_xml, rgba) -> str:
    ixx, iyy, izz = inertia
    return (
        '<?xml version="1.0"?>\n'
        f"<!-- Generated by generate_hands.py; do not edit by hand. {comment} -->\n"
        f'<sdf version="1.9" {XMLNS}>\n'
        f'  <model name="{model}">\n'
        f'    <link name="{link}">\n'
        "      <inertial>\n"
        f"        <mass>{_f(mass)}</mass>\n"
        f"        <inertia><ixx>{_f(ixx)}</ixx><ixy>0</ixy><ixz>0</ixz><iyy>{_f(iyy)}</iyy>"
        f"<iyz>0</iyz><izz>{_f(izz)}</izz></inertia>\n"
        "      </inertial>\n"
        '      <visual name="visual">\n'
        f"        <geometry>{shape_xml}</geometry>\n"
        f"        <material><diffuse>{rgba}</diffuse></material>\n"
        "      </visual>\n"
        '      <collision name="collision">\n'
        f"        <geometry>{shape_xml}</geometry>\n"
        + _proximity(OBJECT_CONTACT, "        ", sdf=True)
        + "      </collision>\n"
        "    </link>\n"
        "  </model>\n"
        "</sdf>\n"
    )


def sphere_object_sdf() -> str:
    m, R = PAPER_SPHERE_MASS, PAPER_R
    i = 0.4 * m * R**2
    return _object_sdf(
        "sphere_object",
        "sphere",
        f"Solid sphere, R = {R} m, m = {m} kg, body frame at its centre (a free body).",
        m,
        (i, i, i),
        f"<sphere><radius>{_f(R)}</radius></sphere>",
        "0.85 0.2 0.2 0.6",
    )


def cylinder_object_sdf() -> str:
    m, r, h = TF_CYL_MASS, TF_CYL_RADIUS, TF_CYL_LENGTH
    ixx = m * (3 * r**2 + h**2) / 12
    return _object_sdf(
        "cylinder_object",
        "cylinder",
        f"Solid cylinder along its z axis, radius {r} m, length {h} m, m = {m} kg, frame at its centre.",
        m,
        (ixx, ixx, 0.5 * m * r**2),
        f"<cylinder><radius>{_f(r)}</radius><length>{_f(h)}</length></cylinder>",
        "0.2 0.6 0.85 0.6",
    )


def three_finger_design() -> dict:
    """Nominal geometry of the three-finger hand in the finger plane (r radial, z up; palm frame)."""
    z_obj = TF_PALM_PAD_RADIUS + TF_CYL_LENGTH / 2  # cylinder centre above the palm top
    pads = []  # per link: (s along link, inward offset d) in the link frame
    theta = -ALPHA0
    r, z = TF_JOINT1_RADIAL, TF_JOINT1_HEIGHT
    joints_rz = []
    for L, q in zip(TF_LINK_LENGTHS, THREE_FINGER_Q0, strict=True):
        theta += q  # inward lean of this link from vertical
        joints_rz.append((r, z, theta))
        s = L / 2
        # pad centre r_c = r - s sin(theta) - d cos(theta) must be R_cyl + r_pad (tangent to the side)
        d = (r - s * math.sin(theta) - TF_CYL_RADIUS - TF_PAD_RADIUS) / math.cos(theta)
        z_pad = z + s * math.cos(theta) - d * math.sin(theta)
        pads.append((s, d, z_pad))
        r, z = r - L * math.sin(theta), z + L * math.cos(theta)
    return dict(z_obj=z_obj, pads=pads, joints_rz=joints_rz, tip_rz=(r, z))


def three_finger_hand_urdf() -> str:
    des = three_finger_design()
    w, t = TF_LINK_WIDTH, TF_LINK_THICKNESS
    q0 = ", ".join(_f(q) for q in THREE_FINGER_Q0)
    out = _robot_head(
        "three_finger_hand",
        "<!-- Generated by generate_hands.py; do not edit by hand.\n"
        "     A three-finger whole-hand gripper (3 fingers at azimuth 0/120/240 deg, 3 revolute joints\n"
        "     each, axes e_r x e_z, positive angle curls inward) holding a vertical cylinder\n"
        f"     (radius {TF_CYL_RADIUS} m, length {TF_CYL_LENGTH} m) that stands on a palm pad. The\n"
        "     cylinder centre is the world origin at the nominal grasp; the palm top is\n"
        f"     z = {_f(-des['z_obj'])} m.\n"
        f"     Nominal joint angles (every finger): (joint1, joint2, joint3) = ({q0}) rad; at q = 0\n"
        f"     the fingers are straight and lean outward by {ALPHA0} rad. Collision geometry: one sphere\n"
        f"     pad (radius {TF_PAD_RADIUS} m) per link and one on the palm (radius {TF_PALM_PAD_RADIUS} m),\n"
        "     each tangent to the cylinder at the nominal grasp; link and palm boxes collide too but\n"
        "     keep millimetres of clearance there. Actuators: finger1_joint1, finger1_joint2, ... -->\n",
        -des["z_obj"],
    )
    palm = (0.13, 0.13, 0.012)
    out.append(
        '  <link name="palm">\n'
        + _inertial(0.25, (0, 0, -palm[2] / 2), 0.0, palm)
        + _palm_box_visual(palm)
        + "    <visual>\n"
        f'      <geometry><sphere radius="{_f(TF_PALM_PAD_RADIUS)}"/></geometry>\n'
        '      <material name="pad_black"/>\n'
        "    </visual>\n"
        + _urdf_collision("palm_pad", f'<sphere radius="{_f(TF_PALM_PAD_RADIUS)}"/>')
        + _palm_box_collision(palm)
    )
    for v_deg in TF_AZIMUTHS_DEG:  # knuckle blocks (visual only)
        v = math.radians(v_deg)
        c = (TF_JOINT1_RADIAL * math.cos(v), TF_JOINT1_RADIAL * math.sin(v), TF_JOINT1_HEIGHT / 2)
        out.append(
            "    <visual>\n"
            f'      <origin xyz="{_vec(c)}" rpy="0 0 {_f(v)}"/>\n'
            f'      <geometry><box size="0.014 {_f(w)} {_f(TF_JOINT1_HEIGHT)}"/></geometry>\n'
            '      <material name="knuckle_grey"/>\n'
            "    </visual>\n"
        )
    out.append("  </link>\n")
    joints = []
    for i, v_deg in enumerate(TF_AZIMUTHS_DEG):
        v = math.radians(v_deg)
        f = f"finger{i + 1}"
        for j, L in enumerate(TF_LINK_LENGTHS):
            link = f"{f}_link{j + 1}"
            jname = f"{f}_joint{j + 1}"
            joints.append(jname)
            if j == 0:
                parent = "palm"
                xyz = (TF_JOINT1_RADIAL * math.cos(v), TF_JOINT1_RADIAL * math.sin(v), TF_JOINT1_HEIGHT)
                rpy = (0.0, ALPHA0, v)  # Rz(v) Ry(alpha0): lean outward at q = 0
            else:
                parent = f"{f}_link{j}"
                xyz = (0.0, 0.0, TF_LINK_LENGTHS[j - 1])
                rpy = (0.0, 0.0, 0.0)
            out.append(_joint(jname, parent, link, xyz, rpy, -0.6, 1.6))
            s, d, _ = des["pads"][j]
            size = (t, w, L)
            c = (0.0, 0.0, L / 2)
            out.append(
                f'  <link name="{link}">\n' + _inertial(TF_LINK_MASS[j], c, 0.0, size) + "    <visual>\n"
                f'      <origin xyz="{_vec(c)}"/>\n'
                f'      <geometry><box size="{_vec(size)}"/></geometry>\n'
                f'      <material name="{_LINK_MATERIALS[j]}"/>\n'
                "    </visual>\n"
                "    <visual>\n"
                f'      <origin xyz="0 0 0" rpy="{_f(math.pi / 2)} 0 0"/>\n'
                f'      <geometry><cylinder radius="0.0065" length="{_f(w + 0.004)}"/></geometry>\n'
                '      <material name="knuckle_grey"/>\n'
                "    </visual>\n"
                "    <visual>\n"
                f'      <origin xyz="{_vec((-d, 0.0, s))}"/>\n'
                f'      <geometry><sphere radius="{_f(TF_PAD_RADIUS)}"/></geometry>\n'
                '      <material name="pad_black"/>\n'
                "    </visual>\n"
                + _urdf_collision(f"{link}_pad", f'<sphere radius="{_f(TF_PAD_RADIUS)}"/>', _vec((-d, 0.0, s)))
                + _urdf_collision(f"{link}_collision", f'<box size="{_vec(size)}"/>', _vec(c))
                + "  </link>\n"
            )
    out.append(_transmissions(joints))
    out.append("</robot>\n")
    return "".join(out)


def main(out_dir: Path) -> None:
    files = {
        "paper_hand.urdf": paper_hand_urdf(),
        "sphere_object.sdf": sphere_object_sdf(),
        "three_finger_hand.urdf": three_finger_hand_urdf(),
        "cylinder_object.sdf": cylinder_object_sdf(),
    }
    for name, text in files.items():
        (out_dir / name).write_text(text)
        print(f"wrote {out_dir / name}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent)
