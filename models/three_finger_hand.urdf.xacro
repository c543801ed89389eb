<?xml version="1.0"?>
<!--
  The three-finger hand of the directional-manipulability seed paper.

  Palm frame `palm`: origin at the palm's centre, z up; the finger bases lie in its z = 0 plane.
  Each finger is a 3R chain:
    joint 1 (fN_joint1) about the finger base's z axis,
    link 1 (length l1) along that axis,
    joints 2 and 3 (fN_joint2, fN_joint3) about parallel horizontal axes (-y of the rotated base),
    so that positive angles lift the finger; link 2 (l2) and link 3 (l3) along the rotated x axis.
  Fingertip in its base frame: ((l2 c2 + l3 c23) c1, (l2 c2 + l3 c23) s1, l1 + l2 s2 + l3 s23).
  A frame `fN_tip` sits at each fingertip.

  Default base poses (see shared paper-notes, "Built-in hand geometry"): the S1 joint angles put each
  fingertip on its S1 contact of a sphere of radius r = 0.020 m centred at (0, 0, h),
  h = l1 + l2 sin30 + l3 sin120; base N lies on the azimuth of contact N at
  r - (l2 cos30 + l3 cos120) from the palm centre and is yawed by (180, 240, 300) deg.
  All lengths in metres, angles in radians.
-->
<robot name="three_finger_hand" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="l1" default="0.020"/>
  <xacro:arg name="l2" default="0.030"/>
  <xacro:arg name="l3" default="0.020"/>
  <xacro:arg name="r_object" default="0.020"/>

  <xacro:property name="l1" value="$(arg l1)"/>
  <xacro:property name="l2" value="$(arg l2)"/>
  <xacro:property name="l3" value="$(arg l3)"/>
  <xacro:property name="r_obj" value="$(arg r_object)"/>
  <!-- radial distance of a finger base from the palm centre in the paper's S1 geometry -->
  <xacro:property name="rho" value="${r_obj - (l2*cos(pi/6) + l3*cos(2*pi/3))}"/>

  <xacro:arg name="f1_x" default="${-rho}"/>
  <xacro:arg name="f1_y" default="0.0"/>
  <xacro:arg name="f1_z" default="0.0"/>
  <xacro:arg name="f1_yaw" default="${pi}"/>
  <xacro:arg name="f2_x" default="${rho*cos(-pi/3)}"/>
  <xacro:arg name="f2_y" default="${rho*sin(-pi/3)}"/>
  <xacro:arg name="f2_z" default="0.0"/>
  <xacro:arg name="f2_yaw" default="${4*pi/3}"/>
  <xacro:arg name="f3_x" default="${rho*cos(pi/3)}"/>
  <xacro:arg name="f3_y" default="${rho*sin(pi/3)}"/>
  <xacro:arg name="f3_z" default="0.0"/>
  <xacro:arg name="f3_yaw" default="${5*pi/3}"/>

  <xacro:property name="link_radius" value="0.0025"/>
  <xacro:property name="joint_radius" value="0.0035"/>

  <material name="palm_grey"><color rgba="0.55 0.57 0.60 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.40 0.80 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="tip_orange"><color rgba="0.95 0.55 0.10 1"/></material>

  <link name="palm">
    <visual>
      <origin xyz="0 0 -0.003" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.006"/></geometry>
      <material name="palm_grey"/>
    </visual>
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>

  <!-- A link whose visual is a cylinder from its frame origin along its x axis -->
  <xacro:macro name="x_link" params="name length color">
    <link name="${name}">
      <visual>
        <origin xyz="${length/2} 0 0" rpy="0 ${pi/2} 0"/>
        <geometry><cylinder radius="${link_radius}" length="${length}"/></geometry>
        <material name="${color}"/>
      </visual>
      <visual>
        <origin xyz="0 0 0" rpy="${pi/2} 0 0"/>
        <geometry><cylinder radius="${joint_radius}" length="${2*joint_radius}"/></geometry>
        <material name="joint_dark"/>
      </visual>
      <inertial>
        <origin xyz="${length/2} 0 0" rpy="0 0 0"/>
        <mass value="0.01"/>
        <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
      </inertial>
    </link>
  </xacro:macro>

  <xacro:macro name="finger" params="prefix x y z yaw">
    <link name="${prefix}_base">
      <visual>
        <origin xyz="0 0 0.001" rpy="0 0 0"/>
        <geometry><cylinder radius="0.004" length="0.002"/></geometry>
        <material name="joint_dark"/>
      </visual>
      <inertial>
        <mass value="0.005"/>
        <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
      </inertial>
    </link>
    <joint name="${prefix}_base_joint" type="fixed">
      <parent link="palm"/>
      <child link="${prefix}_base"/>
      <origin xyz="${x} ${y} ${z}" rpy="0 0 ${yaw}"/>
    </joint>

    <!-- link 1: along the joint-1 axis (z) -->
    <link name="${prefix}_link1">
      <visual>
        <origin xyz="0 0 ${l1/2}" rpy="0 0 0"/>
        <geometry><cylinder radius="${link_radius}" length="${l1}"/></geometry>
        <material name="link_blue"/>
      </visual>
      <inertial>
        <origin xyz="0 0 ${l1/2}" rpy="0 0 0"/>
        <mass value="0.01"/>
        <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
      </inertial>
    </link>
    <joint name="${prefix}_joint1" type="revolute">
      <parent link="${prefix}_base"/>
      <child link="${prefix}_link1"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${-pi}" upper="${pi}" effort="1.0" velocity="5.0"/>
    </joint>

    <xacro:x_link name="${prefix}_link2" length="${l2}" color="link_blue"/>
    <joint name="${prefix}_joint2" type="revolute">
      <parent link="${prefix}_link1"/>
      <child link="${prefix}_link2"/>
      <origin xyz="0 0 ${l1}" rpy="0 0 0"/>
      <axis xyz="0 -1 0"/>
      <limit lower="${-pi/2}" upper="${pi/2}" effort="1.0" velocity="5.0"/>
    </joint>

    <xacro:x_link name="${prefix}_link3" length="${l3}" color="link_blue"/>
    <joint name="${prefix}_joint3" type="revolute">
      <parent link="${prefix}_link2"/>
      <child link="${prefix}_link3"/>
      <origin xyz="${l2} 0 0" rpy="0 0 0"/>
      <axis xyz="0 -1 0"/>
      <limit lower="${-3*pi/4}" upper="${3*pi/4}" effort="1.0" velocity="5.0"/>
    </joint>

    <link name="${prefix}_tip">
      <visual>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="0.003"/></geometry>
        <material name="tip_orange"/>
      </visual>
      <inertial>
        <mass value="0.001"/>
        <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
      </inertial>
    </link>
    <joint name="${prefix}_tip_joint" type="fixed">
      <parent link="${prefix}_link3"/>
      <child link="${prefix}_tip"/>
      <origin xyz="${l3} 0 0" rpy="0 0 0"/>
    </joint>
  </xacro:macro>

  <xacro:finger prefix="f1" x="$(arg f1_x)" y="$(arg f1_y)" z="$(arg f1_z)" yaw="$(arg f1_yaw)"/>
  <xacro:finger prefix="f2" x="$(arg f2_x)" y="$(arg f2_y)" z="$(arg f2_z)" yaw="$(arg f2_yaw)"/>
  <xacro:finger prefix="f3" x="$(arg f3_x)" y="$(arg f3_y)" z="$(arg f3_z)" yaw="$(arg f3_yaw)"/>
</robot>
