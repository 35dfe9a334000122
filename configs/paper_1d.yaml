# Section III of the paper: two prismatic joints on one axis, x = q_L + q_F, J = [1 1].
# v_L = -1.2 (x - 1), k = 1 (q_hat_dot = [-k q_L, 0]), q_L(0) = 0.5, q_F(0) = 0.1, v_F(0) = 0.
# W = diag(1, w_F); the paper varies w_F (fig. 2) and does not give alpha (10 here).
name: paper_1d
description: "section III: two prismatic joints on one axis"
model:
  urdf: ../urdf/prismatic_1d.urdf
partition:
  leader: [q_L]
  follower: [q_F]
task:
  frame: tip
  axes: [x]
  gain: 1.2
  targets: [[1.0]]
  target_duration: 10.0
posture:
  reference: {q_L: 0.0}
  gains: {q_L: 1.0}
weights: {q_L: 1.0, q_F: 0.5}
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 10.0
simulation:
  dt: 0.01
  initial: {q_L: 0.5, q_F: 0.1}
