"""
Utilities shared by the screw_calib nodes: QoS, parameters, argv, shutdown, fast raw topics.

Everything here is a thin layer over rclpy; the numerics live in ``screw_calib.core``.

Why the raw-topic helpers exist: rclpy's executor costs a few hundred microseconds per
subscription callback, far too slow for a 1 kHz IMU replayed five times faster than real time.
``RawIntake`` takes messages straight from the middleware in batches (no executor, no
deserialisation), and ``CdrBatchSerializer`` builds CDR bytes of many messages with numpy by
patching a serialised template, which ``Publisher.publish(bytes)`` sends unchanged.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from dataclasses import dataclass
import os
from pathlib import Path
import struct
from typing import Any

import numpy as np

from screw_calib.core.constants import NS_PER_S, split_stamp_ns, stamp_ns

ROS_PACKAGE = 'screw_calib'

#: Depth of sensor-topic queues: 1 s of a 1 kHz IMU, so a busy reader loses nothing.
SENSOR_QUEUE_DEPTH = 1000

IMU_TOPIC = '/imu/data_raw'
JOINT_STATES_TOPIC = '/joint_states'
TRAJECTORY_TOPIC = '/joint_trajectory_controller/joint_trajectory'


# --- QoS ---------------------------------------------------------------------------------------

def sensor_qos(depth: int = SENSOR_QUEUE_DEPTH, reliable: bool = False) -> Any:
    """
    Sensor-data QoS (best effort, volatile) with a deep keep-last queue.

    ``reliable=True`` gives the same queue with reliable delivery: a reliable publisher still
    serves best-effort (sensor-data) subscribers, and a reliable subscriber (the recorder)
    gets every sample retransmitted that a busy machine would otherwise drop.

    """
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=int(depth), history=HistoryPolicy.KEEP_LAST,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> Any:
    """Return the result QoS: reliable, transient local, depth 1 (late joiners get the last)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def command_qos() -> Any:
    """Command QoS (reliable, volatile, depth 10), as joint_trajectory_controller subscribes."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


# --- parameters --------------------------------------------------------------------------------

@dataclass(frozen=True)
class ParameterSpec:
    """
    One ROS parameter: name, default, description and optional numeric range.

    Attributes
    ----------
    name : str
        Parameter name.
    default : Any
        Default value; its type fixes the parameter type (use a list of floats for arrays).
    description : str
        What the parameter means, with units.
    low, high : float or None
        Inclusive range for numbers (also checked element-wise for number lists).
    array_type : str
        For an empty-list default: ``'double'`` or ``'string'`` (the element type ROS cannot
        infer from ``[]``).

    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    array_type: str = 'double'


def declare_parameters(node: Any, specs: Sequence[ParameterSpec]) -> dict[str, Any]:
    """
    Declare parameters with descriptors and return their values, checked against the ranges.

    Raises
    ------
    ValueError
        If a value is outside its range (message names the parameter, expected vs got).

    """
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    values: dict[str, Any] = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description)
        scalar = isinstance(spec.default, (int, float)) and not isinstance(spec.default, bool)
        if scalar and (spec.low is not None or spec.high is not None):
            low = -np.inf if spec.low is None else spec.low
            high = np.inf if spec.high is None else spec.high
            if isinstance(spec.default, int):
                descriptor.integer_range = [IntegerRange(
                    from_value=int(max(low, -2**62)), to_value=int(min(high, 2**62)), step=0)]
            else:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(low), to_value=float(high), step=0.0)]
        if isinstance(spec.default, list) and not spec.default:
            from rclpy.parameter import Parameter

            kind = (Parameter.Type.STRING_ARRAY if spec.array_type == 'string'
                    else Parameter.Type.DOUBLE_ARRAY)
            node.declare_parameter(spec.name, kind, descriptor)
        else:
            node.declare_parameter(spec.name, spec.default, descriptor)
        value = node.get_parameter_or(spec.name, None).value
        if value is None:
            value = []
        elif isinstance(spec.default, list):
            value = list(value)
        values[spec.name] = value
        numbers = value if isinstance(value, (list, tuple)) else [value]
        for number in numbers:
            if isinstance(number, bool) or not isinstance(number, (int, float)):
                continue
            if (spec.low is not None and number < spec.low) or (
                    spec.high is not None and number > spec.high):
                raise ValueError(f'parameter {spec.name}: expected values in '
                                 f'[{spec.low}, {spec.high}], got {value!r}')
    return values


