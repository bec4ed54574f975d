# Challenging well-ordered arrangement 00 (Table 3, Figs A.3-A.5): blocks packed tightly, one
# isolated block as a sanity check.
name: challenging/00
kind: testcase
n_objects: 0
testcase: challenging/00
