<?xml version="1.0"?>
<!--
  The nominal two-link planar arm of dobc_ros.core.plant_library (Slotine & Li, Applied Nonlinear
  Control, 1991, Example 9.2): m1 = 1 kg, me = 2 kg, l1 = 1 m, lc1 = 0.5 m, lce = 0.6 m,
  I1 = 0.12 kg m^2, Ie = 0.25 kg m^2, delta_e = pi/6 (30 deg).
  The arm moves in the x-y plane of base_link; both joints turn about z, q = 0 along x.
  Link 2's centre of mass is at lce (cos delta_e, -sin delta_e) in its frame, i.e. at the angle
  q1 + q2 - delta_e from the x axis (the sign of the library model).
  With the default gravity [0, 0, -9.81] the joint axes are parallel to gravity: the arm is
  "horizontal" (= plant two_link_arm); gravity [0, -9.81, 0] gives two_link_arm_vertical.
  Only izz matters for motion about z; ixx = iyy = izz are placeholders that keep the inertia valid.
-->
<robot name="two_link_arm">
  <link name="base_link"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="50"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.12" ixy="0" ixz="0" iyy="0.12" iyz="0" izz="0.12"/>
    </inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283" upper="6.283" effort="100" velocity="50"/>
  </joint>
  <link name="link2">
    <inertial>
      <!-- lce (cos 30 deg, -sin 30 deg) = (0.6 * 0.8660254037844386, -0.3) -->
      <origin xyz="0.5196152422706632 -0.3 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.25" ixy="0" ixz="0" iyy="0.25" iyz="0" izz="0.25"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
