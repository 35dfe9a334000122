# The experiment of section V of the paper, with a simulated participant as the leader.
# The participant moves hip and shoulder; the elbow is the follower (a prosthesis). The
# controller's settings are the paper's: alpha = 40, W = diag(1, 1, .15),
# K = diag(2, .2, 0), q_hat = [0, -2.7, 0], a 50 Hz loop. 28 targets, 6 s each
# (T = 168 s), in the frontal reachable workspace: a 4 x 7 grid (x 0.25-0.49 m,
# z 0.3-0.9 m; the shoulder is at z = 0.6 m when upright) in a fixed shuffled order, each
# reach starting where the last ended. The paper lists no target coordinates.
# `pinfollow experiment` runs this config under the conditions HC, FE, SS, PC, PC-S, PC-N.
name: experiment_3link
description: "section V: the paper's experiment, a simulated participant on the 3-link arm, 28 targets of 6 s (for pinfollow experiment)"
model:
  urdf: ../urdf/sagittal_arm.urdf
partition:
  leader: [hip, shoulder]
  follower: [elbow]
task:
  frame: hand
  axes: [x, z]
  gain: 2.0
  targets:
    - [0.33, 0.7]
    - [0.41, 0.7]
    - [0.25, 0.3]
    - [0.33, 0.4]
    - [0.33, 0.3]
    - [0.25, 0.4]
    - [0.49, 0.6]
    - [0.49, 0.7]
    - [0.41, 0.4]
    - [0.33, 0.6]
    - [0.33, 0.5]
    - [0.41, 0.9]
    - [0.33, 0.9]
    - [0.25, 0.8]
    - [0.49, 0.8]
    - [0.41, 0.5]
    - [0.41, 0.6]
    - [0.49, 0.5]
    - [0.25, 0.5]
    - [0.25, 0.9]
    - [0.41, 0.8]
    - [0.49, 0.9]
    - [0.49, 0.4]
    - [0.25, 0.7]
    - [0.25, 0.6]
    - [0.33, 0.8]
    - [0.49, 0.3]
    - [0.41, 0.3]
  target_duration: 6.0
posture:
  reference: {hip: 0.0, shoulder: -2.7, elbow: 0.0}
  gains: {hip: 2.0, shoulder: 0.2}
weights: {hip: 1.0, shoulder: 1.0, elbow: 0.15}
leader:
  type: simulated-human
  assumes: paper            # the experiment sets `aware` for FE and SS
  participant:              # the median participant; `pinfollow experiment` draws others around it
    weights: {hip: 1.0, shoulder: 1.0, elbow: 0.15}
    posture_gains: {hip: 2.0, shoulder: 0.2}
    delay: 0.15             # s, visuomotor reaction delay
    noise: 0.01             # rad/s, constant motor noise
    signal_noise: 0.05      # signal-dependent motor noise (std per unit speed)
    max_speed: 3.0          # rad/s
    reaching: minimum-jerk
    movement_time: 1.0      # s
    seed: 0
follower:
  type: intent-filter
  alpha: 40.0
simulation:
  dt: 0.02
  initial: {hip: 0.0, shoulder: -2.7, elbow: 0.5235987755982988}
# The paper's four marker clusters (section V: Optitrack on the hip, shoulder, elbow and
# wrist), on the right side of the body (-y), for `pinfollow ik` (docs/mocap.md). The
# capture volume is Motive's Y-up: its y is the world's z.
markers:
  set:
    HIP: {frame: trunk, at: [0.05, -0.10, 0.08]}
    SHOULDER: {frame: trunk, at: [0.0, -0.12, 0.60]}
    ELBOW: {frame: upper_arm, at: [0.0, -0.06, 0.30]}
    WRIST: {frame: forearm, at: [0.0, -0.04, 0.25]}
  world: {rpy: [1.5707963267948966, 0.0, 0.0]}
