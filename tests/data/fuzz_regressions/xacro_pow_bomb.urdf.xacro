<?xml version="1.0"?>
<!-- fuzz regression: a xacro expression that computes 9**9**9 (CPU). The loader refuses it only after its
     30 s xacro budget, beyond the fuzz budget of 10 s per input. -->
<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="base"/>
  <link name="tip_${9**9**9}"/>
</robot>
