# A real failure mode of the method (docs/method.md, Appendix): a stall at a leader singularity.
# The 3-link sagittal arm starts with its hand on the line through the hip and the
# shoulder (shoulder -0.5 rad, elbow bent so that the hand is back over the hip:
# elbow = asin(0.3 sin 0.5 / 0.25) + 0.5). There the leader's columns of J are parallel
# (J_L W_L^-1 J_L^T is singular): the leader can only move the hand forward/back, and the
# target straight below the hand lies along the direction it cannot move. The follower
# learns the intended velocity only from what it observes (eq. 6 line 3), so its estimate
# gets no drive along that direction: the run stalls about 9 cm short of the target while
# the whole task stays well conditioned (sigma_task ~ 0.1). `pinfollow run` reports
# stalled_at_leader_singularity = 1 in metrics.json and says so on stdout; the same
# config with `--set follower.type=centralized` reaches the target.
name: leader_singularity
description: "the 3-link arm started at a leader singularity: a stall, reported by the conditioning metrics"
model:
  urdf: ../urdf/sagittal_arm.urdf
partition:
  leader: [hip, shoulder]
  follower: [elbow]
task:
  frame: hand
  axes: [x, z]
  gain: 1.0
  targets: [[0.0, 1.0]]
  target_duration: 20.0
posture:
  reference: {hip: 0.0, shoulder: 0.0, elbow: 0.0}
  gains: {hip: 2.0}
weights: {hip: 1.0, shoulder: 1.0, elbow: 0.5}
leader:
  type: paper
  assumes: paper
follower:
  type: intent-filter
  alpha: 10.0
simulation:
  dt: 0.01
  initial: {hip: 0.0, shoulder: -0.5, elbow: 1.1129838907570755}
guard:
  singular_threshold: 1.0e-3
  stall_window: 2.0