def overrides_list(overrides: dict[str, Any]) -> list[Any]:
    """``rclpy.parameter.Parameter`` overrides (they win over parameter files and defaults)."""
    from rclpy.parameter import Parameter

    return [Parameter(name, value=value) for name, value in overrides.items()]


def float_list(value: Any, name: str, size: int | None = None) -> list[float]:
    """Return a parameter holding a list of numbers as floats, optionally of a fixed length."""
    try:
        items = [float(v) for v in value]
    except (TypeError, ValueError) as err:
        raise ValueError(f'parameter {name}: expected a list of numbers, got {value!r}') from err
    if size is not None and len(items) != size:
        raise ValueError(f'parameter {name}: expected {size} numbers, got {len(items)}')
    return items


# --- argv and configuration files --------------------------------------------------------------

def config_path(filename: str) -> Path:
    """Installed (colcon share/) or source-tree path of ``config/<filename>``."""
    try:
        from ament_index_python.packages import get_package_share_directory

        candidate = Path(get_package_share_directory(ROS_PACKAGE)) / 'config' / filename
        if candidate.is_file():
            return candidate
    except (ImportError, LookupError, ValueError, OSError):
        pass
    return Path(__file__).resolve().parents[2] / 'config' / filename


def ros_argv(argv: Sequence[str], config_file: str | None) -> list[str]:
    """
    Argument vector for ``rclpy.init`` with the default parameter file loaded first.

    The default file comes in its own ``--ros-args`` block before the user's arguments, so any
    ``--params-file`` or ``-p name:=value`` the user gives overrides it.

    """
    args = list(argv)
    if config_file is None:
        return args
    path = config_path(config_file)
    if not path.is_file():
        return args
    return args[:1] + ['--ros-args', '--params-file', str(path), '--'] + args[1:]


def parse_cli(parser: argparse.ArgumentParser, argv: Sequence[str]) -> argparse.Namespace:
    """
    Parse the non-ROS arguments of ``argv`` (full vector incl. program name).

    ROS-style ``name:=value`` arguments outside ``--ros-args`` are left to ROS (``mock:=true``
    is handled by the caller).

    """
    from rclpy.utilities import remove_ros_args

    # name:=value outside --ros-args is ROS's deprecated remap syntax; keep it away from rcl's
    # parser (it warns) and from argparse (the caller reads the ones it knows), unless it is the
    # value of an option (``--mock-param imu_profile:=consumer``).
    valued = {flag for action in parser._actions if action.nargs != 0
              for flag in action.option_strings}
    ros_items = _ros_block_items(argv)
    args: list[str] = []
    protected: dict[str, str] = {}
    for k, item in enumerate(argv):
        if ':=' in item and item not in ros_items:
            if not ((k > 0 and argv[k - 1] in valued) or item.split('=', 1)[0] in valued):
                continue
            # An option's value: hidden from rcl, which would take it for a remap rule.
            placeholder = f'__screw_calib_value_{k}__'
            protected[placeholder] = item
            item = placeholder
        args.append(item)
    rest = [protected.get(a, a) for a in remove_ros_args(args)[1:]]
    return parser.parse_args(rest)


def _ros_block_items(argv: Sequence[str]) -> set[str]:
    """Return the arguments inside ``--ros-args ... [--]`` blocks."""
    inside = False
    items = set()
    for item in argv:
        if item == '--ros-args':
            inside = True
        elif item == '--' and inside:
            inside = False
        elif inside:
            items.add(item)
    return items


def check_dds_environment(prog: str) -> None:
    """
    Refuse to start a node without the project's loopback DDS profile when asked to enforce it.

    Only enforced when ``SCREW_CALIB_REQUIRE_LOOPBACK=1`` (tests and demos set it); a user on a
    real robot network runs with their own DDS set-up.

    """
    if os.environ.get('SCREW_CALIB_REQUIRE_LOOPBACK') != '1':
        return
    profile = os.environ.get('FASTRTPS_DEFAULT_PROFILES_FILE', '')
    if not profile or not Path(profile).is_file():
        raise SystemExit(f'{prog}: FASTRTPS_DEFAULT_PROFILES_FILE must name the loopback '
                         f'profile, got {profile!r}')


