<?xml version="1.0"?>
<!-- The 3-link planar arm of planar3.json as a URDF: link frames at the proximal joints, joint axes
     along z, the arm in the x-y plane. URDF has no gravity and no motor inertia: the import takes
     gravity along -z of the root link, so the base is turned by -90 deg about x to put the arm's
     plane upright with y up (as in planar3.json); the motor inertias of planar3.json are missing. -->
<robot name="planar3_urdf">
  <link name="world"/>
  <link name="base"/>
  <joint name="mount" type="fixed">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <link name="upper">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0018" iyy="0.1209" izz="0.1209" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="fore">
    <inertial>
      <origin xyz="0.25 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.00135" iyy="0.06317" izz="0.06317" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <link name="hand">
    <inertial>
      <origin xyz="0.2 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0009" iyy="0.02712" izz="0.02712" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="shoulder" type="continuous">
    <parent link="base"/>
    <child link="upper"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.5" friction="5.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/>
    <child link="fore"/>
    <origin xyz="0.6 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="100" velocity="5"/>
    <dynamics damping="0.5" friction="3.0"/>
  </joint>
  <joint name="wrist" type="revolute">
    <parent link="fore"/>
    <child link="hand"/>
    <origin xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8" upper="2.8" effort="50" velocity="5"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
</robot>
