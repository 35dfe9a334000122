<?xml version="1.0"?>
<!--
  A transhumeral prosthesis: socket, powered elbow, forearm, hand.

  Frame of every link: x forward, y to the left, z along the limb (up at the socket top);
  the limb hangs along -z. The root link `socket` has its origin at the top of the socket,
  where it meets the residual upper arm. The powered elbow flexes the forearm forward
  (positive angle) about the -y axis, from 0 (straight) to 2.4 rad.

  Masses and lengths are those of a mid-sized powered elbow with a myoelectric hand:
  socket 0.35 kg (0.176 m to the elbow axis), elbow and forearm 0.55 kg (0.26 m to the
  wrist), hand 0.45 kg. Inertias are those of a uniform cylinder (socket, forearm) and a
  uniform box (hand) of the given size.

  To fit it to a right upper arm of example-robot-data's human (ISB axes: x forward, y up,
  z to the right), attach it with rpy = [-pi/2, 0, 0]: the device's z then points up the
  arm and its flexion axis along the human's right (+z) axis.
-->
<robot name="transhumeral_prosthesis">
  <material name="carbon"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="shell"><color rgba="0.80 0.80 0.82 1"/></material>

  <link name="socket">
    <inertial>
      <origin xyz="0 0 -0.088" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.0011222" ixy="0" ixz="0" iyy="0.0011222" iyz="0" izz="0.0004375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.088" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.176"/></geometry>
      <material name="shell"/>
    </visual>
  </link>

  <joint name="elbow" type="revolute">
    <origin xyz="0 0 -0.176" rpy="0 0 0"/>
    <parent link="socket"/>
    <child link="forearm"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="2.4" velocity="2.5" effort="12"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.0032668" ixy="0" ixz="0" iyy="0.0032668" iyz="0" izz="0.0003369"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.26"/></geometry>
      <material name="carbon"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.09"/></geometry>
      <material name="carbon"/>
    </visual>
  </link>

  <joint name="wrist" type="fixed">
    <origin xyz="0 0 -0.26" rpy="0 0 0"/>
    <parent link="forearm"/>
    <child link="hand"/>
  </joint>

  <link name="hand">
    <inertial>
      <origin xyz="0 0 -0.085" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="0.0011175" ixy="0" ixz="0" iyy="0.0013875" iyz="0" izz="0.0003375"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.085" rpy="0 0 0"/>
      <geometry><box size="0.09 0.03 0.17"/></geometry>
      <material name="shell"/>
    </visual>
  </link>

  <joint name="palm_joint" type="fixed">
    <origin xyz="0 0 -0.08" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="palm"/>
  </joint>

  <!-- The grip point, at the centre of the palm. -->
  <link name="palm"/>
</robot>