class ShutdownRequest:
    """
    SIGINT/SIGTERM handlers that ask for an orderly stop instead of killing the context.

    rclpy's own handlers shut the context down at once, after which queued messages can no
    longer be taken; these only set a flag (and remember the signal), so the owner finishes its
    work (drain, close the bag, hold the arm) while the middleware is still up, then shuts down.
    A second signal falls back to the default behaviour (KeyboardInterrupt / termination).

    """

    def __init__(self) -> None:
        """Install the handlers (main thread only)."""
        import signal
        import threading

        self.event = threading.Event()
        self.signal_name = ''
        self._previous = {}
        for number in (signal.SIGINT, signal.SIGTERM):
            self._previous[number] = signal.signal(number, self._handle)

    def _handle(self, number: int, _frame: Any) -> None:
        import signal

        if self.event.is_set():
            signal.signal(number, self._previous.get(number, signal.SIG_DFL))
            if number == signal.SIGINT:
                raise KeyboardInterrupt
            signal.raise_signal(number)
            return
        self.signal_name = signal.Signals(number).name
        self.event.set()

    @property
    def requested(self) -> bool:
        """Return True once a signal arrived."""
        return self.event.is_set()

    def restore(self) -> None:
        """Put the previous handlers back."""
        import signal

        for number, handler in self._previous.items():
            signal.signal(number, handler)


def init_rclpy(argv: Sequence[str], config_file: str | None) -> ShutdownRequest:
    """``rclpy.init`` with the default parameter file and the orderly-shutdown signal handlers."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=ros_argv(argv, config_file),
               signal_handler_options=SignalHandlerOptions.NO)
    return ShutdownRequest()


def run_node(node_factory: Callable[[], Any], argv: Sequence[str],
             config_file: str | None) -> int:
    """
    Init rclpy, build the node, spin it until SIGINT/SIGTERM, and shut down the Jazzy way.

    ``try/except (KeyboardInterrupt, ExternalShutdownException)/finally`` as in ros2/demos.
    A signal sets a flag (``ShutdownRequest``); the spin loop then ends and the node is
    destroyed (its ``destroy_node`` drains and closes files) while the middleware is still
    up, then rclpy is shut down.

    Returns
    -------
    int
        The node's ``exit_code`` attribute if it sets one, else 0.

    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    shutdown = init_rclpy(argv, config_file)
    node = None
    code = 0
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not shutdown.requested and not getattr(node, 'done', False):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            code = int(getattr(node, 'exit_code', 0) or 0)
            node.destroy_node()
        rclpy.try_shutdown()
        shutdown.restore()
    return code


# --- executor spun in a background thread ------------------------------------------------------

#: Longest wait for the spin thread and for callbacks already handed to worker threads [s].
CALLBACK_DRAIN_TIMEOUT_S = 5.0


