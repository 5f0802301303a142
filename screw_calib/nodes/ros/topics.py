"""Default topic names of the arm's sensors and command, as ros2_control arms publish them."""

IMU_TOPIC = '/imu/data_raw'
JOINT_STATES_TOPIC = '/joint_states'
TRAJECTORY_TOPIC = '/joint_trajectory_controller/joint_trajectory'
