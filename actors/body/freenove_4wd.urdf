<?xml version="1.0"?>
<!--
  Freenove 4WD car (skid-steer), the geometry of world/robot_model.py (FREENOVE_4WD).
  Frames follow REP 103: x forward, y left, z up. base_link sits at the wheel axle height
  (0.034 m above the floor) at the centre of the chassis. Wheels: radius 0.034 m, track 0.14 m
  (contact lines at y = +-0.07), wheelbase 0.16 m; continuous joints about +y, so a positive
  velocity drives the car forward. Sensor links point their +x axis along the beam:
  front_sensor on the ultrasonic head at x = 0.10, left/right_sensor on the bracket at the
  chassis centre, y = +-0.04, all 0.085 m above the floor. tests/body/test_pybullet_sim.py
  checks these numbers against the robot model.
  Wheels collide as spheres of the wheel radius (one contact point each, as a tyre; the visual
  is the cylinder). The chassis' centre of mass sits 1.83 mm behind the centre (batteries) so
  that the whole car's centre of mass is over the wheel centre: with equal loads on the four
  wheels a spin in place stays in place.
-->
<robot name="freenove_4wd">
  <material name="chassis_blue"><color rgba="0.10 0.25 0.70 1"/></material>
  <material name="tyre_black"><color rgba="0.08 0.08 0.08 1"/></material>
  <material name="sensor_silver"><color rgba="0.75 0.75 0.78 1"/></material>
  <material name="sensor_red"><color rgba="0.85 0.10 0.10 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="-0.00183 0 0"/>
      <mass value="0.60"/>
      <inertia ixx="0.001305" ixy="0" ixz="0" iyy="0.003305" iyz="0" izz="0.004250"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.011"/>
      <geometry><box size="0.25 0.15 0.06"/></geometry>
      <material name="chassis_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.011"/>
      <geometry><box size="0.25 0.15 0.06"/></geometry>
    </collision>
  </link>

  <!-- wheels: cylinder axis turned from z onto y -->
  <link name="front_left_wheel">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="0.0000173" ixy="0" ixz="0" iyy="0.0000289" iyz="0" izz="0.0000173"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.034" length="0.026"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.034"/></geometry>
    </collision>
  </link>
  <joint name="front_left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="front_left_wheel"/>
    <origin xyz="0.08 0.07 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.5" velocity="20"/>
  </joint>

  <link name="rear_left_wheel">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="0.0000173" ixy="0" ixz="0" iyy="0.0000289" iyz="0" izz="0.0000173"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.034" length="0.026"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.034"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="rear_left_wheel"/>
    <origin xyz="-0.08 0.07 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.5" velocity="20"/>
  </joint>

  <link name="front_right_wheel">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="0.0000173" ixy="0" ixz="0" iyy="0.0000289" iyz="0" izz="0.0000173"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.034" length="0.026"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.034"/></geometry>
    </collision>
  </link>
  <joint name="front_right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="front_right_wheel"/>
    <origin xyz="0.08 -0.07 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.5" velocity="20"/>
  </joint>

  <link name="rear_right_wheel">
    <inertial>
      <mass value="0.05"/>
      <inertia ixx="0.0000173" ixy="0" ixz="0" iyy="0.0000289" iyz="0" izz="0.0000173"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963 0 0"/>
      <geometry><cylinder radius="0.034" length="0.026"/></geometry>
      <material name="tyre_black"/>
    </visual>
    <collision>
      <geometry><sphere radius="0.034"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="rear_right_wheel"/>
    <origin xyz="-0.08 -0.07 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="0.5" velocity="20"/>
  </joint>

  <!-- HC-SR04 ultrasonic head on top of the chassis, front sensor at its transducers -->
  <link name="ultrasonic_head">
    <inertial>
      <mass value="0.01"/>
      <inertia ixx="0.000002" ixy="0" ixz="0" iyy="0.000001" iyz="0" izz="0.000002"/>
    </inertial>
    <visual>
      <geometry><box size="0.02 0.045 0.02"/></geometry>
      <material name="sensor_silver"/>
    </visual>
  </link>
  <joint name="ultrasonic_head_joint" type="fixed">
    <parent link="base_link"/>
    <child link="ultrasonic_head"/>
    <origin xyz="0.10 0 0.051"/>
  </joint>

  <link name="front_sensor">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="0.0000001" ixy="0" ixz="0" iyy="0.0000001" iyz="0" izz="0.0000001"/>
    </inertial>
    <visual>
      <origin xyz="0.012 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.008" length="0.004"/></geometry>
      <material name="sensor_red"/>
    </visual>
  </link>
  <joint name="front_sensor_joint" type="fixed">
    <parent link="ultrasonic_head"/>
    <child link="front_sensor"/>
    <origin xyz="0 0 0"/>
  </joint>

  <link name="left_sensor">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="0.0000001" ixy="0" ixz="0" iyy="0.0000001" iyz="0" izz="0.0000001"/>
    </inertial>
    <visual>
      <origin xyz="0.004 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.008" length="0.008"/></geometry>
      <material name="sensor_red"/>
    </visual>
  </link>
  <joint name="left_sensor_joint" type="fixed">
    <parent link="base_link"/>
    <child link="left_sensor"/>
    <origin xyz="0 0.04 0.051" rpy="0 0 1.5707963"/>
  </joint>

  <link name="right_sensor">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="0.0000001" ixy="0" ixz="0" iyy="0.0000001" iyz="0" izz="0.0000001"/>
    </inertial>
    <visual>
      <origin xyz="0.004 0 0" rpy="0 1.5707963 0"/>
      <geometry><cylinder radius="0.008" length="0.008"/></geometry>
      <material name="sensor_red"/>
    </visual>
  </link>
  <joint name="right_sensor_joint" type="fixed">
    <parent link="base_link"/>
    <child link="right_sensor"/>
    <origin xyz="0 -0.04 0.051" rpy="0 0 -1.5707963"/>
  </joint>
</robot>
