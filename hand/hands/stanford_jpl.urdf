<?xml version="1.0"?>
<!-- A Stanford/JPL-like hand (graspbag's default 3-D hand): a thumb T opposing fingers 1 and 2,
     each finger a base abduction joint about the palm normal and two parallel flexion joints.
     The layout follows Salisbury's hand (three fingers of three joints); the numbers are not
     its drawings: see hand/hands/README.md for where each comes from.
     Frames: the root link "palm" has z along the palm normal (down towards the object is -z);
     each finger's base frame has x pointing at the palm centre. -->
<robot name="stanford_jpl_like">
  <link name="palm"/>
  <!-- finger t: base at -90 deg on a 60 mm circle -->
  <link name="t_knuckle"/>
  <link name="t_proximal"/>
  <link name="t_distal"/>
  <link name="t_tip"/>
  <joint name="t_abduction" type="revolute">
    <parent link="palm"/><child link="t_knuckle"/>
    <origin xyz="0.000000 -0.060000 0" rpy="0 0 1.570796"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.221730" upper="1.221730" effort="1" velocity="1"/>
  </joint>
  <joint name="t_proximal" type="revolute">
    <parent link="t_knuckle"/><child link="t_proximal"/>
    <origin xyz="0.012 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.872665" upper="1.396263" effort="1" velocity="1"/>
  </joint>
  <joint name="t_distal" type="revolute">
    <parent link="t_proximal"/><child link="t_distal"/>
    <origin xyz="0 0 -0.065" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.919862" effort="1" velocity="1"/>
  </joint>
  <joint name="t_tip" type="fixed">
    <parent link="t_distal"/><child link="t_tip"/>
    <origin xyz="0 0 -0.055" rpy="0 0 0"/>
  </joint>
  <!-- finger f1: base at 50 deg on a 60 mm circle -->
  <link name="f1_knuckle"/>
  <link name="f1_proximal"/>
  <link name="f1_distal"/>
  <link name="f1_tip"/>
  <joint name="f1_abduction" type="revolute">
    <parent link="palm"/><child link="f1_knuckle"/>
    <origin xyz="0.038567 0.045963 0" rpy="0 0 -2.268928"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.221730" upper="1.221730" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_proximal" type="revolute">
    <parent link="f1_knuckle"/><child link="f1_proximal"/>
    <origin xyz="0.012 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.872665" upper="1.396263" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_distal" type="revolute">
    <parent link="f1_proximal"/><child link="f1_distal"/>
    <origin xyz="0 0 -0.065" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.919862" effort="1" velocity="1"/>
  </joint>
  <joint name="f1_tip" type="fixed">
    <parent link="f1_distal"/><child link="f1_tip"/>
    <origin xyz="0 0 -0.055" rpy="0 0 0"/>
  </joint>
  <!-- finger f2: base at 130 deg on a 60 mm circle -->
  <link name="f2_knuckle"/>
  <link name="f2_proximal"/>
  <link name="f2_distal"/>
  <link name="f2_tip"/>
  <joint name="f2_abduction" type="revolute">
    <parent link="palm"/><child link="f2_knuckle"/>
    <origin xyz="-0.038567 0.045963 0" rpy="0 0 -0.872665"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.221730" upper="1.221730" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_proximal" type="revolute">
    <parent link="f2_knuckle"/><child link="f2_proximal"/>
    <origin xyz="0.012 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-0.872665" upper="1.396263" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_distal" type="revolute">
    <parent link="f2_proximal"/><child link="f2_distal"/>
    <origin xyz="0 0 -0.065" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.919862" effort="1" velocity="1"/>
  </joint>
  <joint name="f2_tip" type="fixed">
    <parent link="f2_distal"/><child link="f2_tip"/>
    <origin xyz="0 0 -0.055" rpy="0 0 0"/>
  </joint>
</robot>
