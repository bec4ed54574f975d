# The simulated UR5 + RG2 + RealSense D435 cell (pushgrasp.hal.sim, MuJoCo); typed by
# pushgrasp.hal.sim.config.SimConfig, which documents every choice.
#   pushgrasp-train robot=sim robot.camera.depth_noise_std=0.001
backend: sim
contact_stop_force: 0.0     # N; descents stop at this gripper contact force (0: press on to a stall)
physics:
  timestep: 0.002           # s (500 Hz)
  integrator: implicitfast  # euler | implicit | implicitfast
  cone: pyramidal           # pyramidal | elliptic
  solver_iterations: 50
  ls_iterations: 10
  noslip_iterations: 0
  impratio: 10.0            # friction-to-normal impedance: blocks stop creeping
  tolerance: 1.0e-06
  sleep: true               # objects at rest sleep until touched
  sleep_tolerance: 0.001    # m/s
arm:
  controller: computed_torque   # computed_torque (eq. 29 feed-forward + PD) | pd_gravcomp
  kp: 3600.0                # 1/s^2
  kd: 120.0                 # 1/s
  pd_kp: [3000.0, 3000.0, 2000.0, 500.0, 500.0, 200.0]   # N m / rad (pd_gravcomp only)
  pd_kd: [150.0, 150.0, 100.0, 20.0, 20.0, 8.0]          # N m s / rad (pd_gravcomp only)
  armature: [0.5, 0.5, 0.5, 0.1, 0.1, 0.1]               # kg m^2, reflected rotor inertia
  damping: 0.0              # N m s / rad
  effort_limit: [150.0, 150.0, 150.0, 28.0, 28.0, 28.0]  # N m
  home_q: [0.0, -2.379, 1.988, -1.18, -1.571, 1.571]     # rad, out of the camera's view
  settle_tolerance: 0.0002  # rad
  settle_velocity: 0.01     # rad/s
  settle_timeout: 1.0       # s (simulated)
  settle_rest_tolerance: 0.001  # rad; at the timeout a resting arm this close is accepted
gripper:
  max_width: 0.110          # m, RG2 stroke
  min_force: 3.0            # N
  max_force: 40.0           # N
  default_force: 40.0       # N
  closing_speed: 0.5        # m/s of the jaw gap
  servo_lead: 0.012         # m the servo target may lead the fingers (0: free ramp, fingers snap shut)
  finger_friction: 1.0
  detect_width: 0.005       # m, eq. 42 threshold on the closed gap
  settle_timeout: 1.0       # s (simulated)
camera:
  width: 640
  height: 480
  fy: 615.0                 # px (fx = fy)
  position: [-0.55, 0.0, 0.80]   # m in base
  look_at: [-0.5, 0.0, 0.0]      # m in base
  right: [0.0, -1.0, 0.0]        # image +u direction in base (approximate)
  znear: 0.1                # m
  zfar: 3.0                 # m
  depth_noise_std: 0.0      # m, seeded Gaussian depth noise
  depth_min: 0.105          # m
  shadows: false
  offscreen_samples: 0
  pose_file: null           # pose file from pushgrasp-calibrate; null = the true camera pose
scene:
  table_size: [1.4, 1.2]    # m (x, y), top at z = 0
  table_center: [-0.45, 0.0]
  drop_margin: 0.04         # m
  drop_candidates: 8        # seeded x, y tried per dropped object; the lowest start wins
  drop_clearance: 0.01      # m
  settle_speed: 0.001       # m/s
  settle_min_time: 0.3      # s
  settle_max_time: 8.0      # s
  out_margin: 0.0           # m past the edge an object centre may lie and stay in play (VPG-like: 0.01)
  lifted_height: 0.08       # m
  fault_speed: 10.0         # m/s
  max_overlap: 0.003        # m: a placed test case overlapping more than this is an error
  fault_penetration: 0.02   # m
  table_friction: [0.5, 0.005, 0.0001]
