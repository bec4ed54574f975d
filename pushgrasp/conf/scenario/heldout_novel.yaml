# Held-out novel objects: 8 shapes in no test case and never trained on (a mug, a bowl, a roll
# of tape, a can, a marker, a spoon, pliers, a box), 8 per run drawn with repetition, dropped
# upright at random yaws, a new seeded arrangement each run. For choosing settings for objects
# other than blocks without looking at Table 4's novel cases (docs/experiments/grasp_primitive.md section 16).
name: heldout_novel
kind: random
n_objects: 8
testcase: null
shapes: heldout
orientation: resting
