<?xml version="1.0"?>
<!-- UR5e from Universal Robots' published DH parameters (standard DH):
     d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996,
     alpha (pi/2, 0, 0, pi/2, -pi/2, 0). Link frames are the DH frames, so joint angles and
     directions are those the UR controller reads, base_link is UR's base frame B and
     flange is UR's tool0 (z out of the flange). Joint limits: +-2pi (elbow +-pi),
     pi rad/s on every joint. Collision geometry: cylinders covering the real links.
     Masses from UR's published link masses; inertias are those of the collision cylinders. -->
<robot name="ur5e">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.045" rpy="0 0 0"/><mass value="4.0"/><inertia ixx="0.008325" ixy="0" ixz="0" iyy="0.008325" iyz="0" izz="0.01125"/></inertial>
    <visual name="base_link_visual_0"><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.09"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="base_link_collision_0"><origin xyz="0 0 0.045" rpy="0 0 0"/><geometry><cylinder radius="0.075" length="0.09"/></geometry></collision>
  </link>
  <link name="shoulder_link">
    <inertial><origin xyz="0 0 0.12" rpy="0 0 0"/><mass value="3.761"/><inertia ixx="0.0078981" ixy="0" ixz="0" iyy="0.0078981" iyz="0" izz="0.0067698"/></inertial>
    <visual name="shoulder_link_visual_0"><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="shoulder_link_collision_0"><origin xyz="0 0 0.11" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.12"/></geometry></collision>
  </link>
  <link name="upper_arm_link">
    <inertial><origin xyz="-0.2125 0 0.138" rpy="0 0 0"/><mass value="8.058"/><inertia ixx="0.0204136" ixy="0" ixz="0" iyy="0.0204136" iyz="0" izz="0.0145044"/></inertial>
    <visual name="upper_arm_link_visual_0"><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="upper_arm_link_collision_0"><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.14"/></geometry></collision>
    <visual name="upper_arm_link_visual_1"><origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="upper_arm_link_collision_1"><origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.054" length="0.425"/></geometry></collision>
    <visual name="upper_arm_link_visual_2"><origin xyz="-0.425 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.14"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="upper_arm_link_collision_2"><origin xyz="-0.425 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.05" length="0.14"/></geometry></collision>
  </link>
  <link name="forearm_link">
    <inertial><origin xyz="-0.2 0 0.007" rpy="0 0 0"/><mass value="2.846"/><inertia ixx="0.0376196" ixy="0" ixz="0" iyy="0.0376196" iyz="0" izz="0.0022768"/></inertial>
    <visual name="forearm_link_visual_0"><origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.3922"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="forearm_link_collision_0"><origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/><geometry><cylinder radius="0.04" length="0.3922"/></geometry></collision>
    <visual name="forearm_link_visual_1"><origin xyz="-0.3922 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.126"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="forearm_link_collision_1"><origin xyz="-0.3922 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.126"/></geometry></collision>
  </link>
  <link name="wrist_1_link">
    <inertial><origin xyz="0 0 0.12" rpy="0 0 0"/><mass value="1.37"/><inertia ixx="0.00161831" ixy="0" ixz="0" iyy="0.00161831" iyz="0" izz="0.00138713"/></inertial>
    <visual name="wrist_1_link_visual_0"><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.09"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="wrist_1_link_collision_0"><origin xyz="0 0 0.12" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.09"/></geometry></collision>
  </link>
  <link name="wrist_2_link">
    <inertial><origin xyz="0 0 0.06" rpy="0 0 0"/><mass value="1.3"/><inertia ixx="0.00153562" ixy="0" ixz="0" iyy="0.00153562" iyz="0" izz="0.00131625"/></inertial>
    <visual name="wrist_2_link_visual_0"><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.09"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="wrist_2_link_collision_0"><origin xyz="0 0 0.06" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.09"/></geometry></collision>
  </link>
  <link name="wrist_3_link">
    <inertial><origin xyz="0 0 0.07" rpy="0 0 0"/><mass value="0.365"/><inertia ixx="0.000294281" ixy="0" ixz="0" iyy="0.000294281" iyz="0" izz="0.000369562"/></inertial>
    <visual name="wrist_3_link_visual_0"><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.06"/></geometry><material name="ur_grey"><color rgba="0.55 0.6 0.65 1"/></material></visual>
    <collision name="wrist_3_link_collision_0"><origin xyz="0 0 0.07" rpy="0 0 0"/><geometry><cylinder radius="0.045" length="0.06"/></geometry></collision>
  </link>
  <link name="flange"/>
  <joint name="shoulder_pan_joint" type="revolute"><parent link="base_link"/><child link="shoulder_link"/><origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/></joint>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="shoulder_link"/><child link="upper_arm_link"/><origin xyz="0 0 0.1625" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.141592653589793"/></joint>
  <joint name="elbow_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/><origin xyz="-0.425 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-3.141592653589793" upper="3.141592653589793" effort="150" velocity="3.141592653589793"/></joint>
  <joint name="wrist_1_joint" type="revolute"><parent link="forearm_link"/><child link="wrist_1_link"/><origin xyz="-0.3922 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/></joint>
  <joint name="wrist_2_joint" type="revolute"><parent link="wrist_1_link"/><child link="wrist_2_link"/><origin xyz="0 0 0.1333" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/></joint>
  <joint name="wrist_3_joint" type="revolute"><parent link="wrist_2_link"/><child link="wrist_3_link"/><origin xyz="0 0 0.0997" rpy="-1.5707963267948966 0 0"/><axis xyz="0 0 1"/><limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.141592653589793"/></joint>
  <joint name="flange_joint" type="fixed"><parent link="wrist_3_link"/><child link="flange"/><origin xyz="0 0 0.0996" rpy="0 0 0"/></joint>
  <transmission type="SimpleTransmission" name="shoulder_pan_joint_trans"><actuator name="shoulder_pan_joint_motor"/><joint name="shoulder_pan_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="shoulder_lift_joint_trans"><actuator name="shoulder_lift_joint_motor"/><joint name="shoulder_lift_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="elbow_joint_trans"><actuator name="elbow_joint_motor"/><joint name="elbow_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="wrist_1_joint_trans"><actuator name="wrist_1_joint_motor"/><joint name="wrist_1_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="wrist_2_joint_trans"><actuator name="wrist_2_joint_motor"/><joint name="wrist_2_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <transmission type="SimpleTransmission" name="wrist_3_joint_trans"><actuator name="wrist_3_joint_motor"/><joint name="wrist_3_joint"/><mechanicalReduction>1</mechanicalReduction></transmission>
</robot>
