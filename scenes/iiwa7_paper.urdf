<?xml version="1.0"?>
<!--
  The VCC paper's 7-DOF scene ("7DOF IIWA", Table I): a KUKA LBR iiwa 7 with box
  collision geometry and a Schunk WSG 50 gripper (fingers welded), between two shelves,
  above the ground. Written for this project from the numbers of the paper's environment
  (github wernerpe/iris_benchmarks, iris_environments/environments.py,
  plant_builder_7dof_iiwa, which loads the model directives
  7_dof_directives_newshelf.yaml; models read from the copy in
  github Michaelszeng/iris_benchmarks_scenes_urdf, iris_environments/):
  - iiwa7_with_box_collision.sdf: collision boxes, joint limits; the SDF's link poses
    (model frame, at q = 0: rpy 1.5708 / -3.14159 as written there) and joint axes
    (model frame) converted to URDF joint origins and child-frame axes, so the link
    frames are the SDF's (tests/test_iiwa7_paper.py checks them against the SDF's
    numbers at random configurations);
  - schunk_wsg_50_welded_fingers.sdf: its 'body' welded at iiwa_link_7 with translation
    (0, 0, 0.114) and rpy (90, 0, 0) deg; the fingers' poses made relative to the body;
  - shelves_big.sdf, twice: its 'bottom' body at world (-0.5, +-0.45, 0); its six boxes
    (all welded to 'bottom') as one link each ('shelves1' at y = +0.45);
  - ground_big.urdf at world (0, 0, -0.05): a 4 x 0.1 x 4 box turned by rpy (1.5707, 0, 0).
  Only collision geometry; dummy inertias. Collision filtering as Drake does it for the
  source: bodies welded together and a joint's parent and child are not checked (the
  source declares no collision filter groups).
