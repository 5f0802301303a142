"""The topics of a bag: listing them for messages, and checking the two a recording needs."""

from __future__ import annotations

from collections.abc import Mapping

from screw_calib.core.errors import BagError
from screw_calib.io.messages import IMU_TYPE, JOINT_STATE_TYPE


def describe_topics(topics: Mapping[str, str]) -> str:
    """
    List a bag's topics for an error message.

    Parameters
    ----------
    topics : mapping of str to str
        Topic name to message type (several types joined by ``', '``).

    Returns
    -------
    str
        ``'topics in the bag: /a (pkg/msg/A), /b (pkg/msg/B)'`` sorted by name, or
        ``'the bag has no topics'``.

    """
    if not topics:
        return 'the bag has no topics'
    return 'topics in the bag: ' + ', '.join(f'{name} ({kind})' for name, kind in
                                             sorted(topics.items()))


def _check_topic(topic: str, msgtype: str, option: str, types: dict[str, set[str]],
                 counts: dict[str, int]) -> None:
    """Raise ``BagError`` unless ``topic`` exists with type ``msgtype`` and has messages."""
    listing = {name: ', '.join(sorted(kinds)) for name, kinds in types.items()}
    if topic not in types:
        same_type = sorted(name for name, kinds in types.items() if msgtype in kinds)
        hint = (f'; {msgtype} topics present: {same_type} (choose one with {option})'
                if same_type else f'; no {msgtype} topic in the bag')
        raise BagError(f'topic {topic!r} not found in the bag; {describe_topics(listing)}{hint}')
    if types[topic] != {msgtype}:
        raise BagError(f'topic {topic!r}: expected type {msgtype}, got {listing[topic]}')
    if counts.get(topic, 0) == 0:
        raise BagError(f'topic {topic!r}: the bag has no messages on it; '
                       f'{describe_topics(listing)}')


def check_topics(imu_topic: str, joint_topic: str, types: dict[str, set[str]],
                 counts: dict[str, int]) -> None:
    """
    Check the IMU and JointState topics of a bag's catalogue.

    Parameters
    ----------
    imu_topic, joint_topic : str
        The requested ``sensor_msgs/msg/Imu`` and ``sensor_msgs/msg/JointState`` topics.
    types : dict of str to set of str
        Message types per topic of the bag.
    counts : dict of str to int
        Messages per topic.

    Raises
    ------
    BagError
        If the two are the same topic, or either is missing, of another type or empty; the
        message lists the bag's topics and the topics of the expected type.

    """
    if imu_topic == joint_topic:
        raise BagError(f'imu_topic and joint_topic: expected different topics, got '
                       f'{imu_topic!r} twice')
    _check_topic(imu_topic, IMU_TYPE, '--imu-topic', types, counts)
    _check_topic(joint_topic, JOINT_STATE_TYPE, '--joint-topic', types, counts)
