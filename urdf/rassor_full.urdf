<?xml version="1.0"?>
<!--
  The whole RASSOR excavator (40 %-scale model): a chassis on four wheels with a front and a
  rear arm, each lifting a bucket drum that holds its own regolith: four actuated revolute
  joints, in Pinocchio's order front_arm_joint, front_drum_joint, rear_arm_joint,
  rear_drum_joint.

  Conventions:
  * The chassis is fixed to the world (a fixed-base model, for now); the wheels are fixed links
    that only show the robot in meshcat (their masses cannot move).
  * World frame z up, x forward; gravity along -z. A URDF cannot set gravity: it is given when
    loading (the paper's lunar 1.65 m/s^2).
  * Each arm is the paper's arm (Greene et al., Table 1): m1 = 5 kg at the arm's tip,
    a1 = 0.3 m; an empty drum m_ex = 5 kg and its regolith m_reg = 3 kg (links
    `front_regolith`, `rear_regolith`, fixed to their drums) both at a2 = 0.092 m from the drum
    axis; friction <dynamics damping="f_v" friction="f_s"/> of Table 1. Point masses, as in
    urdf/rassor.urdf, so each arm alone has Table 1's
    theta = [1.237712, 0.067712, 0.2208, 6.435, 1.2144, 1.3, 1.1, 0.2, 0.4] at g = 1.65.
  * The front arm points along +x at q = 0, the rear arm along -x (its joint frame is turned
    by pi about z); in both, a positive arm angle lifts the drum, as in urdf/rassor.urdf.
  * Visual geometry (chassis box, wheels, twin arm bars, drums with a stripe, regolith
    spheres) carries no mass.
-->
<robot name="rassor_full">
  <material name="chassis"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="wheel_black"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="arm_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <material name="drum_blue"><color rgba="0.15 0.35 0.85 1"/></material>
  <material name="regolith_grey"><color rgba="0.45 0.40 0.35 1"/></material>

  <link name="chassis">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="40.0"/>
      <inertia ixx="0.47" ixy="0" ixz="0" iyy="1.07" iyz="0" izz="1.33"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><box size="0.6 0.4 0.2"/></geometry>
      <material name="chassis"/>
    </visual>
  </link>

  <joint name="wheel_front_left_joint" type="fixed">
    <parent link="chassis"/>
    <child link="wheel_front_left"/>
    <origin xyz="0.2 0.27 0.15" rpy="0 0 0"/>
  </joint>

  <link name="wheel_front_left">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.0225" iyz="0" izz="0.012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.1"/></geometry>
      <material name="wheel_black"/>
    </visual>
  </link>

  <joint name="wheel_front_right_joint" type="fixed">
    <parent link="chassis"/>
    <child link="wheel_front_right"/>
    <origin xyz="0.2 -0.27 0.15" rpy="0 0 0"/>
  </joint>

  <link name="wheel_front_right">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.0225" iyz="0" izz="0.012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.1"/></geometry>
      <material name="wheel_black"/>
    </visual>
  </link>

  <joint name="wheel_rear_left_joint" type="fixed">
    <parent link="chassis"/>
    <child link="wheel_rear_left"/>
    <origin xyz="-0.2 0.27 0.15" rpy="0 0 0"/>
  </joint>

  <link name="wheel_rear_left">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.0225" iyz="0" izz="0.012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.1"/></geometry>
      <material name="wheel_black"/>
    </visual>
  </link>

  <joint name="wheel_rear_right_joint" type="fixed">
    <parent link="chassis"/>
    <child link="wheel_rear_right"/>
    <origin xyz="-0.2 -0.27 0.15" rpy="0 0 0"/>
  </joint>

  <link name="wheel_rear_right">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.012" ixy="0" ixz="0" iyy="0.0225" iyz="0" izz="0.012"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.1"/></geometry>
      <material name="wheel_black"/>
    </visual>
  </link>

  <joint name="front_arm_joint" type="revolute">
    <parent link="chassis"/>
    <child link="front_arm"/>
    <origin xyz="0.3 0 0.35" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5236" upper="2.618" effort="80" velocity="2"/>
    <dynamics damping="1.3" friction="0.2"/>
  </joint>

  <link name="front_arm">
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
    <visual>
      <origin xyz="0.15 -0.2 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.04 0.05"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <joint name="front_drum_joint" type="revolute">
    <parent link="front_arm"/>
    <child link="front_drum"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="80" velocity="4"/>
    <dynamics damping="1.1" friction="0.4"/>
  </joint>

  <link name="front_drum">
    <inertial>
      <origin xyz="0.092 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.36"/></geometry>
      <material name="drum_blue"/>
    </visual>
    <visual>
      <!-- a stripe on the drum so its rotation is visible -->
      <origin xyz="0.13 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.37 0.03"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <joint name="front_regolith_joint" type="fixed">
    <parent link="front_drum"/>
    <child link="front_regolith"/>
    <origin xyz="0.092 0 0" rpy="0 0 0"/>
  </joint>

  <link name="front_regolith">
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

  <joint name="rear_arm_joint" type="revolute">
    <parent link="chassis"/>
    <child link="rear_arm"/>
    <origin xyz="-0.3 0 0.35" rpy="0 0 3.141592653589793"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.5236" upper="2.618" effort="80" velocity="2"/>
    <dynamics damping="1.3" friction="0.2"/>
  </joint>

  <link name="rear_arm">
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
    <visual>
      <origin xyz="0.15 -0.2 0" rpy="0 0 0"/>
      <geometry><box size="0.36 0.04 0.05"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <joint name="rear_drum_joint" type="revolute">
    <parent link="rear_arm"/>
    <child link="rear_drum"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="80" velocity="4"/>
    <dynamics damping="1.1" friction="0.4"/>
  </joint>

  <link name="rear_drum">
    <inertial>
      <origin xyz="0.092 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.15" length="0.36"/></geometry>
      <material name="drum_blue"/>
    </visual>
    <visual>
      <!-- a stripe on the drum so its rotation is visible -->
      <origin xyz="0.13 0 0" rpy="0 0 0"/>
      <geometry><box size="0.05 0.37 0.03"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <joint name="rear_regolith_joint" type="fixed">
    <parent link="rear_drum"/>
    <child link="rear_regolith"/>
    <origin xyz="0.092 0 0" rpy="0 0 0"/>
  </joint>

  <link name="rear_regolith">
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
