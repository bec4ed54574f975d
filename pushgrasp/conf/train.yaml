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

workcell:
  push_finger_width: 0.02
  push_height_margin: 0.0
  empty_height: 0.02
  empty_pixels: 300

hydra:
  run:
    dir: runs/train/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  job:
    chdir: false
