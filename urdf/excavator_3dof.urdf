<?xml version="1.0"?>
<!--
  A small (about 2-tonne class) excavator's digging arm: boom, stick and bucket, three actuated
  revolute joints about parallel horizontal axes, with the bucket's load as its own fixed link
  `payload`. The upper structure (cab and swing) is fixed to the world; it carries no mass the
  arm can feel.

  Conventions:
  * World frame z up, x forward; gravity along -z. A URDF cannot set gravity: this arm is meant
    for Earth, g = 9.80665 m/s^2, to be given when loading (the command-line option gravity = 9.80665).
  * Every joint turns about the world -y axis, so a positive angle lifts (boom), or curls
    upward (stick, bucket). q = 0 (inside every joint's limits): boom along +x, stick and bucket in line with it.
  * Lengths: boom 1.8 m (pin to pin), stick 1.0 m, bucket 0.5 m pin to teeth.
  * Masses: boom 95 kg, stick 45 kg, bucket 30 kg, payload 60 kg of soil (about 0.037 m^3 at
    1600 kg/m^3). Centres of mass lie off the pin-to-pin lines (a boom is bent, a bucket is
    curved), which the paper's 9-parameter model cannot express and the base parameters can.
  * Inertias: slender bars for boom and stick, a box for the bucket and the soil lump, about
    each link's centre of mass.
  * Limits: hydraulic cylinders give ranges of about 100-130 degrees, a few kN*m of torque
    (the boom at full reach holds about 4.5 kN*m of gravity torque with a full bucket) and
    about 1 rad/s.
  * Friction: <dynamics damping="f_v" friction="f_s"/> of each joint (cylinder seals).
-->
<robot name="excavator_3dof">
  <material name="cab_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="boom_yellow"><color rgba="0.95 0.75 0.10 1"/></material>
  <material name="bucket_dark"><color rgba="0.20 0.20 0.22 1"/></material>
  <material name="soil_brown"><color rgba="0.45 0.33 0.22 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="-0.4 0 0.45" rpy="0 0 0"/>
      <geometry><box size="1.4 1.2 0.9"/></geometry>
      <material name="cab_grey"/>
    </visual>
  </link>

  <joint name="boom_joint" type="revolute">
    <parent link="base_link"/>
    <child link="boom"/>
    <origin xyz="0.3 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.9" upper="1.1" effort="9000" velocity="0.8"/>
    <dynamics damping="60" friction="120"/>
  </joint>

  <link name="boom">
    <inertial>
      <origin xyz="0.85 0 0.12" rpy="0 0 0"/>
      <mass value="95.0"/>
      <inertia ixx="0.6" ixy="0" ixz="0" iyy="26.0" iyz="0" izz="25.8"/>
    </inertial>
    <visual>
      <origin xyz="0.9 0 0.1" rpy="0 0 0"/>
      <geometry><box size="1.9 0.18 0.22"/></geometry>
      <material name="boom_yellow"/>
    </visual>
  </link>

  <joint name="stick_joint" type="revolute">
    <parent link="boom"/>
    <child link="stick"/>
    <origin xyz="1.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.5" upper="0.3" effort="5000" velocity="1.0"/>
    <dynamics damping="40" friction="60"/>
  </joint>

  <link name="stick">
    <inertial>
      <origin xyz="0.48 0 -0.04" rpy="0 0 0"/>
      <mass value="45.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="4.1" iyz="0" izz="4.0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <geometry><box size="1.1 0.14 0.16"/></geometry>
      <material name="boom_yellow"/>
    </visual>
  </link>

  <joint name="bucket_joint" type="revolute">
    <parent link="stick"/>
    <child link="bucket"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.2" upper="0.6" effort="2500" velocity="1.2"/>
    <dynamics damping="15" friction="25"/>
  </joint>

  <link name="bucket">
    <inertial>
      <origin xyz="0.26 0 0.07" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="0.9" ixy="0" ixz="0" iyy="0.8" iyz="0" izz="1.1"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.5 0.55 0.32"/></geometry>
      <material name="bucket_dark"/>
    </visual>
  </link>

  <joint name="payload_joint" type="fixed">
    <parent link="bucket"/>
    <child link="payload"/>
    <origin xyz="0.22 0 0.1" rpy="0 0 0"/>
  </joint>

  <link name="payload">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="60.0"/>
      <!-- a 0.3 x 0.45 x 0.25 m lump: I = m/12 (b^2 + c^2) -->
      <inertia ixx="1.325" ixy="0" ixz="0" iyy="0.7625" iyz="0" izz="1.4625"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.45 0.25"/></geometry>
      <material name="soil_brown"/>
    </visual>
  </link>
</robot>
