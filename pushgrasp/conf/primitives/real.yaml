# Motion primitives for a first run on a real UR5 (pushgrasp.control.config.PrimitiveConfig).
# The defaults (primitives=default) are tuned for the simulation's 0.5 s time budget; these keep
# them but move at URScript's default speeds (movej a = 1.4 rad/s^2, v = 1.05 rad/s; movel
# a = 1.2 m/s^2, v = 0.25 m/s) and grasp no lower than VPG's 2 cm above the table, leaving room
# for calibration error.   pushgrasp-eval robot=real primitives=real ...
defaults:
  - default
  - _self_

grasp_min_height: 0.02
joint_velocity: 1.05
joint_acceleration: 1.4
joint_jerk: 14.0
linear_velocity: 0.25
linear_acceleration: 1.2
push_velocity: 0.1
