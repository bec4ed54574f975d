# make demo: a short training run of the light preset in the simulation, then an evaluation and
# its report (under 3 minutes on a quiet 2-core CPU). Extra overrides pass through to the two apps,
# e.g.  python -m pushgrasp.apps.demo iterations=30 'eval_overrides=[video=true]'
defaults:
  - demo_schema
  - _self_

iterations: 200        # light preset: about 0.6 s each on a 2-core CPU
scenarios: [challenging/00]
runs: 3
max_actions: 30
seed: 0
train_overrides: []
eval_overrides: []
output_dir: null

hydra:
  run:
    dir: runs/demo/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