-->
<robot name="iiwa7_paper">
  <link name="world"/>
  <link name="iiwa_link_0"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="-0.004563 0.0 0.07875" rpy="0.0 0.0 0.0"/><geometry><box size="0.216874 0.207874 0.1575"/></geometry></collision></link>
  <joint name="iiwa_base_weld" type="fixed"><parent link="world"/><child link="iiwa_link_0"/><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/></joint>
  <link name="iiwa_link_1"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 -0.023301 0.127997" rpy="0.0 0.0 0.0"/><geometry><box size="0.13596 0.182584 0.260995"/></geometry></collision></link>
  <joint name="iiwa_joint_1" type="revolute"><parent link="iiwa_link_0"/><child link="iiwa_link_1"/><origin xyz="0.0 0.0 0.1575" rpy="0.0 0.0 0.0"/><axis xyz="0.0 0.0 1.0"/><limit lower="-2.96706" upper="2.96706" effort="300" velocity="10"/></joint>
  <link name="iiwa_link_2"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0580045 0.0173035" rpy="0.0 0.0 0.0"/><geometry><box size="0.135988 0.251991 0.182605"/></geometry></collision></link>
  <joint name="iiwa_joint_2" type="revolute"><parent link="iiwa_link_1"/><child link="iiwa_link_2"/><origin xyz="0.0 0.0 0.18300000000000002" rpy="1.5708 0.0 -3.14159"/><axis xyz="-2.65358979335273e-06 3.6732051033336414e-06 0.999999999989733"/><limit lower="-2.0944" upper="2.0944" effort="300" velocity="10"/></joint>
  <link name="iiwa_link_3"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0182965 0.11073" rpy="0.0 0.0 0.0"/><geometry><box size="0.135987 0.182593 0.29346"/></geometry></collision></link>
  <joint name="iiwa_joint_3" type="revolute"><parent link="iiwa_link_2"/><child link="iiwa_link_3"/><origin xyz="0.0 0.18399999999875866 -6.758697390157694e-07" rpy="1.5708 2.653589793337943e-06 -3.1415926535800462"/><axis xyz="0.0 0.0 1.0"/><limit lower="-2.96706" upper="2.96706" effort="300" velocity="10"/></joint>
  <link name="iiwa_link_4"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0580045 0.0233035" rpy="0.0 0.0 0.0"/><geometry><box size="0.135988 0.251991 0.182605"/></geometry></collision></link>
  <joint name="iiwa_joint_4" type="revolute"><parent link="iiwa_link_3"/><child link="iiwa_link_4"/><origin xyz="0.0 0.0 0.21550000000000002" rpy="1.5708 0.0 0.0"/><axis xyz="0.0 3.673205103346574e-06 0.9999999999932537"/><limit lower="-2.0944" upper="2.0944" effort="300" velocity="10"/></joint>
  <link name="iiwa_link_5"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.015546 0.102458" rpy="0.0 0.0 0.0"/><geometry><box size="0.135999 0.167092 0.276916"/></geometry></collision></link>
  <joint name="iiwa_joint_5" type="revolute"><parent link="iiwa_link_4"/><child link="iiwa_link_5"/><origin xyz="0.0 0.18399999999875882 -6.758697390157703e-07" rpy="1.5708 -2.6535897933379425e-06 3.1415926535800462"/><axis xyz="0.0 0.0 1.0"/><limit lower="-2.96706" upper="2.96706" effort="300" velocity="10"/></joint>
  <link name="iiwa_link_6"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.132334 0.177387 0.137409"/></geometry></collision></link>
  <joint name="iiwa_joint_6" type="revolute"><parent link="iiwa_link_5"/><child link="iiwa_link_6"/><origin xyz="0.0 0.0 0.2154999999999999" rpy="1.5708 0.0 0.0"/><axis xyz="-2.65358979335273e-06 3.6732051033336414e-06 0.999999999989733"/><limit lower="-2.0944" upper="2.0944" effort="300" velocity="10"/></joint>
  <link name="iiwa_link_7"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.021997" rpy="0.0 0.0 0.0"/><geometry><box size="0.10385 0.103885 0.045"/></geometry></collision></link>
  <joint name="iiwa_joint_7" type="revolute"><parent link="iiwa_link_6"/><child link="iiwa_link_7"/><origin xyz="0.0 0.08049999999945712 -2.956930108193996e-07" rpy="1.5708 2.653589793337943e-06 -3.1415926535800462"/><axis xyz="0.0 0.0 1.0"/><limit lower="-3.05433" upper="3.05433" effort="300" velocity="10"/></joint>
  <link name="wsg_body"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.146 0.0725 0.05"/></geometry></collision></link>
  <joint name="wsg_weld" type="fixed"><parent link="iiwa_link_7"/><child link="wsg_body"/><origin xyz="0.0 0.0 0.114" rpy="1.5707963267948966 0.0 0.0"/></joint>
  <link name="wsg_left_finger"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.012 0.082 0.02"/></geometry></collision></link>
  <joint name="wsg_left_finger_weld" type="fixed"><parent link="wsg_body"/><child link="wsg_left_finger"/><origin xyz="-0.06 0.07713300000000001 0.0" rpy="0.0 3.141592 0.0"/></joint>
  <link name="wsg_right_finger"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.012 0.082 0.02"/></geometry></collision></link>
  <joint name="wsg_right_finger_weld" type="fixed"><parent link="wsg_body"/><child link="wsg_right_finger"/><origin xyz="0.06 0.07713300000000001 0.0" rpy="0.0 0.0 0.0"/></joint>
  <link name="shelves1"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision><collision><origin xyz="0.0 0.0 1.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision><collision><origin xyz="0.0 0.3 0.5" rpy="1.57 0.0 0.0"/><geometry><box size="0.3 1.0 0.016"/></geometry></collision><collision><origin xyz="0.0 -0.3 0.5" rpy="1.57 0.0 0.0"/><geometry><box size="0.3 1.0 0.016"/></geometry></collision><collision><origin xyz="0.0 0.0 0.45" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision><collision><origin xyz="0.0 0.0 0.78" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision></link>
  <joint name="shelves1_weld" type="fixed"><parent link="world"/><child link="shelves1"/><origin xyz="-0.5 0.45 0.0" rpy="0.0 0.0 0.0"/></joint>
  <link name="shelves2"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision><collision><origin xyz="0.0 0.0 1.0" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision><collision><origin xyz="0.0 0.3 0.5" rpy="1.57 0.0 0.0"/><geometry><box size="0.3 1.0 0.016"/></geometry></collision><collision><origin xyz="0.0 -0.3 0.5" rpy="1.57 0.0 0.0"/><geometry><box size="0.3 1.0 0.016"/></geometry></collision><collision><origin xyz="0.0 0.0 0.45" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision><collision><origin xyz="0.0 0.0 0.78" rpy="0.0 0.0 0.0"/><geometry><box size="0.3 0.6 0.016"/></geometry></collision></link>
  <joint name="shelves2_weld" type="fixed"><parent link="world"/><child link="shelves2"/><origin xyz="-0.5 -0.45 0.0" rpy="0.0 0.0 0.0"/></joint>
  <link name="ground"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial><collision><origin xyz="0.0 0.0 0.0" rpy="1.5707 0.0 0.0"/><geometry><box size="4.0 0.1 4.0"/></geometry></collision></link>
  <joint name="ground_weld" type="fixed"><parent link="world"/><child link="ground"/><origin xyz="0.0 0.0 -0.05" rpy="0.0 0.0 0.0"/></joint>
</robot>
