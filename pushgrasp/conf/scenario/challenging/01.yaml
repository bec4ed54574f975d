# Challenging well-ordered arrangement 01 (Table 3, Figs A.3-A.5): blocks packed tightly, one
# isolated block as a sanity check.
name: challenging/01
kind: testcase
n_objects: 0
testcase: challenging/01
