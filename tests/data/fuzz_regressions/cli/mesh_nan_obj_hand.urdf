<?xml version="1.0"?>
<robot name="mesh_finger">
  <!-- fuzz regression (CLI): an OBJ mesh with a nan coordinate. coal printed "eigen: too many iterations in Jacobi transform." twelve times before the one-line error: now the file is refused before assimp reads it. -->
  <link name="palm"/>
  <joint name="j1" type="revolute">
    <parent link="palm"/><child link="l1"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0 0 0.01"/><geometry><mesh filename="mesh_nan.obj" scale="1 1 1"/></geometry></collision>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="f1_tip"/><origin xyz="0 0 0.03" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <link name="f1_tip"><collision><geometry><mesh filename="mesh_nan.obj"/></geometry></collision></link>
</robot>
