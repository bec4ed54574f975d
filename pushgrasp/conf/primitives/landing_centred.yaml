# The landing_soft preset (fitted jaw opening, the agent's finger check, a 10 N close) with the
# centred check: the jaw's centre line must come down on something on both sides of the grasp
# point across the jaw, so a grasp at an object's edge, or over the bare floor of a cup or a
# ring, is refused. Chosen on held-out novel objects (scenario=heldout_novel: shapes in no test
# case; seeds 1000-4000, 30 runs each: 90.0 % completion, 66.4 % grasp success over the 120
# runs against 85.8 % / 58.5 % for landing_soft and 79.2 % / 48.1 % with the paper's
# primitives; docs/experiments/grasp_primitive.md section 16). On held-out random26 blocks it completes fewer
# runs than landing_soft (73.3 % over seeds 1000-4000, 120 runs, against 79.2 %): a preset for
# objects other than blocks; landing_soft stays the one for block clutter.
# Not the paper's.
#   pushgrasp-eval primitives=landing_centred ...
# On a real RG2 it needs robot.gripper.mode=urcap (tool_io mode only opens fully).
defaults:
  - landing_soft
  - _self_

grasp_landing: centred
