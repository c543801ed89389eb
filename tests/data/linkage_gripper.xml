<!-- A two-finger parallel-linkage gripper written for dexmanip's tests, after the kinematic structure of the
     Robotiq 2F-85 in MuJoCo Menagerie (dimensions rounded, primitive geoms, no meshes): on each side a driver
     (actuated) carrying a coupler, and a spring link carrying a follower, closed by a connect equality between
     the follower and the coupler; a joint equality ties the two drivers and an actuated fixed tendon
     ("split") restates that coupling. -->
<mujoco model="linkage_gripper">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <joint axis="1 0 0"/>
    <geom type="capsule" size="0.004" density="1000"/>
    <default class="driver"><joint range="0 0.8" armature="0.005" damping="0.1"/></default>
    <default class="coupler"><joint range="-1.57 0"/></default>
    <default class="spring"><joint range="-0.3 0.8" stiffness="0.05" springref="2.6" damping="0.00125"/></default>
    <default class="follower"><joint range="-0.87 0.87" pos="0 -0.018 0.0065"/></default>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.01">
      <geom type="box" size="0.03 0.045 0.03" pos="0 0 0.03"/>
      <body name="right_driver" pos="0 0.031 0.055">
        <joint name="right_driver_joint" class="driver"/>
        <geom fromto="0 0 0 0 0.0315 -0.004"/>
        <body name="right_coupler" pos="0 0.0315 -0.004">
          <joint name="right_coupler_joint" class="coupler"/>
          <geom fromto="0 0 0 0 0.004 0.048"/>
        </body>
      </body>
      <body name="right_spring_link" pos="0 0.013 0.061">
        <joint name="right_spring_link_joint" class="spring"/>
        <geom fromto="0 0 0 0 0.055 0.0375"/>
        <body name="right_follower" pos="0 0.055 0.0375">
          <joint name="right_follower_joint" class="follower"/>
          <geom fromto="0 -0.018 0.0065 0 -0.019 0.0135"/>
          <body name="right_pad" pos="0 -0.019 0.0135">
            <geom type="box" size="0.011 0.004 0.019" pos="0 -0.0026 0.019"/>
          </body>
        </body>
      </body>
      <body name="left_driver" pos="0 -0.031 0.055" quat="0 0 0 1">
        <joint name="left_driver_joint" class="driver"/>
        <geom fromto="0 0 0 0 0.0315 -0.004"/>
        <body name="left_coupler" pos="0 0.0315 -0.004">
          <joint name="left_coupler_joint" class="coupler"/>
          <geom fromto="0 0 0 0 0.004 0.048"/>
        </body>
      </body>
      <body name="left_spring_link" pos="0 -0.013 0.061" quat="0 0 0 1">
        <joint name="left_spring_link_joint" class="spring"/>
        <geom fromto="0 0 0 0 0.055 0.0375"/>
        <body name="left_follower" pos="0 0.055 0.0375">
          <joint name="left_follower_joint" class="follower"/>
          <geom fromto="0 -0.018 0.0065 0 -0.019 0.0135"/>
          <body name="left_pad" pos="0 -0.019 0.0135">
            <geom type="box" size="0.011 0.004 0.019" pos="0 -0.0026 0.019"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <tendon>
    <fixed name="split">
      <joint joint="right_driver_joint" coef="0.5"/>
      <joint joint="left_driver_joint" coef="0.5"/>
    </fixed>
  </tendon>
  <equality>
    <connect anchor="0 0 0" body1="right_follower" body2="right_coupler"/>
    <connect anchor="0 0 0" body1="left_follower" body2="left_coupler"/>
    <joint joint1="right_driver_joint" joint2="left_driver_joint" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <general name="fingers" tendon="split" ctrlrange="0 255" gainprm="0.3" biasprm="0 -100 -10" biastype="affine"/>
  </actuator>
</mujoco>
