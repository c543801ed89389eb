<?xml version="1.0"?>
<!--
  MJCF version of dexmanip's built-in three-finger hand (models/three_finger_hand.urdf.xacro at its
  default args): the same kinematics, joint axes and limits, so that `load_hand("three_finger_hand.xml")`
  gives the same metrics as `load_hand("three_finger")` (tests/test_mjcf.py checks this to 1e-10).

  Palm body `palm` at the world origin, z up. Finger N: body fN_base on the palm (position and yaw of the
  xacro's defaults, written out to 17 significant digits), hinge fN_joint1 about the base's z axis, link 1
  of length l1 = 0.020 m along z, hinges fN_joint2 and fN_joint3 about -y (positive angles lift the
  finger), links 2 and 3 of lengths l2 = 0.030 m and l3 = 0.020 m along x, and a body fN_tip (no joint) at
  the end of link 3, so that Pinocchio names the fingertip frames f1_tip, f2_tip, f3_tip as in the URDF.
  Base N sits at rho = r - (l2 cos30 + l3 cos120) = 4.019237886466836 mm from the palm centre on the
  azimuth (180, 300, 60) deg and is yawed by (180, 240, 300) deg. Units: metres, radians.

  Collision geoms (class "collision": contype = conaffinity = 1, group 3) are the xacro's <collision>
  elements, with the names Pinocchio gives those (<link>_<k>): palm_0 and fN_base_0 (the discs),
  fN_link1_0 (the post), fN_link2_0 and fN_link3_0 (cylinders of radius 2.5 mm along the link; link 3's
  stops 4 mm short of the tip), fN_link2_1 and fN_link3_1 (the joints, balls of radius 3.4 mm: below half
  the 6.96 mm between neighbouring posts, so that S1 is collision free); fN_tip has no collision geom:
  the fingertip is the paper's point (see the xacro's header).
  The other geoms are visuals (contype = conaffinity = 0), as before; no body, joint or inertia changed.
