<?xml version="1.0"?>
<!-- A planar 3-link arm about parallel z axes (links 0.9 / 0.8 / 0.5 m, point-like masses 1.0 / 0.7 / 0.3 kg
     at the link tips, as the paper's arm has): one joint more than a planar task's two coordinates, the
     smallest redundant arm (preset planar3, D30). -->
<robot name="planar3">
  <link name="world"/>
  <joint name="q1" type="continuous">
    <parent link="world"/><child link="link1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.9 0 0"/><mass value="1.0"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="q2" type="continuous">
    <parent link="link1"/><child link="link2"/><origin xyz="0.9 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.8 0 0"/><mass value="0.7"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="q3" type="continuous">
    <parent link="link2"/><child link="link3"/><origin xyz="0.8 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.5 0 0"/><mass value="0.3"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
  </link>
  <joint name="tip_joint" type="fixed"><parent link="link3"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
  <link name="tip"/>
</robot>
