<?xml version="1.0"?>
<!--
  KUKA LBR iiwa 14 R820: a 7-joint arm for impedtool's workspace analysis.

  Kinematic and inertial parameters: google-deepmind/mujoco_menagerie, kuka_iiwa_14/iiwa14.xml
  at commit c71a0fa7ee4ebd1c7bc957418eb0f82c7bc1e035 (BSD-3-Clause), itself derived from
  Drake's iiwa14 URDF (RobotLocomotion/drake v1.27.0,
  manipulation/models/iiwa_description/urdf/iiwa14_spheres_dense_collision.urdf). Joint torque
  limits (effort, N*m) and ranges: KUKA's LBR iiwa technical data sheet, as the menagerie model
  cites it (320, 320, 176, 176, 110, 40, 40 N*m). The link lengths are KUKA's published 0.36,
  0.42, 0.40 and 0.126 m (base to shoulder, shoulder to elbow, elbow to wrist, wrist to
  flange). Geometry is not needed for dynamics: the meshes below are package:// URIs that this
  repository does not ship, and impedtool loads the model without them.

  The "tool" link is the flange's attachment site (0.045 m beyond link 7's frame); a tool's
  own mass is not modelled.
-->
<robot name="iiwa14">
  <link name="base">
    <inertial>
      <origin xyz="-0.1 0 0.07" rpy="0 0 0"/>
      <mass value="5"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.06" iyz="0" izz="0.03"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_0.obj"/></geometry></visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="320" velocity="1.5"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.03 0.12" rpy="0 0 0"/>
      <mass value="5.76"/>
      <inertia ixx="0.0333" ixy="0" ixz="0" iyy="0.033" iyz="0" izz="0.0123"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_1.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_1.obj"/></geometry></collision>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 0.2025" rpy="1.570796327 0 3.141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0944" upper="2.0944" effort="320" velocity="1.5"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.0003 0.059 0.042" rpy="1.570796327 0 3.141592654"/>
      <mass value="6.35"/>
      <inertia ixx="0.0305" ixy="0" ixz="0" iyy="0.0304" iyz="0" izz="0.011"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_2.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_2.obj"/></geometry></collision>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0 0.2045 0" rpy="1.570796327 0 3.141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="176" velocity="1.5"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0.03 0.13" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.025" ixy="0" ixz="0" iyy="0.0238" iyz="0" izz="0.0076"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_3.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_3.obj"/></geometry></collision>
  </link>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0 0 0.2155" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0944" upper="2.0944" effort="176" velocity="1.5"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0 0.067 0.034" rpy="1.570796327 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.017" ixy="0" ixz="0" iyy="0.0164" iyz="0" izz="0.006"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_4.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_4.obj"/></geometry></collision>
  </link>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0.1845 0" rpy="1.570796327 0 3.141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" effort="110" velocity="1.5"/>
  </joint>
  <link name="link5">
    <inertial>
      <origin xyz="0.0001 0.021 0.076" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.0087" iyz="0" izz="0.00449"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_5.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_5.obj"/></geometry></collision>
  </link>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0.2155" rpy="1.570796327 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0944" upper="2.0944" effort="40" velocity="1.5"/>
  </joint>
  <link name="link6">
    <inertial>
      <origin xyz="0 0.0006 0.0004" rpy="1.570796327 0 0"/>
      <mass value="1.8"/>
      <inertia ixx="0.0049" ixy="0" ixz="0" iyy="0.0047" iyz="0" izz="0.0036"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_6.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_6.obj"/></geometry></collision>
  </link>
  <joint name="joint7" type="revolute">
    <parent link="link6"/>
    <child link="link7"/>
    <origin xyz="0 0.081 0" rpy="1.570796327 0 3.141592654"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.05433" upper="3.05433" effort="40" velocity="1.5"/>
  </joint>
  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
    <visual><geometry><mesh filename="package://iiwa_description/meshes/link_7.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://iiwa_description/meshes/link_7.obj"/></geometry></collision>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link7"/>
    <child link="tool"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
