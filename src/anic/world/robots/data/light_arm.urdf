<?xml version="1.0"?>
<!-- Two uniform 1 kg rods of 1 m about parallel z axes: the paper's planar arm (1 m links) with its
     point masses at the link tips replaced by rods, a third of its inertia about joint 1 (preset light_arm). -->
<robot name="light_arm">
  <link name="world"/>
  <joint name="q1" type="continuous">
    <parent link="world"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.5 0 0"/><mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.0833333333333333"/></inertial>
  </link>
  <joint name="q2" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.5 0 0"/><mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="0.0833333333333333" iyz="0" izz="0.0833333333333333"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="1 0 0"/></joint>
  <link name="tip"/>
</robot>
