"""
Raw (CDR) subscriptions drained in batches, bypassing the executor.

rclpy's executor costs a few hundred microseconds per subscription callback, far too slow for a
1 kHz IMU replayed five times faster than real time. ``RawIntake`` takes messages straight
from the middleware in batches, without an executor and without deserialising them.
"""

from __future__ import annotations

from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from rclpy.qos import ReliabilityPolicy

from screw_calib.nodes.ros.qos import sensor_qos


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
        infos = self._node.get_publishers_info_by_topic(topic)
        if not infos:
            return None
        return all(info.qos_profile.reliability == ReliabilityPolicy.RELIABLE for info in infos)

    def unsubscribe(self, topic: str) -> None:
        """Destroy the subscription of ``topic`` (its queued messages are dropped)."""
        subscription = self._subscriptions.pop(topic, None)
        if subscription is not None:
            self._node.destroy_subscription(subscription)

    def destroy(self) -> None:
        """Destroy the helper node and its subscriptions."""
        self._subscriptions.clear()
        self._node.destroy_node()
