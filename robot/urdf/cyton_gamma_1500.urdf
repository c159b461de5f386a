<?xml version="1.0"?>
<!--
  Cyton Gamma 1500 (Robai), written for activepick from ../shared/facts/cyton.md.
  Kinematics: the nominal chain (joint origins in the parent link frame, rpy = 0).
  Velocity and effort limits: the Dynamixel MX servo on each joint at 12 V (no-load speed, stall torque).
  Masses: estimated from the servos (the public URDFs hold dummies); about 2 kg for the arm.
  Collision geometry: one box per link along the segment to the next joint (3 mm past each end),
  52 x 48 mm in section (an MX servo, 40 x 41 mm, with its bracket), plus the base, gripper palm,
  fingers and camera body.
  Gripper: two parallel fingers on prismatic joints, the right one mimicking the left; the opening
  between the finger pads is twice the joint value, 0 (closed) to 0.030 m (Robai's "open", 0.015).
-->
<robot name="cyton_gamma_1500">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.0265" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.0005748" ixy="0" ixz="0" iyy="0.0005748" iyz="0" izz="0.0009858"/>
    </inertial>
    <visual name="base_link_visual_0">
      <origin xyz="0 0 0.0265" rpy="0 0 0"/>
      <geometry><box size="0.13 0.13 0.053"/></geometry>
    </visual>
    <collision name="base_link_collision_0">
      <origin xyz="0 0 0.0265" rpy="0 0 0"/>
      <geometry><box size="0.13 0.13 0.053"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_roll" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_roll_link"/>
    <origin xyz="0 0 0.05315" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" velocity="6.5973" effort="6.0"/>
    <!-- MX-64 -->
  </joint>
  <link name="shoulder_roll_link">
    <inertial>
      <origin xyz="0.01025 0 0.062175" rpy="0 0.163388 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0004934" ixy="0" ixz="0" iyy="0.0005034" iyz="0" izz="0.0001252"/>
    </inertial>
    <visual name="shoulder_roll_link_visual_0">
      <origin xyz="0.01025 0 0.062175" rpy="0 0.163388 0"/>
      <geometry><box size="0.052 0.048 0.132028"/></geometry>
    </visual>
    <collision name="shoulder_roll_link_collision_0">
      <origin xyz="0.01025 0 0.062175" rpy="0 0.163388 0"/>
      <geometry><box size="0.052 0.048 0.132028"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder_roll_link"/>
    <child link="shoulder_pitch_link"/>
    <origin xyz="0.0205 0 0.12435" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.8326" upper="1.8326" velocity="4.7124" effort="8.4"/>
    <!-- MX-106 -->
  </joint>
  <link name="shoulder_pitch_link">
    <inertial>
      <origin xyz="-0.01075 -0.01025 0.06275" rpy="0.161917 -0.16749 -0.0136211"/>
      <mass value="0.3"/>
      <inertia ixx="0.000513" ixy="0" ixz="0" iyy="0.000523" iyz="0" izz="0.0001252"/>
    </inertial>
    <visual name="shoulder_pitch_link_visual_0">
      <origin xyz="-0.01075 -0.01025 0.06275" rpy="0.161917 -0.16749 -0.0136211"/>
      <geometry><box size="0.052 0.048 0.134968"/></geometry>
    </visual>
    <collision name="shoulder_pitch_link_collision_0">
      <origin xyz="-0.01075 -0.01025 0.06275" rpy="0.161917 -0.16749 -0.0136211"/>
      <geometry><box size="0.052 0.048 0.134968"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="shoulder_pitch_link"/>
    <child link="shoulder_yaw_link"/>
    <origin xyz="-0.0215 -0.0205 0.1255" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.8326" upper="1.8326" velocity="6.5973" effort="6.0"/>
    <!-- MX-64 -->
  </joint>
  <link name="shoulder_yaw_link">
    <inertial>
      <origin xyz="0.009 0.0103 0.0579" rpy="-0.176051 0.15186 -0.0134278"/>
      <mass value="0.25"/>
      <inertia ixx="0.0003735" ixy="0" ixz="0" iyy="0.0003818" iyz="0" izz="0.0001043"/>
    </inertial>
    <visual name="shoulder_yaw_link_visual_0">
      <origin xyz="0.009 0.0103 0.0579" rpy="-0.176051 0.15186 -0.0134278"/>
      <geometry><box size="0.052 0.048 0.124987"/></geometry>
    </visual>
    <collision name="shoulder_yaw_link_collision_0">
      <origin xyz="0.009 0.0103 0.0579" rpy="-0.176051 0.15186 -0.0134278"/>
      <geometry><box size="0.052 0.048 0.124987"/></geometry>
    </collision>
  </link>
  <joint name="elbow_pitch" type="revolute">
    <parent link="shoulder_yaw_link"/>
    <child link="elbow_pitch_link"/>
    <origin xyz="0.018 0.0206 0.1158" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.8326" upper="1.8326" velocity="6.5973" effort="6.0"/>
    <!-- MX-64 -->
  </joint>
  <link name="elbow_pitch_link">
    <inertial>
      <origin xyz="-0.00855 -0.009 0.04873" rpy="0.182633 -0.170856 -0.0156834"/>
      <mass value="0.22"/>
      <inertia ixx="0.0002505" ixy="0" ixz="0" iyy="0.0002578" iyz="0" izz="9.181e-05"/>
    </inertial>
    <visual name="elbow_pitch_link_visual_0">
      <origin xyz="-0.00855 -0.009 0.04873" rpy="0.182633 -0.170856 -0.0156834"/>
      <geometry><box size="0.052 0.048 0.106573"/></geometry>
    </visual>
    <collision name="elbow_pitch_link_collision_0">
      <origin xyz="-0.00855 -0.009 0.04873" rpy="0.182633 -0.170856 -0.0156834"/>
      <geometry><box size="0.052 0.048 0.106573"/></geometry>
    </collision>
  </link>
  <joint name="elbow_yaw" type="revolute">
    <parent link="elbow_pitch_link"/>
    <child link="elbow_yaw_link"/>
    <origin xyz="-0.0171 -0.018 0.09746" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.8326" upper="1.8326" velocity="5.7596" effort="2.5"/>
    <!-- MX-28 -->
  </joint>
  <link name="elbow_yaw_link">
    <inertial>
      <origin xyz="0.01313 0.009 0.0359" rpy="-0.245634 0.340909 -0.0424872"/>
      <mass value="0.18"/>
      <inertia ixx="0.0001418" ixy="0" ixz="0" iyy="0.0001478" iyz="0" izz="7.512e-05"/>
    </inertial>
    <visual name="elbow_yaw_link_visual_0">
      <origin xyz="0.01313 0.009 0.0359" rpy="-0.245634 0.340909 -0.0424872"/>
      <geometry><box size="0.052 0.048 0.0845419"/></geometry>
    </visual>
    <collision name="elbow_yaw_link_collision_0">
      <origin xyz="0.01313 0.009 0.0359" rpy="-0.245634 0.340909 -0.0424872"/>
      <geometry><box size="0.052 0.048 0.0845419"/></geometry>
    </collision>
  </link>
  <joint name="wrist_pitch" type="revolute">
    <parent link="elbow_yaw_link"/>
    <child link="wrist_pitch_link"/>
    <origin xyz="0.02626 0.018 0.0718" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.8326" upper="1.8326" velocity="5.7596" effort="2.5"/>
    <!-- MX-28 -->
  </joint>
  <link name="wrist_pitch_link">
    <inertial>
      <origin xyz="-0.0131275 0 0.0257125" rpy="0 -0.472051 0"/>
      <mass value="0.12"/>
      <inertia ixx="6.367e-05" ixy="0" ixz="0" iyy="6.767e-05" iyz="0" izz="5.008e-05"/>
    </inertial>
    <visual name="wrist_pitch_link_visual_0">
      <origin xyz="-0.0131275 0 0.0257125" rpy="0 -0.472051 0"/>
      <geometry><box size="0.052 0.048 0.0637396"/></geometry>
    </visual>
    <collision name="wrist_pitch_link_collision_0">
      <origin xyz="-0.0131275 0 0.0257125" rpy="0 -0.472051 0"/>
      <geometry><box size="0.052 0.048 0.0637396"/></geometry>
    </collision>
  </link>
  <joint name="wrist_roll" type="revolute">
    <parent link="wrist_pitch_link"/>
    <child link="wrist_roll_link"/>
    <origin xyz="-0.026255 0 0.051425" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" velocity="5.7596" effort="2.5"/>
    <!-- MX-28 -->
  </joint>
  <link name="wrist_roll_link">
    <inertial>
      <origin xyz="-0.001158 0.00395 0.0397125" rpy="-0.0991388 -0.0290083 0.0014392"/>
      <mass value="0.1"/>
      <inertia ixx="8.062e-05" ixy="0" ixz="0" iyy="8.395e-05" iyz="0" izz="4.173e-05"/>
    </inertial>
    <visual name="wrist_roll_link_visual_0">
      <origin xyz="-0.001158 0.00395 0.0397125" rpy="-0.0991388 -0.0290083 0.0014392"/>
      <geometry><box size="0.052 0.048 0.0858505"/></geometry>
    </visual>
    <collision name="wrist_roll_link_collision_0">
      <origin xyz="-0.001158 0.00395 0.0397125" rpy="-0.0991388 -0.0290083 0.0014392"/>
      <geometry><box size="0.052 0.048 0.0858505"/></geometry>
    </collision>
  </link>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_roll_link"/>
    <child link="flange"/>
    <origin xyz="-0.002316 0.0079 0.079425" rpy="0 0 0"/>
  </joint>
  <link name="flange"/>
  <joint name="gripper_mount" type="fixed">
    <parent link="flange"/>
    <child link="gripper_base_link"/>
    <origin xyz="0 0 0.009275" rpy="0 0 0"/>
  </joint>
  <link name="gripper_base_link">
    <inertial>
      <origin xyz="0 0 0.006" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="3e-05" ixy="0" ixz="0" iyy="6.96e-06" iyz="0" izz="3.504e-05"/>
    </inertial>
    <visual name="gripper_base_link_visual_0">
      <origin xyz="0 0 0.006" rpy="0 0 0"/>
      <geometry><box size="0.03 0.066 0.012"/></geometry>
    </visual>
    <collision name="gripper_base_link_collision_0">
      <origin xyz="0 0 0.006" rpy="0 0 0"/>
      <geometry><box size="0.03 0.066 0.012"/></geometry>
    </collision>
  </link>
  <joint name="gripper_finger_left" type="prismatic">
    <parent link="gripper_base_link"/>
    <child link="finger_left_link"/>
    <origin xyz="0 0 0.012" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="0.015" velocity="0.05" effort="10"/>
  </joint>
  <link name="finger_left_link">
    <inertial>
      <origin xyz="0 0.003 0.01115" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="4.444e-07" ixy="0" ixz="0" iyy="5.777e-07" iyz="0" izz="1.933e-07"/>
    </inertial>
    <visual name="finger_left_link_visual_0">
      <origin xyz="0 0.003 0.01115" rpy="0 0 0"/>
      <geometry><box size="0.014 0.006 0.0223"/></geometry>
    </visual>
    <collision name="finger_left_link_collision_0">
      <origin xyz="0 0.003 0.01115" rpy="0 0 0"/>
      <geometry><box size="0.014 0.006 0.0223"/></geometry>
    </collision>
  </link>
  <joint name="gripper_finger_right" type="prismatic">
    <parent link="gripper_base_link"/>
    <child link="finger_right_link"/>
    <origin xyz="0 0 0.012" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.015" velocity="0.05" effort="10"/>
    <mimic joint="gripper_finger_left" multiplier="1" offset="0"/>
  </joint>
  <link name="finger_right_link">
    <inertial>
      <origin xyz="0 -0.003 0.01115" rpy="0 0 0"/>
      <mass value="0.01"/>
      <inertia ixx="4.444e-07" ixy="0" ixz="0" iyy="5.777e-07" iyz="0" izz="1.933e-07"/>
    </inertial>
    <visual name="finger_right_link_visual_0">
      <origin xyz="0 -0.003 0.01115" rpy="0 0 0"/>
      <geometry><box size="0.014 0.006 0.0223"/></geometry>
    </visual>
    <collision name="finger_right_link_collision_0">
      <origin xyz="0 -0.003 0.01115" rpy="0 0 0"/>
      <geometry><box size="0.014 0.006 0.0223"/></geometry>
    </collision>
  </link>
  <joint name="tcp_joint" type="fixed">
    <parent link="flange"/>
    <child link="tcp"/>
    <origin xyz="0 0 0.032425" rpy="0 0 0"/>
  </joint>
  <link name="tcp"/>
  <joint name="fingertip_joint" type="fixed">
    <parent link="flange"/>
    <child link="fingertip"/>
    <origin xyz="0 0 0.043575" rpy="0 0 0"/>
  </joint>
  <link name="fingertip"/>
  <joint name="camera_mount" type="fixed">
    <parent link="flange"/>
    <child link="camera_link"/>
    <origin xyz="0.05 0 -0.034" rpy="0 0 0"/>
  </joint>
  <link name="camera_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.17"/>
      <inertia ixx="0.0004944" ixy="0" ixz="0" iyy="5.277e-05" iyz="0" izz="0.0004764"/>
    </inertial>
    <visual name="camera_link_visual_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.18 0.05"/></geometry>
    </visual>
    <collision name="camera_link_collision_0">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.18 0.05"/></geometry>
    </collision>
  </link>
  <joint name="camera_optical_joint" type="fixed">
    <parent link="camera_link"/>
    <child link="camera_optical"/>
    <origin xyz="0 0 0.025" rpy="0 0 1.5707963268"/>
  </joint>
  <link name="camera_optical"/>
</robot>
