# Ablation: pushes earn 0 even when they change the scene (they learn only through the future term).
name: no_push_reward
grasp_only: false
no_push_reward: true
sgd_no_momentum: false
