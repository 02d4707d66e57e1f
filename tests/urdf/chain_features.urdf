<?xml version="1.0"?>
<!--
  chain_features.urdf: a serial chain that exercises what the Panda does not:
  rpy on fixed joints, oblique (non axis-aligned) joint axes, a prismatic joint in the
  middle of the chain, a continuous joint, off-diagonal inertias with rotated inertial
  frames (rpy on <inertial><origin>), links without <inertial> (a fixed sensor frame, and a
  moving link whose only mass is a link fixed to it), URDF <dynamics> damping, and a mesh
  collision named by a package:// URI that does not exist on this machine.
-->
<robot name="chain_features">
  <link name="base"/>
  <link name="mount">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
  </link>
  <joint name="base_to_mount" type="fixed">
    <origin xyz="0.1 -0.05 0.2" rpy="0.3 -0.2 0.7"/>
    <parent link="base"/>
    <child link="mount"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.02 0.05 0.15" rpy="0.4 0.1 -0.3"/>
      <mass value="1.7"/>
      <inertia ixx="0.031" ixy="0.004" ixz="-0.002" iyy="0.027" iyz="0.003" izz="0.012"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><mesh filename="package://not_installed/meshes/link1.stl"/></geometry>
    </collision>
  </link>
  <joint name="j1_oblique" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 0 0.25"/>
    <parent link="mount"/>
    <child link="link1"/>
    <axis xyz="0.3 0.2 1.0"/>
    <limit lower="-2.5" upper="2.5" effort="50" velocity="2"/>
    <dynamics damping="0.5" friction="0.1"/>
  </joint>
  <link name="slider">
    <inertial>
      <origin xyz="0.01 -0.02 0.03" rpy="-0.2 0.5 0.1"/>
      <mass value="0.9"/>
      <inertia ixx="0.004" ixy="-0.0005" ixz="0.0003" iyy="0.005" iyz="0.0004" izz="0.003"/>
    </inertial>
    <collision>
      <geometry><box size="0.05 0.05 0.2"/></geometry>
    </collision>
  </link>
  <joint name="j2_prismatic" type="prismatic">
    <origin xyz="0.05 0 0.3" rpy="0 0.4 0"/>
    <parent link="link1"/>
    <child link="slider"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-0.2" upper="0.3" effort="100" velocity="0.5"/>
  </joint>
  <link name="sensor_frame"/>
  <joint name="slider_to_sensor" type="fixed">
    <origin xyz="0 0.03 0.12" rpy="1.1 0 -0.6"/>
    <parent link="slider"/>
    <child link="sensor_frame"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.1 0 0.02" rpy="0 0 0.8"/>
      <mass value="0.8"/>
      <inertia ixx="0.002" ixy="0.0002" ixz="0" iyy="0.006" iyz="-0.0001" izz="0.0065"/>
    </inertial>
    <collision>
      <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.2"/></geometry>
    </collision>
  </link>
  <joint name="j3_continuous" type="continuous">
    <origin xyz="0.02 0.01 0.05" rpy="0.2 0 0"/>
    <parent link="sensor_frame"/>
    <child link="link3"/>
    <axis xyz="1 0 0"/>
    <limit effort="20" velocity="3"/>
  </joint>
  <link name="knuckle"/>
  <joint name="j4_knuckle" type="revolute">
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
    <parent link="link3"/>
    <child link="knuckle"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="3"/>
  </joint>
  <link name="finger">
    <inertial>
      <origin xyz="0.04 0.01 0" rpy="0.3 0.2 0.1"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0.00001" ixz="0.00002" iyy="0.0004" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <joint name="knuckle_to_finger" type="fixed">
    <origin xyz="0.03 0 0.01" rpy="0 -0.3 0.2"/>
    <parent link="knuckle"/>
    <child link="finger"/>
  </joint>
  <link name="tool"/>
  <joint name="finger_to_tool" type="fixed">
    <origin xyz="0.09 0 0" rpy="0 0 0"/>
    <parent link="finger"/>
    <child link="tool"/>
  </joint>
</robot>
