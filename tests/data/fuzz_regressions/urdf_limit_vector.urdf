<?xml version="1.0"?>
<!-- fuzz regression: a joint limit given as three numbers. Expected: ModelLoadError naming the joint. -->
<robot name="r">
  <link name="base"/>
  <link name="tip"/>
  <joint name="j" type="revolute">
    <parent link="base"/>
    <child link="tip"/>
    <axis xyz="0 0 1"/>
    <limit lower="0 0 0" upper="1" effort="1" velocity="1"/>
  </joint>
</robot>
