<?xml version="1.0"?>
<!--
  3DOF "Flipper" (after the VCC paper's 3-DOF Flipper environment): a two-joint arm
  (joints arm_shoulder, arm_elbow) and a one-joint flipper (flipper_hinge) facing each
  other across a table, with a box standing between them. All joints turn about the
  vertical z axis, so the three moving links sweep one horizontal layer and can hit the
  box, the two bases and each other. Primitive geometry only; every link but the world
  is a child of a joint, and the fixed links (bases, box) are welded to the world.
-->
<robot name="flipper3">
  <link name="world"/>

  <!-- fixed obstacles -->
  <link name="table_box">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0.36 0.05"/><geometry><box size="0.26 0.26 0.30"/></geometry></collision>
    <collision><origin xyz="-0.05 -0.48 0.05"/><geometry><box size="0.16 0.16 0.30"/></geometry></collision>
  </link>
  <joint name="table_box_weld" type="fixed">
    <parent link="world"/><child link="table_box"/>
  </joint>

  <link name="arm_base">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision>
  </link>
  <joint name="arm_base_weld" type="fixed">
    <parent link="world"/><child link="arm_base"/><origin xyz="-0.7 0 0"/>
  </joint>

  <link name="flipper_base">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 -0.1"/><geometry><cylinder radius="0.08" length="0.1"/></geometry></collision>
  </link>
  <joint name="flipper_base_weld" type="fixed">
    <parent link="world"/><child link="flipper_base"/><origin xyz="0.7 0 0"/>
  </joint>

  <!-- the two-joint arm -->
  <link name="arm_link1">
    <inertial><origin xyz="0.25 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.26 0 0"/><geometry><box size="0.40 0.07 0.07"/></geometry></collision>
  </link>
  <joint name="arm_shoulder" type="revolute">
    <parent link="arm_base"/><child link="arm_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="10" velocity="1"/>
  </joint>

  <link name="arm_link2">
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.24 0 0"/><geometry><box size="0.36 0.06 0.06"/></geometry></collision>
  </link>
  <joint name="arm_elbow" type="revolute">
    <parent link="arm_link1"/><child link="arm_link2"/>
    <origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="10" velocity="1"/>
  </joint>

  <!-- the one-joint flipper, pointing at the arm (along -x) at q = 0 -->
  <link name="flipper_link">
    <inertial><origin xyz="-0.3 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.03" iyz="0" izz="0.03"/></inertial>
    <collision><origin xyz="-0.34 0 0"/><geometry><box size="0.52 0.08 0.08"/></geometry></collision>
  </link>
  <joint name="flipper_hinge" type="revolute">
    <parent link="flipper_base"/><child link="flipper_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="10" velocity="1"/>
  </joint>
</robot>
