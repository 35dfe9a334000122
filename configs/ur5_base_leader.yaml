# Any URDF: the method on an industrial arm. example-robot-data's UR5 with its three
# base joints (pan, lift, elbow) as the leader and its three wrist joints as the follower;
# the task is the position of the tool flange (tool0). The wrist moves the flange through
# the wrist offsets only, so it is a weak but real helper; it has no posture of its own,
# while the base joints prefer their start posture.
description: "any URDF: the UR5's first three joints lead, its wrist follows"
model:
  urdf: example-robot-data:ur5
partition:
  leader: [shoulder_pan_joint, shoulder_lift_joint, elbow_joint]
  follower: [wrist_1_joint, wrist_2_joint, wrist_3_joint]
task:
  frame: tool0
  axes: [x, y, z]
  gain: 1.0
  targets:
    - [0.45, 0.25, 0.35]
    - [0.55, -0.10, 0.50]
    - [0.40, 0.00, 0.30]
  target_duration: 6.0
posture:
  reference: {shoulder_lift_joint: -1.57, elbow_joint: 1.57, wrist_1_joint: -1.57,
              wrist_2_joint: -1.57}
  gains: {shoulder_pan_joint: 0.5, shoulder_lift_joint: 0.5, elbow_joint: 0.5}
weights:
  shoulder_pan_joint: 1.0
  shoulder_lift_joint: 1.0
  elbow_joint: 1.0
  wrist_1_joint: 0.5
  wrist_2_joint: 0.5
  wrist_3_joint: 0.5
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 40.0
simulation:
  dt: 0.01
  initial: {shoulder_lift_joint: -1.57, elbow_joint: 1.57, wrist_1_joint: -1.57,
            wrist_2_joint: -1.57}
