<?xml version="1.0"?>
<!--
  Three-link sagittal arm of Khoramshahi, Morel, Jarrasse (ICRA 2021), section IV:
  hip, shoulder and elbow, links 0.6, 0.3 and 0.25 m. World x forward, z up. Every joint
  turns about the world -y axis and the links lie along +z at q = 0 (upright), so the hand
  is at x = -sum(l_i sin(phi_i)), z = sum(l_i cos(phi_i)), phi_i = q_1 + ... + q_i.
  The hip and shoulder are the human's (leader), the elbow a prosthetic one (follower).
-->
<robot name="sagittal_arm">
  <link name="base">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><box size="0.3 0.2 0.04"/></geometry>
      <material name="base_grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
  </link>
  <link name="trunk">
    <inertial>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <mass value="30.0"/>
      <inertia ixx="0.900000" ixy="0" ixz="0" iyy="0.900000" iyz="0" izz="0.037500"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.3" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.6"/></geometry>
      <material name="human_skin"><color rgba="0.93 0.75 0.6 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.070"/></geometry>
      <material name="joint_grey"><color rgba="0.35 0.35 0.38 1"/></material>
    </visual>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.015000" ixy="0" ixz="0" iyy="0.015000" iyz="0" izz="0.001225"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.3"/></geometry>
      <material name="human_skin"><color rgba="0.93 0.75 0.6 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.049"/></geometry>
      <material name="joint_grey"><color rgba="0.35 0.35 0.38 1"/></material>
    </visual>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.005208" ixy="0" ixz="0" iyy="0.005208" iyz="0" izz="0.000450"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.125" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.25"/></geometry>
      <material name="prosthesis_blue"><color rgba="0.2 0.45 0.85 1"/></material>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.042"/></geometry>
      <material name="joint_grey"><color rgba="0.35 0.35 0.38 1"/></material>
    </visual>
  </link>
  <link name="hand">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="prosthesis_blue"><color rgba="0.2 0.45 0.85 1"/></material>
    </visual>
  </link>
  <joint name="hip" type="revolute">
    <parent link="base"/>
    <child link="trunk"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.2" upper="1.2" effort="200" velocity="2.0"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="trunk"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0.6" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="1.0" effort="80" velocity="4.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.1" upper="2.6" effort="20" velocity="3.0"/>
  </joint>
  <joint name="wrist_fixed" type="fixed">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0 0 0.25" rpy="0 0 0"/>
  </joint>
</robot>
