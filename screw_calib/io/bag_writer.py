"""
Write rosbag2 folders (MCAP or sqlite3 storage) with rosbags.

``BagWriter`` takes raw CDR as received by rclpy raw subscriptions (the recorder), or messages
(rosbags typestore or rclpy objects). ``write_recording`` turns a core ``Recording`` into a bag
with ``sensor_msgs/Imu`` and ``sensor_msgs/JointState`` topics; tests, benchmarks and the sample
bag use it.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
import threading
from types import TracebackType
from typing import Any

import numpy as np

from screw_calib.core.errors import BagError
from screw_calib.core.recording import Recording
from screw_calib.io.fast_cdr import encode_imu, encode_joint_states
from screw_calib.io.messages import (
    imu_to_message, IMU_TYPE, jazzy_typestore, joint_state_to_message, JOINT_STATE_TYPE,
    rosbags_message_types, serialize_rclpy_message)

STORAGES = ('mcap', 'sqlite3')
VERSIONS = (8, 9)
COMPRESSIONS = (None, 'storage', 'file', 'message')


def _msgtype_of(msg: Any) -> str:
    """``'package/msg/Name'`` of a rosbags or rclpy message object."""
    msgtype = getattr(msg, '__msgtype__', None)
    if isinstance(msgtype, str):
        return msgtype
    cls = type(msg)
    package = cls.__module__.split('.')[0]
    return f'{package}/msg/{cls.__name__}'


class BagWriter:
    """
    A rosbag2 folder being written; a context manager that always closes the bag.

    Parameters
    ----------
    path : str or Path
        Bag folder to create; must not exist.
    storage : {'mcap', 'sqlite3'}
        Storage plugin (MCAP by default, as on Jazzy).
    version : {8, 9}
        rosbag2 metadata version (8 is read by Iron and later, 9 by Jazzy and later).
    typestore : rosbags Typestore, optional
        Message definitions (ROS 2 Jazzy by default).
    compression : {None, 'storage', 'file', 'message'}
        zstd compression: none (default), of MCAP chunks ('storage'), of the whole file, or of
        every message.

    Raises
    ------
    BagError
        If the folder exists, the storage or version is unknown, or it cannot be created.

    Notes
    -----
    The bag becomes readable when ``close`` writes the MCAP summary / sqlite3 metadata and
    ``metadata.yaml``; leaving the ``with`` block, normally or by an exception, closes it with
    every message written so far. ``write`` may be called from several threads.

    """

    def __init__(self, path: str | Path, storage: str = 'mcap', version: int = 8,
                 typestore: Any = None, compression: str | None = None) -> None:
        """Create the bag folder and open the storage (see the class docstring)."""
        # rosbags.rosbag2 costs about 0.2 s of imports, which readers of screw_calib.io skip
        from rosbags.rosbag2 import (CompressionFormat, CompressionMode, StoragePlugin,
                                     Writer, WriterError)

        if storage not in STORAGES:
            raise BagError(f'storage: expected one of {STORAGES}, got {storage!r}')
        if version not in VERSIONS:
            raise BagError(f'version: expected one of {VERSIONS}, got {version!r}')
        if compression not in COMPRESSIONS:
            raise BagError(f'compression: expected one of {COMPRESSIONS}, got {compression!r}')
        self.path = Path(path)
        self.storage = storage
        self.typestore = typestore if typestore is not None else jazzy_typestore()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._lock = threading.Lock()
        self._connections: dict[str, Any] = {}
        self._msgtypes: dict[str, str] = {}
        self._counts: dict[str, int] = {}
        try:
            self._writer: Any = Writer(self.path, version=version, storage_plugin=plugin)
            if compression is not None:
                self._writer.set_compression(CompressionMode[compression.upper()],
                                             CompressionFormat.ZSTD)
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'bag {self.path}: cannot create it: {err}') from err
        self._open = True

    def __enter__(self) -> BagWriter:
        """Return the open writer."""
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 traceback: TracebackType | None) -> None:
        """Close the bag, keeping every message written so far, even on an exception."""
        self.close()

    @property
    def is_open(self) -> bool:
        """Return True until ``close``."""
        return self._open

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic (a copy)."""
        with self._lock:
            return dict(self._counts)

    @property
    def topics(self) -> dict[str, str]:
        """Message type per added topic (a copy)."""
        return dict(self._msgtypes)

    def add_topic(self, topic: str, msgtype: str, offered_qos_profiles: Sequence[Any] = ()
                  ) -> None:
        """
        Register ``topic`` with message type ``msgtype`` (e.g. ``'sensor_msgs/msg/Imu'``).

        Parameters
        ----------
        topic : str
            Topic name.
        msgtype : str
            Message type known to the typestore.
        offered_qos_profiles : sequence of rosbags.interfaces.Qos
            QoS recorded in the metadata (optional).

        Raises
        ------
        BagError
            If the bag is closed, the topic exists or the type is unknown.

        """
        from rosbags.rosbag2 import WriterError

        with self._lock:
            self._require_open()
            if topic in self._connections:
                raise BagError(f'topic {topic!r}: already added with type '
                               f'{self._msgtypes[topic]}')
            if msgtype not in self.typestore.types:
                raise BagError(f'msgtype: expected a type known to the typestore, '
                               f'got {msgtype!r} for topic {topic!r}')
            try:
                connection = self._writer.add_connection(
                    topic, msgtype, typestore=self.typestore,
                    offered_qos_profiles=list(offered_qos_profiles))
            except WriterError as err:
                raise BagError(f'topic {topic!r}: cannot add it: {err}') from err
            self._connections[topic] = connection
            self._msgtypes[topic] = msgtype
            self._counts[topic] = 0

    def write(self, topic: str, stamp_ns: int, serialized_cdr: bytes | memoryview) -> None:
        """
        Append one serialised message.

        Parameters
        ----------
        topic : str
            A topic added with ``add_topic``.
        stamp_ns : int
            Bag (receive) time [ns].
        serialized_cdr : bytes
            The message as CDR with its 4-byte encapsulation header, as rclpy raw
            subscriptions deliver it.

        Raises
        ------
        BagError
            If the bag is closed, the topic unknown, the stamp negative or the data empty.

        """
        stamp = int(stamp_ns)
        if stamp < 0:
            raise BagError(f'stamp_ns: expected >= 0, got {stamp} for topic {topic!r}')
        if len(serialized_cdr) < 4:
            raise BagError(f'serialized_cdr: expected CDR with a 4-byte header, got '
                           f'{len(serialized_cdr)} bytes for topic {topic!r}')
        with self._lock:
            self._require_open()
            connection = self._connections.get(topic)
            if connection is None:
                raise BagError(f'topic {topic!r}: not added; added topics: '
                               f'{sorted(self._connections)}')
            self._writer.write(connection, stamp, serialized_cdr)
            self._counts[topic] += 1

    def write_message(self, topic: str, stamp_ns: int, msg: Any) -> None:
        """
        Serialise and append a rosbags or rclpy message of the topic's type.

        Raises
        ------
        BagError
            If the message type differs from the topic's, or as ``write``.

        """
        expected = self._msgtypes.get(topic)
        if expected is None:
            raise BagError(f'topic {topic!r}: not added; added topics: '
                           f'{sorted(self._connections)}')
        got = _msgtype_of(msg)
        if got != expected:
            raise BagError(f'topic {topic!r}: expected a {expected} message, got {got}')
        if hasattr(msg, '__msgtype__'):
            data = self.typestore.serialize_cdr(msg, expected)
        else:
            data = serialize_rclpy_message(msg, expected, self.typestore)
        self.write(topic, stamp_ns, data)

    def close(self) -> None:
        """Finish the bag (summary, index, metadata.yaml); idempotent."""
        with self._lock:
            if not self._open:
                return
            self._open = False
            try:
                self._writer.close()
            except OSError as err:
                raise BagError(f'bag {self.path}: cannot finish it: {err}') from err

    def _require_open(self) -> None:
        if not self._open:
            raise BagError(f'bag {self.path}: already closed')


