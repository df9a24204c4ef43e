<?xml version="1.0"?>
<!--
  UR3 in front of a shelf (the VCC paper's 5-DOF UR3 environment). Kinematics: the
  published UR3 parameters (d1 0.1519, a2 0.24365, a3 0.21325, d4 0.11235, d5 0.08535,
  d6 0.0819; ur_description's joint frames); collision geometry: cylinders of roughly
  the links' size (primitive geometry, no meshes). The last joint (wrist_3) is fixed,
  so the arm has 5 DOF. The shelf is made of boxes welded to the world.
-->
<robot name="ur3_shelf">
  <link name="world"/>
  <link name="base_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><cylinder radius="0.064" length="0.09"/></geometry></collision></link>
  <joint name="base_weld" type="fixed"><parent link="world"/><child link="base_link"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="shoulder_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.058" length="0.11"/></geometry></collision></link>
  <joint name="shoulder_pan_joint" type="revolute"><parent link="base_link"/><child link="shoulder_link"/><origin xyz="0 0 0.1519" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3.141593" upper="3.141593" effort="50" velocity="3"/></joint>
  <link name="upper_arm_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.058" length="0.11"/></geometry></collision><collision><origin xyz="0 -0.003 0.13" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.16"/></geometry></collision></link>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_link"/><child link="upper_arm_link"/><origin xyz="0 0.1198 0" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/><limit lower="-3.141593" upper="3.141593" effort="50" velocity="3"/></joint>
  <link name="forearm_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.048" length="0.09"/></geometry></collision><collision><origin xyz="0 0 0.115" rpy="0 0 0"/><geometry><cylinder radius="0.038" length="0.15"/></geometry></collision></link>
  <joint name="elbow_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/><origin xyz="0 -0.0925 0.24365" rpy="0 0 0"/><axis xyz="0 1 0"/><limit lower="-3.141593" upper="3.141593" effort="50" velocity="3"/></joint>
  <link name="wrist_1_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.035" length="0.09"/></geometry></collision></link>
  <joint name="wrist_1_joint" type="revolute"><parent link="forearm_link"/><child link="wrist_1_link"/><origin xyz="0 0 0.21325" rpy="0 1.5707963267948966 0"/><axis xyz="0 1 0"/><limit lower="-3.141593" upper="3.141593" effort="50" velocity="3"/></joint>
  <link name="wrist_2_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.035" length="0.085"/></geometry></collision></link>
  <joint name="wrist_2_joint" type="revolute"><parent link="wrist_1_link"/><child link="wrist_2_link"/><origin xyz="0 0.08505 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3.141593" upper="3.141593" effort="50" velocity="3"/></joint>
  <link name="wrist_3_link"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0 0.02 0" rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.033" length="0.05"/></geometry></collision><collision><origin xyz="0.000 0.080 0.000"/><geometry><box size="0.050 0.060 0.050"/></geometry></collision></link>
  <joint name="wrist_3_joint" type="fixed"><parent link="wrist_2_link"/><child link="wrist_3_link"/><origin xyz="0 0 0.08535" rpy="0 0 0"/></joint>
  <link name="shelf"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.620 0.000 0.450"/><geometry><box size="0.020 0.700 0.900"/></geometry></collision><collision><origin xyz="0.470 0.350 0.450"/><geometry><box size="0.300 0.020 0.900"/></geometry></collision><collision><origin xyz="0.470 -0.350 0.450"/><geometry><box size="0.300 0.020 0.900"/></geometry></collision><collision><origin xyz="0.470 0.000 0.200"/><geometry><box size="0.300 0.700 0.020"/></geometry></collision><collision><origin xyz="0.470 0.000 0.500"/><geometry><box size="0.300 0.700 0.020"/></geometry></collision><collision><origin xyz="0.470 0.000 0.900"/><geometry><box size="0.300 0.700 0.020"/></geometry></collision></link>
  <joint name="shelf_weld" type="fixed"><parent link="world"/><child link="shelf"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
  <link name="floor"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.000 0.000 -0.030"/><geometry><box size="2.000 2.000 0.040"/></geometry></collision></link>
  <joint name="floor_weld" type="fixed"><parent link="world"/><child link="floor"/><origin xyz="0 0 0" rpy="0 0 0"/></joint>
</robot>
