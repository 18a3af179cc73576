<?xml version="1.0"?>
<!--
  tri_hand: a small three-finger hand written for grasp_planner (kinematics only, no meshes).

  Hand frame = palm frame: z is the palm normal (fingers point +z when straight),
  the palm's top face is the plane z = 0. Fingers f1, f2, f3 stand on a circle of
  radius 30 mm at 90, 210 and 330 degrees about z. Finger k has its own base frame
  (yaw = its angle): x radially outward, z up. Per finger:

    fk_abd  revolute about the radial x axis (abduction, sideways), at the base
    fk_mcp  revolute about -y (flexion: positive bends the finger toward the palm axis), 10 mm up
    fk_pip  revolute about -y (flexion), 45 mm further along the proximal link
    fk_tip  fixed frame 35 mm along the distal link: the centre of a 10 mm fingertip sphere

  Straight (q = 0) the fingertip centres are at radius 30 mm, height 90 mm.
  The pad of a fingertip faces its local -x (toward the palm axis when flexed).
-->
<robot name="tri_hand">
  <link name="palm">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.000128" ixy="0" ixz="0" iyy="0.000128" iyz="0" izz="0.000128"/>
    </inertial>
    <collision>
      <origin xyz="0 0 -0.005" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.01"/></geometry>
    </collision>
  </link>
  <!-- finger f1 at 90 degrees -->
  <joint name="f1_abd" type="revolute">
    <parent link="palm"/>
    <child link="f1_knuckle"/>
    <origin xyz="0 0.03 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="1.0" velocity="5.0"/>
  </joint>
  <link name="f1_knuckle">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="2.56e-07" ixy="0" ixz="0" iyy="2.56e-07" iyz="0" izz="2.56e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.01"/></geometry>
    </collision>
  </link>
  <joint name="f1_mcp" type="revolute">
    <parent link="f1_knuckle"/>
    <child link="f1_proximal"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.6" effort="1.5" velocity="5.0"/>
  </joint>
  <link name="f1_proximal">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="4.8e-06" ixy="0" ixz="0" iyy="4.8e-06" iyz="0" izz="4.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.045"/></geometry>
    </collision>
  </link>
  <joint name="f1_pip" type="revolute">
    <parent link="f1_proximal"/>
    <child link="f1_distal"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="1.7" effort="1.0" velocity="5.0"/>
  </joint>
  <link name="f1_distal">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="1.8e-06" ixy="0" ixz="0" iyy="1.8e-06" iyz="0" izz="1.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0175" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.035"/></geometry>
    </collision>
  </link>
  <joint name="f1_tip_joint" type="fixed">
    <parent link="f1_distal"/>
    <child link="f1_tip"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
  </joint>
  <link name="f1_tip">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="2e-07" ixy="0" ixz="0" iyy="2e-07" iyz="0" izz="2e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
  <!-- finger f2 at 210 degrees -->
  <joint name="f2_abd" type="revolute">
    <parent link="palm"/>
    <child link="f2_knuckle"/>
    <origin xyz="-0.025980762113533 -0.015 0" rpy="0 0 3.6651914291880923"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="1.0" velocity="5.0"/>
  </joint>
  <link name="f2_knuckle">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="2.56e-07" ixy="0" ixz="0" iyy="2.56e-07" iyz="0" izz="2.56e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.01"/></geometry>
    </collision>
  </link>
  <joint name="f2_mcp" type="revolute">
    <parent link="f2_knuckle"/>
    <child link="f2_proximal"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.6" effort="1.5" velocity="5.0"/>
  </joint>
  <link name="f2_proximal">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="4.8e-06" ixy="0" ixz="0" iyy="4.8e-06" iyz="0" izz="4.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.045"/></geometry>
    </collision>
  </link>
  <joint name="f2_pip" type="revolute">
    <parent link="f2_proximal"/>
    <child link="f2_distal"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="1.7" effort="1.0" velocity="5.0"/>
  </joint>
  <link name="f2_distal">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="1.8e-06" ixy="0" ixz="0" iyy="1.8e-06" iyz="0" izz="1.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0175" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.035"/></geometry>
    </collision>
  </link>
  <joint name="f2_tip_joint" type="fixed">
    <parent link="f2_distal"/>
    <child link="f2_tip"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
  </joint>
  <link name="f2_tip">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="2e-07" ixy="0" ixz="0" iyy="2e-07" iyz="0" izz="2e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
  <!-- finger f3 at 330 degrees -->
  <joint name="f3_abd" type="revolute">
    <parent link="palm"/>
    <child link="f3_knuckle"/>
    <origin xyz="0.025980762113533 -0.015 0" rpy="0 0 5.759586531581287"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="1.0" velocity="5.0"/>
  </joint>
  <link name="f3_knuckle">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="2.56e-07" ixy="0" ixz="0" iyy="2.56e-07" iyz="0" izz="2.56e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.005" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.01"/></geometry>
    </collision>
  </link>
  <joint name="f3_mcp" type="revolute">
    <parent link="f3_knuckle"/>
    <child link="f3_proximal"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5" upper="1.6" effort="1.5" velocity="5.0"/>
  </joint>
  <link name="f3_proximal">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="4.8e-06" ixy="0" ixz="0" iyy="4.8e-06" iyz="0" izz="4.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0225" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.045"/></geometry>
    </collision>
  </link>
  <joint name="f3_pip" type="revolute">
    <parent link="f3_proximal"/>
    <child link="f3_distal"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="1.7" effort="1.0" velocity="5.0"/>
  </joint>
  <link name="f3_distal">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="1.8e-06" ixy="0" ixz="0" iyy="1.8e-06" iyz="0" izz="1.8e-06"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.0175" rpy="0 0 0"/>
      <geometry><box size="0.016 0.016 0.035"/></geometry>
    </collision>
  </link>
  <joint name="f3_tip_joint" type="fixed">
    <parent link="f3_distal"/>
    <child link="f3_tip"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
  </joint>
  <link name="f3_tip">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="2e-07" ixy="0" ixz="0" iyy="2e-07" iyz="0" izz="2e-07"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.01"/></geometry>
    </collision>
  </link>
</robot>
