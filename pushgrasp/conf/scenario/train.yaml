# Training (section 3.4.6): 10 random training blocks dropped into the workspace, re-dropped
# whenever the workspace is cleared.
name: train
kind: random
n_objects: 10
testcase: null
