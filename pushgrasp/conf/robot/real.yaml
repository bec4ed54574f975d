# The real UR5 + RG2 + RealSense D435 cell (pushgrasp.hal.real); typed by
# pushgrasp.hal.real.config.RealConfig, which documents every choice.
#   pushgrasp-train robot=real robot.host=192.168.1.100
#   python -m pushgrasp.hal.real.fake_controller   # try it without a robot: prints the ports
backend: real
host: 192.168.1.100
rtde_port: 30004
script_port: 30002        # secondary interface: URScript text
dashboard_port: 29999     # dashboard server: power, brakes, protective-stop recovery
rtde_frequency: 125.0     # Hz (CB3 maximum; e-Series: up to 500)
rtde_rt_priority: 0       # SCHED_FIFO 1-99 for the RTDE receiver (0: ordinary), as ur_rtde
connect_timeout: 2.0      # s
reply_timeout: 1.0        # s, every RTDE request
state_timeout: 0.5        # s without a fresh state -> HardwareTimeout
execute_mode: servoj      # servoj (one program of servoj lines) | movej (blended waypoints)
servo_rate: 125.0         # Hz, servoj sample rate
servo_lookahead: 0.1      # s (0.03-0.2)
servo_gain: 300.0         # (100-2000)
movej_waypoint_dt: 0.1    # s between waypoints (execute_mode=movej)
movej_blend: 0.01         # m
joint_tolerance: 0.01     # rad: target reached
still_velocity: 0.02      # rad/s: joints still
start_timeout: 2.0        # s for the controller to start a program
settle_timeout: 2.0       # s past the nominal duration before a motion times out (stopj sent)
stop_deceleration: 3.0    # rad/s^2, stopj
contact_stop_force: 0.0   # N: guarded descents stop (stopj) above this TCP force estimate; 0: off
done_register: 23         # output int register: each program writes -token first, +token last
dry_run: false            # true: log the URScript instead of sending it
speed_fraction: 1.0       # (0, 1]: < 1 sets the speed slider over RTDE inputs at connect
protective_stop_wait: 5.0 # s after a protective stop before unlocking (UR's rule)
recovery_timeout: 20.0    # s for the whole protective-stop recovery
workspace:                # the tabletop box in the robot base frame (m)
  x_min: -0.724
  x_max: -0.276
  y_min: -0.224
  y_max: 0.224
  z_table: 0.0
  z_max: 0.30
  resolution: 0.002
safety:
  safe_box:               # every tool point stays inside (base frame, m)
    x_min: -0.90
    x_max: 0.10
    y_min: -0.60
    y_max: 0.60
    z_min: -0.01
    z_max: 0.90
  tool_points:            # tool0 frame (m): flange and RG2 fingertip ends
    - [0.0, 0.0, 0.0]
    - [0.0, 0.0, 0.20]
  max_joint_velocity: 3.15      # rad/s
  max_joint_acceleration: 40.0  # rad/s^2
  max_tcp_velocity: 2.5         # m/s, any tool point
  start_tolerance: 0.05         # rad between the arm and a trajectory's first sample
gripper:
  mode: tool_io           # tool_io (tool digital output + analog width, as VPG) | urcap (rg_grip)
  force: 20.0             # N (urcap mode)
  closed_width: 0.005     # m; wider after closing = object held
  timeout: 3.0            # s per open/close
  settle_time: 0.15       # s the width must stay still to count as done
  settle_tolerance: 0.0005  # m
  tool_output: 0          # tool digital output driving the RG2 (tool_io)
  close_level: true       # its level that closes
  width_field: tool_analog_input0  # RTDE field with the width voltage (VPG's "analog input 2")
  volts_closed: 0.0       # V at width 0
  volts_open: 3.7         # V at max_width
  max_width: 0.110        # m
  urcap_width_register: 23          # output float register receiving the width (urcap)
  urcap_width_expression: rg_get_width()   # URScript expression, mm (urcap)
camera:
  serial: ""              # "" = the only RealSense connected
  width: 640
  height: 480
  fps: 30
  pose_file: camera_pose.json  # T_base_cam + depth_scale from pushgrasp-calibrate
  warmup_frames: 30
  timeout_ms: 2000
  max_depth: 2.0          # m; farther readings become 0 (unknown)
