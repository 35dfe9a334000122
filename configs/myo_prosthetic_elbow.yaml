# MyoSuite's arm (myo-sim's myotorso_arm_r: the MoBL-ARMS upper limb on a torso with a
# lumbar spine) reaching with the right hand; the trunk and the shoulder lead, a
# prosthetic elbow follows. Needs the biomech extra: pip install 'pinfollow[biomech]'.
#
# The model comes from the installed myo-sim package, compiled by MuJoCo. Its couplings
# are kept: the three trunk coordinates drive the lumbar vertebrae (15 coupled joints) and
# the shoulder elevation drives the clavicle and the scapula (the shoulder rhythm, 10
# coupled joints), so the leader commands 6 coordinates that move 31 joints. The forearm
# rotation, the wrist and the fingers are locked straight. MuJoCo's world is Z up with the
# person facing -y; base_placement turns it to face +x (world x forward, y to the left, z
# up).
#
# The targets lie in front of the right shoulder, where the hand gets with the elbow
# flexed 1 to 1.6 rad: the elbow starts at 0.5 rad, so without its help the trunk leans.
description: "MyoSuite's arm (myo-sim, MoBL-ARMS) on a torso: trunk + shoulder lead (their couplings kept), a prosthetic elbow follows"
model:
  mjcf: myo-sim:myotorso_arm_r
  base_placement: {rpy: [0.0, 0.0, 1.5707963267948966]}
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
partition:
  leader: [flex_extension, lat_bending, axial_rotation, elv_angle_r, shoulder_elv_r, shoulder_rot_r]
  follower: [elbow_flexion_r]
task:
  frame: thirdmc_r            # the third metacarpal: the middle of the palm
  axes: [x, y, z]
  gain: 1.0
  targets:
    - [0.35, -0.25, 1.40]
    - [0.30, -0.25, 1.25]
    - [0.38, -0.32, 1.40]
    - [0.26, -0.22, 1.45]
    - [0.33, -0.20, 1.30]
    - [0.28, -0.30, 1.30]
  target_duration: 6.0
posture:
  # Upright trunk; the shoulder's preferred posture is weak, the elbow has none.
  reference: {elv_angle_r: 1.0, shoulder_elv_r: 0.3}
  gains:
    flex_extension: 2.0
    lat_bending: 2.0
    axial_rotation: 2.0
    elv_angle_r: 0.2
    shoulder_elv_r: 0.2
    shoulder_rot_r: 0.2
weights:
  flex_extension: 1.0
  lat_bending: 1.0
  axial_rotation: 1.0
  elv_angle_r: 1.0
  shoulder_elv_r: 1.0
  shoulder_rot_r: 1.0
  elbow_flexion_r: 0.15
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 40.0
  # Used by `--set follower.type=linear-synergy`: the elbow turns with the shoulder elevation.
  synergy: {elbow_flexion_r: {shoulder_elv_r: 1.0}}
simulation:
  dt: 0.01
  initial: {elv_angle_r: 1.0, shoulder_elv_r: 0.3, elbow_flexion_r: 0.5}
# An ISB-style upper-body marker set for `pinfollow ik` (docs/mocap.md, with a picture), on
# the marker sites MyoSuite's model carries (each marker sits on its site: at = 0):
# thorax C7 (C7_marker_r), T8 (thoracis_spine), PX (chest: the lower sternum); SC on the
# clavicle (Clavicle_marker_r) and AC on the scapula (Shoulder_marker_r, the acromion),
# which the shoulder rhythm moves with shoulder_elv_r; UA (Bicep_marker_r, mid-humerus),
# EL, EM (lateral, medial epicondyle) on the humerus; FA (Forearm_marker_r), RS, US
# (radial, ulnar styloid) on the forearm. The thorax markers ride on the five lumbar
# vertebrae, the clavicle and scapula markers on the coupled shoulder girdle: the IK solves
# the 7 independent coordinates through the couplings. The capture volume is Motive's
# Y-up: its y is the world's z.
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
  world: {rpy: [1.5707963267948966, 0.0, 0.0]}
