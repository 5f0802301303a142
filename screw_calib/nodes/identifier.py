"""
Identifier node: serves tip poses, Jacobians, screw axes and the URDF of an identified arm.

Loads a calibration file (``calibration_file``) or takes a model in the same process
(``IdentifierNode(model=...)`` / ``set_model``). For every ``sensor_msgs/JointState`` on
``joint_states`` it publishes the IMU (tip) pose ``T(q)`` as ``geometry_msgs/PoseStamped`` on
``~/tip_pose`` (stamp copied from the JointState, ``frame_id`` the reference frame) and,
with ``publish_jacobian``, the 6 x n space (or body) Jacobian on ``~/jacobian``.

Latched (transient local) and republished whenever the model changes:
``~/screw_axes`` (visualization_msgs/MarkerArray, an arrow per joint), ``~/robot_description``
(std_msgs/String URDF), ``~/calibration`` (std_msgs/String, the calibration YAML) and
``~/screws`` (std_msgs/Float64MultiArray, n x 6 rows ``[w; v]`` in chain order).

With ``live_identification`` it also subscribes to ``imu/data_raw`` and identifies joints on the
fly: ``screw_calib.core.live.detector`` recognises completed single-joint arc groups, the engine
runs on each group's window in a child process (``screw_calib.core.live.engine_process``; a
thread with ``live.engine_process:=false``), and the joint's screw is replaced and everything
republished.
``~/live_status`` (latched std_msgs/String, JSON) reports counters and skipped groups.

Its parts are in ``screw_calib.nodes.serving``: the pose thread, the latched model topics and
live identification.
"""

from __future__ import annotations

import argparse
import gc
import sys
import threading
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from screw_calib.core.errors import (
    exit_code_for, exit_code_help, ExitCode, HelpFormatter, ModelError, ScrewCalibError,
    UsageError)
from screw_calib.core.kinematics import ArmModel, chain_for
from screw_calib.core.live import WindowEngine
from screw_calib.io import read_calibration, write_calibration
from screw_calib.nodes.ros import (
    declare_parameters, lossless_qos, parse_cli, run_node, sensor_qos)
from screw_calib.nodes.serving import (
    LiveIdentification, ModelTopics, PARAMETERS, PoseStream)

NODE_NAME = 'identifier'
GIL_SWITCH_INTERVAL_S = 0.0005


class IdentifierNode(PoseStream, LiveIdentification, Node):
    """
    Serve tip poses and screw axes of an ``ArmModel``; optionally identify it live.

    Parameters
    ----------
    model : ArmModel, optional
        Model to serve (in-process use, e.g. by ``calibrate``); takes precedence over
        ``calibration_file``.
    engine : callable, optional
        ``engine(window_recording, joint_name) -> Joint`` for live identification; default the
        identification engine (``screw_calib.core.identification.identify_recording``).
    **kwargs
        Passed to ``rclpy.node.Node`` (``parameter_overrides``, ``context``, ``namespace``...).

    Raises
    ------
    ModelError
        If ``calibration_file`` is set but cannot be read or is invalid.

    """

    def __init__(self, model: ArmModel | None = None, engine: WindowEngine | None = None,
                 node_name: str = NODE_NAME, **kwargs: Any) -> None:
        """Create the node, declare parameters, load the model and start publishing."""
        super().__init__(node_name, **kwargs)
        self.params = declare_parameters(self, PARAMETERS)
        if model is None and self.params['calibration_file']:
            model = read_calibration(self.params['calibration_file'])
        self._lock = threading.Lock()
        self._model: ArmModel | None = None
        self.model_updates = 0
        input_qos = lossless_qos() if self.params['reliable_input'] else sensor_qos()
        self._init_pose_stream(node_name, input_qos)
        self.model_topics = ModelTopics(self)
        self._init_live(node_name, engine, input_qos)
        if model is not None:
            self.set_model(model)
        elif not self.params['live_identification']:
            self.get_logger().info('no model yet: waiting for set_model()')
        if self.params['live_identification'] and self._chain_known():
            # Rings allocated (and their pages touched) now, not on the pose thread when the
            # first JointState arrives.
            self._start_live(())
        self._start_status()
        self._joint_thread.start()

    # --- model ---------------------------------------------------------------------------------

    @property
    def model(self) -> ArmModel | None:
        """Return the model being served (None until one is known)."""
        return self._model

    def set_model(self, model: ArmModel) -> None:
        """Serve ``model`` from now on and republish the latched topics."""
        if not isinstance(model, ArmModel):
            raise ModelError(f'model: expected an ArmModel, got {type(model).__name__}')
        # Build the kinematic chain here (about 2 ms), not on the pose thread's first message.
        chain_for(model)
        with self._lock:
            self._model = model
            self._index_cache = {}
            self.model_updates += 1
            if self._live is not None and self._live.config.joint_names != model.names:
                self._live = None
        self._publish_model(model)

    def _publish_model(self, model: ArmModel) -> None:
        self.model_topics.publish(model)
        output = self.params['live.output_file']
        if output and self.params['live_identification']:
            write_calibration(output, model)

    def destroy_node(self) -> None:
        """Stop the engine (process and thread) and the pose thread, then destroy the node."""
        self._stop_engine()
        self._stop_pose_stream()
        self._close_imu_intake()
        self._input_node.destroy_node()
        super().destroy_node()


