# Parameters of the calibration pipeline (loaded by default by `calibrate` and
# `trajectory_commander`; override with --ros-args --params-file FILE or -p name:=value).
# Empty lists (home, limits) are left out: ROS cannot type an empty YAML list.
trajectory_commander:
  ros__parameters:
    joints: [joint_1, joint_2, joint_3, joint_4, joint_5, joint_6]   # base first
    # home: [0.0, 0.63, 1.2109, 0.0, 2.2, 0.0]   # default: current position at start
    sweep_deg: 15.0
    repeats: 6
    periods_s: [1.0, 2.5]
    rest_s: 0.5
    hold_s: 0.2
    settle_s: 1.0
    alternate: true
    profile: minimum_jerk
    # After the arcs: multi-joint moves through poses away from home, with holds (about 15 s
    # of arm time); the identification checks the model and finds the chain order on them.
    verification: true
    verification_moves: 4
    verification_amplitude_deg: 20.0
    verification_move_s: 2.0
    verification_hold_s: 1.0
    # Limits per joint, same order as joints (these fit the Ranger Mark I mock arm).
    limits_lower: [-3.1, -0.5, 0.2, -3.1, 0.8, -3.1]
    limits_upper: [3.1, 1.8, 2.4, 3.1, 3.0, 3.1]
    max_velocity: [1.5, 1.5, 1.5, 2.0, 2.0, 2.0]
    max_acceleration: [10.0, 10.0, 10.0, 15.0, 15.0, 15.0]
    limit_margin: 0.05         # plans keep 5 % of the velocity/acceleration limits free
    joint_states_timeout_s: 10.0
    watchdog_timeout_s: 2.0
    watch_imu: true
    tracking_error_limit_rad: 0.05
    waypoint_rate_hz: 50.0
    start_lead_s: 0.2
    dry_run: false
    # IMU intrinsics pass before the arcs (about 50 s on the Ranger): off for the commander
    # alone; calibrate turns it on (calibrate --no-imu-pass or --set imu_pass=false: off).
    imu_pass: false
    imu_pass_orientations: 14
    imu_pass_hold_s: 1.2
    imu_pass_max_s: 60.0
recorder:
  ros__parameters:
    autostart: false
    storage: mcap
    drain_rate_hz: 100.0
    queue_depth: 30000
    gap_factor: 1.5
    reliability: auto     # reliable when every publisher is (the mock arm is)
    save_then: stop
calibrate:
  ros__parameters:
    topics_timeout_s: 20.0
