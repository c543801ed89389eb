<?xml version="1.0"?>
<!-- fuzz regression: a xacro expression that builds a 10 GB string (memory). It used to end in the OOM
     killer in-process; the loader now caps a xacro expansion's address space (2 GiB) and says so. -->
<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <link name="base"/>
  <link name="tip_${len('a'*10**10)}"/>
</robot>
