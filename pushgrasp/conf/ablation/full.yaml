# The full method: pushing and grasping, push reward 0.5, SGD with momentum (Fig. 14).
name: full
grasp_only: false
no_push_reward: false
sgd_no_momentum: false
