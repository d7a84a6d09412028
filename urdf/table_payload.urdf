<?xml version="1.0"?>
<!--
  The table of the assembly task as a payload held at the tool frame: a 0.55 m x 0.55 m x
  0.018 m top of particle board (about 650 kg/m^3: 3.5 kg), held at its centre from below,
  so its centre of mass is 0.009 m above the tool frame. Inertia of a uniform slab:
  Ixx = Iyy = m (b^2 + c^2) / 12, Izz = m (a^2 + b^2) / 12. Each leg (0.5 kg) is a separate
  body until it is screwed in.
-->
<robot name="table_payload">
  <link name="table">
    <inertial>
      <origin xyz="0 0 0.009" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.088323" ixy="0" ixz="0" iyy="0.088323" iyz="0" izz="0.176458"/>
    </inertial>
  </link>
</robot>
