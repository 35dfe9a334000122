<?xml version="1.0"?>
<!--
  One-dimensional example of Khoramshahi, Morel, Jarrasse (ICRA 2021), section III: two
  prismatic joints on the world x axis, x = q_L + q_F, J = [1 1]. The leader moves the
  carriage, the follower slides the rod on it; the task frame `tip` is at the rod's end.
-->
<robot name="prismatic_1d">
  <link name="rail">
    <visual>
      <origin xyz="0.5 0 -0.05" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.01" length="3.0"/></geometry>
      <material name="rail_grey"><color rgba="0.6 0.6 0.6 1"/></material>
    </visual>
  </link>
  <link name="carriage">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual>
      <geometry><box size="0.1 0.1 0.06"/></geometry>
      <material name="human_skin"><color rgba="0.93 0.75 0.6 1"/></material>
    </visual>
  </link>
  <link name="rod">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.005" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.04"/></geometry>
      <material name="prosthesis_blue"><color rgba="0.2 0.45 0.85 1"/></material>
    </visual>
  </link>
  <link name="tip">
    <visual>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="prosthesis_blue"><color rgba="0.2 0.45 0.85 1"/></material>
    </visual>
  </link>
  <joint name="q_L" type="prismatic">
    <parent link="rail"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5" upper="5" effort="100" velocity="10"/>
  </joint>
  <joint name="q_F" type="prismatic">
    <parent link="carriage"/>
    <child link="rod"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-5" upper="5" effort="100" velocity="10"/>
  </joint>
  <joint name="tip_fixed" type="fixed">
    <parent link="rod"/>
    <child link="tip"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
