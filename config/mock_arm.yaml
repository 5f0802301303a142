# Parameters of the mock_arm node (loaded by default; override with --ros-args).
# Empty list parameters (joint_names, home, dh_*, screw_*, initial_positions) are left out
# here: ROS cannot type an empty YAML list. See `ros2 param describe /mock_arm <name>`.
mock_arm:
  ros__parameters:
    model: ranger_mark1          # ranger_mark1 | seven_dof | dh | screws | file
    model_file: ''
    imu_mount_xyz: [0.021, -0.014, 0.032]   # IMU in the tool frame [m]
    imu_mount_rpy: [0.35, -0.6, 1.2]        # fixed-axis roll, pitch, yaw [rad]
    gravity: [0.0, 0.0, -9.80665]           # base frame [m/s^2]; zeros = microgravity
    imu_rate_hz: 1000.0
    joint_state_rate_hz: 250.0
    imu_time_offset_s: 0.0
    noise_profile: bmi088        # bmi088 | icm42688 | nimu | ideal
    imu_profile: none            # none (noise_profile) | ideal | industrial | consumer | hobby
    vibration_accel_rms: 0.0
    vibration_frequency_hz: 50.0
    seed: 0
    encoder_resolution_rad: 2.396844981071e-05   # 2 pi / 2^18
    tracker_natural_frequency_hz: 8.0
    tracker_damping: 1.0
    publish_clock: true
    time_scale: 1.0
    tick_rate_hz: 100.0
    max_batch_s: 0.2
    start_time_s: 0.0
    ground_truth_file: ''
    stats_file: ''
    imu_frame: imu_link
    queue_depth: 30000           # 6 s of 1 kHz IMU at 5x for a slow reliable reader
    reliable: true               # reliable publishers still serve best-effort subscribers
