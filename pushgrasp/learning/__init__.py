"""Deep Q-learning of pushing and grasping (paper sections 3.4-3.4.6, eqs 33-45).

- ``config``      dataclasses mirroring ``conf/model/*.yaml``, ``conf/ablation/*.yaml`` and the
                  ``agent``/``replay``/``trainer`` sections of the training config
- ``networks``    push and grasp Q-networks over ``model.num_rotations`` (36) rotations in one batch
- ``agent``       selection (eq. 40), rewards (42-45), labels (34), Huber loss (41), target net
- ``selection``   eq. 40's argmax and the selection rules around it, one module each
- ``replay``      rank-based prioritized replay (36-37) with compact storage
- ``trainer``     the training loop (3.4.6), log, checkpoints, resume, Ctrl-C
- ``checkpoint``  atomic, ``weights_only`` checkpoint files
- ``synthetic``   a scripted workcell of synthetic heightmaps (tests, benchmarks)

Nothing here imports mujoco; the package import itself loads no torch.
"""
