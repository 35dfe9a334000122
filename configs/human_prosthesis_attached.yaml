# The human of human_prosthetic_elbow.yaml with a transhumeral prosthesis: the human's
# right elbow, forearm and hand are locked (straight), and pinfollow's own prosthesis
# (urdf/transhumeral_prosthesis.urdf: socket, powered elbow with its own limits and mass,
# forearm, hand) is fixed to the right upper arm, 0.10 m below the shoulder, so that its
# elbow sits where the human's was. The device's elbow is the follower; the task is its
# palm. The device frame (z up the limb, flexion about -y) is turned into the arm's ISB
# frame (y up the limb, flexion about +z) by rpy = [-pi/2, 0, 0].
#
# Targets: 0.35-0.58 m from the shoulder, inside the sphere the palm sweeps with the
# device's elbow at its start angle (0.60 m).
description: "the 3-D human with pinfollow's transhumeral prosthesis (urdf/transhumeral_prosthesis.urdf) on the upper arm; the device's elbow follows"
model:
  urdf: example-robot-data:human
  base_placement: {xyz: [0.0, 0.0, 1.05], rpy: [1.5707963267948966, 0.0, 0.0]}
  attach:
    - urdf: ../urdf/transhumeral_prosthesis.urdf
      parent_frame: right_upperarm
      placement: {xyz: [0.0, -0.10, 0.0], rpy: [-1.5707963267948966, 0.0, 0.0]}
      prefix: prosthesis_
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
    right_elbow_Z: 0.0
    right_elbow_Y: 0.0
    right_wrist_Z: 0.0
    right_wrist_X: 0.0
partition:
  leader: [middle_lumbar_Z, middle_lumbar_X, middle_thoracic_Z, middle_thoracic_X,
           middle_thoracic_Y, right_clavicle_joint_X, right_shoulder_Z, right_shoulder_X,
           right_shoulder_Y]
  follower: [prosthesis_elbow]
task:
  frame: prosthesis_palm
  axes: [x, y, z]
  gain: 1.0
  targets:
    - [0.45, -0.20, 1.15]
    - [0.35, -0.15, 1.30]
    - [0.55, -0.25, 1.25]
    - [0.40, -0.10, 1.00]
    - [0.50, -0.35, 1.10]
    - [0.30, -0.25, 1.10]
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
  prosthesis_elbow: 0.15
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 40.0
  # Used by `--set follower.type=linear-synergy`: the elbow turns with the shoulder
  # flexion (the paper's SS variant, q3_dot = q2_dot).
  synergy: {prosthesis_elbow: {right_shoulder_Z: 1.0}}
simulation:
  dt: 0.01
  initial: {right_shoulder_Z: 0.3, prosthesis_elbow: 0.5}
