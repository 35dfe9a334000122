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
