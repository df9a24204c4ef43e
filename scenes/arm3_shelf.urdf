<?xml version="1.0"?>
<!--
  A 3-joint arm in front of a box shelf (vcc-pipeline's own 3-DOF benchmark scene).
  arm_yaw turns the column about the vertical z axis; arm_shoulder and arm_elbow pitch
  the two arm links about horizontal axes, so the arm reaches into the shelf's two
  compartments (between the boards at z = 0.10, 0.35 and 0.60), over the shelf, down to
  the floor and round behind itself. Primitive geometry only (boxes, cylinders, a
  sphere); the base, the shelf and the floor are welded to the world.
-->
<robot name="arm3_shelf">
  <link name="world"/>

  <!-- fixed obstacles -->
  <link name="base">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.08" length="0.10"/></geometry></collision>
  </link>
  <joint name="base_weld" type="fixed"><parent link="world"/><child link="base"/></joint>

  <link name="shelf">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <!-- back panel, two sides, three boards -->
    <collision><origin xyz="0.86 0 0.36"/><geometry><box size="0.02 0.80 0.72"/></geometry></collision>
    <collision><origin xyz="0.70 0.40 0.36"/><geometry><box size="0.34 0.02 0.72"/></geometry></collision>
    <collision><origin xyz="0.70 -0.40 0.36"/><geometry><box size="0.34 0.02 0.72"/></geometry></collision>
    <collision><origin xyz="0.70 0 0.10"/><geometry><box size="0.34 0.80 0.02"/></geometry></collision>
    <collision><origin xyz="0.70 0 0.35"/><geometry><box size="0.34 0.80 0.02"/></geometry></collision>
    <collision><origin xyz="0.70 0 0.60"/><geometry><box size="0.34 0.80 0.02"/></geometry></collision>
  </link>
  <joint name="shelf_weld" type="fixed"><parent link="world"/><child link="shelf"/></joint>

  <link name="floor">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0.2 0 -0.02"/><geometry><box size="2.0 2.0 0.04"/></geometry></collision>
  </link>
  <joint name="floor_weld" type="fixed"><parent link="world"/><child link="floor"/></joint>

  <!-- the arm -->
  <link name="column">
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <collision><origin xyz="0 0 0.07"/><geometry><cylinder radius="0.045" length="0.14"/></geometry></collision>
  </link>
  <joint name="arm_yaw" type="revolute">
    <parent link="base"/><child link="column"/><origin xyz="0 0 0.10"/>
    <axis xyz="0 0 1"/><limit lower="-2.6" upper="2.6" effort="10" velocity="1"/>
  </joint>

  <link name="upper_arm">
    <inertial><origin xyz="0.25 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.25 0 0"/><geometry><box size="0.44 0.06 0.06"/></geometry></collision>
  </link>
  <joint name="arm_shoulder" type="revolute">
    <parent link="column"/><child link="upper_arm"/><origin xyz="0 0 0.16"/>
    <axis xyz="0 1 0"/><limit lower="-1.5" upper="1.5" effort="10" velocity="1"/>
  </joint>

  <link name="forearm">
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial>
    <collision><origin xyz="0.21 0 0"/><geometry><box size="0.36 0.05 0.05"/></geometry></collision>
    <collision><origin xyz="0.42 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="arm_elbow" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/><origin xyz="0.50 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="10" velocity="1"/>
  </joint>
</robot>
