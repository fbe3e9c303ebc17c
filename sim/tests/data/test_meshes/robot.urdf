<?xml version="1.0"?>
<!-- A fixed base and four links whose collision meshes come in each format clearbench loads. -->
<robot name="mesh_formats">
  <link name="base"/>
  <link name="obj_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><geometry><mesh filename="package://test_meshes/meshes/cube.obj"/></geometry></collision>
  </link>
  <link name="stl_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><geometry><mesh filename="package://test_meshes/meshes/cube.stl"/></geometry></collision>
  </link>
  <link name="dae_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><geometry><mesh filename="package://test_meshes/meshes/cube.dae"/></geometry></collision>
  </link>
  <link name="corrupt_link">
    <inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <collision><geometry><mesh filename="package://test_meshes/meshes/corrupt.stl"/></geometry></collision>
  </link>
  <joint name="j_obj" type="fixed"><origin xyz="0.2 0 0.5"/><parent link="base"/><child link="obj_link"/></joint>
  <joint name="j_stl" type="fixed"><origin xyz="0.4 0 0.5"/><parent link="base"/><child link="stl_link"/></joint>
  <joint name="j_dae" type="fixed"><origin xyz="0.6 0 0.5"/><parent link="base"/><child link="dae_link"/></joint>
  <joint name="j_corrupt" type="fixed"><origin xyz="0.8 0 0.5"/><parent link="base"/><child link="corrupt_link"/></joint>
</robot>
