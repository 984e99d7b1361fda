<?xml version="1.0"?>
<!--
  zoo: UR3 (CB3) arm + adaptor + Allegro left hand, one robot, primitive shapes only (no meshes).

  Written for zoo by hand (numbers from zoo's MISSION.md sections 4 and 5). Sources of those numbers:
  the ros-industrial universal_robot ur3 config (DH offsets, joint limits, link masses and COMs; radii
  measured from the UR3 meshes) and the Allegro hand's published kinematics, masses and link boxes.
  Nothing here is copied from another file: every element was written for zoo.

  Names: every link and joint carries the prefix "left_". Joint order: 6 arm joints
  (shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3), then left_joint_0 .. left_joint_15
  (index 0-3, middle 4-7, ring 8-11, thumb 12-15). Fixed links: base_link_inertia, adaptor_link, palm_link,
  link_3_tip, link_7_tip, link_11_tip, link_15_tip (the 4 fingertips used for contact), grip_site.

  Frames:
  - left_base_link is the URDF origin. The environment places it (left: (-0.3375, +0.1, 1.037) yaw 0;
    right: (-0.3375, -0.1, 1.037) yaw 180 deg); no placement is baked in here.
  - tool0 coincides with left_wrist_3_link (z out of the flange), so no separate tool0 link.
    Sanity check (MISSION 4): at q = 0 the wrist_3_link origin is at (0.4569, 0.1942, 0.0665) in base_link.
  - Mount (same for both hands): wrist_3_link -> adaptor_link (identity), adaptor_link -> palm_link at
    (0, 0, 0.11) rpy (0, 0, pi/2); grip_site = tool0 + (0, 0.02, 0.0625) in the tool0 frame, with the
    tool0 orientation (its quaternion is the grip-site quaternion of the observation).
  - Left hand = the right hand mirrored across the palm's xz plane (y -> -y): finger-base y and roll
    flip sign; abduction axes of joints 0/4/8 become -z; flexion axes (y) unchanged; joint_12 at
    (-0.0182, -0.019333, -0.045987) rpy (0, -1.65806, +1.5707963) axis +x; joint_13 at
    (-0.027, -0.005, 0.0399) axis -z; the thumb base box centre y flips to -0.009. Limits and masses unchanged.
  - rpy is URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll).

  Shapes: every visual mirrors its collision. URDF cylinders and capsules lie along their origin's local z
  and are centred on it. <capsule radius length> (urdf-rs Geometry::Capsule): length is the cylindrical
  section, i.e. the distance between the two hemisphere centres; the caps add radius at each end.
  The arm's capsules are set by the two end points of MISSION 4 (origin at the midpoint, rotated so the
  capsule's +z runs from the first point to the second). wrist_1 and wrist_2 have no end points in MISSION 4
  ("r 0.032, about 0.09 long"): zoo puts them along the link's own z (the joint axis), centred at the link
  origin, 0.09 tip to tip (segment 0.026).

  Inertia (kg m^2), each about the link's COM, in the link frame, computed from the link's collision
  primitive with the link's mass (m), then rotated with the primitive's origin rotation (I' = R I R^T):
    solid cylinder r, h along z:  Ixx = Iyy = m (3 r^2 + h^2) / 12,  Izz = m r^2 / 2
    solid box a x b x c:          Ixx = m (b^2 + c^2) / 12, Iyy = m (a^2 + c^2) / 12, Izz = m (a^2 + b^2) / 12
    solid sphere r:               I = 2 m r^2 / 5
    solid capsule r, segment h along z (mass split by volume: m_c = m pi r^2 h / V, m_s = m (4/3) pi r^3 / V,
    V = pi r^2 h + (4/3) pi r^3):
                                  Izz = m_c r^2 / 2 + 2 m_s r^2 / 5
                                  Ixx = Iyy = m_c (h^2/12 + r^2/4) + m_s (2 r^2/5 + h^2/4 + 3 h r/8)
  The arm's COMs are MISSION 4's; where a COM sits a little off its primitive's centre (shoulder 4.5 mm,
  base 43.5 mm, upper arm 0.175 mm, forearm 0.125 mm) the tensor is the primitive's about its own centre,
  placed at the stated COM. The base is fixed to the world, so its inertia has no effect.
  Frame links (base_link_inertia, grip_site) carry a token mass of 1e-6 kg (inertia of a 5 mm sphere of
  that mass) so that every body has valid mass properties; this is dynamically negligible.
  Hand mass (palm + 16 finger links + 4 tips, adaptor excluded): 0.9549 kg (MISSION 5: about 0.955).

  Limits: arm position +-2 pi (elbow +-pi), velocity pi, pi, pi, 2 pi, 2 pi, 2 pi rad/s, effort 56, 56, 28,
  12, 12, 12 N m. Fingers: position limits of MISSION 5, effort 0.7 N m, velocity 7 rad/s.
