"""
The identifier's live identification: IMU and JointState in, a joint's screw out per arc group.

``screw_calib.core.live.detector`` recognises completed single-joint arc groups; the engine runs
on each group's window in a child process (``screw_calib.core.live.engine_process``; a thread
with ``live.engine_process:=false``), and the joint's screw is merged into the served model.
``~/live_status`` (latched, JSON) reports counters and skipped groups.
"""

from __future__ import annotations

import json
import math
import queue
import threading
import time
from typing import Any

import numpy as np
from rclpy.serialization import deserialize_message

from screw_calib.core.constants import stamp_ns_from_time
from screw_calib.core.errors import EngineError, ModelError, ScrewCalibError
from screw_calib.core.kinematics import Joint
from screw_calib.core.live import (
    apply_model_imu_terms, ArcGroup, engine_from_identify, EngineProcess, EngineProcessConfig,
    LiveArcDetector, merge_joint, WindowEngine)
from screw_calib.io import decode_imu, FastPathError, read_imu_calibration
from screw_calib.nodes.ros import latched_qos, RawIntake
from screw_calib.nodes.serving.parameters import live_config
from sensor_msgs.msg import Imu
from std_msgs.msg import String

IMU_DRAIN_PERIOD_S = 0.01
STATUS_PERIOD_S = 1.0
ENGINE_QUEUE_SIZE = 4


class LiveIdentification:
    """
    Mixin of ``IdentifierNode``: the detector, the IMU intake, the engine worker, the status.

    Reads the node's ``params``, ``_lock``, ``_model`` and ``set_model``; the pose thread
    feeds it through ``_feed_joint``.

    """

    def _earlier_imu_calibration(self) -> Any:
        """Return the IMU calibration of ``imu_calibration_file`` (None when empty)."""
        path = self.params['imu_calibration_file']
        if not path:
            return None
        calibration = read_imu_calibration(path)
        self.get_logger().info(f'live identification applies the IMU calibration of {path} '
                               f'({calibration.orientations} orientations, calibrated '
                               f'{calibration.calibrated_at})')
        return calibration

    def _init_live(self, node_name: str, engine: WindowEngine | None, input_qos: Any) -> None:
        """Create the live state; with ``live_identification`` the intake, engine and worker."""
        self._live_columns: dict[tuple[str, ...], np.ndarray | list[str]] = {}
        self.status_pub = self.create_publisher(String, '~/live_status', latched_qos())
        self._live_lock = threading.Lock()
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
        if not self.params['live_identification']:
            return
        # 2 kHz IMU: drained raw in batches and decoded with numpy, not one executor
        # callback per message (rclpy's executor costs ~0.1-0.3 ms per callback).
        self._imu_intake = RawIntake(f'{node_name}_imu_intake', context=self.context)
        self._imu_topic = self.resolve_topic_name('imu/data_raw')
        self._imu_intake.subscribe(self._imu_topic, Imu, input_qos)
        self._imu_timer = self.create_timer(IMU_DRAIN_PERIOD_S, self._drain_imu)
        earlier = self._earlier_imu_calibration()
        if self._engine is None and self.params['live.engine_process']:
            # Started now so its imports are done before the first group completes.
            try:
                self._engine_process = EngineProcess(EngineProcessConfig(
                    gravity=self.params['live.gravity'],
                    timeout_s=self.params['live.engine_timeout_s'],
                    niceness=self.params['live.engine_niceness'],
                    imu_calibration=None if earlier is None else earlier.to_dict()))
            except EngineError as err:
                raise ModelError(f'live.engine_process: {err}') from err
            self._engine = self._engine_process
        elif self._engine is None:
            # Import the engine now, not while the first group waits (the import holds
            # the GIL for a good part of a second).
            self._engine = engine_from_identify(gravity=self.params['live.gravity'],
                                                imu_calibration=earlier)
        self._worker = threading.Thread(target=self._engine_loop, name='live_engine',
                                        daemon=True)
        self._worker.start()
        self._flush_timer = self.create_timer(
            min(0.25, self.params['live.idle_flush_s'] / 2.0), self._flush_if_idle)

    def _start_status(self) -> None:
        """Publish the status now and every ``STATUS_PERIOD_S``."""
        self._publish_status()
        self._status_timer = self.create_timer(STATUS_PERIOD_S, self._publish_status)

    def _stop_engine(self) -> None:
        """Stop the engine process and the worker thread; queued groups are dropped."""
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

    def _close_imu_intake(self) -> None:
        """Release the raw IMU subscription."""
        if self._imu_intake is not None:
            self._imu_intake.destroy()
            self._imu_intake = None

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
            detector = LiveArcDetector(live_config(self.params, chain, home))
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
        self._last_input_wall = time.monotonic()
        self._flushed = False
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
        # The served model's IMU terms, applied as offline identify applies them; an
        # imu_calibration_file replaces them (the engine applies it), never both at once.
        window = group.recording if self.params['imu_calibration_file'] \
            else apply_model_imu_terms(group.recording, self._model)
        joint = self._engine(window, group.joint_name)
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
