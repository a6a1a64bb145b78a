<?xml version="1.0"?>
<!--
  Truck-mounted loader crane of the COPMA 510 class, 1:1 scale, written by hand.
  Frame: metres, z up, x forward along the truck, slew axis at x = 0.
  Figures where no data sheet was at hand (see ../../README.md): slew 15 deg/s,
  luff -10..75 deg at 8 deg/s, boom (pivot to tip) 4..12 m at 0.4 m/s.
  Accelerations use the URDF 1.2 limit attribute `acceleration` (rad/s^2, m/s^2).
  Convention read by crane-core: joints `slew` (revolute, axis z), `luff`
  (revolute, axis 0 -1 0: positive raises the boom), `telescope` (prismatic,
  axis x, position = pivot-to-extension distance), `tip` (fixed, on the boom axis).
-->
<robot name="copma510_loader_crane" version="1.2">
  <link name="truck">
    <inertial><origin xyz="-1.5 0 0.9"/><mass value="9000"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="chassis"><origin xyz="-1.9 0 0.75"/><geometry><box size="9.0 2.2 0.5"/></geometry></collision>
    <collision name="cab"><origin xyz="1.6 0 1.7"/><geometry><box size="2.0 2.4 1.4"/></geometry></collision>
    <collision name="wheel_front_left"><origin xyz="1.6 1.0 0.5" rpy="1.5708 0 0"/><geometry><cylinder radius="0.5" length="0.4"/></geometry></collision>
    <collision name="wheel_front_right"><origin xyz="1.6 -1.0 0.5" rpy="1.5708 0 0"/><geometry><cylinder radius="0.5" length="0.4"/></geometry></collision>
    <collision name="wheel_rear_left"><origin xyz="-4.4 1.0 0.5" rpy="1.5708 0 0"/><geometry><cylinder radius="0.5" length="0.4"/></geometry></collision>
    <collision name="wheel_rear_right"><origin xyz="-4.4 -1.0 0.5" rpy="1.5708 0 0"/><geometry><cylinder radius="0.5" length="0.4"/></geometry></collision>
  </link>

  <link name="bed">
    <collision name="bed_floor"><origin xyz="0 0 0"/><geometry><box size="5.6 2.5 0.2"/></geometry></collision>
  </link>
  <joint name="bed_mount" type="fixed">
    <parent link="truck"/><child link="bed"/>
    <origin xyz="-3.6 0 1.1"/>
  </joint>

  <link name="column">
    <inertial><mass value="400"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="column"><origin xyz="0 0 1.0"/><geometry><cylinder radius="0.3" length="2.0"/></geometry></collision>
  </link>
  <joint name="slew" type="revolute">
    <parent link="truck"/><child link="column"/>
    <origin xyz="0 0 1.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.4907" upper="3.4907" effort="50000" velocity="0.2618" acceleration="0.2618"/>
  </joint>

  <link name="boom">
    <inertial><mass value="300"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="boom"><origin xyz="2.0 0 0"/><geometry><box size="4.0 0.32 0.36"/></geometry></collision>
  </link>
  <joint name="luff" type="revolute">
    <parent link="column"/><child link="boom"/>
    <origin xyz="0.2 0 2.0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.1745" upper="1.3090" effort="200000" velocity="0.1396" acceleration="0.1745"/>
  </joint>

  <link name="extension">
    <inertial><mass value="150"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision name="extension"><origin xyz="-2.1 0 0"/><geometry><box size="4.2 0.24 0.28"/></geometry></collision>
  </link>
  <joint name="telescope" type="prismatic">
    <parent link="boom"/><child link="extension"/>
    <origin xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="4.0" upper="12.0" effort="50000" velocity="0.4" acceleration="0.4"/>
  </joint>

  <link name="boom_tip"/>
  <joint name="tip" type="fixed">
    <parent link="extension"/><child link="boom_tip"/>
    <origin xyz="0.15 0 0"/>
  </joint>
</robot>
