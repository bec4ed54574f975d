# The landing preset (fitted jaw opening and the agent's finger check) with the RG2 closing at
# 20 N instead of 40 N (the paper quotes 20-235 N, the RG2 closes at 3-40 N): the softer close
# squeezes fewer blocks out of the jaw. Chosen on held-out random26 scenes (seeds 1000, 2000,
# 3000: 67.8 % completion over 90 runs against 52.2 % with the paper's primitives and 57.8 %
# with `landing`; docs/EXPERIMENTS.md sections 14-15). Not the paper's.
#   pushgrasp-eval primitives=landing_soft ...      pushgrasp-train primitives=landing_soft ...
# On a real RG2 it needs robot.gripper.mode=urcap (tool_io mode only opens fully).
defaults:
  - landing
  - _self_

grasp_force: 20.0
