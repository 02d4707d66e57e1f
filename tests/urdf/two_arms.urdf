<?xml version="1.0"?>
<!--
  two_arms.urdf: a branching tree. A torso turns on a waist joint and carries two
  3-dof arms (shoulder pitch, shoulder roll, elbow) whose joints interleave in the file,
  so the depth-first dof order differs from the file order.
-->
<robot name="two_arms">
  <link name="pelvis">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/>
    </inertial>
  </link>
  <link name="torso">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="8.0"/>
      <inertia ixx="0.3" ixy="0.01" ixz="0" iyy="0.25" iyz="0.02" izz="0.1"/>
    </inertial>
  </link>
  <joint name="waist" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <parent link="pelvis"/>
    <child link="torso"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
  <link name="left_shoulder">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="left_upper">
    <inertial>
      <origin xyz="0 0.02 -0.15" rpy="0.1 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.012" ixy="0.001" ixz="0.0005" iyy="0.011" iyz="-0.001" izz="0.003"/>
    </inertial>
  </link>
  <link name="left_fore">
    <inertial>
      <origin xyz="0.01 0 -0.12" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.008" ixy="0" ixz="0.0004" iyy="0.008" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <link name="right_shoulder">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <link name="right_upper">
    <inertial>
      <origin xyz="0 -0.02 -0.15" rpy="0.1 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.012" ixy="0.001" ixz="0.0005" iyy="0.011" iyz="-0.001" izz="0.003"/>
    </inertial>
  </link>
  <link name="right_fore">
    <inertial>
      <origin xyz="0.01 0 -0.12" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.008" ixy="0" ixz="0.0004" iyy="0.008" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <joint name="left_shoulder_pitch" type="revolute">
    <origin xyz="0 0.2 0.45" rpy="0.2 0 0"/>
    <parent link="torso"/>
    <child link="left_shoulder"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
  <joint name="right_shoulder_pitch" type="revolute">
    <origin xyz="0 -0.2 0.45" rpy="-0.2 0 0"/>
    <parent link="torso"/>
    <child link="right_shoulder"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
  <joint name="left_shoulder_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="left_shoulder"/>
    <child link="left_upper"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
  <joint name="left_elbow" type="revolute">
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <parent link="left_upper"/>
    <child link="left_fore"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" effort="50" velocity="2"/>
  </joint>
  <joint name="right_shoulder_roll" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="right_shoulder"/>
    <child link="right_upper"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
  </joint>
  <joint name="right_elbow" type="revolute">
    <origin xyz="0 0 -0.3" rpy="0 0 0"/>
    <parent link="right_upper"/>
    <child link="right_fore"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="0" effort="50" velocity="2"/>
  </joint>
</robot>
