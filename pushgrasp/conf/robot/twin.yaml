# The digital twin (pushgrasp.hal.twin): a UR controller on loopback (RTDE, URScript, dashboard)
# whose plant is the MuJoCo cell, driven by the real adapters; typed by
# pushgrasp.hal.twin.config.TwinConfig, which documents every choice.
#   pushgrasp-eval robot=twin robot.time_scale=4
#   pushgrasp-train robot=twin iterations=100
# robot.sim.* is the MuJoCo cell (as robot=sim's keys), robot.real.* the adapters (as
# robot=real's keys; host and ports are the twin's own).
backend: twin
controller_rate: 500.0    # Hz: 500 (e-Series) | 125 (CB3)
time_scale: 1.0           # controller seconds per wall second (1: wall time, as a robot)
force_limit: 150.0        # N on the RG2: protective stop above it
rtde_port: 0              # 0: OS-chosen loopback ports
script_port: 0
dashboard_port: 0
confirm_unlock: false     # true: unlock protective stops without asking (only on the twin)
contact_stop_force: 0.0   # N: guarded descents stop above it (0: off); the key of every backend
realtime_priority: 20     # SCHED_FIFO priority of the controller's loop where allowed (0: off)
switch_interval: 0.0005   # s: Python's thread switch interval at most this while a twin is open
real:
  rtde_rt_priority: 10    # the adapters' RTDE receiver under SCHED_FIFO where allowed (0: off)
  camera:
    pose_file: ""         # "": the twin's true camera pose; or the file pushgrasp-calibrate wrote
    warmup_frames: 1      # renders need no auto-exposure settling
