<?xml version="1.0" encoding="utf-8"?>
<!--
  SO-101 arm (TheRobotStudio / Hugging Face LeRobot), simplified model written for armsync.
  NOT the manufacturer's file: an approximation, written by hand for the leader role.

  Chain: base_link -> shoulder_pan -> shoulder_lift -> elbow_flex -> wrist_flex -> wrist_roll
  (5 revolute joints, LeRobot's motor order 1..5) -> fixed joint -> gripper_tip. The gripper
  joint (motor 6) is left out; the moving jaw's mass is lumped into gripper_link (jaw closed).

  Where the numbers come from
  - Joint origins, axes (with their signs), joint limits, link masses and centres of mass:
    read from the published SO-101 model, github.com/TheRobotStudio/SO-ARM100,
    Simulation/SO101/so101_new_calib.urdf (last changed in commit 385e8d7, read at fda892c;
    generated there by onshape-to-robot from the CAD). "new calib": q = 0 is the middle of
    each joint's range, as in LeRobot. Here they are re-expressed in frames that are all
    parallel to base_link at q = 0 (x forward, z up), rounded to 0.1 mm; the published
    frames' rotations are not used. gripper_tip is that file's gripper_frame_link origin
    (between the jaw tips); its axes here are gripper_link's (x = approach at q = 0).
  - Inertia tensors: NOT the published ones. Each moving link is a solid box (its first
    <visual>, same origin and size) of the published mass, about the published centre of
    mass: I = m/12 (b^2 + c^2), ... Principal moments are 0.67 to 1.26 times the CAD
    values; products of inertia are left out.
  - effort 2.94 N m: Feetech STS3215 (1/345 gear, 12 V) stall torque, 30 kg cm, the value the
    SO-ARM100 MuJoCo model uses. The SO-101 leader's servos (1/191 and 1/147 at 7.4 V, one
    1/345) are weaker; for a leader moved by hand this is a bound, not a drive.
    velocity 4.71 rad/s: STS3215 no-load speed, 0.222 s / 60 deg at 12 V (45 rpm).
  - Visual geometry: boxes and cylinders only (no meshes).

  Licence: SO-ARM100 is Apache-2.0 (Copyright TheRobotStudio and contributors); this file
  reproduces none of its text or meshes, only numbers of the published design, with this
  attribution. It is distributed with armsync under armsync's licence (BSD-3-Clause).
-->
<robot name="so101">
  <material name="printed"><color rgba="0.95 0.85 0.2 1"/></material>
  <material name="servo"><color rgba="0.1 0.1 0.1 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0.0137 0 0.0335" rpy="0 0 0"/>
      <mass value="0.147"/>
      <inertia ixx="1.302e-4" ixy="0" ixz="0" iyy="1.743e-4" iyz="0" izz="2.009e-4"/>
    </inertial>
    <visual>
      <origin xyz="0.0137 0 0.0335" rpy="0 0 0"/>
      <geometry><box size="0.10 0.08 0.065"/></geometry>
      <material name="printed"/>
    </visual>
  </link>

  <joint name="shoulder_pan" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0.0388 0 0.0624" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.91986" upper="1.91986" effort="2.94" velocity="4.71"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.0308 0 0.0253" rpy="0 0 0"/>
      <mass value="0.100"/>
      <inertia ixx="7.708e-5" ixy="0" ixz="0" iyy="7.354e-5" iyz="0" izz="3.021e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.0308 0 0.0253" rpy="0 0 0"/>
      <geometry><box size="0.04 0.045 0.085"/></geometry>
      <material name="printed"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.012" length="0.01"/></geometry>
      <material name="servo"/>
    </visual>
  </link>

  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0.0304 -0.0183 0.0542" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.74533" upper="1.74533" effort="2.94" velocity="4.71"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.0084 0.0184 0.0899" rpy="0 0.2439 0"/>
      <mass value="0.103"/>
      <inertia ixx="1.515e-4" ixy="0" ixz="0" iyy="1.418e-4" iyz="0" izz="2.511e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.0084 0.0184 0.0899" rpy="0 0.2439 0"/>
      <geometry><box size="0.03 0.045 0.125"/></geometry>
      <material name="printed"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.012" length="0.01"/></geometry>
      <material name="servo"/>
    </visual>
  </link>

  <joint name="elbow_flex" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="lower_arm_link"/>
    <origin xyz="0.0280 0 0.1126" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.69" upper="1.69" effort="2.94" velocity="4.71"/>
  </joint>

  <link name="lower_arm_link">
    <inertial>
      <origin xyz="0.0981 0.0183 0.0032" rpy="0 0 0"/>
      <mass value="0.104"/>
      <inertia ixx="2.535e-5" ixy="0" ixz="0" iyy="1.543e-4" iyz="0" izz="1.640e-4"/>
    </inertial>
    <visual>
      <origin xyz="0.0981 0.0183 0.0032" rpy="0 0 0"/>
      <geometry><box size="0.13 0.045 0.03"/></geometry>
      <material name="printed"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.012" length="0.01"/></geometry>
      <material name="servo"/>
    </visual>
  </link>

  <joint name="wrist_flex" type="revolute">
    <parent link="lower_arm_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.1349 0 0.0052" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.65806" upper="1.65806" effort="2.94" velocity="4.71"/>
  </joint>

  <link name="wrist_link">
    <inertial>
      <origin xyz="0.0386 0.0281 0.0001" rpy="0 0 0"/>
      <mass value="0.079"/>
      <inertia ixx="2.140e-5" ixy="0" ixz="0" iyy="2.452e-5" iyz="0" izz="2.979e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.0386 0.0281 0.0001" rpy="0 0 0"/>
      <geometry><box size="0.05 0.045 0.035"/></geometry>
      <material name="printed"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.012" length="0.01"/></geometry>
      <material name="servo"/>
    </visual>
  </link>

  <joint name="wrist_roll" type="revolute">
    <parent link="wrist_link"/>
    <child link="gripper_link"/>
    <origin xyz="0.0611 0.0181 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-2.74385" upper="2.84121" effort="2.94" velocity="4.71"/>
  </joint>

  <!-- gripper body with the moving jaw (published 0.087 kg + 0.012 kg) lumped in -->
  <link name="gripper_link">
    <inertial>
      <origin xyz="0.0286 0 0.0025" rpy="0 0 0"/>
      <mass value="0.099"/>
      <inertia ixx="2.681e-5" ixy="0" ixz="0" iyy="4.641e-5" iyz="0" izz="3.981e-5"/>
    </inertial>
    <visual>
      <origin xyz="0.0286 0 0.0025" rpy="0 0 0"/>
      <geometry><box size="0.06 0.035 0.045"/></geometry>
      <material name="printed"/>
    </visual>
    <visual>
      <origin xyz="0.0735 0.0002 -0.0079" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.004" length="0.05"/></geometry>
      <material name="servo"/>
    </visual>
  </link>

  <joint name="gripper_tip_joint" type="fixed">
    <parent link="gripper_link"/>
    <child link="gripper_tip"/>
    <origin xyz="0.0981 0.0002 -0.0079" rpy="0 0 0"/>
  </joint>

  <link name="gripper_tip"/>
</robot>
