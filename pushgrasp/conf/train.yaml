# pushgrasp-train: deep Q-learning of pushing and grasping (section 3.4.6).
#   pushgrasp-train                                   # simulation, paper model, 3000 iterations
#   pushgrasp-train model=light iterations=200        # CPU-friendly preset
#   pushgrasp-train resume=true                       # continue the latest run in runs/train
#   pushgrasp-train -m ablation=full,grasp_only,no_push_reward,sgd_no_momentum
# Every key is typed by pushgrasp.apps.config.TrainAppConfig: unknown keys and bad values fail
# at start-up.
defaults:
  - train_schema
  - schema/robot@robot: ${robot}
  - robot: sim
  - primitives: default
  - model: paper
  - ablation: full
  - scenario: train
  - _self_

iterations: 3000
seed: 0
resume: false
run_dir: null
plot_every: 25
plot_window: 200
progress: true

# Deep Q-learning (eqs 34-45); see pushgrasp.learning.config for the choices behind each value.
agent:
  gamma: 0.5
  learning_rate: 1.0e-4
  momentum: 0.9
  weight_decay: 2.0e-5
  epsilon_start: 0.5
  epsilon_end: 0.1
  epsilon_decay: 0.99946
  exploration: primitive
  target_sync_every: 50
  huber_delta: 1.0
  grasp_symmetric_loss: true
  grasp_reward: 1.0
  push_reward: 0.5
  lost_object_reward: null   # the paper; e.g. -0.5 = an action that moved an object out of the workspace earns -0.5
  bootstrap_on_reset: false
  future_value: target_max   # eq. 34; double = double DQN (pushgrasp.learning.agent)
  no_change_future: bootstrap  # eq. 34; zero = VPG: a failed action that changed nothing has no future term
  action_mask: none          # the paper; objects = only pixels near an object (SPOT)
  mask_height: 0.01
  grasp_mask_pixels: 5
  push_mask_pixels: 25
  edge_first_pixels: 0        # the paper; N > 0 = a grasp on an object within N px of the border is taken first (selection only)
  edge_first_bonus: 0.5       # ... when its Q is at most this below the greedy action's
  no_change_skip_pixels: 0    # the paper; N > 0 = an action that failed and changed nothing is not repeated (N px, 1 rotation) until a change (selection only)
  lr_decay_at: []            # the paper: constant; e.g. [1500] multiplies lr by lr_decay_factor
  lr_decay_factor: 0.1

# Rank-based prioritized replay (eqs 36-37).
replay:
  capacity: 10000
  alpha: 0.7
  beta: 0.0
  batch_size: 1
  storage: memory
  memmap_dir: null

# The loop of section 3.4.6. run_dir is set by the app (hydra's output directory).
trainer:
  iterations: ${iterations}
  seed: ${seed}
  run_dir: .
  log_format: jsonl
  checkpoint_every: 50
  resume: ${resume}
  init_weights: null   # a policy file or checkpoint.pt to start from (fine-tuning); null: random
  n_objects: null
  no_change_reset: 10
  actors: 0          # 0: one process; N: N Ray actors feed one learner (pip install 'pushgrasp[distributed]')

# trainer.actors > 0 only (pushgrasp.distributed): where Ray runs, and how the learner consumes.
ray:
  address: local     # local (this machine) | auto (the cluster this node is in) | host:port
  num_cpus: null     # local: CPUs Ray may use (null: all)
  cpus_per_actor: 1.0
  connect_timeout: 30.0   # s: a host:port that does not answer by then stops with one line
learner:
  updates_per_transition: 1.0  # replay ratio: the paper's one update (1 new + 1 replayed) per step
  publish_every: 10            # learner updates between weight broadcasts to the actors
  actor_epsilon: schedule      # schedule (the paper's, at the global step) | apex (fixed per actor)
  stats_every: 30.0            # seconds between rows of throughput.jsonl
  max_failed_starts: 3

# Extra views of the run (the JSONL log is always written).
logger:
  tensorboard: false   # true: TensorBoard events under run_dir/tb (pip install 'pushgrasp[tensorboard]')

workcell:
  push_finger_width: 0.02
  push_height_margin: 0.0
  empty_height: 0.02
  empty_pixels: 300
  # the heightmap reaches this many pixels (2 mm each) past every side of the workspace, so an
  # object lying across the border is seen whole; actions stay inside (0: the paper's view)
  view_margin_pixels: 0

hydra:
  run:
    dir: runs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${ablation.name}
  job:
    chdir: false
