# A supernumerary arm on MyoSuite's torso (fig. 1b of the paper): example-robot-data's
# Unitree Z1 on a plate in front of the chest of myo-sim's myotorso_arm_r (the MoBL-ARMS
# upper limb on a torso with a lumbar spine). The trunk leads, the robot's six joints
# follow, the task is the robot's gripper position. Needs the biomech extra:
# pip install 'pinfollow[biomech]'.
#
# The trunk's three coordinates drive the five lumbar vertebrae (15 coupled joints); the
# right arm is locked (its shoulder coordinates hold the clavicle and scapula that follow
# them) with the elbow at 0.5 rad. base_placement turns MuJoCo's world (the person facing
# -y) to face +x: world x forward, y to the left, z up. The Z1 stands 0.16 m in front of
# and 0.20 m above the torso body's origin (the lumbar spine), its z axis up the trunk
# (the torso frame is y up: rpy = [-pi/2, 0, 0] maps the robot's z to it).
#
# The task is the gripper's position on the horizontal axes x and y: the three trunk
# coordinates all turn the trunk about the lumbar spine, so they cannot move the gripper
# toward or away from it (their Jacobian on x, y, z has rank 2); on x and y the flexion
# moves it forward and the bending and axial rotation sideways.
description: "a Z1 arm on MyoSuite's torso (myo-sim): the trunk leads with its lumbar couplings, the robot follows (fig. 1b)"
model:
  mjcf: myo-sim:myotorso_arm_r
  base_placement: {rpy: [0.0, 0.0, 1.5707963267948966]}
  attach:
    - urdf: example-robot-data:z1
      parent_frame: torso
      placement: {xyz: [0.16, 0.20, 0.0], rpy: [-1.5707963267948966, 0.0, 0.0]}
      prefix: z1_
  locked:
    pro_sup_r: 0.0
    deviation_r: 0.0
    flexion_r: 0.0
    cmc_flexion: 0.0
    cmc_abduction: 0.0
    mp_flexion_r: 0.0
    ip_flexion_r: 0.0
    mcp2_flexion_r: 0.0
    mcp2_abduction_r: 0.0
    pm2_flexion_r: 0.0
    md2_flexion_r: 0.0
    mcp3_flexion_r: 0.0
    mcp3_abduction_r: 0.0
    pm3_flexion_r: 0.0
    md3_flexion: 0.0
    mcp4_flexion_r: 0.0
    mcp4_abduction_r: 0.0
    pm4_flexion: 0.0
    md4_flexion_r: 0.0
    mcp5_flexion_r: 0.0
    mcp5_abduction_r: 0.0
    pm5_flexion_r: 0.0
    md5_flexion_r: 0.0
    elv_angle_r: 1.0
    shoulder_elv_r: 0.3
    shoulder_rot_r: 0.0
    elbow_flexion_r: 0.5
    z1_jointGripper: 0.0
partition:
  leader: [flex_extension, lat_bending, axial_rotation]
  follower: [z1_joint1, z1_joint2, z1_joint3, z1_joint4, z1_joint5, z1_joint6]
task:
  frame: z1_gripperStator
  axes: [x, y]                # the gripper's place on a horizontal plane (see above)
  gain: 1.0
  targets:
    - [0.55, -0.10]
    - [0.50, 0.15]
    - [0.42, -0.20]
  target_duration: 8.0
posture:
  # Upright trunk; the robot has no preferred posture of its own.
  reference: {z1_joint2: 2.3, z1_joint3: -1.0}
  gains:
    flex_extension: 2.0
    lat_bending: 2.0
    axial_rotation: 2.0
weights:
  flex_extension: 1.0
  lat_bending: 1.0
  axial_rotation: 1.0
  z1_joint1: 0.2
  z1_joint2: 0.2
  z1_joint3: 0.2
  z1_joint4: 0.2
  z1_joint5: 0.2
  z1_joint6: 0.2
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 40.0
simulation:
  dt: 0.01
  initial: {z1_joint2: 2.3, z1_joint3: -1.0}
# A marker set for `pinfollow ik` (docs/mocap.md, with a picture): the person's ISB-style
# upper-body set on the marker sites MyoSuite's model carries (each marker on its site:
# at = 0; the same set as myo_prosthetic_elbow's) — thorax C7, T8, PX; SC (clavicle), AC
# (acromion); UA, EL, EM on the humerus; FA, RS, US on the forearm: the locked arm rides
# on the trunk, so they all follow the three trunk coordinates through the lumbar
# couplings — and a cluster on the robot, Z1_* [m] in its links' frames: one on its base
# plate, one on link 3, one on link 4 and three on the gripper, which together determine
# its six joints. The capture volume is Motive's Y-up: its y is the world's z.
markers:
  set:
    C7: {frame: C7_marker_r, at: [0.0, 0.0, 0.0]}
    T8: {frame: thoracis_spine, at: [0.0, 0.0, 0.0]}
    PX: {frame: chest, at: [0.0, 0.0, 0.0]}
    SC: {frame: Clavicle_marker_r, at: [0.0, 0.0, 0.0]}
    AC: {frame: Shoulder_marker_r, at: [0.0, 0.0, 0.0]}
    UA: {frame: Bicep_marker_r, at: [0.0, 0.0, 0.0]}
    EL: {frame: Elbow_Lateral_marker_r, at: [0.0, 0.0, 0.0]}
    EM: {frame: Elbow_Medial_marker_r, at: [0.0, 0.0, 0.0]}
    FA: {frame: Forearm_marker_r, at: [0.0, 0.0, 0.0]}
    RS: {frame: Radius_marker_r, at: [0.0, 0.0, 0.0]}
    US: {frame: Ulna_marker_r, at: [0.0, 0.0, 0.0]}
    Z1_BASE: {frame: z1_link00, at: [0.06, 0.0, 0.02]}
    Z1_L3: {frame: z1_link03, at: [0.0, 0.05, 0.0]}
    Z1_L4: {frame: z1_link04, at: [0.0, 0.05, 0.0]}
    Z1_G1: {frame: z1_gripperStator, at: [0.0, 0.04, 0.0]}
    Z1_G2: {frame: z1_gripperStator, at: [0.0, -0.04, 0.0]}
    Z1_G3: {frame: z1_gripperStator, at: [0.05, 0.0, 0.03]}
  world: {rpy: [1.5707963267948966, 0.0, 0.0]}
