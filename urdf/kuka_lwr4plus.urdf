<?xml version="1.0"?>
<!--
  KUKA LWR 4+ for supple, written from published figures.

  Kinematics: standard Denavit-Hartenberg parameters, a = 0 for every joint,
    alpha = +pi/2, -pi/2, -pi/2, +pi/2, +pi/2, -pi/2, 0
    d     = 0.3105, 0, 0.40, 0, 0.39, 0, 0.078 m (to the flange)
  (../shared/PROTOCOLS.md, "KUKA LWR 4+ description"; the same figures as Gaz, Flacco and
  De Luca, "Identifying the Dynamic Model Used by the KUKA LWR: A Reverse Engineering
  Approach", ICRA 2014). A URDF joint rotates after its origin, so joint i's origin holds
  the fixed part of DH transform i-1, Tz(d) Rx(alpha), and link i's frame is DH frame i-1
  turned by q_i. The chain base -> flange is then exactly the DH product
  prod_i Rz(q_i) Tz(d_i) Rx(alpha_i).

  Limits: position +-170, 120, 170, 120, 170, 120, 170 deg; velocity 110, 110, 128, 128, 204,
  184, 184 deg/s; torque 176, 176, 100, 100, 100, 38, 38 N m (KUKA LWR 4+ specification, as
  listed in PROTOCOLS.md).

  Inertia: link masses 4.20, 4.30, 3.66, 2.39, 1.70, 0.40, 0.65 kg are the identified values
  of Gaz et al. 2014. Centres of mass and inertia tensors are NOT the identified ones: each
  link is modelled as a uniform solid cylinder of radius 0.06 m along its share of the arm
  segment (I_axial = m r^2 / 2, I_transverse = m (3 r^2 + L^2) / 12), centred on it. Replace
  them with identified values when calibrating against a real arm.

  After the flange: an ATI Mini45 wrist force/torque sensor (measurement frame 0.0157 m
  above the flange, its datasheet height) on a 0.02 m adapter, then the tool frame where the
  table is held, 0.05 m further. The sensor and adapter masses are small (0.092 kg and
  0.1 kg) and lumped into the sensor link.
-->
<robot name="kuka_lwr4plus">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="4.2"/>
      <inertia ixx="0.035280" ixy="0" ixz="0" iyy="0.035280" iyz="0" izz="0.007560"/>
    </inertial>
  </link>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="1.919862" effort="176"/>
  </joint>
  <link name="link_2">
    <inertial>
      <origin xyz="0 0.1 0" rpy="0 0 0"/>
      <mass value="4.3"/>
      <inertia ixx="0.018203" ixy="0" ixz="0" iyy="0.007740" iyz="0" izz="0.018203"/>
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.3105" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094395" upper="2.094395" velocity="1.919862" effort="176"/>
  </joint>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="3.66"/>
      <inertia ixx="0.015494" ixy="0" ixz="0" iyy="0.015494" iyz="0" izz="0.006588"/>
    </inertial>
  </link>
  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="2.234021" effort="100"/>
  </joint>
  <link name="link_4">
    <inertial>
      <origin xyz="0 -0.1 0" rpy="0 0 0"/>
      <mass value="2.39"/>
      <inertia ixx="0.010118" ixy="0" ixz="0" iyy="0.004302" iyz="0" izz="0.010118"/>
    </inertial>
  </link>
  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.4" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094395" upper="2.094395" velocity="2.234021" effort="100"/>
  </joint>
  <link name="link_5">
    <inertial>
      <origin xyz="0 0 0.27" rpy="0 0 0"/>
      <mass value="1.7"/>
      <inertia ixx="0.009690" ixy="0" ixz="0" iyy="0.009690" iyz="0" izz="0.003060"/>
    </inertial>
  </link>
  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="3.560472" effort="100"/>
  </joint>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0.01 0" rpy="0 0 0"/>
      <mass value="0.4"/>
      <inertia ixx="0.000480" ixy="0" ixz="0" iyy="0.000720" iyz="0" izz="0.000480"/>
    </inertial>
  </link>
  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0 0.39" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.094395" upper="2.094395" velocity="3.211406" effort="38"/>
  </joint>
  <link name="link_7">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.65"/>
      <inertia ixx="0.000932" ixy="0" ixz="0" iyy="0.000932" iyz="0" izz="0.001170"/>
    </inertial>
  </link>
  <joint name="joint_7" type="revolute">
    <parent link="link_6"/>
    <child link="link_7"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" velocity="3.211406" effort="38"/>
  </joint>
  <link name="flange"/>
  <joint name="joint_flange" type="fixed">
    <parent link="link_7"/>
    <child link="flange"/>
    <origin xyz="0 0 0.078" rpy="0 0 0"/>
  </joint>
  <link name="ft_sensor">
    <inertial>
      <origin xyz="0 0 0.018" rpy="0 0 0"/>
      <mass value="0.192"/>
      <inertia ixx="0.00008" ixy="0" ixz="0" iyy="0.00008" iyz="0" izz="0.00008"/>
    </inertial>
  </link>
  <joint name="joint_ft_sensor" type="fixed">
    <parent link="flange"/>
    <child link="ft_sensor"/>
    <origin xyz="0 0 0.0357" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
  <joint name="joint_tool" type="fixed">
    <parent link="ft_sensor"/>
    <child link="tool"/>
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
  </joint>
</robot>
