# Section IV of the paper: 3-link sagittal arm (hip, shoulder, prosthetic elbow).
# gamma = 0.1, q_hat = 0, K = diag(2, 0, 0), dt = 0.01, start q = [0, -7pi/8, pi/6],
# target x_d = [0.5, 0.5] on the axes (x, z). Leader-follower W = diag(1, .1, .5)
# (the centralized reference uses W = diag(1, .1, .05)). The paper gives no alpha for
# this section; 10 satisfies alpha > gamma and alpha > max(K).
# With gamma = 0.1 the task error decays as exp(-0.1 t): 80 s brings it below 1 mm.
name: paper_3link
description: "section IV: the 3-link sagittal arm, W = diag(1, .1, .5)"
model:
  urdf: ../urdf/sagittal_arm.urdf
partition:
  leader: [hip, shoulder]
  follower: [elbow]
task:
  frame: hand
  axes: [x, z]
  gain: 0.1
  targets: [[0.5, 0.5]]
  target_duration: 80.0
posture:
  reference: {hip: 0.0, shoulder: 0.0, elbow: 0.0}
  gains: {hip: 2.0}
weights: {hip: 1.0, shoulder: 0.1, elbow: 0.5}
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 10.0
simulation:
  dt: 0.01
  initial: {hip: 0.0, shoulder: -2.748893571891069, elbow: 0.5235987755982988}
# The paper's four marker clusters (section V) for `pinfollow ik`, in Motive's Y-up lab
# (docs/mocap.md).
markers:
  set:
    HIP: {frame: trunk, at: [0.05, -0.10, 0.08]}
    SHOULDER: {frame: trunk, at: [0.0, -0.12, 0.60]}
    ELBOW: {frame: upper_arm, at: [0.0, -0.06, 0.30]}
    WRIST: {frame: forearm, at: [0.0, -0.04, 0.25]}
  world: {rpy: [1.5707963267948966, 0.0, 0.0]}
