# pushgrasp-bench: which sub-benchmark to run and where the JSON goes.
defaults:
  - bench_schema
  - _self_

suite: all        # kinematics | sim | control | perception | learning | distributed | real | twin | all
quick: false      # true: fewer repetitions, for a smoke run
output: bench.json
hydra:
  run:
    dir: outputs/bench/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: true
