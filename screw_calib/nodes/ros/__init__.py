"""
ROS plumbing shared by the nodes: QoS, parameters, command lines, process life, raw intake.

A thin layer over rclpy; the numerics live in ``screw_calib.core`` and the message encoding in
``screw_calib.io``.
"""

from screw_calib.nodes.command_line import parse_cli
from screw_calib.nodes.ros.executor import BackgroundExecutor, init_rclpy, run_node
from screw_calib.nodes.ros.intake import RawIntake
from screw_calib.nodes.ros.parameters import (
    declare_parameters, float_list, overrides_list, ParameterSpec)
from screw_calib.nodes.ros.qos import command_qos, latched_qos, lossless_qos, sensor_qos
from screw_calib.nodes.ros.topics import IMU_TOPIC, JOINT_STATES_TOPIC, TRAJECTORY_TOPIC

__all__ = [
    'BackgroundExecutor', 'command_qos', 'declare_parameters', 'float_list', 'IMU_TOPIC',
    'init_rclpy', 'JOINT_STATES_TOPIC', 'latched_qos', 'lossless_qos', 'overrides_list',
    'ParameterSpec', 'parse_cli', 'RawIntake', 'run_node', 'sensor_qos', 'TRAJECTORY_TOPIC',
]
