<?xml version="1.0"?>
<!-- fuzz regression: a xacro expression that builds a 10 GB string (memory). Nothing bounds the memory a
     xacro expression may take: in-process it ends in the OOM killer, under RLIMIT_AS in a MemoryError. -->
<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="base"/>
  <link name="tip_${len('a'*10**10)}"/>
</robot>
