# Motion primitives (pushgrasp.control.config.PrimitiveConfig; sections 3.4.3-3.4.4).
# Heights are metres above the table; the TCP is the middle of the RG2 fingertip ends.
tcp_offset: [0.0, 0.0, 0.20, 0.0, 0.0, 0.0]  # tool0 -> TCP: x y z (m), rx ry rz (rad)
approach_height: 0.10
travel_height: 0.15
lift_height: 0.12
grasp_depth: 0.036         # paper: 3 cm; 3.6 cm holds round bodies (see PrimitiveConfig)
grasp_min_height: 0.002    # fingertips 2 mm above the table at the lowest (flat objects)
grasp_width: null          # null: open fully (RG2 110 mm)
grasp_opening: full        # full: open to grasp_width (paper); fit: just clear of neighbours
grasp_landing: any         # any: greedy grasp = best Q (paper); clear: best Q whose pads land clear; enclosing: ... and centred on something; centred: ... on both sides of the grasp point
grasp_clearance: 0.01      # m per side added to a fitted opening while it stays clear
grasp_straddle: false      # true: a grasp point inside walls (an open cup's floor) opens past them (fit / landing check)
grasp_wall_thickness: null # m: the landing check skips grasps whose jaw lies along a wall this thin (a cup's rim)
finger_thickness: 0.010    # m, RG2 pad along the jaw (fitted opening)
finger_width: 0.020        # m, RG2 pad across the jaw
finger_length: 0.085       # m, RG2 finger bars below the housing (a straddled wall must be lower)
grasp_force: 40.0
grasp_success_width: 0.005 # eq. 42 antipodal-distance threshold (m)
push_length: 0.10          # paper: 10 cm
push_min_height: 0.010
push_retreat_height: 0.10
push_jaw_angle: 0.0
joint_velocity: 3.141592653589793
joint_acceleration: 20.0
joint_jerk: 200.0
linear_velocity: 1.0
linear_acceleration: 10.0
push_velocity: 0.25
waypoint_spacing: 0.005
max_joint_step: 0.25
home_joints: [0.0, -2.379, 1.988, -1.18, -1.571, 1.571]
return_home: true
