# Challenging well-ordered arrangement 02 (Table 3, Figs A.3-A.5): blocks packed tightly, one
# isolated block as a sanity check.
name: challenging/02
kind: testcase
n_objects: 0
testcase: challenging/02
