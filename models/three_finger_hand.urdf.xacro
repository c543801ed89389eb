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

  Collision geometry (for dexmanip.geometry_collision; the visuals, frames and inertias are untouched),
  coal primitives in each link's frame, following the visuals:
    palm: the visual's disc (radius 15 mm, 6 mm thick, below z = 0); fN_base: the visual's disc (radius
    4 mm, 2 mm thick); both belong to no finger;
    fN_link1: the post, a cylinder of radius link_radius = 2.5 mm from the base to joint 2;
    fN_link2, fN_link3: a cylinder of radius link_radius along x from the joint (Pinocchio names it
    fN_linkK_0), and the joint, a ball of radius joint_collision_radius = 3.4 mm at the joint's origin
    (fN_linkK_1); fN_link3's cylinder stops pad_length = 4 mm (at most l3 / 2) short of the tip;
    fN_tip: no collision geometry: the fingertip is the paper's point.
  The hand is tight at the palm: the finger bases sit rho = 4.0192 mm from the palm centre, so the posts
  and the joint-2 origins of neighbouring fingers are 2 rho sin60 = 6.96 mm apart (centre to centre).
  The visuals' joint cylinders (radius 3.5 mm, 7 mm along the joint axis) would make the joint-2
  cylinders of neighbouring fingers overlap at the S1 posture itself (by 2.15 mm; by 2.10 mm at radius
  3.4 mm, since their ends reach along the joint axes towards the neighbours). So the joints collide as
  balls, and every collision radius near the palm stays below 6.96 / 2 = 3.48 mm: at S1 neighbouring
  joint-2 balls are 2 rho sin60 - 2 (3.4 mm) = 0.16 mm apart, and S1 is collision free (shared
  paper-notes, "The built-in hand is tight at the palm").
  The fingertip is the paper's point contact at fN_tip, and it has no collision geometry: a hand whose
  other links collide but whose tip link has no shape touches with that point (dexmanip.hand.model.Hand.
  touch_shape), loaded by name, from a copy of this file or from the MJCF copy. Nothing is excused in a
  collision check: a solid ball at the tip would dip into the object wherever its normal is not the
  object's. Link 3's cylinder stops 4 mm short of the tip so that at S1, where link 3 meets the sphere
  30 deg off its tangent plane, it stays 0.39 mm clear of the sphere.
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
  <!-- collision geometry (see the header): radii below 3.48 mm near the palm, so that S1 is collision free -->
  <xacro:property name="joint_collision_radius" value="0.0034"/>
  <xacro:property name="pad_length" value="0.004"/>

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
    <collision>
      <origin xyz="0 0 -0.003" rpy="0 0 0"/>
      <geometry><cylinder radius="0.015" length="0.006"/></geometry>
    </collision>
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>

  <!-- A link whose visual is a cylinder from its frame origin along its x axis; it collides as a cylinder
       from the origin along x for collision_length and a ball of radius joint_collision_radius at the
       joint (Pinocchio names them ${name}_0 and ${name}_1) -->
  <xacro:macro name="x_link" params="name length color collision_length">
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
      <collision>
        <origin xyz="${collision_length/2} 0 0" rpy="0 ${pi/2} 0"/>
        <geometry><cylinder radius="${link_radius}" length="${collision_length}"/></geometry>
      </collision>
      <collision>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <geometry><sphere radius="${joint_collision_radius}"/></geometry>
      </collision>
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
      <collision>
        <origin xyz="0 0 0.001" rpy="0 0 0"/>
        <geometry><cylinder radius="0.004" length="0.002"/></geometry>
      </collision>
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
      <collision>
        <origin xyz="0 0 ${l1/2}" rpy="0 0 0"/>
        <geometry><cylinder radius="${link_radius}" length="${l1}"/></geometry>
      </collision>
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

    <xacro:x_link name="${prefix}_link2" length="${l2}" color="link_blue" collision_length="${l2}"/>
    <joint name="${prefix}_joint2" type="revolute">
      <parent link="${prefix}_link1"/>
      <child link="${prefix}_link2"/>
      <origin xyz="0 0 ${l1}" rpy="0 0 0"/>
      <axis xyz="0 -1 0"/>
      <limit lower="${-pi/2}" upper="${pi/2}" effort="1.0" velocity="5.0"/>
    </joint>

    <xacro:x_link name="${prefix}_link3" length="${l3}" color="link_blue" collision_length="${l3 - min(pad_length, l3/2)}"/>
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
