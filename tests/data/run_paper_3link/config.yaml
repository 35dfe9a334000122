name: paper_3link
description: 'section IV: the 3-link sagittal arm, W = diag(1, .1, .5)'
model:
  urdf: {REPO}/urdf/sagittal_arm.urdf
  package_dirs: []
  locked: {}
  free_flyer: false
partition:
  leader: [hip, shoulder]
  follower: [elbow]
task:
  frame: hand
  axes: [x, z]
  gain: 0.1
  targets:
  - [0.5, 0.5]
  target_duration: 80.0
posture:
  reference: {hip: 0.0, shoulder: 0.0, elbow: 0.0}
  gains: {hip: 2.0}
weights: {hip: 1.0, shoulder: 0.1, elbow: 0.5}
simulation:
  dt: 0.01
  duration: 0.5
  initial: {hip: 0.0, shoulder: -2.748893571891069, elbow: 0.5235987755982988}
  damping: {threshold: 0.0001, max: 0.0001}
follower:
  type: intent-filter
  alpha: 10.0
  weights: {}
leader:
  type: paper
  assumes: paper
  weights: {}
limits:
  enabled: true
  position: {}
  velocity: {}
  margin: 0.0
  saturation: redistribute
guard: {enabled: true, max_consecutive_faults: 0, max_dt_factor: 5.0, range_tolerance: .inf,
  max_task_speed: null, task_speed_factor: 2.0, singular_threshold: 0.001, stall_window: 2.0}
markers:
  set:
    HIP:
      frame: trunk
      at: [0.05, -0.1, 0.08]
    SHOULDER:
      frame: trunk
      at: [0.0, -0.12, 0.6]
    ELBOW:
      frame: upper_arm
      at: [0.0, -0.06, 0.3]
    WRIST:
      frame: forearm
      at: [0.0, -0.04, 0.25]
  world:
    xyz: [0.0, 0.0, 0.0]
    rpy: [1.5707963267948963, -0.0, 0.0]