#: Exit codes of ``identifier`` (SIGINT/SIGTERM is its normal stop).
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.MODEL, ExitCode.OUTPUT, ExitCode.INTERNAL)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options (ROS parameters can also be given with ``--ros-args -p``)."""
    parser = argparse.ArgumentParser(
        prog='identifier', formatter_class=HelpFormatter,
        description='Serve tip poses (~/tip_pose), Jacobians, screw axes, URDF and the '
                    'calibration of an identified arm; optionally identify it live from IMU and '
                    'JointState. ROS parameters: ' + ', '.join(p.name for p in PARAMETERS),
        epilog=exit_code_help(EXIT_CODES, {
            ExitCode.OK: 'stopped by SIGINT/SIGTERM',
            ExitCode.USAGE: 'also: neither a calibration file nor live identification',
            ExitCode.OUTPUT: 'live.output_file'})
        + '\n\nexamples:\n  identifier --calibration-file calib.yaml\n  ros2 run screw_calib '
        'identifier --ros-args -p calibration_file:=calib.yaml -p publish_jacobian:=true')
    parser.add_argument('--calibration-file', help='calibration YAML (sets calibration_file)')
    parser.add_argument('--live', action='store_true',
                        help='live identification (sets live_identification:=true)')
    parser.add_argument('--jacobian', action='store_true',
                        help='publish ~/jacobian (sets publish_jacobian:=true)')
    parser.add_argument('--reliable', action='store_true',
                        help='reliable keep-all input QoS (sets reliable_input:=true)')
    return parser


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    Returns
    -------
    int
        Exit code (``EXIT_CODES``, listed by ``--help``).

    """
    argv = list(sys.argv if args is None else args)
    options = parse_cli(build_parser(), argv)
    # The pose thread waits for the GIL whenever another thread runs Python (IMU drain,
    # republishing after a live identification); hand it over every 0.5 ms instead of 5 ms.
    # Measured in bench_live phase 2: worst tip-pose delay around a re-identification
    # 23-33 ms -> 13-14 ms.
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    overrides = []
    if options.calibration_file:
        overrides.append(Parameter('calibration_file', value=options.calibration_file))
    for flag, name in ((options.live, 'live_identification'),
                       (options.jacobian, 'publish_jacobian'),
                       (options.reliable, 'reliable_input')):
        if flag:
            overrides.append(Parameter(name, value=True))

    def factory() -> IdentifierNode:
        node = IdentifierNode(parameter_overrides=overrides)
        if node.model is None and not node.params['live_identification']:
            node.destroy_node()
            raise UsageError('calibration_file: expected a calibration YAML (or '
                             'live_identification:=true), got none')
        # Everything alive now (modules, rclpy, the node) lives as long as the process: keep
        # it out of the cyclic collector, so a full collection (triggered by the allocations
        # of a model republish) scans only what came later and cannot hold the GIL for the
        # ~13 ms it took over the whole heap.
        gc.collect()
        gc.freeze()
        return node

    try:
        return run_node(factory, argv, 'identifier.yaml')
    except (ScrewCalibError, OSError) as err:
        print(f'identifier: error: {err}', file=sys.stderr)
        return exit_code_for(err)


if __name__ == '__main__':
    sys.exit(main())
