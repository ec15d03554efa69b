<?xml version="1.0" encoding="utf-8"?>
<robot name="ur5e">
  <material name="ur_grey">
    <color rgba="0.78 0.79 0.81 1.0"/>
  </material>
  <material name="ur_blue">
    <color rgba="0.16 0.27 0.46 1.0"/>
  </material>
  <material name="ur_dark">
    <color rgba="0.20 0.20 0.22 1.0"/>
  </material>
  <link name="base_link">
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.075" length="0.09"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.008325" ixy="0.0" ixz="0.0" iyy="0.008325" iyz="0.0" izz="0.01125"/>
    </inertial>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
    <vguide_drive armature="0.1"/>
  </joint>
  <link name="shoulder_link">
    <visual>
      <origin xyz="0 0 -0.0275" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.09"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.065 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.061" length="0.01"/>
      </geometry>
      <material name="ur_blue"/>
    </visual>
    <inertial>
      <origin xyz="0 -0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.0104368" ixy="0.0" ixz="0.0" iyy="0.0067698" iyz="0.0" izz="0.0104368"/>
    </inertial>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
    <vguide_drive armature="0.1"/>
  </joint>
  <link name="upper_arm_link">
    <visual>
      <origin xyz="0 0 0.12" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.12"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.2125 0 0.12" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.425"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.425 0 0.115" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.11"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.425 0 0.175" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.051" length="0.01"/>
      </geometry>
      <material name="ur_blue"/>
    </visual>
    <inertial>
      <origin xyz="-0.2125 0 0.11336" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.0145044" ixy="0.0" ixz="0.0" iyy="0.210381" iyz="0.0" izz="0.210381"/>
    </inertial>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
    <vguide_drive armature="0.1"/>
  </joint>
  <link name="forearm_link">
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.09"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.1961 0 0.0265" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.038" length="0.3922"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.3922 0 0.07" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.12"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.3922 0 0.135" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.046" length="0.01"/>
      </geometry>
      <material name="ur_blue"/>
    </visual>
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0.3 0.1 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.00242764" ixy="0.0" ixz="0.0" iyy="0.0489484" iyz="0.0" izz="0.0495318"/>
    </inertial>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
    <vguide_drive armature="0.1"/>
  </joint>
  <link name="wrist_1_link">
    <visual>
      <origin xyz="0 -0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.11"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 -0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.00233756" ixy="0.0" ixz="0.0" iyy="0.00138713" iyz="0.0" izz="0.00233756"/>
    </inertial>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
    <vguide_drive armature="0.1"/>
  </joint>
  <link name="wrist_2_link">
    <visual>
      <origin xyz="0 0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry>
        <cylinder radius="0.045" length="0.11"/>
      </geometry>
      <material name="ur_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00221813" ixy="0.0" ixz="0.0" iyy="0.00131625" iyz="0.0" izz="0.00221813"/>
    </inertial>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0.0" friction="0.0"/>
    <vguide_drive armature="0.1"/>
  </joint>
  <link name="wrist_3_link">
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.0375" length="0.04"/>
      </geometry>
      <material name="ur_dark"/>
    </visual>
    <inertial>
      <origin xyz="0 0 -0.001159" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.000176987" ixy="0.0" ixz="0.0" iyy="0.000176987" iyz="0.0" izz="0.000256641"/>
    </inertial>
  </link>
  <joint name="wrist_3-tool0" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
