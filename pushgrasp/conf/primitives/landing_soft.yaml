# The landing preset (fitted jaw opening and the agent's finger check) with the RG2 closing at
# 10 N instead of 40 N (the RG2 closes at 3-40 N; VPG and the default close at full force): a
# softer close squeezes fewer blocks out of the jaw and drags fewer neighbours. Chosen on
# held-out random26 scenes (seeds 1000, 2000, 3000, 4000, 30 runs each: 79.2 % completion over
# the 120 runs at 10 N against 67.5 % at 20 N and 54.2 % with the paper's primitives; over seeds
# 1000-3000 57.8 % with `landing` at 40 N; docs/experiments/grasp_primitive.md sections 14-15).
# Not the paper's.
#   pushgrasp-eval primitives=landing_soft ...      pushgrasp-train primitives=landing_soft ...
# On a real RG2 it needs robot.gripper.mode=urcap (tool_io mode only opens fully).
defaults:
  - landing
  - _self_

grasp_force: 10.0
