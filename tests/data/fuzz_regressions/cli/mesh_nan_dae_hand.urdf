<?xml version="1.0"?>
<robot name="mesh_finger">
  <!-- fuzz regression (CLI): a COLLADA mesh with a nan in a float_array, as the OBJ case. -->
  <link name="palm"/>
  <joint name="j1" type="revolute">
    <parent link="palm"/><child link="l1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0 0.01"/><geometry><mesh filename="mesh_nan.dae" scale="1 1 1"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="f1_tip"/><origin xyz="0 0 0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="f1_tip"><collision><geometry><mesh filename="mesh_nan.dae"/></geometry></collision></link>
</robot>
