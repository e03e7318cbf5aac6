<!--
  vt-gym: the two DIGIT-carrying fingers of the Franka hand.
  This fragment replaces the stock Panda fingers; vt_gym.sim.robot appends it to pybullet_data's panda.urdf
  (whose arm and hand meshes are read from pybullet_data at run time, not copied here).

  Frames (hand frame: +z along the approach direction, fingers slide along +/-y):
  - panda_finger_jointN: prismatic, q in [0, 0.04] m (Franka hand: 80 mm stroke, datasheet).
    The gel surfaces lie at y = +/- q, so the gripper width (gel-to-gel distance) is q1 + q2.
  - digit_*_housing: the DIGIT body, 22 x 18 x 62 mm box behind the gel (DIGIT: about 20 x 27 x 18 mm, Lambeta 2020,
    lengthened here to also stand for the Panda finger it is mounted on). Its 0.4 kg is the finger's effective
    moving mass: finger, DIGIT (about 20 g) and the reflected inertia of the hand's geared drive; it also keeps the
    explicit finger-force law of vt_gym.sim.robot stable at the 1/120 s physics step.
  - digit_*_gel_pad: the 24 x 18 mm elastomer pad, 3 mm thick; its contact stiffness (set at load time from the
    task spec) makes it give under load like the real gel.
  - digit_*_gel: massless marker whose frame is the sensor's gel frame: origin at the centre of the gel surface,
    +z its outward normal (towards the other finger), x along the finger (towards the tip), y across it.
    The gel centre sits 0.105 m from the hand origin, at the Panda's grasp target.
-->
  <link name="digit_left_housing">
    <inertial><origin xyz="0 0.012 0.031"/><mass value="0.4"/><inertia ixx="1.6e-4" ixy="0" ixz="0" iyy="1.6e-4" iyz="0" izz="4e-5"/></inertial>
    <visual><origin xyz="0 0.012 0.031"/><geometry><box size="0.022 0.018 0.062"/></geometry><material name="digit_grey"><color rgba="0.25 0.25 0.28 1"/></material></visual>
    <collision><origin xyz="0 0.012 0.031"/><geometry><box size="0.022 0.018 0.062"/></geometry></collision>
  </link>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/><child link="digit_left_housing"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/><axis xyz="0 1 0"/>
    <limit effort="70" lower="0.0" upper="0.04" velocity="0.2"/>
  </joint>
  <link name="digit_left_gel_pad">
    <inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><geometry><box size="0.018 0.003 0.024"/></geometry><material name="gel"><color rgba="0.85 0.85 0.9 1"/></material></visual>
    <collision><geometry><box size="0.018 0.003 0.024"/></geometry></collision>
  </link>
  <joint name="digit_left_gel_pad_joint" type="fixed">
    <parent link="digit_left_housing"/><child link="digit_left_gel_pad"/><origin rpy="0 0 0" xyz="0 0.0015 0.0466"/>
  </joint>
  <link name="digit_left_gel">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="digit_left_gel_joint" type="fixed">
    <parent link="digit_left_housing"/><child link="digit_left_gel"/>
    <origin rpy="0 -1.5707963267948966 1.5707963267948966" xyz="0 0 0.0466"/>
  </joint>

  <link name="digit_right_housing">
    <inertial><origin xyz="0 -0.012 0.031"/><mass value="0.4"/><inertia ixx="1.6e-4" ixy="0" ixz="0" iyy="1.6e-4" iyz="0" izz="4e-5"/></inertial>
    <visual><origin xyz="0 -0.012 0.031"/><geometry><box size="0.022 0.018 0.062"/></geometry><material name="digit_grey"/></visual>
    <collision><origin xyz="0 -0.012 0.031"/><geometry><box size="0.022 0.018 0.062"/></geometry></collision>
  </link>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/><child link="digit_right_housing"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/><axis xyz="0 -1 0"/>
    <limit effort="70" lower="0.0" upper="0.04" velocity="0.2"/>
  </joint>
  <link name="digit_right_gel_pad">
    <inertial><origin xyz="0 0 0"/><mass value="0.005"/><inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/></inertial>
    <visual><geometry><box size="0.018 0.003 0.024"/></geometry><material name="gel"/></visual>
    <collision><geometry><box size="0.018 0.003 0.024"/></geometry></collision>
  </link>
  <joint name="digit_right_gel_pad_joint" type="fixed">
    <parent link="digit_right_housing"/><child link="digit_right_gel_pad"/><origin rpy="0 0 0" xyz="0 -0.0015 0.0466"/>
  </joint>
  <link name="digit_right_gel">
    <inertial><mass value="0.0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
  </link>
  <joint name="digit_right_gel_joint" type="fixed">
    <parent link="digit_right_housing"/><child link="digit_right_gel"/>
    <origin rpy="0 -1.5707963267948966 -1.5707963267948966" xyz="0 0 0.0466"/>
  </joint>
