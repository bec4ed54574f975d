# The paper's primitives with a grasp planner's finger check (docs/experiments/grasp_primitive.md section 14):
# the jaw opens just wide enough that both RG2 pads land clear of the heightmap, and the agent's
# greedy grasp is the best of its 300 highest-Q grasps whose pads land clear and whose centre
# line comes down on something (the labels' future term ranges over the same grasps).
# Not the paper's.
#   pushgrasp-eval primitives=landing ...      pushgrasp-train primitives=landing ...
# On a real RG2 it needs robot.gripper.mode=urcap (tool_io mode only opens fully).
defaults:
  - default
  - _self_

grasp_opening: fit
grasp_landing: enclosing