class BackgroundExecutor:
    """
    An rclpy executor spun in a thread, stopped so that no callback outlives it.

    rclpy 7.1 (Jazzy) ``Executor.shutdown`` does not wait for running callbacks (its wait sits
    behind ``if not self._is_shutdown`` right after setting that flag) and destroys the
    executor's guard condition, which every callback handler triggers after taking its
    message and which ``wait_for_ready_callbacks`` puts in every wait set. Called from another
    thread while ``spin`` runs, a callback still queued in a worker pool (``/clock`` under
    ``use_sim_time``, the recorder's drain timer, parameter services) then fails with
    ``InvalidHandle: cannot use Destroyable because destruction was requested``; the spin loop
    has ended, so nobody retrieves that exception and rclpy prints ``The following exception
    was never retrieved`` when the task is collected; and the spin thread itself can die on
    the destroyed guard (or the guard set to None) with a traceback. ``stop`` therefore ends
    the spin loop first (no new callbacks), joins the spin thread (a single-threaded executor
    runs its callbacks there), waits for the callbacks already handed to a worker pool,
    reports any that failed, and only then shuts the executor down; the caller destroys the
    nodes after.

    Parameters
    ----------
    num_threads : int
        1: a ``SingleThreadedExecutor`` (callbacks run in the spin thread, in order);
        more: a ``MultiThreadedExecutor`` with that many worker threads.
    context : rclpy.context.Context, optional
        Context of the executor (default context).
    prog : str
        Program name that prefixes the messages ``stop`` prints on stderr.

    Raises
    ------
    ValueError
        If ``num_threads`` is below 1.

    """

    def __init__(self, num_threads: int = 1, context: Any = None,
                 prog: str = ROS_PACKAGE) -> None:
        """Create the executor (rclpy must be initialised)."""
        import threading

        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor

        if int(num_threads) < 1:
            raise ValueError(f'num_threads: expected 1 or more, got {num_threads}')
        if int(num_threads) == 1:
            self.executor: Any = SingleThreadedExecutor(context=context)
        else:
            self.executor = MultiThreadedExecutor(num_threads=int(num_threads), context=context)
        self.prog = prog
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def add_node(self, node: Any) -> None:
        """Let the executor run ``node``'s callbacks."""
        self.executor.add_node(node)

    def start(self) -> None:
        """Spin in a daemon thread until ``stop`` (or the context shuts down)."""
        import threading

        from rclpy.executors import ExternalShutdownException

        def spin() -> None:
            try:
                while not self._stop.is_set() and self.executor.context.ok():
                    self.executor.spin_once(timeout_sec=0.1)
            except (ExternalShutdownException, KeyboardInterrupt):
                pass

        self._thread = threading.Thread(target=spin, name='ros-executor', daemon=True)
        self._thread.start()

    def stop(self, timeout_s: float = CALLBACK_DRAIN_TIMEOUT_S) -> None:
        """
        End the spin loop, wait for the callbacks in flight, then shut the executor down.

        Parameters
        ----------
        timeout_s : float
            Longest wait for the spin thread and, separately, for the callbacks in flight [s].

        """
        import sys
        import time

        self._stop.set()
        self.executor.wake()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                print(f'{self.prog}: the ROS executor thread still runs a callback after '
                      f'{timeout_s:g} s; shutting the executor down anyway', file=sys.stderr)
        # Handlers handed to a worker pool (rclpy keeps them in ``_futures`` until the next
        # spin_once, which will not come): let them finish while the guard and nodes exist.
        handed: list[Any] = list(getattr(self.executor, '_futures', ()))
        deadline = time.monotonic() + timeout_s
        while not all(task.done() for task in handed) and time.monotonic() < deadline:
            time.sleep(0.005)
        for task in handed:
            if task.done() and task.exception() is not None:
                print(f'{self.prog}: a ROS callback failed: {task.exception()!r}',
                      file=sys.stderr)
        pool = getattr(self.executor, '_executor', None)
        if pool is not None:
            pool.shutdown(wait=False)
        self.executor.shutdown(timeout_sec=timeout_s)


# --- stamps ------------------------------------------------------------------------------------

