<mujoco model="user_hand">
  <!-- A small user-made MJCF hand (palm, two fingers and a thumb of three hinges, position servos with
       forcerange, a joint equality with an offset): tests/test_hands.py varies it. -->
  <compiler angle="radian"/>
  <option gravity="0 0 -9.81"/>
  
  <worldbody>
    <body name="palm" pos="0 0 0.3">
      <joint name="WRJ0" type="hinge" axis="0 1 0" range="-0.5 0.5"/>
      <inertial pos="0.011 0 0.05" mass="0.3" diaginertia="1e-4 1e-4 1e-4"/>
      <geom name="palm_g" type="box" size="0.045 0.0111 0.05" pos="0.011 0 0.05" contype="2" conaffinity="1"/>
      <geom name="palm_visual" type="sphere" size="0.005" pos="0.011 -0.02 0.05" contype="0" conaffinity="0"/>
      
    <body name="FF1" pos="-0.01 0 0.1">
      <joint name="FFJ3" type="hinge" axis="1 0 0" range="-0.2 1.6"/>
      <geom name="FF_g1" type="capsule" size="0.008" fromto="0 0 0 0 0 0.04" contype="1" conaffinity="0"/>
      <body name="FF2" pos="0 0 0.04">
        <joint name="FFJ2" type="hinge" axis="1 0 0" range="0 1.6"/>
        <geom name="FF_g2" type="capsule" size="0.008" fromto="0 0 0 0 0 0.03" contype="1" conaffinity="0"/>
        <body name="FF3" pos="0 0 0.03">
          <joint name="FFJ1" type="hinge" axis="1 0 0" range="0 1.6"/>
          <geom name="FF_g3" type="capsule" size="0.008" fromto="0 0 0 0 0 0.025" contype="1" conaffinity="0"/>
        </body>
      </body>
    </body>
      
    <body name="MF1" pos="0.032 0 0.1">
      <joint name="MFJ3" type="hinge" axis="1 0 0" range="-0.2 1.6"/>
      <geom name="MF_g1" type="capsule" size="0.008" fromto="0 0 0 0 0 0.04" contype="1" conaffinity="0"/>
      <body name="MF2" pos="0 0 0.04">
        <joint name="MFJ2" type="hinge" axis="1 0 0" range="0 1.6"/>
        <geom name="MF_g2" type="capsule" size="0.008" fromto="0 0 0 0 0 0.03" contype="1" conaffinity="0"/>
        <body name="MF3" pos="0 0 0.03">
          <joint name="MFJ1" type="hinge" axis="1 0 0" range="0 1.6"/>
          <geom name="MF_g3" type="capsule" size="0.008" fromto="0 0 0 0 0 0.025" contype="1" conaffinity="0"/>
        </body>
      </body>
    </body>
      
    <body name="TH1" pos="0.011 0 0.0">
      <joint name="THJ3" type="hinge" axis="-1 0 0" range="-0.2 1.6"/>
      <geom name="TH_g1" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.04" contype="1" conaffinity="0"/>
      <body name="TH2" pos="0 0 -0.04">
        <joint name="THJ2" type="hinge" axis="-1 0 0" range="0 1.6"/>
        <geom name="TH_g2" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.03" contype="1" conaffinity="0"/>
        <body name="TH3" pos="0 0 -0.03">
          <joint name="THJ1" type="hinge" axis="-1 0 0" range="0 1.6"/>
          <geom name="TH_g3" type="capsule" size="0.008" fromto="0 0 0 0 0 -0.025" contype="1" conaffinity="0"/>
        </body>
      </body>
    </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="FF_g3" geom2="MF_g3"/>
    <exclude body1="palm" body2="TH2"/>
  </contact>
  <equality><joint name="eqFF" joint1="MFJ1" joint2="MFJ2" polycoef="0.3 0.8 0 0 0"/></equality>
  <actuator>
    <position name="A_FFJ3" joint="FFJ3" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/><position name="A_FFJ2" joint="FFJ2" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/><position name="A_MFJ3" joint="MFJ3" kp="5" ctrlrange="0 1.6" forcerange="-0.5 0.5" gear="2"/><position name="A_MFJ2" joint="MFJ2" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/><position name="A_THJ3" joint="THJ3" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/><position name="A_THJ2" joint="THJ2" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/><position name="A_THJ1" joint="THJ1" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/><position name="A_WRJ0" joint="WRJ0" kp="10" ctrlrange="-0.5 0.5" forcerange="-3 3"/>
  <position name="A_FFJ1" joint="FFJ1" kp="5" ctrlrange="0 1.6" forcerange="-0.8 0.8"/></actuator>
</mujoco>
