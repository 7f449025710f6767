<?xml version="1.0"?>
<!-- The Stanford/JPL (Salisbury) hand: three 3-joint fingers T, 1, 2 (thumb T opposing 1 and 2).
     Frame convention: the palm frame is the HAND frame, z = approach direction (pointing away
     from the palm, towards the object), x from the thumb towards fingers 1 and 2.
     Each finger: joint j1 about the palm normal (z), then j2 and j3 about parallel axes (y of
     the finger frame) perpendicular to j1; links point along +z at zero angles (straight down).
     Dimensions and their sources: see robot.toml [parameters] and [sources].
     The fingertip is a sphere of radius tip_radius centred at the end of the distal link; only
     its distal hemisphere can touch an object (the link cylinder covers the other half). -->
<robot name="salisbury">
  <link name="palm">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/>
    </inertial>
    <visual><origin xyz="0 0 -0.0125"/><geometry><cylinder radius="0.065" length="0.025"/></geometry></visual>
    <collision><origin xyz="0 0 -0.0125"/><geometry><cylinder radius="0.065" length="0.025"/></geometry></collision>
  </link>
  <joint name="T_j1" type="revolute">
    <parent link="palm"/><child link="T_base"/>
    <origin xyz="-0.055 0.0 0" rpy="0 0 -0.000000"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="3"/>
  </joint>
  <link name="T_base">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
    <visual><geometry><sphere radius="0.008"/></geometry></visual>
  </link>
  <joint name="T_j2" type="revolute">
    <parent link="T_base"/><child link="T_proximal"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8326" upper="1.5708" effort="5" velocity="3"/>
  </joint>
  <link name="T_proximal">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0254"/><geometry><cylinder radius="0.006" length="0.0508"/></geometry></visual>
    <collision><origin xyz="0 0 0.0254"/><geometry><cylinder radius="0.006" length="0.0508"/></geometry></collision>
  </link>
  <joint name="T_j3" type="revolute">
    <parent link="T_proximal"/><child link="T_distal"/>
    <origin xyz="0 0 0.0508"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="2.3562" effort="5" velocity="3"/>
  </joint>
  <link name="T_distal">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="5e-06" ixy="0" ixz="0" iyy="5e-06" iyz="0" izz="5e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.01795"/><geometry><cylinder radius="0.006" length="0.0359"/></geometry></visual>
    <collision><origin xyz="0 0 0.01795"/><geometry><cylinder radius="0.006" length="0.0359"/></geometry></collision>
  </link>
  <joint name="T_tip_mount" type="fixed">
    <parent link="T_distal"/><child link="T_tip"/>
    <origin xyz="0 0 0.0359"/>
  </joint>
  <link name="T_tip">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>
    <visual><geometry><sphere radius="0.0095"/></geometry></visual>
    <collision><geometry><sphere radius="0.0095"/></geometry></collision>
  </link>
  <joint name="1_j1" type="revolute">
    <parent link="palm"/><child link="1_base"/>
    <origin xyz="0.035 0.045 0" rpy="0 0 -2.231839"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="3"/>
  </joint>
  <link name="1_base">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
    <visual><geometry><sphere radius="0.008"/></geometry></visual>
  </link>
  <joint name="1_j2" type="revolute">
    <parent link="1_base"/><child link="1_proximal"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8326" upper="1.5708" effort="5" velocity="3"/>
  </joint>
  <link name="1_proximal">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0254"/><geometry><cylinder radius="0.006" length="0.0508"/></geometry></visual>
    <collision><origin xyz="0 0 0.0254"/><geometry><cylinder radius="0.006" length="0.0508"/></geometry></collision>
  </link>
  <joint name="1_j3" type="revolute">
    <parent link="1_proximal"/><child link="1_distal"/>
    <origin xyz="0 0 0.0508"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="2.3562" effort="5" velocity="3"/>
  </joint>
  <link name="1_distal">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="5e-06" ixy="0" ixz="0" iyy="5e-06" iyz="0" izz="5e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.01795"/><geometry><cylinder radius="0.006" length="0.0359"/></geometry></visual>
    <collision><origin xyz="0 0 0.01795"/><geometry><cylinder radius="0.006" length="0.0359"/></geometry></collision>
  </link>
  <joint name="1_tip_mount" type="fixed">
    <parent link="1_distal"/><child link="1_tip"/>
    <origin xyz="0 0 0.0359"/>
  </joint>
  <link name="1_tip">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>
    <visual><geometry><sphere radius="0.0095"/></geometry></visual>
    <collision><geometry><sphere radius="0.0095"/></geometry></collision>
  </link>
  <joint name="2_j1" type="revolute">
    <parent link="palm"/><child link="2_base"/>
    <origin xyz="0.035 -0.045 0" rpy="0 0 2.231839"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5708" upper="1.5708" effort="5" velocity="3"/>
  </joint>
  <link name="2_base">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="1e-06" ixy="0" ixz="0" iyy="1e-06" iyz="0" izz="1e-06"/>
    </inertial>
    <visual><geometry><sphere radius="0.008"/></geometry></visual>
  </link>
  <joint name="2_j2" type="revolute">
    <parent link="2_base"/><child link="2_proximal"/>
    <origin xyz="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.8326" upper="1.5708" effort="5" velocity="3"/>
  </joint>
  <link name="2_proximal">
    <inertial>
      <mass value="0.03"/>
      <inertia ixx="1e-05" ixy="0" ixz="0" iyy="1e-05" iyz="0" izz="1e-05"/>
    </inertial>
    <visual><origin xyz="0 0 0.0254"/><geometry><cylinder radius="0.006" length="0.0508"/></geometry></visual>
    <collision><origin xyz="0 0 0.0254"/><geometry><cylinder radius="0.006" length="0.0508"/></geometry></collision>
  </link>
  <joint name="2_j3" type="revolute">
    <parent link="2_proximal"/><child link="2_distal"/>
    <origin xyz="0 0 0.0508"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="2.3562" effort="5" velocity="3"/>
  </joint>
  <link name="2_distal">
    <inertial>
      <mass value="0.02"/>
      <inertia ixx="5e-06" ixy="0" ixz="0" iyy="5e-06" iyz="0" izz="5e-06"/>
    </inertial>
    <visual><origin xyz="0 0 0.01795"/><geometry><cylinder radius="0.006" length="0.0359"/></geometry></visual>
    <collision><origin xyz="0 0 0.01795"/><geometry><cylinder radius="0.006" length="0.0359"/></geometry></collision>
  </link>
  <joint name="2_tip_mount" type="fixed">
    <parent link="2_distal"/><child link="2_tip"/>
    <origin xyz="0 0 0.0359"/>
  </joint>
  <link name="2_tip">
    <inertial>
      <mass value="0.005"/>
      <inertia ixx="1e-07" ixy="0" ixz="0" iyy="1e-07" iyz="0" izz="1e-07"/>
    </inertial>
    <visual><geometry><sphere radius="0.0095"/></geometry></visual>
    <collision><geometry><sphere radius="0.0095"/></geometry></collision>
  </link>
</robot>
