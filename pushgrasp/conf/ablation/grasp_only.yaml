# Ablation: the grasp network alone selects and learns (no pushes).
name: grasp_only
grasp_only: true
no_push_reward: false
sgd_no_momentum: false
