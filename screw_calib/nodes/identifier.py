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
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import queue
import sys
import threading
import time
from typing import Any

from geometry_msgs.msg import PoseStamped
import numpy as np
from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message

from screw_calib.core.constants import GRAVITY_MODES, stamp_ns_from_time
from screw_calib.core.description import urdf_from_model
from screw_calib.core.errors import (
    EngineError, exit_code_for, exit_code_help, ExitCode, HelpFormatter, ModelError,
    ScrewCalibError, UsageError)
from screw_calib.core.kinematics import (
    ArmModel, body_jacobian, chain_for, Joint, quaternion_from_matrix, space_jacobian,
    tip_pose_from_joints)
from screw_calib.core.live import (
    ArcGroup, engine_from_identify, EngineProcess, EngineProcessConfig, LiveArcDetector,
    LiveConfig, merge_joint, WindowEngine)
from screw_calib.io import (
    decode_imu, dumps_calibration, FastPathError, jacobian_to_message, JointStateDecoder,
    model_markers, PoseStampedEncoder, read_calibration, write_calibration)
from screw_calib.nodes.ros import (
    declare_parameters, latched_qos, lossless_qos, ParameterSpec, parse_cli, RawIntake, run_node,
    sensor_qos)
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String
from visualization_msgs.msg import MarkerArray

NODE_NAME = 'identifier'
IMU_DRAIN_PERIOD_S = 0.01
JOINT_WAIT_TIMEOUT_NS = 50_000_000
STATUS_PERIOD_S = 1.0
ENGINE_QUEUE_SIZE = 4
GIL_SWITCH_INTERVAL_S = 0.0005

#: Parameters (config/identifier.yaml holds the same defaults; a test checks they agree).
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('calibration_file', '',
                  'Calibration YAML to serve (screw_calib schema v1); empty: no file (a model '
                  'given in-process, or live identification from scratch).'),
    ParameterSpec('publish_jacobian', False,
                  'Also publish the Jacobian on ~/jacobian for every JointState.'),
    ParameterSpec('jacobian_frame', 'space',
                  "Jacobian kind: 'space' (tip twist in the reference frame) or 'body' (tip "
                  'twist in the IMU frame).', choices=('space', 'body')),
    ParameterSpec('reliable_input', False,
                  'Subscribe with reliable keep-all QoS instead of sensor-data QoS (lossless '
                  'bag replay; replay --rate 0 paces on acknowledgements).'),
    ParameterSpec('missing_joint_warn_period_s', 5.0,
                  'Period of the throttled warning about unusable JointStates [s].', 0.1, 3600.0),
    ParameterSpec('joints', '',
                  'Chain order for live identification from scratch, comma-separated, base '
                  "first; '': the names of the first JointState, in its order."),
    ParameterSpec('reference_frame', 'imu_home',
                  'Reference frame of a model identified from scratch.'),
    ParameterSpec('imu_frame', '',
                  "IMU frame of a model identified from scratch; '': the Imu frame_id."),
    ParameterSpec('live_identification', False,
                  'Subscribe to imu/data_raw too and identify joints from completed '
                  'single-joint arc groups as they happen.'),
    ParameterSpec('live.buffer_s', 120.0,
                  'History kept in the ring buffers [s]; longer groups are skipped.', 1.0, 3600.0),
    ParameterSpec('live.imu_rate_max_hz', 2500.0,
                  'Highest IMU rate expected; sizes the IMU ring [Hz].', 1.0, 20000.0),
    ParameterSpec('live.joint_rate_max_hz', 1200.0,
                  'Highest JointState rate expected; sizes the joint ring [Hz].', 1.0, 20000.0),
    ParameterSpec('live.motion_threshold_deg', 0.5,
                  'A joint farther than this from the rest pose is moving [deg].', 0.001, 20.0),
    ParameterSpec('live.settle_s', 0.5,
                  'All joints still this long makes a rest pose [s].', 0.0, 60.0),
    ParameterSpec('live.group_end_rest_s', 1.5,
                  'The moving joint back at rest this long completes its group [s]; choose it '
                  'longer than the rests between the arcs of one joint.', 0.01, 60.0),
    ParameterSpec('live.pre_rest_s', 1.0,
                  'Rest kept in the window before the first motion of a group [s].', 0.0, 60.0),
    ParameterSpec('live.min_end_rest_s', 0.3,
                  'Least rest after the motion that still completes a group when another joint '
                  'starts moving or the data end [s].', 0.0, 60.0),
    ParameterSpec('live.min_arcs', 2, 'Fewest arcs a group needs.', 1, 1000),
    ParameterSpec('live.min_sweep_deg', 5.0,
                  'Smallest largest-excursion a group needs [deg].', 0.0, 180.0),
    ParameterSpec('live.home_tolerance_deg', 0.5,
                  'A rest pose within this of home (every joint) counts as home [deg].',
                  0.001, 20.0),
    ParameterSpec('live.imu_wait_s', 30.0,
                  'How far joint stamps may run past a group end while its IMU samples are '
                  'awaited [s].', 0.0, 60.0),
    ParameterSpec('live.idle_flush_s', 1.0,
                  'No Imu or JointState for this long (wall time) ends the data: a group whose '
                  'joint is back at rest is completed [s].', 0.05, 3600.0),
    ParameterSpec('live.gravity', 'auto',
                  "Engine gravity model: 'auto', 'on' or 'off' (microgravity).",
                  choices=GRAVITY_MODES),
    ParameterSpec('live.engine_process', True,
                  'Run the identification engine in a child process (tip poses never wait on '
                  'it; its memory is its own); false: in a thread of this process.'),
    ParameterSpec('live.engine_timeout_s', 120.0,
                  'Longest wait for one identification; the worker is then killed and '
                  'restarted [s].', 1.0, 3600.0),
    ParameterSpec('live.engine_niceness', 10,
                  'Niceness added to the engine process, so serving keeps the CPU it needs.',
                  0, 19),
    ParameterSpec('live.output_file', '',
                  'Write the live-updated calibration YAML here after every update; empty: do '
                  'not write.'),
)


