robot:
  backend: sim
  physics:
    timestep: 0.002
    integrator: implicitfast
    cone: pyramidal
    solver_iterations: 50
    ls_iterations: 10
    noslip_iterations: 0
    impratio: 10.0
    tolerance: 1.0e-06
    sleep: true
    sleep_tolerance: 0.001
  arm:
    controller: computed_torque
    kp: 3600.0
    kd: 120.0
    pd_kp:
    - 3000.0
    - 3000.0
    - 2000.0
    - 500.0
    - 500.0
    - 200.0
    pd_kd:
    - 150.0
    - 150.0
    - 100.0
    - 20.0
    - 20.0
    - 8.0
    armature:
    - 0.5
    - 0.5
    - 0.5
    - 0.1
    - 0.1
    - 0.1
    damping: 0.0
    effort_limit:
    - 150.0
    - 150.0
    - 150.0
    - 28.0
    - 28.0
    - 28.0
    home_q:
    - 0.0
    - -2.379
    - 1.988
    - -1.18
    - -1.571
    - 1.571
    settle_tolerance: 0.0002
    settle_velocity: 0.01
    settle_timeout: 1.0
  gripper:
    max_width: 0.11
    min_force: 3.0
    max_force: 40.0
    default_force: 40.0
    closing_speed: 0.5
    finger_friction: 1.0
    detect_width: 0.005
    settle_timeout: 1.0
  camera:
    width: 640
    height: 480
    fy: 615.0
    position:
    - -0.55
    - 0.0
    - 0.8
    look_at:
    - -0.5
    - 0.0
    - 0.0
    right:
    - 0.0
    - -1.0
    - 0.0
    znear: 0.1
    zfar: 3.0
    depth_noise_std: 0.0
    depth_min: 0.105
    shadows: false
    offscreen_samples: 0
    pose_file: null
  scene:
    table_size:
    - 1.4
    - 1.2
    table_center:
    - -0.45
    - 0.0
    drop_margin: 0.04
    drop_candidates: 8
    drop_clearance: 0.01
    settle_speed: 0.001
    settle_min_time: 0.3
    settle_max_time: 8.0
    lifted_height: 0.08
    fault_speed: 10.0
    fault_penetration: 0.02
    table_friction:
    - 0.5
    - 0.005
    - 0.0001
model:
  name: compact
  trunk: light
  pretrained_weights: null
  trunk_scale: 0.5
  trunk_stride: 4
  light_channels:
  - 16
  - 32
  - 32
  - 32
  light_dilations:
  - 1
  - 1
  - 2
  - 4
  head_channels: 32
  batchnorm: per_image
  num_rotations: 36
  rotation_chunk: 36
  device: auto
  precision: auto
  channels_last: auto
ablation:
  name: full
  grasp_only: false
  no_push_reward: false
  sgd_no_momentum: false
scenario:
  name: train
  kind: random
  n_objects: 10
  testcase: null
agent:
  gamma: 0.5
  learning_rate: 0.0001
  momentum: 0.9
  weight_decay: 2.0e-05
  epsilon_start: 0.5
  epsilon_end: 0.1
  epsilon_decay: 0.99946
  exploration: primitive
  target_sync_every: 50
  huber_delta: 1.0
  grasp_symmetric_loss: true
  grasp_reward: 1.0
  push_reward: 0.5
  bootstrap_on_reset: false
  future_value: double
  action_mask: objects
  mask_height: 0.01
  grasp_mask_pixels: 5
  push_mask_pixels: 25
replay:
  capacity: 10000
  alpha: 0.7
  beta: 0.0
  batch_size: 1
  storage: memory
  memmap_dir: null
trainer:
  iterations: 3000
  seed: 0
  run_dir: .
  log_format: jsonl
  checkpoint_every: 50
  resume: false
  n_objects: null
  no_change_reset: 10
primitives:
  tcp_offset:
  - 0.0
  - 0.0
  - 0.2
  - 0.0
  - 0.0
  - 0.0
  approach_height: 0.1
  travel_height: 0.15
  lift_height: 0.12
  grasp_depth: 0.03
  grasp_min_height: 0.006
  grasp_width: null
  grasp_force: 40.0
  grasp_success_width: 0.005
  push_length: 0.1
  push_min_height: 0.01
  push_retreat_height: 0.1
  push_jaw_angle: 0.0
  joint_velocity: 3.141592653589793
  joint_acceleration: 20.0
  joint_jerk: 200.0
  linear_velocity: 1.0
  linear_acceleration: 10.0
  push_velocity: 0.25
  waypoint_spacing: 0.005
  max_joint_step: 0.25
  home_joints:
  - 0.0
  - -2.379
  - 1.988
  - -1.18
  - -1.571
  - 1.571
  return_home: true
perception:
  heightmap:
    fill: border_min
  normalize:
    mode: fixed
    color_mean:
    - 0.485
    - 0.456
    - 0.406
    color_std:
    - 0.229
    - 0.224
    - 0.225
    depth_mean: 0.01
    depth_std: 0.03
    eps: 1.0e-06
  change:
    method: pdd
    pdd_threshold: 6.0
    pdd_deadband: 0.01
    dh_min: 0.01
    dh_max: 0.3
    pixel_count_threshold: 300
workcell:
  push_finger_width: 0.02
  push_height_margin: 0.0
  empty_height: 0.02
  empty_pixels: 300
iterations: 3000
seed: 0
resume: false
run_dir: /root/runs/m2
plot_every: 25
plot_window: 200
progress: false
