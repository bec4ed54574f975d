# Dense clutter (Table 2): 26 random training blocks per run, a new seeded arrangement each run.
name: random26
kind: random
n_objects: 26
testcase: null