def write_recording(recording: Recording, path: str | Path, storage: str = 'mcap',
                    imu_topic: str = '/imu/data_raw', joint_topic: str = '/joint_states',
                    imu_frame: str | None = None, version: int = 8,
                    imu_receive_delay_ns: int = 150_000,
                    joint_receive_delay_ns: int = 250_000,
                    gyro_variance: float | None = None,
                    accel_variance: float | None = None,
                    compression: str | None = None) -> dict[str, int]:
    """
    Write a ``Recording`` as a rosbag2 folder of Imu and JointState messages.

    Parameters
    ----------
    recording : Recording
        Samples to write; header stamps are the recording's stamps, exactly.
    path : str or Path
        Bag folder to create (must not exist).
    storage : {'mcap', 'sqlite3'}
        Storage plugin.
    imu_topic, joint_topic : str
        Topic names.
    imu_frame : str, optional
        IMU ``header.frame_id``; default ``recording.imu_frame`` or ``'imu_link'`` if empty.
    version : {8, 9}
        rosbag2 metadata version.
    imu_receive_delay_ns, joint_receive_delay_ns : int
        Bag receive time minus header stamp [ns], as a recorder would see them.
    gyro_variance, accel_variance : float, optional
        Diagonal covariances written into the messages; None writes zeros (unknown).
    compression : {None, 'storage', 'file', 'message'}
        zstd compression, as ``BagWriter``.

    Returns
    -------
    dict of str to int
        Messages written per topic.

    """
    frame = imu_frame if imu_frame is not None else (recording.imu_frame or 'imu_link')
    types = rosbags_message_types()
    imu_receive = recording.imu_stamp_ns + int(imu_receive_delay_ns)
    joint_receive = recording.joint_stamp_ns + int(joint_receive_delay_ns)
    # Interleave both topics by receive time, as a recorder would write them.
    receive = np.concatenate([imu_receive, joint_receive])
    is_joint = np.concatenate([np.zeros(imu_receive.size, dtype=bool),
                               np.ones(joint_receive.size, dtype=bool)])
    index = np.concatenate([np.arange(imu_receive.size), np.arange(joint_receive.size)])
    order = np.argsort(receive, kind='stable')
    names = recording.joint_names
    with BagWriter(path, storage=storage, version=version, compression=compression) as writer:
        serialize = writer.typestore.serialize_cdr
        writer.add_topic(imu_topic, IMU_TYPE)
        writer.add_topic(joint_topic, JOINT_STATE_TYPE)
        # Serialise one message of each topic with rosbags and patch the rest in bulk (the
        # layout is fixed: one frame_id, one name list); byte-identical to serialising each.
        imu_rows = joint_rows = np.zeros((0, 0), dtype=np.uint8)
        if recording.imu_stamp_ns.size:
            imu_rows = encode_imu(serialize(imu_to_message(
                int(recording.imu_stamp_ns[0]), recording.gyro[0], recording.accel[0], frame,
                gyro_variance, accel_variance, types=types), IMU_TYPE),
                recording.imu_stamp_ns, recording.gyro, recording.accel)
        if recording.joint_stamp_ns.size:
            joint_rows = encode_joint_states(serialize(joint_state_to_message(
                int(recording.joint_stamp_ns[0]), names, recording.joint_positions[0],
                types=types), JOINT_STATE_TYPE), recording.joint_stamp_ns,
                recording.joint_positions)
        imu_data = memoryview(imu_rows.tobytes())
        joint_data = memoryview(joint_rows.tobytes())
        imu_size, joint_size = imu_rows.shape[1], joint_rows.shape[1]
        write = writer.write
        for k, receive_ns, joint in zip(index[order].tolist(), receive[order].tolist(),
                                        is_joint[order].tolist()):
            if joint:
                write(joint_topic, receive_ns, joint_data[k * joint_size:(k + 1) * joint_size])
            else:
                write(imu_topic, receive_ns, imu_data[k * imu_size:(k + 1) * imu_size])
        return writer.counts
