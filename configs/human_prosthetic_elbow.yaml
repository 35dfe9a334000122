# A 3-D human (example-robot-data's ISB model) reaching with the right hand; the trunk,
# clavicle and shoulder lead, a prosthetic elbow follows (the paper's section V, in 3-D).
#
# The model is Y up (ISB); base_placement stands it in a Z-up world with the pelvis 1.05 m
# above the floor: world x forward, y to the left, z up. Only the trunk and the right arm
# move; everything else is locked at the neutral standing posture. The right elbow's
# pronation and the wrist are locked too: the elbow flexion is the only follower joint.
#
# The targets lie in front of the chest at 0.26-0.50 m from the shoulder, inside the
# sphere the hand sweeps with the elbow held at its start angle (0.55 m): without the
# elbow's help, the trunk must lean to reach them.
description: "the default: example-robot-data's 3-D human, trunk + right arm lead, the elbow follows, six targets in front of the chest"
model:
  urdf: example-robot-data:human
  base_placement: {xyz: [0.0, 0.0, 1.05], rpy: [1.5707963267948966, 0.0, 0.0]}
  locked:
    left_hip_Z: 0.0
    left_hip_X: 0.0
    left_hip_Y: 0.0
    left_knee_Z: 0.0
    left_ankle_Z: 0.0
    left_ankle_X: 0.0
    right_hip_Z: 0.0
    right_hip_X: 0.0
    right_hip_Y: 0.0
    right_knee_Z: 0.0
    right_ankle_Z: 0.0
    right_ankle_X: 0.0
    middle_cervical_Z: 0.0
    middle_cervical_X: 0.0
    middle_cervical_Y: 0.0
    left_clavicle_joint_X: 0.0
    left_shoulder_Z: 0.0
    left_shoulder_X: 0.0
    left_shoulder_Y: 0.0
    left_elbow_Z: 0.0
    left_elbow_Y: 0.0
    left_wrist_Z: 0.0
    left_wrist_X: 0.0
    right_elbow_Y: 0.0
    right_wrist_Z: 0.0
    right_wrist_X: 0.0
partition:
  leader: [middle_lumbar_Z, middle_lumbar_X, middle_thoracic_Z, middle_thoracic_X,
           middle_thoracic_Y, right_clavicle_joint_X, right_shoulder_Z, right_shoulder_X,
           right_shoulder_Y]
  follower: [right_elbow_Z]
task:
  frame: right_hand
  axes: [x, y, z]
  gain: 1.0
  targets:
    - [0.35, -0.20, 1.15]
    - [0.25, -0.15, 1.30]
    - [0.45, -0.25, 1.25]
    - [0.30, -0.10, 1.00]
    - [0.40, -0.35, 1.10]
    - [0.20, -0.25, 1.10]
  target_duration: 6.0
posture:
  # Upright trunk; the arm's own preferred posture is weak, the elbow has none.
  reference: {right_shoulder_Z: 0.3}
  gains:
    middle_lumbar_Z: 2.0
    middle_lumbar_X: 2.0
    middle_thoracic_Z: 2.0
    middle_thoracic_X: 2.0
    middle_thoracic_Y: 2.0
    right_clavicle_joint_X: 0.5
    right_shoulder_Z: 0.2
    right_shoulder_X: 0.2
    right_shoulder_Y: 0.2
weights:
  middle_lumbar_Z: 1.0
  middle_lumbar_X: 1.0
  middle_thoracic_Z: 1.0
  middle_thoracic_X: 1.0
  middle_thoracic_Y: 1.0
  right_clavicle_joint_X: 1.0
  right_shoulder_Z: 1.0
  right_shoulder_X: 1.0
  right_shoulder_Y: 1.0
  right_elbow_Z: 0.15
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 40.0
  # Used by `--set follower.type=linear-synergy`: the elbow turns with the shoulder
  # flexion (the paper's SS variant, q3_dot = q2_dot).
  synergy: {right_elbow_Z: {right_shoulder_Z: 1.0}}
simulation:
  dt: 0.01
  initial: {right_shoulder_Z: 0.3, right_elbow_Z: 0.5}
# An ISB-style upper-body marker set for `pinfollow ik` (docs/mocap.md, with a picture):
# thorax C7, T8, IJ (incisura jugularis), PX (xiphoid); L3 on the abdomen; AC (acromion)
# on the clavicle; UA (lateral mid-humerus), EL, EM (lateral, medial epicondyle) on the
# upper arm; RS, US (radial, ulnar styloid) on the forearm; MCP2 (second metacarpal head)
# on the hand. Positions [m] in the segments' ISB frames (x anterior, y up, z right).
# The capture volume is Motive's Y-up: its y is the world's z.
markers:
  set:
    C7: {frame: middle_thorax, at: [-0.06, 0.23, 0.0]}
    T8: {frame: middle_thorax, at: [-0.11, 0.06, 0.0]}
    IJ: {frame: middle_thorax, at: [0.05, 0.17, 0.0]}
    PX: {frame: middle_thorax, at: [0.10, 0.0, 0.0]}
    L3: {frame: middle_abdomen, at: [-0.09, 0.08, 0.0]}
    AC: {frame: right_clavicle, at: [0.0, -0.035, 0.20]}
    UA: {frame: right_upperarm, at: [0.0, -0.13, 0.045]}
    EL: {frame: right_upperarm, at: [0.0, -0.27, 0.04]}
    EM: {frame: right_upperarm, at: [0.0, -0.27, -0.045]}
    RS: {frame: right_lowerarm, at: [0.0, -0.275, 0.035]}
    US: {frame: right_lowerarm, at: [0.0, -0.275, -0.035]}
    MCP2: {frame: right_hand, at: [0.01, -0.08, 0.025]}
  world: {rpy: [1.5707963267948966, 0.0, 0.0]}
