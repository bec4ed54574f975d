# @package _global_
# preset=recommended (pushgrasp-eval's default): the shipped weights with the four options that
# completed the most held-out runs, each chosen on scenes no table reports (held-out random26
# seeds 1000-8000 and held-out novel shapes, scenario=heldout_novel seeds 1000-4000;
# docs/experiments/selection_rules.md and grasp_primitive.md):
#   primitives=landing_soft            fitted jaw opening, the pads' landing check, a 10 N close
#   edge_first_pixels=10               an object within 10 px of the border is grasped first
#   workcell.view_margin_pixels=12     the heightmap sees 2.4 cm past the workspace border
#   no_change_skip_pixels=2            a failed action that changed nothing is not repeated
# The paper's protocol otherwise (online learning during each run, 30 runs, 10 failures).
# None of the four is the paper's: preset=paper evaluates without them.
#   pushgrasp-eval                      pushgrasp-eval preset=recommended
defaults:
  - override /primitives: landing_soft

preset:
  name: recommended
  chosen_on: held-out random26 sets and held-out novel shapes, never Tables 2-4 or VPG's cases
checkpoint: null
edge_first_pixels: 10
edge_first_bonus: null
no_change_skip_pixels: 2
learn_online: true
online_learning_rate: 1.0e-4
max_failures: 10
workcell:
  view_margin_pixels: 12
