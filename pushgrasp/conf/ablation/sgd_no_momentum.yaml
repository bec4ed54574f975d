# Ablation: plain SGD (momentum 0 instead of 0.9).
name: sgd_no_momentum
grasp_only: false
no_push_reward: false
sgd_no_momentum: true
