<?xml version="1.0"?>
<!--
  planar-se2.urdf: the paper's 2-D rigid body in SE(2): prismatic x, prismatic y, then a
  continuous yaw joint about z. Workspace [-1, 1] m on each axis. The end effector is a
  1 kg plate (0.12 x 0.04 m) whose long axis marks its heading; its centre of mass is
  offset 0.01 m along that axis so that yaw couples into the translation dynamics.
-->
<robot name="planar_se2">
  <link name="world_base"/>
  <link name="carriage_x">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <link name="carriage_y">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <link name="ee">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="1.4e-4" ixy="0" ixz="0" iyy="1.2e-3" iyz="0" izz="1.33e-3"/>
    </inertial>
    <collision>
      <geometry><box size="0.12 0.04 0.02"/></geometry>
    </collision>
  </link>
  <joint name="x" type="prismatic">
    <parent link="world_base"/>
    <child link="carriage_x"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="50" velocity="1"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="carriage_x"/>
    <child link="carriage_y"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="50" velocity="1"/>
  </joint>
  <joint name="yaw" type="continuous">
    <parent link="carriage_y"/>
    <child link="ee"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" velocity="3"/>
  </joint>
</robot>
