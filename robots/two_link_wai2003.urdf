<?xml version="1.0"?>
<!-- The planar two-link arm of R.-J. Wai, Neurocomputing 51 (2003), Eq. 29-30, Fig. 2.
     Point masses m1 = 0.8 kg and m2 = 2.3 kg at the link tips, l1 = l2 = 1 m.
     The arm moves in the world x-z plane; joint angles are measured from the
     horizontal (x axis), positive upwards (rotation about -y), so gravity
     (-z, 9.8 m/s^2 set in two_link_wai2003.json) acts in the plane of motion.
     Visual geometry is simple: a cylinder per link, a sphere per joint and per mass. -->
<robot name="two_link_wai2003">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.15 0.45 0.85 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.10 1"/></material>
  <material name="mass_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <link name="base_link">
    <visual>
      <origin xyz="0 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.25 0.25 0.3"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="1000" velocity="100"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.08"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="mass_red"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="1000" velocity="100"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963268 0"/>
      <geometry><cylinder radius="0.035" length="1.0"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin xyz="1 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.09"/></geometry>
      <material name="mass_red"/>
    </visual>
  </link>

  <joint name="tip1_joint" type="fixed">
    <parent link="link1"/>
    <child link="tip1"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip1"/>

  <joint name="tip2_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip2"/>
</robot>
