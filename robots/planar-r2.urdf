<?xml version="1.0"?>
<!--
  planar-r2.urdf: the paper's 2-D point robot in R^2, as two prismatic joints (x then y) in
  the base's x-y plane. Workspace [-1, 1] m on each axis. The end effector is a 1 kg disc of
  radius 0.03 m; each carriage has 0.5 kg so that MuJoCo accepts every moving body.
  Gravity acts along -z, orthogonal to both axes, so it produces no joint torque.
-->
<robot name="planar_r2">
  <link name="world_base"/>
  <link name="carriage_x">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0" izz="1e-3"/>
    </inertial>
  </link>
  <link name="ee">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="2.5e-4" ixy="0" ixz="0" iyy="2.5e-4" iyz="0" izz="4.5e-4"/>
    </inertial>
    <collision>
      <geometry><sphere radius="0.03"/></geometry>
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
    <child link="ee"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="50" velocity="1"/>
  </joint>
</robot>
