# A prosthetic-elbow reach on the 3-link sagittal arm with the settings
# of the paper's experiment (section V): alpha = 40, W = diag(1, 1, .15),
# K = diag(2, .2, 0), q_hat = [0, -2.7, 0]. The model-based leader reaches four targets
# in front of the body, 6 s each, with gamma = 1.
name: sagittal_reach
description: "the 3-link arm with the experiment's settings (section V), four targets"
model:
  urdf: ../urdf/sagittal_arm.urdf
partition:
  leader: [hip, shoulder]
  follower: [elbow]
task:
  frame: hand
  axes: [x, z]
  gain: 1.0
  targets: [[0.45, 0.55], [0.35, 0.3], [0.5, 0.75], [0.3, 0.5]]
  target_duration: 6.0
posture:
  reference: {hip: 0.0, shoulder: -2.7, elbow: 0.0}
  gains: {hip: 2.0, shoulder: 0.2}
weights: {hip: 1.0, shoulder: 1.0, elbow: 0.15}
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 40.0
simulation:
  dt: 0.02
  initial: {hip: 0.0, shoulder: -2.7, elbow: 0.5235987755982988}
