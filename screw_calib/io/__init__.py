"""
Input and output at the ROS boundary: bags, calibration files and messages.

- Bags: ``load_bag`` / ``read_recording`` turn a rosbag2 bag (MCAP or sqlite3) into a core
  ``Recording`` and report every repair; ``BagWriter`` / ``write_recording`` write bags;
  ``open_bag`` opens one with rosbags (the replay node).
- Calibration files: ``read_calibration`` / ``write_calibration`` (and the string forms).
- Messages: builders and readers of the ROS 2 messages the nodes publish, and the CDR codecs
  (``fast_cdr``): bulk decoders and encoders, the identifier's hot path.

Modules: ``bag_reader`` (assembling a recording), ``storage`` (finding and opening a bag),
``topics`` (checking and listing topics), ``mcap_reader`` and ``rosbags_reader`` (raw messages),
``decoding`` (raw messages to arrays), ``fast_cdr`` (bulk numpy CDR), ``messages``,
``bag_writer``, ``calibration_file``, and ``abb_imu_dataset`` (the converter of the real ABB
recordings, used by the benchmarks). Nodes and commands import from here.
"""

from screw_calib.io.bag_reader import BagReadResult, BagReadWarning, load_bag, read_recording
from screw_calib.io.bag_writer import BagWriter, write_recording
from screw_calib.io.calibration_file import (
    dumps_calibration, identification_metadata, loads_calibration, read_calibration,
    read_imu_calibration,
    write_calibration)
from screw_calib.io.fast_cdr import (
    decode_imu, FastPathError, ImuBatchEncoder, JointStateBatchEncoder, JointStateDecoder,
    PoseStampedEncoder, stamp_ns_from_cdr)
from screw_calib.io.messages import (
    accuracy_to_message, imu_to_message, IMU_TYPE, jacobian_to_message, joint_state_to_message,
    JOINT_STATE_TYPE, model_markers, rclpy_message_types, rosbags_message_types,
    serialize_rclpy_message, time_from_stamp_ns)
from screw_calib.io.storage import open_bag, resolve_bag_storage
from screw_calib.io.topics import describe_topics

__all__ = [
    'accuracy_to_message',
    'BagReadResult',
    'BagReadWarning',
    'BagWriter',
    'decode_imu',
    'describe_topics',
    'dumps_calibration',
    'FastPathError',
    'identification_metadata',
    'ImuBatchEncoder',
    'IMU_TYPE',
    'imu_to_message',
    'jacobian_to_message',
    'JOINT_STATE_TYPE',
    'joint_state_to_message',
    'JointStateBatchEncoder',
    'JointStateDecoder',
    'load_bag',
    'loads_calibration',
    'model_markers',
    'open_bag',
    'PoseStampedEncoder',
    'rclpy_message_types',
    'read_calibration',
    'read_imu_calibration',
    'read_recording',
    'resolve_bag_storage',
    'rosbags_message_types',
    'serialize_rclpy_message',
    'stamp_ns_from_cdr',
    'time_from_stamp_ns',
    'write_calibration',
    'write_recording',
]
