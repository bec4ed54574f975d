# pushgrasp-eval: the paper's evaluation protocol (section 3.4.7, Tables 2-4).
#   pushgrasp-eval                                  # preset=recommended: the shipped policy, every scenario
#   pushgrasp-eval preset=paper                     # the paper's primitives, selection and protocol
#   pushgrasp-eval checkpoint=runs/train/<run>                     # every scenario, 30 runs each
#   pushgrasp-eval checkpoint=<ckpt.pt> scenarios=[challenging/00] runs=5
#   pushgrasp-eval checkpoint=<ckpt.pt> scenario=file scenario.testcase=/path/case.txt
# Exploration is off; learn_online=true (VPG's test protocol) learns within each run.
# Writes report.md, report.json, episodes.jsonl and Q-map PNGs.
defaults:
  - eval_schema
  - schema/robot@robot: ${robot}
  - robot: sim
  - primitives: default
  - model: paper
  - scenario: null
  - _self_
  - preset: recommended   # conf/preset: recommended | paper (after _self_: the preset's values win)

checkpoint: null   # null: the shipped policy (pushgrasp/models/compact_seed0.pt)
scenarios: [random26, challenging/00, challenging/01, challenging/02, novel/00, novel/01, novel/02]
runs: 30
seed: 0
max_failures: 10
max_actions: 100
testcase_jitter_position: 0.001   # m: each run moves every test-case object by up to this in x, y
testcase_jitter_yaw: 0.0175       # rad (1 degree): ... and turns it by up to this (seeded per run)
model_from_checkpoint: true
learn_online: true             # VPG's test protocol: learn from each action, weights restored per run
online_learning_rate: 1.0e-4   # VPG's (and the paper's) training rate
edge_first_pixels: null        # null: the checkpoint's; N > 0: grasp an object within N px of the border first
edge_first_bonus: null         # null: the checkpoint's (default 0.5: when its Q is at most 0.5 below the best)
no_change_skip_pixels: null    # null: the checkpoint's; N > 0: never repeat (N px, 1 rotation) an action that failed and changed nothing
qmap_pngs: 2
video: false
output_dir: null
progress: true
workers: 0          # N > 0: spread the runs over N Ray workers (pip install 'pushgrasp[distributed]')
ray:
  address: local    # local | auto | host:port
  num_cpus: null
  cpus_per_actor: 1.0
  connect_timeout: 30.0   # s: a host:port that does not answer by then stops with one line

logger:
  tensorboard: false   # true: each scenario's metrics as TensorBoard events under output_dir/tb
  qmap_images: false   # ... and the Q map of each run's first decision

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
    dir: runs/eval/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: runs/eval-multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
