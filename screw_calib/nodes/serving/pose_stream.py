"""
The identifier's pose stream: every JointState in, the tip pose (and Jacobian) out.

JointState -> tip pose runs on its own thread that waits on a raw subscription of a private
node: no executor in the path (the Python executor costs ~0.1-0.3 ms per callback, too much
for 1 kHz within a 2 ms p99 budget on a shared machine).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

from geometry_msgs.msg import PoseStamped
import numpy as np
from rclpy.exceptions import InvalidHandle
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.serialization import deserialize_message

from screw_calib.core.constants import stamp_ns_from_time
from screw_calib.core.errors import ScrewCalibError
from screw_calib.core.kinematics import (
    ArmModel, body_jacobian, quaternion_from_matrix, space_jacobian, tip_pose_from_joints)
from screw_calib.io import (
    FastPathError, jacobian_to_message, JointStateDecoder, PoseStampedEncoder)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

JOINT_WAIT_TIMEOUT_NS = 50_000_000


class PoseStream:
    """
    Mixin of ``IdentifierNode``: the pose thread and what it publishes.

    Reads the node's ``params``, ``_model`` and ``_live``, and hands each JointState to
    ``_feed_joint`` while live identification runs (``LiveIdentification``).

    """

    def _init_pose_stream(self, node_name: str, input_qos: Any) -> None:
        """Create the pose publishers and the raw JointState subscription (thread not started)."""
        self._index_cache: dict[tuple[str, ...], np.ndarray | list[str]] = {}
        self._pose_encoder: PoseStampedEncoder | None = None
        self._last_missing_warning = -math.inf
        self.tip_poses_published = 0
        self.joint_states_received = 0
        self.tip_pose_pub = self.create_publisher(PoseStamped, '~/tip_pose', 10)
        self.jacobian_pub = (self.create_publisher(Float64MultiArray, '~/jacobian', 10)
                             if self.params['publish_jacobian'] else None)
        # Topic names are resolved (namespace, remapping) by this node, then used as given.
        self._input_node = Node(f'{node_name}_joint_intake', context=self.context,
                                start_parameter_services=False)
        self.joint_sub = self._input_node.create_subscription(
            JointState, self.resolve_topic_name('joint_states'), lambda _msg: None,
            input_qos, raw=True)
        self._stop = threading.Event()
        self._joint_thread = threading.Thread(target=self._joint_loop, name='joint_states',
                                              daemon=True)

    def _stop_pose_stream(self) -> None:
        """End the pose thread (its subscription's node is destroyed with the node)."""
        self._stop.set()
        if self._joint_thread.is_alive():
            self._joint_thread.join(timeout=2.0)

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
            self._feed_joint(live, stamp_ns, names, positions)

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
