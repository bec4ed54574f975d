# Any test-case file (VPG's format, one object per line: shape r g b x y z rx ry rz):
#   pushgrasp-eval checkpoint=... scenario=file scenario.testcase=/path/to/case.txt
name: file
kind: testcase
n_objects: 0
testcase: ???
