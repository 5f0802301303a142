"""QoS profiles of the package's topics: sensor data, latched results, commands."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Depth of sensor-topic queues: 1 s of a 1 kHz IMU, so a busy reader loses nothing.
SENSOR_QUEUE_DEPTH = 1000


def sensor_qos(depth: int = SENSOR_QUEUE_DEPTH, reliable: bool = False) -> QoSProfile:
    """
    Sensor-data QoS (best effort, volatile) with a deep keep-last queue.

    ``reliable=True`` gives the same queue with reliable delivery: a reliable publisher still
    serves best-effort (sensor-data) subscribers, and a reliable subscriber (the recorder)
    gets every sample retransmitted that a busy machine would otherwise drop.

    """
    return QoSProfile(depth=int(depth), history=HistoryPolicy.KEEP_LAST,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=DurabilityPolicy.VOLATILE)


def lossless_qos(keep_all: bool = True) -> QoSProfile:
    """
    Reliable, volatile QoS for lossless streams (bag replay and its subscribers).

    ``keep_all=True`` keeps every message until acknowledged (a publish then waits for slow
    reliable readers); ``False`` keeps the last ``SENSOR_QUEUE_DEPTH`` messages.

    """
    return QoSProfile(depth=SENSOR_QUEUE_DEPTH,
                      history=HistoryPolicy.KEEP_ALL if keep_all else HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def latched_qos() -> QoSProfile:
    """Return the result QoS: reliable, transient local, depth 1 (late joiners get the last)."""
    return QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def command_qos() -> QoSProfile:
    """Command QoS (reliable, volatile, depth 10), as joint_trajectory_controller subscribes."""
    return QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)