def labelled_array(values: np.ndarray, labels: tuple[str, str]) -> Float64MultiArray:
    """
    Build a row-major 2-D ``Float64MultiArray`` whose two dimensions carry the given labels.

    Parameters
    ----------
    values : numpy.ndarray, shape (rows, columns)
        The matrix.
    labels : tuple of str
        Labels of the row and column dimensions (e.g. ``'twist:wx,wy,wz,vx,vy,vz'``).

    """
    rows, columns = values.shape
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=labels[0], size=rows, stride=rows * columns),
                      MultiArrayDimension(label=labels[1], size=columns, stride=columns)]
    msg.layout.data_offset = 0
    msg.data = np.ascontiguousarray(values, dtype=np.float64).reshape(-1).tolist()
    return msg


class IdentifierNode(Node):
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
        self._index_cache: dict[tuple[str, ...], np.ndarray | list[str]] = {}
        self._live_columns: dict[tuple[str, ...], np.ndarray | list[str]] = {}
        self._pose_encoder: PoseStampedEncoder | None = None
        self._last_missing_warning = -math.inf
        self.tip_poses_published = 0
        self.joint_states_received = 0
        self.model_updates = 0
        latched = latched_qos()
        input_qos = lossless_qos() if self.params['reliable_input'] else sensor_qos()
        self.tip_pose_pub = self.create_publisher(PoseStamped, '~/tip_pose', 10)
        self.jacobian_pub = (self.create_publisher(Float64MultiArray, '~/jacobian', 10)
                             if self.params['publish_jacobian'] else None)
        self.screw_axes_pub = self.create_publisher(MarkerArray, '~/screw_axes', latched)
        self.description_pub = self.create_publisher(String, '~/robot_description', latched)
        self.calibration_pub = self.create_publisher(String, '~/calibration', latched)
        self.screws_pub = self.create_publisher(Float64MultiArray, '~/screws', latched)
        self.status_pub = self.create_publisher(String, '~/live_status', latched)
        # JointState -> tip pose runs on its own thread that waits on a raw subscription of a
        # private node: no executor in the path (the Python executor costs ~0.1-0.3 ms per
        # callback, too much for 1 kHz within a 2 ms p99 budget on a shared machine).
        # Topic names are resolved (namespace, remapping) by this node, then used as given.
        self._input_node = Node(f'{node_name}_joint_intake', context=self.context,
                                start_parameter_services=False)
        self.joint_sub = self._input_node.create_subscription(
            JointState, self.resolve_topic_name('joint_states'), lambda _msg: None,
            input_qos, raw=True)
        self._live_lock = threading.Lock()
        self._stop = threading.Event()
        self._joint_thread = threading.Thread(target=self._joint_loop, name='joint_states',
                                              daemon=True)
        self._live: LiveArcDetector | None = None
        self._live_known: dict[str, Joint] = {}
        self._engine = engine
        self._engine_process: EngineProcess | None = None
        self._groups: queue.Queue[ArcGroup | None] = queue.Queue(maxsize=ENGINE_QUEUE_SIZE)
        self._worker: threading.Thread | None = None
        self._imu_frame_seen = ''
        self._last_input_wall = math.inf
        self._flushed = True
        self._imu_intake: RawIntake | None = None
        self._imu_backlog: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._imu_backlog_samples = 0
        self.imu_dropped_before_joints = 0
        self.imu_non_finite = 0
        self._live_identified: set[str] = set()
        if self.params['live_identification']:
            # 2 kHz IMU: drained raw in batches and decoded with numpy, not one executor
            # callback per message (rclpy's executor costs ~0.1-0.3 ms per callback).
            self._imu_intake = RawIntake(f'{node_name}_imu_intake', context=self.context)
            self._imu_topic = self.resolve_topic_name('imu/data_raw')
            self._imu_intake.subscribe(self._imu_topic, Imu, input_qos)
            self._imu_timer = self.create_timer(IMU_DRAIN_PERIOD_S, self._drain_imu)
            if self._engine is None and self.params['live.engine_process']:
                # Started now so its imports are done before the first group completes.
                try:
                    self._engine_process = EngineProcess(EngineProcessConfig(
                        gravity=self.params['live.gravity'],
                        timeout_s=self.params['live.engine_timeout_s'],
                        niceness=self.params['live.engine_niceness']))
                except EngineError as err:
                    raise ModelError(f'live.engine_process: {err}') from err
                self._engine = self._engine_process
            elif self._engine is None:
                # Import the engine now, not while the first group waits (the import holds
                # the GIL for a good part of a second).
                self._engine = engine_from_identify(gravity=self.params['live.gravity'])
            self._worker = threading.Thread(target=self._engine_loop, name='live_engine',
                                            daemon=True)
            self._worker.start()
            self._flush_timer = self.create_timer(
                min(0.25, self.params['live.idle_flush_s'] / 2.0), self._flush_if_idle)
        if model is not None:
            self.set_model(model)
        elif not self.params['live_identification']:
            self.get_logger().info('no model yet: waiting for set_model()')
        if self.params['live_identification'] and self._chain_known():
            # Rings allocated (and their pages touched) now, not on the pose thread when the
            # first JointState arrives.
            self._start_live(())
        self._publish_status()
        self._status_timer = self.create_timer(STATUS_PERIOD_S, self._publish_status)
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
        self.screw_axes_pub.publish(model_markers(model))
        self.description_pub.publish(String(data=urdf_from_model(model)))
        self.calibration_pub.publish(String(data=dumps_calibration(model)))
        self.screws_pub.publish(labelled_array(
            model.screws, ('joint:' + ','.join(model.names), 'screw:wx,wy,wz,vx,vy,vz')))
        output = self.params['live.output_file']
        if output and self.params['live_identification']:
            write_calibration(output, model)

    # --- tip poses -----------------------------------------------------------------------------

    @staticmethod
    def _indices_in(wanted: tuple[str, ...], names: tuple[str, ...],
                    cache: dict[tuple[str, ...], np.ndarray | list[str]]
                    ) -> np.ndarray | list[str]:
        """Return where ``wanted`` sit in a JointState's names, or the missing names."""
        cached = cache.get(names)
        if cached is not None:
            return cached
        where = {name: i for i, name in enumerate(names)}
        missing = [name for name in wanted if name not in where]
        result: np.ndarray | list[str] = (
            missing if missing else np.array([where[name] for name in wanted], dtype=int))
        if len(cache) > 64:
            cache.clear()
        cache[names] = result
        return result

    def _warn_missing(self, text: str) -> None:
        now = time.monotonic()
        if now - self._last_missing_warning >= self.params['missing_joint_warn_period_s']:
            self._last_missing_warning = now
            self.get_logger().warning(text)

    def _joint_loop(self) -> None:
        """Wait on the raw JointState subscription; handle every message as it arrives."""
        subscription = self.joint_sub
        # CDR read with struct (~3 us) rather than rclpy's message objects (~30 us); the
        # first message of every layout is checked against rclpy's own deserialiser.
        decoder = JointStateDecoder(reference=lambda raw: deserialize_message(raw, JointState))
        try:
            wait_set = rclpy_implementation.WaitSet(1, 0, 0, 0, 0, 0, self.context.handle)
            while not self._stop.is_set() and self.context.ok():
                with subscription.handle:
                    wait_set.clear_entities()
                    wait_set.add_subscription(subscription.handle)
                    wait_set.wait(JOINT_WAIT_TIMEOUT_NS)
                    while not self._stop.is_set():
                        taken = subscription.handle.take_message(JointState, True)
                        if taken is None:
                            break
                        try:
                            self._handle_raw_joint_state(taken[0], decoder)
                        except ScrewCalibError as err:
                            self._warn_missing(f'JointState rejected: {err}')
                        except Exception as err:  # noqa: BLE001 - one bad message must not
                            # end the pose stream; say what happened and keep serving.
                            self._warn_missing(f'JointState could not be handled: {err!r}')
        except (InvalidHandle, rclpy_implementation.RCLError):
            return  # shutting down

    def _handle_raw_joint_state(self, raw: bytes, decoder: JointStateDecoder) -> None:
        try:
            stamp_ns, names, positions = decoder.decode(raw)
        except FastPathError:
            msg = deserialize_message(raw, JointState)
            stamp_ns = stamp_ns_from_time(msg.header.stamp)
            names, positions = tuple(msg.name), tuple(msg.position)
        self._on_joint_state(stamp_ns, names, positions)

    def _on_joint_state(self, stamp_ns: int, names: tuple[str, ...],
                        positions: tuple[float, ...]) -> None:
        self.joint_states_received += 1
        if len(positions) != len(names):
            self._warn_missing(f'JointState with {len(names)} names but {len(positions)} '
                               f'positions: ignored')
            return
        model = self._model
        live = self._live
        if live is None and self.params['live_identification']:
            live = self._start_live(names)
        if model is not None:
            columns = self._indices_in(model.names, names, self._index_cache)
            if isinstance(columns, list):
                self._warn_missing(f'JointState lacks joint(s) {columns} of the model: no tip '
                                   f'pose published')
            else:
                q = np.asarray(positions, dtype=np.float64)[columns]
                self._publish_pose(stamp_ns, model, q)
        if live is not None:
            self._last_input_wall = time.monotonic()
            self._flushed = False
            self._feed_joint(live, stamp_ns, names, positions)

    def _flush_if_idle(self) -> None:
        live = self._live
        if live is None or self._flushed:
            return
        if time.monotonic() - self._last_input_wall >= self.params['live.idle_flush_s']:
            self._flushed = True
            with self._live_lock:
                groups = live.flush()
            self._dispatch(live, groups)
            self._publish_status()

    def _publish_pose(self, stamp_ns: int, model: ArmModel, q: np.ndarray) -> None:
        if not np.all(np.isfinite(q)):
            self._warn_missing(f'JointState with non-finite positions {q.tolist()}: ignored')
            return
        pose = tip_pose_from_joints(model, q)
        quaternion = quaternion_from_matrix(pose[:3, :3])
        encoder = self._pose_encoder
        if encoder is None or encoder.frame_id != model.reference_frame:
            encoder = self._pose_encoder = PoseStampedEncoder(model.reference_frame)
        # Serialised here and published raw: building the PoseStamped object and letting
        # rclpy serialise it costs ~35 us more per message (test_identifier_node checks the
        # bytes decode to core FK).
        self.tip_pose_pub.publish(encoder.encode(stamp_ns, pose[:3, 3].tolist(),
                                                 quaternion.tolist()))
        self.tip_poses_published += 1
        if self.jacobian_pub is not None:
            if self.params['jacobian_frame'] == 'body':
                jacobian = body_jacobian(model, q)
            else:
                jacobian = space_jacobian(model, q)
            self.jacobian_pub.publish(jacobian_to_message(jacobian))

    # --- live identification -------------------------------------------------------------------

    def _live_config(self, chain: tuple[str, ...], home: tuple[float, ...] | None) -> LiveConfig:
        p = self.params
        return LiveConfig(
            joint_names=chain, buffer_s=p['live.buffer_s'],
            imu_rate_max_hz=p['live.imu_rate_max_hz'],
            joint_rate_max_hz=p['live.joint_rate_max_hz'],
            motion_threshold_rad=math.radians(p['live.motion_threshold_deg']),
            settle_s=p['live.settle_s'], group_end_rest_s=p['live.group_end_rest_s'],
            pre_rest_s=p['live.pre_rest_s'], min_end_rest_s=p['live.min_end_rest_s'],
            min_arcs=p['live.min_arcs'],
            min_sweep_rad=math.radians(p['live.min_sweep_deg']), home=home,
            home_tolerance_rad=math.radians(p['live.home_tolerance_deg']),
            imu_wait_s=p['live.imu_wait_s'])

    def _start_live(self, names: tuple[str, ...]) -> LiveArcDetector:
        with self._lock:
            if self._live is not None:
                return self._live
            model = self._model
            if model is not None:
                chain, home = model.names, tuple(model.home.tolist())
            else:
                given = tuple(n.strip() for n in self.params['joints'].split(',') if n.strip())
                chain, home = (given or names), None
            detector = LiveArcDetector(self._live_config(chain, home))
            self._live_columns = {}
            with self._live_lock:
                for stamps, gyro, accel in self._imu_backlog:
                    detector.add_imu_batch(stamps, gyro, accel)
                self._imu_backlog.clear()
                self._imu_backlog_samples = 0
                self._live = detector
            if self.imu_dropped_before_joints:
                self.get_logger().warning(
                    f'live: {self.imu_dropped_before_joints} IMU samples arrived more than '
                    f"live.buffer_s={self.params['live.buffer_s']} s before the first "
                    f'JointState and were not kept')
            self.get_logger().info(f'live identification watching joints {list(chain)}')
            return detector

    def _chain_known(self) -> bool:
        """Whether live identification knows its joint chain before any JointState."""
        return self._model is not None or bool(self.params['joints'].strip(' ,'))

    def _feed_joint(self, live: LiveArcDetector, stamp_ns: int, names: tuple[str, ...],
                    positions: tuple[float, ...]) -> None:
        columns = self._indices_in(live.config.joint_names, names, self._live_columns)
        if isinstance(columns, list):
            self._warn_missing(f'JointState lacks some of {list(live.config.joint_names)}: '
                               f'not used for live identification')
            return
        q = np.asarray(positions, dtype=np.float64)[columns]
        if not np.all(np.isfinite(q)):
            return
        with self._live_lock:
            groups = live.add_joint_state(stamp_ns, q)
        self._dispatch(live, groups)

    def _drain_imu(self) -> None:
        intake = self._imu_intake
        if intake is None:
            return
        taken = intake.drain(self._imu_topic)
        if not taken:
            return
        self._last_input_wall = time.monotonic()
        self._flushed = False
        raws = [raw for raw, _ in taken]
        try:
            batch = decode_imu(raws)
            stamps, gyro, accel = batch.stamp_ns, batch.gyro, batch.accel
            frame = batch.frame_ids[0] if batch.frame_ids else ''
        except FastPathError:
            messages = [deserialize_message(raw, Imu) for raw in raws]
            stamps = np.array([stamp_ns_from_time(m.header.stamp) for m in messages],
                              dtype=np.int64)
            gyro = np.array([[m.angular_velocity.x, m.angular_velocity.y,
                              m.angular_velocity.z] for m in messages])
            accel = np.array([[m.linear_acceleration.x, m.linear_acceleration.y,
                               m.linear_acceleration.z] for m in messages])
            frame = messages[0].header.frame_id
        if not self._imu_frame_seen:
            self._imu_frame_seen = frame or 'imu_link'
        finite = np.isfinite(gyro).all(axis=1) & np.isfinite(accel).all(axis=1)
        self.imu_non_finite += int(finite.size - np.count_nonzero(finite))
        with self._live_lock:
            live = self._live
            if live is None:
                # No detector until the chain is known (first JointState): keep the samples.
                self._keep_imu_backlog(stamps[finite], gyro[finite], accel[finite])
                return
            groups = live.add_imu_batch(stamps[finite], gyro[finite], accel[finite])
        self._dispatch(live, groups)

    def _keep_imu_backlog(self, stamps: np.ndarray, gyro: np.ndarray,
                          accel: np.ndarray) -> None:
        """Hold IMU samples that arrive before the detector exists (bounded like its ring)."""
        self._imu_backlog.append((stamps, gyro, accel))
        self._imu_backlog_samples += stamps.size
        limit = int(math.ceil(self.params['live.buffer_s'] * self.params['live.imu_rate_max_hz']))
        while self._imu_backlog_samples > limit and self._imu_backlog:
            dropped = self._imu_backlog.pop(0)[0].size
            self._imu_backlog_samples -= dropped
            self.imu_dropped_before_joints += dropped

    def _dispatch(self, live: LiveArcDetector, groups: list[ArcGroup]) -> None:
        for group in groups:
            try:
                self._groups.put_nowait(group)
            except queue.Full:
                live.status.groups_skipped += 1
                self.get_logger().warning(
                    f'live: engine busy, group of {group.joint_name} dropped')
        if groups:
            self._publish_status()

    def _engine_loop(self) -> None:
        while True:
            group = self._groups.get()
            if group is None:
                return
            try:
                self._identify_group(group)
            except ScrewCalibError as err:
                self._groups.task_done()
                self.get_logger().warning(
                    f'live: joint {group.joint_name}: identification failed: {err}')
            except Exception as err:  # noqa: BLE001 - keep serving; report what went wrong
                self._groups.task_done()
                self.get_logger().error(
                    f'live: joint {group.joint_name}: unexpected engine error: {err!r}')
            else:
                self._groups.task_done()

    def _identify_group(self, group: ArcGroup) -> None:
        started = time.monotonic()
        joint = self._engine(group.recording, group.joint_name)
        elapsed = time.monotonic() - started
        live = self._live
        with self._lock:
            chain = live.config.joint_names if live is not None else (group.joint_name,)
            self._live_identified.add(joint.name)
            model = merge_joint(self._model, joint, chain, self._live_known,
                                reference_frame=self.params['reference_frame'],
                                imu_frame=self.params['imu_frame'] or self._imu_frame_seen
                                or 'imu_link')
        self.get_logger().info(
            f'live: joint {group.joint_name} identified from {group.arcs} arcs '
            f'({group.recording.imu_stamp_ns.size} IMU samples) in {elapsed:.3f} s: '
            f'axis {np.round(joint.axis, 5).tolist()}, point {np.round(joint.point, 5).tolist()}')
        if model is not None:
            self.set_model(model)
        else:
            missing = [n for n in chain if n not in self._live_known]
            self.get_logger().info(f'live: waiting for joints {missing}')
        self._publish_status()

    def _publish_status(self) -> None:
        live = self._live
        status = live.status.as_dict() if live is not None else {}
        if live is not None:
            status['buffer_mib'] = round(live.buffer_bytes / 2**20, 1)
        status.update({
            'live_identification': bool(self.params['live_identification']),
            'joint_states_received': self.joint_states_received,
            'tip_poses_published': self.tip_poses_published,
            'model_updates': self.model_updates,
            'identified_joints': sorted(self._live_identified),
        })
        if self.params['live_identification']:
            status['imu_non_finite'] = self.imu_non_finite
            status['imu_dropped_before_joints'] = self.imu_dropped_before_joints
            process = self._engine_process
            status['engine'] = 'process' if process is not None else 'thread'
            if process is not None:
                status['engine_pid'] = process.pid
                status['engine_restarts'] = process.restarts
        self.status_pub.publish(String(data=json.dumps(status)))

    def destroy_node(self) -> None:
        """Stop the engine (process and thread), then destroy the node."""
        if self._engine_process is not None:
            self._engine_process.close()  # a group in progress ends at once
        if self._worker is not None:
            dropped = 0
            while True:  # queued groups are not identified any more: make room for the stop
                try:
                    dropped += self._groups.get_nowait() is not None
                    self._groups.task_done()
                except queue.Empty:
                    break
            if dropped:
                self.get_logger().warning(f'live: {dropped} queued group(s) not identified '
                                          f'(shutting down)')
            try:
                self._groups.put(None, timeout=1.0)
            except queue.Full:
                pass
            self._worker.join(timeout=5.0)
        self._stop.set()
        if self._joint_thread.is_alive():
            self._joint_thread.join(timeout=2.0)
        if self._imu_intake is not None:
            self._imu_intake.destroy()
            self._imu_intake = None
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
