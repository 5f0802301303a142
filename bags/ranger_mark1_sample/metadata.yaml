rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 33001900000
  files:
  - duration:
      nanoseconds: 33001900000
    message_count: 8252
    path: ranger_mark1_sample.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000250000
  message_count: 8252
  relative_file_paths:
  - ranger_mark1_sample.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000250000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 6601
    topic_metadata:
      name: /imu/data_raw
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 1651
    topic_metadata:
      name: /joint_states
      offered_qos_profiles: ''
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 8
