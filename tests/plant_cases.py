"""Helpers for tests on the built-in scenes (moved contexts, actuated joints)."""

import numpy as np

KIN_TOL = 1e-9  # kinematic identities (exact up to rounding)


def moved_context(scene, dp_W=(0.0, 0.0, 0.0), dq_hand=None):
    """A diagram context at q0 with the object translated by dp_W [m] and hand positions offset."""
    context = scene.create_context()
    plant, pc = scene.plant, scene.plant_context(context)
    q = scene.q0.copy()
    if dq_hand is not None:
        for index, dq in dq_hand.items():
            q[index] += dq
    plant.SetPositions(pc, q)
    X_WO = plant.GetFreeBodyPose(pc, scene.object_body)
    X_WO.set_translation(X_WO.translation() + np.asarray(dp_W))
    plant.SetFreeBodyPose(pc, scene.object_body, X_WO)
    return context


def actuated_position_indices(plant):
    return [plant.get_joint_actuator(i).joint().position_start() for i in plant.GetJointActuatorIndices()]


# A one-joint URDF for user-model tests; {transmission} is filled with TRANSMISSION or left empty.
TINY_URDF = """<?xml version="1.0"?>
<robot name="tiny" xmlns:drake="http://drake.mit.edu">
  <link name="world"/>
  <link name="pusher">
    <inertial><mass value="0.03"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.04 0.04 0.01"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.5"/><drake:mu_static value="0.5"/>
      </drake:proximity_properties></collision>
  </link>
  <joint name="slide" type="revolute"><parent link="world"/><child link="pusher"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="3"/></joint>
  <link name="ball">
    <inertial><mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/>
      </drake:proximity_properties></collision>
  </link>
  {transmission}
</robot>
"""


TRANSMISSION = """<transmission name="t"><type>transmission_interface/SimpleTransmission</type>
    <joint name="slide"/><actuator name="slide"/></transmission>"""
