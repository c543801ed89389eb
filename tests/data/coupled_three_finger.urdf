<?xml version="1.0" ?>
<!--
  Generated file: do not edit. The project's built-in three-finger hand with coupled distal joints.

  Made by running xacro on models/three_finger_hand.urdf.xacro with its default args
  (python: xacro.process_file("models/three_finger_hand.urdf.xacro")), dropping xacro's banner, and
  adding to joint 3 of each finger (fN_joint3) the tag
      <mimic joint="fN_joint2" multiplier="1.0" offset="1.0471975511965976"/>
  i.e. q3 = q2 + pi/3 [rad]: the paper's S1 posture (q2 = pi/6, q3 = pi/2) lies on the coupling.
  Independent joints: fN_joint1, fN_joint2 (N = 1, 2, 3), 6 in all; 9 joints in the plain model.
  Used by tests/test_hand_couplings.py and tests/test_hand_pads.py.
-->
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
<robot name="three_finger_hand">
  <material name="palm_grey">
    <color rgba="0.55 0.57 0.60 1"/>
  </material>
  <material name="link_blue">
    <color rgba="0.20 0.40 0.80 1"/>
  </material>
  <material name="joint_dark">
    <color rgba="0.15 0.15 0.18 1"/>
  </material>
  <material name="tip_orange">
    <color rgba="0.95 0.55 0.10 1"/>
  </material>
  <link name="palm">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 -0.003"/>
      <geometry>
        <cylinder length="0.006" radius="0.015"/>
      </geometry>
      <material name="palm_grey"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 -0.003"/>
      <geometry>
        <cylinder length="0.006" radius="0.015"/>
      </geometry>
    </collision>
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial>
  </link>
  <link name="f1_base">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.001"/>
      <geometry>
        <cylinder length="0.002" radius="0.004"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.001"/>
      <geometry>
        <cylinder length="0.002" radius="0.004"/>
      </geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>
  <joint name="f1_base_joint" type="fixed">
    <parent link="palm"/>
    <child link="f1_base"/>
    <origin rpy="0 0 3.141592653589793" xyz="-0.004019237886466836 0.0 0.0"/>
  </joint>
  <!-- link 1: along the joint-1 axis (z) -->
  <link name="f1_link1">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f1_joint1" type="revolute">
    <parent link="f1_base"/>
    <child link="f1_link1"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1.0" lower="-3.141592653589793" upper="3.141592653589793" velocity="5.0"/>
  </joint>
  <link name="f1_link2">
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="0.015 0 0"/>
      <geometry>
        <cylinder length="0.03" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.007" radius="0.0035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 1.5707963267948966 0" xyz="0.015 0 0"/>
      <geometry>
        <cylinder length="0.03" radius="0.0025"/>
      </geometry>
    </collision>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.0034"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0.015 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f1_joint2" type="revolute">
    <parent link="f1_link1"/>
    <child link="f1_link2"/>
    <origin rpy="0 0 0" xyz="0 0 0.02"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="5.0"/>
  </joint>
  <link name="f1_link3">
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="0.01 0 0"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.007" radius="0.0035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 1.5707963267948966 0" xyz="0.008 0 0"/>
      <geometry>
        <cylinder length="0.016" radius="0.0025"/>
      </geometry>
    </collision>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.0034"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0.01 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f1_joint3" type="revolute">
    <mimic joint="f1_joint2" multiplier="1.0" offset="1.0471975511965976"/>
    <parent link="f1_link2"/>
    <child link="f1_link3"/>
    <origin rpy="0 0 0" xyz="0.03 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1.0" lower="-2.356194490192345" upper="2.356194490192345" velocity="5.0"/>
  </joint>
  <link name="f1_tip">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.003"/>
      </geometry>
      <material name="tip_orange"/>
    </visual>
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>
  <joint name="f1_tip_joint" type="fixed">
    <parent link="f1_link3"/>
    <child link="f1_tip"/>
    <origin rpy="0 0 0" xyz="0.02 0 0"/>
  </joint>
  <link name="f2_base">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.001"/>
      <geometry>
        <cylinder length="0.002" radius="0.004"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.001"/>
      <geometry>
        <cylinder length="0.002" radius="0.004"/>
      </geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>
  <joint name="f2_base_joint" type="fixed">
    <parent link="palm"/>
    <child link="f2_base"/>
    <origin rpy="0 0 4.1887902047863905" xyz="0.0020096189432334184 -0.003480762113533155 0.0"/>
  </joint>
  <!-- link 1: along the joint-1 axis (z) -->
  <link name="f2_link1">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f2_joint1" type="revolute">
    <parent link="f2_base"/>
    <child link="f2_link1"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1.0" lower="-3.141592653589793" upper="3.141592653589793" velocity="5.0"/>
  </joint>
  <link name="f2_link2">
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="0.015 0 0"/>
      <geometry>
        <cylinder length="0.03" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.007" radius="0.0035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 1.5707963267948966 0" xyz="0.015 0 0"/>
      <geometry>
        <cylinder length="0.03" radius="0.0025"/>
      </geometry>
    </collision>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.0034"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0.015 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f2_joint2" type="revolute">
    <parent link="f2_link1"/>
    <child link="f2_link2"/>
    <origin rpy="0 0 0" xyz="0 0 0.02"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="5.0"/>
  </joint>
  <link name="f2_link3">
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="0.01 0 0"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.007" radius="0.0035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 1.5707963267948966 0" xyz="0.008 0 0"/>
      <geometry>
        <cylinder length="0.016" radius="0.0025"/>
      </geometry>
    </collision>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.0034"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0.01 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f2_joint3" type="revolute">
    <mimic joint="f2_joint2" multiplier="1.0" offset="1.0471975511965976"/>
    <parent link="f2_link2"/>
    <child link="f2_link3"/>
    <origin rpy="0 0 0" xyz="0.03 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1.0" lower="-2.356194490192345" upper="2.356194490192345" velocity="5.0"/>
  </joint>
  <link name="f2_tip">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.003"/>
      </geometry>
      <material name="tip_orange"/>
    </visual>
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>
  <joint name="f2_tip_joint" type="fixed">
    <parent link="f2_link3"/>
    <child link="f2_tip"/>
    <origin rpy="0 0 0" xyz="0.02 0 0"/>
  </joint>
  <link name="f3_base">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.001"/>
      <geometry>
        <cylinder length="0.002" radius="0.004"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.001"/>
      <geometry>
        <cylinder length="0.002" radius="0.004"/>
      </geometry>
    </collision>
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-8" ixy="0" ixz="0" iyy="1e-8" iyz="0" izz="1e-8"/>
    </inertial>
  </link>
  <joint name="f3_base_joint" type="fixed">
    <parent link="palm"/>
    <child link="f3_base"/>
    <origin rpy="0 0 5.235987755982989" xyz="0.0020096189432334184 0.003480762113533155 0.0"/>
  </joint>
  <!-- link 1: along the joint-1 axis (z) -->
  <link name="f3_link1">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0.01"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f3_joint1" type="revolute">
    <parent link="f3_base"/>
    <child link="f3_link1"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="1.0" lower="-3.141592653589793" upper="3.141592653589793" velocity="5.0"/>
  </joint>
  <link name="f3_link2">
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="0.015 0 0"/>
      <geometry>
        <cylinder length="0.03" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.007" radius="0.0035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 1.5707963267948966 0" xyz="0.015 0 0"/>
      <geometry>
        <cylinder length="0.03" radius="0.0025"/>
      </geometry>
    </collision>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.0034"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0.015 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f3_joint2" type="revolute">
    <parent link="f3_link1"/>
    <child link="f3_link2"/>
    <origin rpy="0 0 0" xyz="0 0 0.02"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1.0" lower="-1.5707963267948966" upper="1.5707963267948966" velocity="5.0"/>
  </joint>
  <link name="f3_link3">
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="0.01 0 0"/>
      <geometry>
        <cylinder length="0.02" radius="0.0025"/>
      </geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.007" radius="0.0035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
    <collision>
      <origin rpy="0 1.5707963267948966 0" xyz="0.008 0 0"/>
      <geometry>
        <cylinder length="0.016" radius="0.0025"/>
      </geometry>
    </collision>
    <collision>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.0034"/>
      </geometry>
    </collision>
    <inertial>
      <origin rpy="0 0 0" xyz="0.01 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="f3_joint3" type="revolute">
    <mimic joint="f3_joint2" multiplier="1.0" offset="1.0471975511965976"/>
    <parent link="f3_link2"/>
    <child link="f3_link3"/>
    <origin rpy="0 0 0" xyz="0.03 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit effort="1.0" lower="-2.356194490192345" upper="2.356194490192345" velocity="5.0"/>
  </joint>
  <link name="f3_tip">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.003"/>
      </geometry>
      <material name="tip_orange"/>
    </visual>
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/>
    </inertial>
  </link>
  <joint name="f3_tip_joint" type="fixed">
    <parent link="f3_link3"/>
    <child link="f3_tip"/>
    <origin rpy="0 0 0" xyz="0.02 0 0"/>
  </joint>
</robot>