-->
<mujoco model="three_finger_hand">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <geom contype="0" conaffinity="0" rgba="0.20 0.40 0.80 1"/>
    <default class="collision">
      <geom contype="1" conaffinity="1" group="3" rgba="0.80 0.30 0.30 0.5"/>
    </default>
  </default>
  <worldbody>
    <body name="palm" pos="0 0 0">
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-5 1e-5 1e-5"/>
      <geom type="cylinder" size="0.015 0.003" pos="0 0 -0.003" rgba="0.55 0.57 0.60 1"/>
      <geom name="palm_0" class="collision" type="cylinder" size="0.015 0.003" pos="0 0 -0.003"/>

      <body name="f1_base" pos="-0.004019237886466836 0 0" euler="0 0 3.141592653589793">
        <inertial pos="0 0 0" mass="0.005" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="f1_base_0" class="collision" type="cylinder" size="0.004 0.001" pos="0 0 0.001"/>
        <body name="f1_link1">
          <joint name="f1_joint1" type="hinge" axis="0 0 1" range="-3.141592653589793 3.141592653589793"/>
          <inertial pos="0 0 0.01" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.020" size="0.0025"/>
          <geom name="f1_link1_0" class="collision" type="cylinder" size="0.0025 0.01" pos="0 0 0.01"/>
          <body name="f1_link2" pos="0 0 0.020">
            <joint name="f1_joint2" type="hinge" axis="0 -1 0" range="-1.5707963267948966 1.5707963267948966"/>
            <inertial pos="0.015 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
            <geom type="capsule" fromto="0 0 0 0.030 0 0" size="0.0025"/>
            <geom name="f1_link2_0" class="collision" type="cylinder" size="0.0025 0.015" pos="0.015 0 0" euler="0 1.5707963267948966 0"/>
            <geom name="f1_link2_1" class="collision" type="sphere" size="0.0034"/>
            <body name="f1_link3" pos="0.030 0 0">
              <joint name="f1_joint3" type="hinge" axis="0 -1 0" range="-2.356194490192345 2.356194490192345"/>
              <inertial pos="0.01 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
              <geom type="capsule" fromto="0 0 0 0.020 0 0" size="0.0025"/>
              <geom name="f1_link3_0" class="collision" type="cylinder" size="0.0025 0.008" pos="0.008 0 0" euler="0 1.5707963267948966 0"/>
              <geom name="f1_link3_1" class="collision" type="sphere" size="0.0034"/>
              <body name="f1_tip" pos="0.020 0 0">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
                <geom type="sphere" size="0.003" rgba="0.95 0.55 0.10 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="f2_base" pos="0.0020096189432334184 -0.003480762113533155 0" euler="0 0 4.1887902047863905">
        <inertial pos="0 0 0" mass="0.005" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="f2_base_0" class="collision" type="cylinder" size="0.004 0.001" pos="0 0 0.001"/>
        <body name="f2_link1">
          <joint name="f2_joint1" type="hinge" axis="0 0 1" range="-3.141592653589793 3.141592653589793"/>
          <inertial pos="0 0 0.01" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.020" size="0.0025"/>
          <geom name="f2_link1_0" class="collision" type="cylinder" size="0.0025 0.01" pos="0 0 0.01"/>
          <body name="f2_link2" pos="0 0 0.020">
            <joint name="f2_joint2" type="hinge" axis="0 -1 0" range="-1.5707963267948966 1.5707963267948966"/>
            <inertial pos="0.015 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
            <geom type="capsule" fromto="0 0 0 0.030 0 0" size="0.0025"/>
            <geom name="f2_link2_0" class="collision" type="cylinder" size="0.0025 0.015" pos="0.015 0 0" euler="0 1.5707963267948966 0"/>
            <geom name="f2_link2_1" class="collision" type="sphere" size="0.0034"/>
            <body name="f2_link3" pos="0.030 0 0">
              <joint name="f2_joint3" type="hinge" axis="0 -1 0" range="-2.356194490192345 2.356194490192345"/>
              <inertial pos="0.01 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
              <geom type="capsule" fromto="0 0 0 0.020 0 0" size="0.0025"/>
              <geom name="f2_link3_0" class="collision" type="cylinder" size="0.0025 0.008" pos="0.008 0 0" euler="0 1.5707963267948966 0"/>
              <geom name="f2_link3_1" class="collision" type="sphere" size="0.0034"/>
              <body name="f2_tip" pos="0.020 0 0">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
                <geom type="sphere" size="0.003" rgba="0.95 0.55 0.10 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="f3_base" pos="0.0020096189432334184 0.003480762113533155 0" euler="0 0 5.235987755982989">
        <inertial pos="0 0 0" mass="0.005" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="f3_base_0" class="collision" type="cylinder" size="0.004 0.001" pos="0 0 0.001"/>
        <body name="f3_link1">
          <joint name="f3_joint1" type="hinge" axis="0 0 1" range="-3.141592653589793 3.141592653589793"/>
          <inertial pos="0 0 0.01" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.020" size="0.0025"/>
          <geom name="f3_link1_0" class="collision" type="cylinder" size="0.0025 0.01" pos="0 0 0.01"/>
          <body name="f3_link2" pos="0 0 0.020">
            <joint name="f3_joint2" type="hinge" axis="0 -1 0" range="-1.5707963267948966 1.5707963267948966"/>
            <inertial pos="0.015 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
            <geom type="capsule" fromto="0 0 0 0.030 0 0" size="0.0025"/>
            <geom name="f3_link2_0" class="collision" type="cylinder" size="0.0025 0.015" pos="0.015 0 0" euler="0 1.5707963267948966 0"/>
            <geom name="f3_link2_1" class="collision" type="sphere" size="0.0034"/>
            <body name="f3_link3" pos="0.030 0 0">
              <joint name="f3_joint3" type="hinge" axis="0 -1 0" range="-2.356194490192345 2.356194490192345"/>
              <inertial pos="0.01 0 0" mass="0.01" diaginertia="1e-7 1e-7 1e-7"/>
              <geom type="capsule" fromto="0 0 0 0.020 0 0" size="0.0025"/>
              <geom name="f3_link3_0" class="collision" type="cylinder" size="0.0025 0.008" pos="0.008 0 0" euler="0 1.5707963267948966 0"/>
              <geom name="f3_link3_1" class="collision" type="sphere" size="0.0034"/>
              <body name="f3_tip" pos="0.020 0 0">
                <inertial pos="0 0 0" mass="0.001" diaginertia="1e-9 1e-9 1e-9"/>
                <geom type="sphere" size="0.003" rgba="0.95 0.55 0.10 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