-->
<robot name="ur3_allegro_left">
  <material name="arm"><color rgba="0.7 0.7 0.72 1"/></material>
  <material name="adaptor"><color rgba="0.25 0.25 0.25 1"/></material>
  <material name="hand"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="tip"><color rgba="0.9 0.9 0.9 1"/></material>

  <!-- links (tree order) -->
  <link name="left_base_link">
    <!-- base: cylinder r 0.064, z 0..0.087; mass 2.0 at the origin (MISSION 4) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0033095" ixy="0" ixz="0" iyy="0.0033095" iyz="0" izz="0.004096"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0435" rpy="0 0 0"/>
      <geometry><cylinder radius="0.064" length="0.087"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0435" rpy="0 0 0"/>
      <geometry><cylinder radius="0.064" length="0.087"/></geometry>
    </collision>
  </link>
  <link name="left_base_link_inertia">
    <!-- frame only (yaw pi); token mass, no shape -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1e-06"/>
      <inertia ixx="1e-11" ixy="0" ixz="0" iyy="1e-11" iyz="0" izz="1e-11"/>
    </inertial>
  </link>
  <link name="left_shoulder_link">
    <!-- shoulder: cylinder r 0.046, z -0.066..0.057 (centre -0.0045); mass 2.0, COM at origin -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="0.0035795" ixy="0" ixz="0" iyy="0.0035795" iyz="0" izz="0.002116"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.0045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.046" length="0.123"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.0045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.046" length="0.123"/></geometry>
    </collision>
  </link>
  <link name="left_upper_arm_link">
    <!-- upper arm: capsule r 0.045 from (0,0,0.12) to (-0.244,0,0.12); rpy (0,-pi/2,0) turns the capsule's +z onto -x; mass 3.42, COM (-0.121825,0,0.12) -->
    <inertial>
      <origin xyz="-0.121825 0 0.12" rpy="0 0 0"/>
      <mass value="3.42"/>
      <inertia ixx="0.0033260625" ixy="0" ixz="0" iyy="0.02838127875" iyz="0" izz="0.02838127875"/>
    </inertial>
    <visual>
      <origin xyz="-0.122 0 0.12" rpy="0 -1.57079632679 0"/>
      <geometry><capsule radius="0.045" length="0.244"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="-0.122 0 0.12" rpy="0 -1.57079632679 0"/>
      <geometry><capsule radius="0.045" length="0.244"/></geometry>
    </collision>
  </link>
  <link name="left_forearm_link">
    <!-- forearm: capsule r 0.0375 from (0,0,0.0275) to (-0.213,0,0.0275); mass 1.26, COM (-0.106625,0,0.0275) -->
    <inertial>
      <origin xyz="-0.106625 0 0.0275" rpy="0 0 0"/>
      <mass value="1.26"/>
      <inertia ixx="0.000852251663498" ixy="0" ixz="0" iyy="0.00778606070817" iyz="0" izz="0.00778606070817"/>
    </inertial>
    <visual>
      <origin xyz="-0.1065 0 0.0275" rpy="0 -1.57079632679 0"/>
      <geometry><capsule radius="0.0375" length="0.213"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="-0.1065 0 0.0275" rpy="0 -1.57079632679 0"/>
      <geometry><capsule radius="0.0375" length="0.213"/></geometry>
    </collision>
  </link>
  <link name="left_wrist_1_link">
    <!-- wrist_1: capsule r 0.032 along the link's own z (its joint axis), centred at the origin, 0.09 tip to tip (segment 0.026, z -0.045..0.045); mass 0.8 at origin -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000537315728155" ixy="0" ixz="0" iyy="0.000537315728155" iyz="0" izz="0.000358698252427"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><capsule radius="0.032" length="0.026"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><capsule radius="0.032" length="0.026"/></geometry>
    </collision>
  </link>
  <link name="left_wrist_2_link">
    <!-- wrist_2: capsule r 0.032 along the link's own z (its joint axis), centred at the origin, 0.09 tip to tip (segment 0.026, z -0.045..0.045); mass 0.8 at origin -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.000537315728155" ixy="0" ixz="0" iyy="0.000537315728155" iyz="0" izz="0.000358698252427"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><capsule radius="0.032" length="0.026"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><capsule radius="0.032" length="0.026"/></geometry>
    </collision>
  </link>
  <link name="left_wrist_3_link">
    <!-- wrist_3 (= tool0 frame, z out of the flange): cylinder r 0.032, z -0.04..0; mass 0.35, COM (0,0,-0.02) -->
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.35"/>
      <inertia ixx="0.000136266666667" ixy="0" ixz="0" iyy="0.000136266666667" iyz="0" izz="0.0001792"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.032" length="0.04"/></geometry>
      <material name="arm"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.032" length="0.04"/></geometry>
    </collision>
  </link>
  <link name="left_adaptor_link">
    <!-- adaptor: cylinder r 0.033, length 0.015, z 0..0.015 in tool0; mass 0.1 -->
    <inertial>
      <origin xyz="0 0 0.0075" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="2.91e-05" ixy="0" ixz="0" iyy="2.91e-05" iyz="0" izz="5.445e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.033" length="0.015"/></geometry>
      <material name="adaptor"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.033" length="0.015"/></geometry>
    </collision>
  </link>
  <link name="left_palm_link">
    <!-- palm: origin at the centre of the palm's top edge, +z along the fingers, +x the grasp side; box 0.0408 x 0.1130 x 0.095 centred (-0.0093,0,-0.0475); mass 0.4154 -->
    <inertial>
      <origin xyz="-0.0093 0 -0.0475" rpy="0 0 0"/>
      <mass value="0.4154"/>
      <inertia ixx="0.000754435633333" ixy="0" ixz="0" iyy="0.000370039704667" iyz="0" izz="0.000499644504667"/>
    </inertial>
    <visual>
      <origin xyz="-0.0093 0 -0.0475" rpy="0 0 0"/>
      <geometry><box size="0.0408 0.113 0.095"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="-0.0093 0 -0.0475" rpy="0 0 0"/>
      <geometry><box size="0.0408 0.113 0.095"/></geometry>
    </collision>
  </link>
  <link name="left_link_0">
    <!-- index finger base: box 0.0196 x 0.0275 x 0.0164 centred (0,0,0.0082); mass 0.0119 -->
    <inertial>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <mass value="0.0119"/>
      <inertia ixx="1.01666658333e-06" ixy="0" ixz="0" iyy="6.47677333333e-07" iyz="0" izz="1.13090658333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0164"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0164"/></geometry>
    </collision>
  </link>
  <link name="left_link_1">
    <!-- index proximal: box 0.0196 x 0.0275 x 0.054 centred (0,0,0.027); mass 0.065 -->
    <inertial>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <mass value="0.065"/>
      <inertia ixx="1.98913541667e-05" ixy="0" ixz="0" iyy="1.78758666667e-05" iyz="0" izz="6.17722083333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.054"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.054"/></geometry>
    </collision>
  </link>
  <link name="left_link_2">
    <!-- index medial: box 0.0196 x 0.0275 x 0.0384 centred (0,0,0.0192); mass 0.0355 -->
    <inertial>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <mass value="0.0355"/>
      <inertia ixx="6.59947958333e-06" ixy="0" ixz="0" iyy="5.49871333333e-06" iyz="0" izz="3.37371291667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0384"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0384"/></geometry>
    </collision>
  </link>
  <link name="left_link_3">
    <!-- index distal: box 0.0196 x 0.0275 x 0.0267 centred (0,0,0.01335); mass 0.0096 -->
    <inertial>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <mass value="0.0096"/>
      <inertia ixx="1.175312e-06" ixy="0" ixz="0" iyy="8.7764e-07" iyz="0" izz="9.12328e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0267"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0267"/></geometry>
    </collision>
  </link>
  <link name="left_link_3_tip">
    <!-- index fingertip: sphere r 0.012; mass 0.0168 -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0168"/>
      <inertia ixx="9.6768e-07" ixy="0" ixz="0" iyy="9.6768e-07" iyz="0" izz="9.6768e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
  </link>
  <link name="left_link_4">
    <!-- middle finger base: box 0.0196 x 0.0275 x 0.0164 centred (0,0,0.0082); mass 0.0119 -->
    <inertial>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <mass value="0.0119"/>
      <inertia ixx="1.01666658333e-06" ixy="0" ixz="0" iyy="6.47677333333e-07" iyz="0" izz="1.13090658333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0164"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0164"/></geometry>
    </collision>
  </link>
  <link name="left_link_5">
    <!-- middle proximal: box 0.0196 x 0.0275 x 0.054 centred (0,0,0.027); mass 0.065 -->
    <inertial>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <mass value="0.065"/>
      <inertia ixx="1.98913541667e-05" ixy="0" ixz="0" iyy="1.78758666667e-05" iyz="0" izz="6.17722083333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.054"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.054"/></geometry>
    </collision>
  </link>
  <link name="left_link_6">
    <!-- middle medial: box 0.0196 x 0.0275 x 0.0384 centred (0,0,0.0192); mass 0.0355 -->
    <inertial>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <mass value="0.0355"/>
      <inertia ixx="6.59947958333e-06" ixy="0" ixz="0" iyy="5.49871333333e-06" iyz="0" izz="3.37371291667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0384"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0384"/></geometry>
    </collision>
  </link>
  <link name="left_link_7">
    <!-- middle distal: box 0.0196 x 0.0275 x 0.0267 centred (0,0,0.01335); mass 0.0096 -->
    <inertial>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <mass value="0.0096"/>
      <inertia ixx="1.175312e-06" ixy="0" ixz="0" iyy="8.7764e-07" iyz="0" izz="9.12328e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0267"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0267"/></geometry>
    </collision>
  </link>
  <link name="left_link_7_tip">
    <!-- middle fingertip: sphere r 0.012; mass 0.0168 -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0168"/>
      <inertia ixx="9.6768e-07" ixy="0" ixz="0" iyy="9.6768e-07" iyz="0" izz="9.6768e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
  </link>
  <link name="left_link_8">
    <!-- ring finger base: box 0.0196 x 0.0275 x 0.0164 centred (0,0,0.0082); mass 0.0119 -->
    <inertial>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <mass value="0.0119"/>
      <inertia ixx="1.01666658333e-06" ixy="0" ixz="0" iyy="6.47677333333e-07" iyz="0" izz="1.13090658333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0164"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0082" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0164"/></geometry>
    </collision>
  </link>
  <link name="left_link_9">
    <!-- ring proximal: box 0.0196 x 0.0275 x 0.054 centred (0,0,0.027); mass 0.065 -->
    <inertial>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <mass value="0.065"/>
      <inertia ixx="1.98913541667e-05" ixy="0" ixz="0" iyy="1.78758666667e-05" iyz="0" izz="6.17722083333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.054"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.027" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.054"/></geometry>
    </collision>
  </link>
  <link name="left_link_10">
    <!-- ring medial: box 0.0196 x 0.0275 x 0.0384 centred (0,0,0.0192); mass 0.0355 -->
    <inertial>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <mass value="0.0355"/>
      <inertia ixx="6.59947958333e-06" ixy="0" ixz="0" iyy="5.49871333333e-06" iyz="0" izz="3.37371291667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0384"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0192" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0384"/></geometry>
    </collision>
  </link>
  <link name="left_link_11">
    <!-- ring distal: box 0.0196 x 0.0275 x 0.0267 centred (0,0,0.01335); mass 0.0096 -->
    <inertial>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <mass value="0.0096"/>
      <inertia ixx="1.175312e-06" ixy="0" ixz="0" iyy="8.7764e-07" iyz="0" izz="9.12328e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0267"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01335" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0267"/></geometry>
    </collision>
  </link>
  <link name="left_link_11_tip">
    <!-- ring fingertip: sphere r 0.012; mass 0.0168 -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0168"/>
      <inertia ixx="9.6768e-07" ixy="0" ixz="0" iyy="9.6768e-07" iyz="0" izz="9.6768e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
  </link>
  <link name="left_link_12">
    <!-- thumb base: box 0.0358 x 0.034 x 0.0455 centred (-0.0179,-0.009,0.0145); mass 0.0176 -->
    <inertial>
      <origin xyz="-0.0179 -0.009 0.0145" rpy="0 0 0"/>
      <mass value="0.0176"/>
      <inertia ixx="4.73183333333e-06" ixy="0" ixz="0" iyy="4.91610533333e-06" iyz="0" izz="3.57520533333e-06"/>
    </inertial>
    <visual>
      <origin xyz="-0.0179 -0.009 0.0145" rpy="0 0 0"/>
      <geometry><box size="0.0358 0.034 0.0455"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="-0.0179 -0.009 0.0145" rpy="0 0 0"/>
      <geometry><box size="0.0358 0.034 0.0455"/></geometry>
    </collision>
  </link>
  <link name="left_link_13">
    <!-- thumb proximal: box 0.0196 x 0.0275 x 0.0177 centred (0,0,0.00885); mass 0.0119 -->
    <inertial>
      <origin xyz="0 0 0.00885" rpy="0 0 0"/>
      <mass value="0.0119"/>
      <inertia ixx="1.06062716667e-06" ixy="0" ixz="0" iyy="6.91637916667e-07" iyz="0" izz="1.13090658333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.00885" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0177"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.00885" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0177"/></geometry>
    </collision>
  </link>
  <link name="left_link_14">
    <!-- thumb medial: box 0.0196 x 0.0275 x 0.0514 centred (0,0,0.0257); mass 0.038 -->
    <inertial>
      <origin xyz="0 0 0.0257" rpy="0 0 0"/>
      <mass value="0.038"/>
      <inertia ixx="1.07609983333e-05" ixy="0" ixz="0" iyy="9.58271333333e-06" iyz="0" izz="3.61129833333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0257" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0514"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0257" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0514"/></geometry>
    </collision>
  </link>
  <link name="left_link_15">
    <!-- thumb distal: box 0.0196 x 0.0275 x 0.0423 centred (0,0,0.02115); mass 0.0388 -->
    <inertial>
      <origin xyz="0 0 0.02115" rpy="0 0 0"/>
      <mass value="0.0388"/>
      <inertia ixx="8.23057933333e-06" ixy="0" ixz="0" iyy="7.02748833333e-06" iyz="0" izz="3.68732566667e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02115" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0423"/></geometry>
      <material name="hand"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.02115" rpy="0 0 0"/>
      <geometry><box size="0.0196 0.0275 0.0423"/></geometry>
    </collision>
  </link>
  <link name="left_link_15_tip">
    <!-- thumb tip: sphere r 0.012; mass 0.0168 -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.0168"/>
      <inertia ixx="9.6768e-07" ixy="0" ixz="0" iyy="9.6768e-07" iyz="0" izz="9.6768e-07"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
      <material name="tip"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.012"/></geometry>
    </collision>
  </link>
  <link name="left_grip_site">
    <!-- grip site (palm centre): tool0 + (0, 0.02, 0.0625); no shape, token mass -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1e-06"/>
      <inertia ixx="1e-11" ixy="0" ixz="0" iyy="1e-11" iyz="0" izz="1e-11"/>
    </inertial>
  </link>

  <!-- joints (tree order: each parent appears before its children) -->
  <joint name="left_base_link_inertia_joint" type="fixed">
    <parent link="left_base_link"/>
    <child link="left_base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.14159265359"/>
  </joint>
  <joint name="left_shoulder_pan_joint" type="revolute">
    <parent link="left_base_link_inertia"/>
    <child link="left_shoulder_link"/>
    <origin xyz="0 0 0.1519" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="56" velocity="3.14159265359"/>
  </joint>
  <joint name="left_shoulder_lift_joint" type="revolute">
    <parent link="left_shoulder_link"/>
    <child link="left_upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="56" velocity="3.14159265359"/>
  </joint>
  <joint name="left_elbow_joint" type="revolute">
    <parent link="left_upper_arm_link"/>
    <child link="left_forearm_link"/>
    <origin xyz="-0.24365 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159265359" upper="3.14159265359" effort="28" velocity="3.14159265359"/>
  </joint>
  <joint name="left_wrist_1_joint" type="revolute">
    <parent link="left_forearm_link"/>
    <child link="left_wrist_1_link"/>
    <origin xyz="-0.21325 0 0.11235" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="12" velocity="6.28318530718"/>
  </joint>
  <joint name="left_wrist_2_joint" type="revolute">
    <parent link="left_wrist_1_link"/>
    <child link="left_wrist_2_link"/>
    <origin xyz="0 -0.08535 0" rpy="1.57079632679 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="12" velocity="6.28318530718"/>
  </joint>
  <joint name="left_wrist_3_joint" type="revolute">
    <parent link="left_wrist_2_link"/>
    <child link="left_wrist_3_link"/>
    <origin xyz="0 0.0819 0" rpy="1.57079632679 3.14159265359 3.14159265359"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.28318530718" upper="6.28318530718" effort="12" velocity="6.28318530718"/>
  </joint>
  <joint name="left_adaptor_joint" type="fixed">
    <parent link="left_wrist_3_link"/>
    <child link="left_adaptor_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="left_palm_joint" type="fixed">
    <parent link="left_adaptor_link"/>
    <child link="left_palm_link"/>
    <origin xyz="0 0 0.11" rpy="0 0 1.57079632679"/>
  </joint>
  <joint name="left_joint_0" type="revolute">
    <parent link="left_palm_link"/>
    <child link="left_link_0"/>
    <origin xyz="0 -0.0435 -0.001542" rpy="0.0872665 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_1" type="revolute">
    <parent link="left_link_0"/>
    <child link="left_link_1"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_2" type="revolute">
    <parent link="left_link_1"/>
    <child link="left_link_2"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_3" type="revolute">
    <parent link="left_link_2"/>
    <child link="left_link_3"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_3_tip" type="fixed">
    <parent link="left_link_3"/>
    <child link="left_link_3_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="left_joint_4" type="revolute">
    <parent link="left_palm_link"/>
    <child link="left_link_4"/>
    <origin xyz="0 0 0.0007" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_5" type="revolute">
    <parent link="left_link_4"/>
    <child link="left_link_5"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_6" type="revolute">
    <parent link="left_link_5"/>
    <child link="left_link_6"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_7" type="revolute">
    <parent link="left_link_6"/>
    <child link="left_link_7"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_7_tip" type="fixed">
    <parent link="left_link_7"/>
    <child link="left_link_7_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="left_joint_8" type="revolute">
    <parent link="left_palm_link"/>
    <child link="left_link_8"/>
    <origin xyz="0 0.0435 -0.001542" rpy="-0.0872665 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.47" upper="0.47" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_9" type="revolute">
    <parent link="left_link_8"/>
    <child link="left_link_9"/>
    <origin xyz="0 0 0.0164" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_10" type="revolute">
    <parent link="left_link_9"/>
    <child link="left_link_10"/>
    <origin xyz="0 0 0.054" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_11" type="revolute">
    <parent link="left_link_10"/>
    <child link="left_link_11"/>
    <origin xyz="0 0 0.0384" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_11_tip" type="fixed">
    <parent link="left_link_11"/>
    <child link="left_link_11_tip"/>
    <origin xyz="0 0 0.0267" rpy="0 0 0"/>
  </joint>
  <joint name="left_joint_12" type="revolute">
    <parent link="left_palm_link"/>
    <child link="left_link_12"/>
    <origin xyz="-0.0182 -0.019333 -0.045987" rpy="0 -1.65806 1.5707963"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.263" upper="1.396" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_13" type="revolute">
    <parent link="left_link_12"/>
    <child link="left_link_13"/>
    <origin xyz="-0.027 -0.005 0.0399" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.105" upper="1.163" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_14" type="revolute">
    <parent link="left_link_13"/>
    <child link="left_link_14"/>
    <origin xyz="0 0 0.0177" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_15" type="revolute">
    <parent link="left_link_14"/>
    <child link="left_link_15"/>
    <origin xyz="0 0 0.0514" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" effort="0.7" velocity="7"/>
  </joint>
  <joint name="left_joint_15_tip" type="fixed">
    <parent link="left_link_15"/>
    <child link="left_link_15_tip"/>
    <origin xyz="0 0 0.0423" rpy="0 0 0"/>
  </joint>
  <joint name="left_grip_site_joint" type="fixed">
    <parent link="left_adaptor_link"/>
    <child link="left_grip_site"/>
    <origin xyz="0 0.02 0.0625" rpy="0 0 0"/>
  </joint>
</robot>
