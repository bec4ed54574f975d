# @package _global_
# preset=paper: the paper's evaluation protocol (section 3.4.7) on the shipped weights: its
# primitives (sections 3.4.3-3.4.4; primitives=default), its greedy selection (no selection rule:
# null takes the checkpoint's, which are the paper's for the shipped policy), its heightmap (the
# workspace, no margin), VPG's online learning during each run, 30 runs a scenario, a run ended
# after more than 10 failures in a row.
#   pushgrasp-eval preset=paper
defaults:
  - override /primitives: default

preset:
  name: paper
  chosen_on: the paper's protocol (section 3.4.7), nothing chosen
checkpoint: null
edge_first_pixels: null
edge_first_bonus: null
no_change_skip_pixels: null
learn_online: true
online_learning_rate: 1.0e-4
max_failures: 10
workcell:
  view_margin_pixels: 0
