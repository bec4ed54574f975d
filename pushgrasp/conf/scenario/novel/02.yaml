# Novel-object arrangement 02 (Table 4, Figs A.6-A.8): objects never seen in training.
name: novel/02
kind: testcase
n_objects: 0
testcase: novel/02
