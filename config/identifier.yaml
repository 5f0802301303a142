# Parameters of the identifier node (loaded by default; override with --ros-args -p or
# --params-file). `ros2 param describe /identifier <name>` prints each description and range.
identifier:
  ros__parameters:
    calibration_file: ''            # calibration YAML to serve; '' = model given in-process or live
    imu_calibration_file: ''        # IMU calibration (imu.calibration) applied to live windows
    publish_jacobian: false         # also publish ~/jacobian (6 x n Float64MultiArray) per JointState
    jacobian_frame: space           # space (twist in the reference frame) | body (in the IMU frame)
    reliable_input: false           # reliable keep-all input QoS (lossless replay) instead of sensor-data
    missing_joint_warn_period_s: 5.0   # [s] throttle of warnings about unusable JointStates
    joints: ''                      # live from scratch: chain order "j1,j2,..."; '' = first JointState order
    reference_frame: imu_home       # frames of a model identified from scratch
    imu_frame: ''                   # '' = the Imu header frame_id
    live_identification: false      # also subscribe imu/data_raw and identify joints as arcs complete
    live.buffer_s: 120.0            # [s] ring-buffer history (1..3600); longer groups are skipped
    live.imu_rate_max_hz: 2500.0    # [Hz] sizes the IMU ring (1..20000)
    live.joint_rate_max_hz: 1200.0  # [Hz] sizes the joint ring (1..20000)
    live.motion_threshold_deg: 0.5  # [deg] farther than this from the rest pose = moving (0.001..20)
    live.settle_s: 0.5              # [s] all joints still this long = a rest pose (0..60)
    live.group_end_rest_s: 1.5      # [s] back at rest this long ends a group (> rest between arcs)
    live.pre_rest_s: 1.0            # [s] rest kept before a group's first motion (0..60)
    live.min_end_rest_s: 0.3        # [s] least rest that ends a group when another joint starts / data end
    live.min_arcs: 2                # fewest arcs per group (1..1000)
    live.min_sweep_deg: 5.0         # [deg] smallest excursion per group (0..180)
    live.home_tolerance_deg: 0.5    # [deg] a rest pose this close to home (every joint) is home
    live.imu_wait_s: 30.0           # [s] wait for IMU samples covering a completed group
    live.idle_flush_s: 1.0          # [s] no input this long (wall) = end of data: finish the group
    live.gravity: auto              # engine gravity model: auto | on | off (microgravity)
    live.engine_process: true       # engine in a child process (tip poses never wait on it); false = thread
    live.engine_timeout_s: 120.0    # [s] longest identification; the worker is then killed and restarted
    live.engine_niceness: 10        # niceness added to the engine process (0..19)
    live.output_file: ''            # write the live-updated calibration YAML here ('' = no)