def stamp_ns_from_cdr(raw: bytes) -> int:
    """
    Header stamp [ns] of a serialised message whose first field is ``std_msgs/Header``.

    Reads the CDR encapsulation (byte 1: 0 big endian, 1 little endian) then
    ``int32 sec, uint32 nanosec``.

    """
    if len(raw) < 12:
        raise ValueError(f'raw message: expected at least 12 bytes of CDR, got {len(raw)}')
    endian = '<' if raw[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(endian + 'iI', raw, 4)
    return stamp_ns(sec, nanosec)


def time_msg(stamp_ns: int) -> Any:
    """``builtin_interfaces/Time`` of a nanosecond stamp."""
    from builtin_interfaces.msg import Time

    sec, nanosec = split_stamp_ns(stamp_ns)
    return Time(sec=sec, nanosec=nanosec)


# --- fast raw subscription ---------------------------------------------------------------------

class RawIntake:
    """
    Raw (CDR) subscriptions drained in batches, bypassing the executor.

    The subscriptions live on a private helper node that is never added to an executor, so no
    callback runs per message; ``drain`` takes everything queued in the middleware.

    Parameters
    ----------
    node_name : str
        Name of the private helper node.
    context : rclpy.context.Context, optional
        Context to create it in (default context).

    """

    def __init__(self, node_name: str, context: Any = None) -> None:
        """Create the helper node."""
        from rclpy.node import Node

        self._node = Node(node_name, context=context, start_parameter_services=False)
        self._subscriptions: dict[str, Any] = {}

    def subscribe(self, topic: str, msg_type: Any, qos: Any = None) -> None:
        """Subscribe to ``topic`` with raw CDR delivery (sensor-data QoS by default)."""
        self._subscriptions[topic] = self._node.create_subscription(
            msg_type, topic, lambda _msg: None, sensor_qos() if qos is None else qos, raw=True)

    def drain(self, topic: str, limit: int = 100_000) -> list[tuple[bytes, int]]:
        """
        Take every queued message of ``topic``.

        Returns
        -------
        list of (bytes, int)
            CDR bytes and the middleware receive time [ns, system clock] of each message.

        """
        from rclpy._rclpy_pybind11 import InvalidHandle

        subscription = self._subscriptions[topic]
        taken: list[tuple[bytes, int]] = []
        try:
            with subscription.handle:
                while len(taken) < limit:
                    result = subscription.handle.take_message(subscription.msg_type, True)
                    if result is None:
                        break
                    raw, info = result
                    taken.append((raw, int(info.get('received_timestamp', 0))))
        except InvalidHandle:
            pass
        return taken

    def publishers_reliable(self, topic: str) -> bool | None:
        """Tell whether every publisher of ``topic`` is reliable (None: no publisher)."""
        from rclpy.qos import ReliabilityPolicy

        infos = self._node.get_publishers_info_by_topic(topic)
        if not infos:
            return None
        return all(info.qos_profile.reliability == ReliabilityPolicy.RELIABLE for info in infos)

    def unsubscribe(self, topic: str) -> None:
        """Destroy the subscription of ``topic`` (its queued messages are dropped)."""
        subscription = self._subscriptions.pop(topic, None)
        if subscription is not None:
            self._node.destroy_subscription(subscription)

    def publisher_count(self, topic: str) -> int:
        """Count the publishers matched on ``topic``."""
        return int(self._node.count_publishers(topic))

    def destroy(self) -> None:
        """Destroy the helper node and its subscriptions."""
        self._subscriptions.clear()
        self._node.destroy_node()


# --- fast batch serialisation ------------------------------------------------------------------

class CdrBatchSerializer:
    """
    Serialise many messages of a fixed layout at once by patching a CDR template.

    A template message is serialised once with distinct sentinel doubles in the fields to fill;
    their byte offsets are found in the template, so the layout comes from rclpy's own
    serialiser (alignment included) rather than from hand-written CDR rules.

    Parameters
    ----------
    template : message
        A message with every variable-length field at its final length and every
        ``float_fields`` entry filled with sentinels by ``set_sentinels``.
    set_sentinels : callable
        ``set_sentinels(msg, field, values)`` writes ``values`` (shape (k,)) into ``field``.
    float_fields : dict of str to int
        Field label -> number of float64 values.
    msgtype : str
        ROS type name of ``template`` (e.g. ``'sensor_msgs/msg/Imu'``), used to cut rclpy's
        serialised buffer to the message's true CDR length.

    """

    _STAMP_SENTINEL = (0x12345678, 0x0ABCDEF1)

    def __init__(self, template: Any, set_sentinels: Callable[[Any, str, np.ndarray], None],
                 float_fields: dict[str, int], msgtype: str) -> None:
        """Locate the stamp and float fields in the serialised template."""
        from screw_calib.io import serialize_rclpy_message

        sentinel = 1.0e300
        for index, (label, size) in enumerate(float_fields.items()):
            set_sentinels(template, label, sentinel * (1.0 + 0.001 * (index * 64 + np.arange(
                size) + 1)))
        template.header.stamp.sec, template.header.stamp.nanosec = self._STAMP_SENTINEL
        # rclpy's serialize_message can append bytes past the message (8 after a JointState's
        # empty effort sequence); strict readers such as rosbags reject such recordings.
        raw = serialize_rclpy_message(template, msgtype)
        if raw[1] & 1 != 1:
            raise RuntimeError('CdrBatchSerializer: expected little-endian CDR from rclpy')
        self._template = np.frombuffer(raw, dtype=np.uint8)
        self._offsets: dict[str, int] = {}
        stamp = struct.pack('<iI', *self._STAMP_SENTINEL)
        self._stamp_offset = raw.find(stamp)
        if self._stamp_offset < 0:
            raise RuntimeError('CdrBatchSerializer: header stamp not found in template')
        for index, (label, size) in enumerate(float_fields.items()):
            first = struct.pack('<d', sentinel * (1.0 + 0.001 * (index * 64 + 1)))
            offset = raw.find(first)
            expected = np.asarray(
                sentinel * (1.0 + 0.001 * (index * 64 + np.arange(size) + 1)), '<f8').tobytes()
            if offset < 0 or raw[offset:offset + 8 * size] != expected:
                raise RuntimeError(f'CdrBatchSerializer: field {label} not found in template')
            self._offsets[label] = offset
        self._sizes = dict(float_fields)

    def serialize(self, stamp_ns: np.ndarray, fields: dict[str, np.ndarray]) -> list[bytes]:
        """
        CDR bytes of N messages.

        Parameters
        ----------
        stamp_ns : numpy.ndarray of int64, shape (N,)
            Header stamps [ns].
        fields : dict of str to numpy.ndarray, each shape (N, k)
            Values of the float fields declared at construction.

        Returns
        -------
        list of bytes
            One serialised message per row.

        """
        stamps = np.asarray(stamp_ns, dtype=np.int64)
        count = stamps.shape[0]
        buffer = np.tile(self._template, (count, 1))
        header = np.empty((count, 2), dtype='<u4')
        header[:, 0] = (stamps // NS_PER_S).astype(np.int64).astype('<i4').view('<u4')
        header[:, 1] = (stamps % NS_PER_S).astype('<u4')
        offset = self._stamp_offset
        buffer[:, offset:offset + 8] = header.view(np.uint8).reshape(count, 8)
        for label, values in fields.items():
            size = self._sizes[label]
            array = np.ascontiguousarray(np.asarray(values, dtype='<f8').reshape(count, size))
            offset = self._offsets[label]
            buffer[:, offset:offset + 8 * size] = array.view(np.uint8).reshape(count, 8 * size)
        return [row.tobytes() for row in buffer]


def imu_serializer(frame_id: str, gyro_covariance: np.ndarray,
                   accel_covariance: np.ndarray) -> CdrBatchSerializer:
    """
    Batch serialiser of ``sensor_msgs/Imu`` (REP-145: no orientation, covariance[0] = -1).

    Fields: ``gyro`` (N, 3) [rad/s] and ``accel`` (N, 3) [m/s^2]; covariances (9,) fixed.

    """
    from sensor_msgs.msg import Imu

    msg = Imu()
    msg.header.frame_id = frame_id
    msg.orientation.w = 1.0
    orientation_covariance = np.zeros(9)
    orientation_covariance[0] = -1.0
    msg.orientation_covariance = orientation_covariance
    msg.angular_velocity_covariance = np.asarray(gyro_covariance, dtype=float).reshape(9)
    msg.linear_acceleration_covariance = np.asarray(accel_covariance, dtype=float).reshape(9)

    def fill(message: Any, label: str, values: np.ndarray) -> None:
        target = message.angular_velocity if label == 'gyro' else message.linear_acceleration
        target.x, target.y, target.z = (float(v) for v in values)

    return CdrBatchSerializer(msg, fill, {'gyro': 3, 'accel': 3}, 'sensor_msgs/msg/Imu')


def joint_state_serializer(names: Sequence[str]) -> CdrBatchSerializer:
    """
    Batch serialiser of ``sensor_msgs/JointState`` with position and velocity (no effort).

    Fields: ``position`` (N, n) and ``velocity`` (N, n).

    """
    from sensor_msgs.msg import JointState

    msg = JointState()
    msg.name = [str(name) for name in names]

    def fill(message: Any, label: str, values: np.ndarray) -> None:
        setattr(message, label, [float(v) for v in values])

    return CdrBatchSerializer(msg, fill, {'position': len(names), 'velocity': len(names)},
                              'sensor_msgs/msg/JointState')
