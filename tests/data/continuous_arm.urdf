<?xml version="1.0"?>
<!--
  Test model with mixed joint kinds: a revolute joint, a continuous joint (nq = 2, nv = 1),
  a prismatic joint and a second continuous joint, with a `tip` frame at the end.
  Origins and axes are skewed on purpose so no Jacobian entry is trivially zero.
-->
<robot name="continuous_arm">
  <link name="base"/>
  <link name="l1"/>
  <link name="l2"/>
  <link name="l3"/>
  <link name="l4"/>
  <link name="tip"/>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="l1"/>
    <origin xyz="0.1 0 0.2" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="10"/>
  </joint>
  <joint name="wheel" type="continuous">
    <parent link="l1"/>
    <child link="l2"/>
    <origin xyz="0 0.05 0.4" rpy="0.3 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="10"/>
  </joint>
  <joint name="slide" type="prismatic">
    <parent link="l2"/>
    <child link="l3"/>
    <origin xyz="0.3 0 0" rpy="0 0.2 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" effort="10" velocity="10"/>
  </joint>
  <joint name="roll" type="continuous">
    <parent link="l3"/>
    <child link="l4"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0.6 0 0.8"/>
    <limit effort="10" velocity="10"/>
  </joint>
  <joint name="tip_fixed" type="fixed">
    <parent link="l4"/>
    <child link="tip"/>
    <origin xyz="0.2 0.1 0.15" rpy="0 0 0"/>
  </joint>
</robot>
