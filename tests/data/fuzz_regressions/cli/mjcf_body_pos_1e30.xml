<?xml version="1.0"?>
<!-- fuzz regression (CLI): the built-in MJCF hand with link 2 of finger 3 at 1e30 m. MuJoCo's compiler warned
     "Inertia matrix is too close to singular" on stderr (and wrote MUJOCO_LOG.TXT into the current folder)
     before dexmanip's one-line error "pos ... is beyond 1000 m": now the error is the only line. -->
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
          <body name="f3_link2" pos="0 0 1e30">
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
