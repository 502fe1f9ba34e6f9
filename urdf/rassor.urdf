<?xml version="1.0"?>
<!--
  RASSOR 40 %-scale lifting arm + bucket-drum excavator, in the point-mass form of
  Greene, DuPuis, Cloud & Dixon, "Simultaneous trajectory tracking control and online mass
  estimation for a regolith excavating robot via integral concurrent learning", Table 1.

  Conventions (rassor-pin checks all of them when it loads a URDF):
  * World frame z up; gravity along -z (ROS convention). A URDF cannot set gravity: the
    magnitude g is given when loading (default lunar 1.65 m/s^2).
  * Both joints are `revolute` (not `continuous`) about the world -y axis, so a positive
    angle lifts the arm: with the arm along +x at q1 = 0 the potential energy is
    V = G1 sin(q1) + G2 sin(q1 + q2) and the gravity torque has the paper's cos form (eq. 4)
    G = [G1 cos q1 + G2 cos(q1 + q2), G2 cos(q1 + q2)] with G1, G2 > 0.
  * q1 = 0: arm horizontal, pointing along +x. q2 = 0: the drum's centre of mass lies on the
    arm's line, pointing away from the arm's pivot (so p3 = m2 a1 a2 > 0).
  * Point masses: m1 = 5 kg at the arm's tip (a1 = 0.3 m, on the drum axis); the empty drum
    m_ex = 5 kg and the regolith m_reg = 3 kg both at a2 = 0.092 m from the drum axis, so
    m2 = m_ex + m_reg = 8 kg sits at a2 as in the paper. The regolith is its own link
    (`regolith`, fixed joint), so m_ex and m_reg are both recoverable from this file.
  * Friction: <dynamics damping="f_v" friction="f_s"/> of each joint (Table 1).
  Table 1 then gives theta = [p1, p2, p3, G1, G2, fv1, fv2, fs1, fs2]
                           = [1.237712, 0.067712, 0.2208, 6.435, 1.2144, 1.3, 1.1, 0.2, 0.4].
  Visual geometry (box arm, cylinder drum, base) carries no mass.
-->
<robot name="rassor">
  <material name="chassis"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="arm_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <material name="drum_blue"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="regolith_grey"><color rgba="0.45 0.40 0.35 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.5 0.3 0.24"/></geometry>
      <material name="chassis"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry><box size="0.5 0.3 0.24"/></geometry>
    </collision>
  </link>

  <joint name="arm_joint" type="revolute">
    <parent link="base_link"/>
    <child link="arm"/>
    <origin xyz="0 0 0.45" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5236" upper="2.618" effort="80" velocity="2"/>
    <dynamics damping="1.3" friction="0.2"/>
  </joint>

  <link name="arm">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0.2 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.04 0.05"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0.15 0.2 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.04 0.05"/></geometry>
    </collision>
  </link>

  <joint name="drum_joint" type="revolute">
    <parent link="arm"/>
    <child link="drum"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="80" velocity="4"/>
    <dynamics damping="1.1" friction="0.4"/>
  </joint>

  <link name="drum">
    <inertial>
      <origin xyz="0.092 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.3"/></geometry>
      <material name="drum_blue"/>
    </visual>
    <visual>
      <!-- a stripe on the drum so its rotation is visible -->
      <origin xyz="0.13 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.31 0.03"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.3"/></geometry>
    </collision>
  </link>

  <joint name="regolith_joint" type="fixed">
    <parent link="drum"/>
    <child link="regolith"/>
    <origin xyz="0.092 0 0" rpy="0 0 0"/>
  </joint>

  <link name="regolith">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.045"/></geometry>
      <material name="regolith_grey"/>
    </visual>
  </link>
</robot>
