# A supernumerary arm (fig. 1b of the paper): example-robot-data's Unitree Z1 mounted on
# a plate in front of the human's chest. The human trunk leads, the robot's six joints
# follow, and the task is the robot's gripper position: the human leans to move it, and
# the robot, reading the human's intent from the gripper's motion, takes over most of the
# reach. The rest of the human is locked at the neutral standing posture.
#
# The human model is Y up (ISB) and stood in a Z-up world by base_placement (pelvis 1.05 m
# above the floor; x forward, y left, z up). The Z1 stands on the plate 0.14 m in front of
# and 0.05 m above the thorax origin, its own z axis along the trunk (rpy = [-pi/2, 0, 0]
# maps its z to the thorax's y, up the trunk).
description: "a Z1 arm mounted on the chest: the trunk leads, the robot follows (fig. 1b)"
model:
  urdf: example-robot-data:human
  base_placement: {xyz: [0.0, 0.0, 1.05], rpy: [1.5707963267948966, 0.0, 0.0]}
  attach:
    - urdf: example-robot-data:z1
      parent_frame: middle_thorax
      placement: {xyz: [0.14, 0.05, 0.0], rpy: [-1.5707963267948966, 0.0, 0.0]}
      prefix: z1_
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
    right_clavicle_joint_X: 0.0
    right_shoulder_Z: 0.0
    right_shoulder_X: 0.0
    right_shoulder_Y: 0.0
    right_elbow_Z: 0.0
    right_elbow_Y: 0.0
    right_wrist_Z: 0.0
    right_wrist_X: 0.0
    z1_jointGripper: 0.0
partition:
  leader: [middle_lumbar_Z, middle_lumbar_X, middle_thoracic_Z, middle_thoracic_X,
           middle_thoracic_Y]
  follower: [z1_joint1, z1_joint2, z1_joint3, z1_joint4, z1_joint5, z1_joint6]
task:
  frame: z1_gripperStator
  axes: [x, y, z]
  gain: 1.0
  targets:
    - [0.60, -0.10, 1.25]
    - [0.55, 0.15, 1.35]
    - [0.45, -0.20, 1.10]
  target_duration: 8.0
posture:
  # Upright trunk; the robot has no preferred posture of its own.
  reference: {z1_joint2: 2.3, z1_joint3: -1.0}
  gains:
    middle_lumbar_Z: 2.0
    middle_lumbar_X: 2.0
    middle_thoracic_Z: 2.0
    middle_thoracic_X: 2.0
    middle_thoracic_Y: 2.0
weights:
  middle_lumbar_Z: 1.0
  middle_lumbar_X: 1.0
  middle_thoracic_Z: 1.0
  middle_thoracic_X: 1.0
  middle_thoracic_Y: 1.0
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
