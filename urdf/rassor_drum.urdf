<?xml version="1.0"?>
<!--
  RASSOR 40 %-scale lifting arm + bucket drum with REAL rigid bodies (not the point masses of
  Greene et al.'s Table 1; urdf/rassor.urdf is that one). Same conventions as urdf/rassor.urdf,
  which rassor-pin checks when it loads a URDF:
  * World z up, gravity along -z; the magnitude g is given when loading (lunar 1.65 m/s^2).
  * Both joints `revolute` about the world -y axis (a positive angle lifts the arm); q1 = 0:
    arm horizontal along +x; q2 = 0: the drum's centre of mass on the arm's line, pointing
    away from the pivot (so G1, G2, p3 > 0). The joint axis is the y axis of the drum frame.
  * Friction: <dynamics damping="f_v" friction="f_s"/> of each joint (Table 1 values).

  Bodies (a1 = 0.3 m between the joint axes):
  * arm: a 4 kg box rod 0.30 x 0.04 x 0.05 m centred at x = 0.15 m, plus the drum motor, a
    fixed link `drum_motor`: a 1 kg solid cylinder (r 0.04 m, length 0.08 m, axis y) centred on
    the drum axis. Known: m1 = 5 kg, m1*lc1 = 4*0.15 + 1*0.3 = 0.9 kg m,
    I1 = 4*0.15^2 + 4/12*(0.30^2 + 0.05^2) + 1*0.3^2 + 1/2*1*0.04^2 = 0.21163333 kg m^2.
  * drum (the empty bucket drum, known): a thin cylindrical shell, m_ex = 5 kg, radius
    r = 0.15 m, length L = 0.3 m, centred ON its axis: I_axis = iyy = m r^2 = 0.1125,
    ixx = izz = 1/2 m r^2 + m L^2/12 = 0.09375 kg m^2; first moment 0.
  * regolith (unknown; link `regolith`, fixed to the drum): a 3 kg compact lump, a solid box
    0.06 (radial, x) x 0.28 (axial, y) x 0.10 (tangential, z) m centred at x = 0.10 m from the
    drum axis (inside the drum: its far corners are 0.139 m from the axis). In the paper's
    trajectory q1 + q2 stays near -pi/2, so +x of the drum points down: the lump lies low in
    the drum. Inertia about its centre: ixx = 3/12*(0.28^2 + 0.10^2) = 0.0221,
    iyy = 3/12*(0.06^2 + 0.10^2) = 0.0034, izz = 3/12*(0.06^2 + 0.28^2) = 0.0205 kg m^2.
  Then m2 = 8 kg, h2 = m2 a2 = 0.3 kg m (a2 = 0.0375 m), I2 = 0.1125 + 0.0034 + 3*0.1^2
  = 0.1459 kg m^2 and (g = 1.65)
  theta = [p1, p2, p3, G1, G2, fv1, fv2, fs1, fs2]
        = [I1 + I2 + m2 a1^2, I2, a1 h2, g (m1 lc1 + m2 a1), g h2, ...]
        = [1.07753333, 0.1459, 0.09, 5.445, 0.495, 1.3, 1.1, 0.2, 0.4].
  Eq. (17) gives G2^2/(p2 g^2) - m_ex = 0.3^2/0.1459 - 5 = -4.38 kg here: it assumes
  p2 = m2 a2^2, which no drum with real inertia satisfies.
-->
<robot name="rassor_drum">
  <material name="chassis"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="arm_orange"><color rgba="0.95 0.45 0.10 1"/></material>
  <material name="drum_blue"><color rgba="0.15 0.35 0.85 0.5"/></material>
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
    <limit lower="-1.5708" upper="1.5708" effort="40" velocity="2"/>
    <dynamics damping="1.3" friction="0.2"/>
  </joint>

  <link name="arm">
    <inertial>
      <origin xyz="0.15 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.00136666666667" ixy="0" ixz="0" iyy="0.0308333333333" iyz="0"
               izz="0.0305333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0.2 0" rpy="0 0 0"/>
      <geometry><box size="0.30 0.04 0.05"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0.15 0.2 0" rpy="0 0 0"/>
      <geometry><box size="0.30 0.04 0.05"/></geometry>
    </collision>
  </link>

  <joint name="drum_motor_joint" type="fixed">
    <parent link="arm"/>
    <child link="drum_motor"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
  </joint>

  <link name="drum_motor">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.000933333333333" ixy="0" ixz="0" iyy="0.0008" iyz="0"
               izz="0.000933333333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0.2 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.08"/></geometry>
      <material name="chassis"/>
    </visual>
  </link>

  <joint name="drum_joint" type="revolute">
    <parent link="arm"/>
    <child link="drum"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-6.2832" upper="6.2832" effort="20" velocity="4"/>
    <dynamics damping="1.1" friction="0.4"/>
  </joint>

  <link name="drum">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.09375" ixy="0" ixz="0" iyy="0.1125" iyz="0" izz="0.09375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.15" length="0.3"/></geometry>
      <material name="drum_blue"/>
    </visual>
    <visual>
      <!-- a stripe on the drum so its rotation is visible -->
      <origin xyz="0.145 0 0" rpy="0 0 0"/>
      <geometry><box size="0.01 0.31 0.03"/></geometry>
      <material name="arm_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.15" length="0.3"/></geometry>
    </collision>
  </link>

  <joint name="regolith_joint" type="fixed">
    <parent link="drum"/>
    <child link="regolith"/>
    <origin xyz="0.10 0 0" rpy="0 0 0"/>
  </joint>

  <link name="regolith">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.0221" ixy="0" ixz="0" iyy="0.0034" iyz="0" izz="0.0205"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.06 0.28 0.10"/></geometry>
      <material name="regolith_grey"/>
    </visual>
  </link>
</robot>
