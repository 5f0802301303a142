"""Raw messages of chosen topics from any bag storage (sqlite3, compressed MCAP) with rosbags."""

from __future__ import annotations

from pathlib import Path

from screw_calib.core.errors import BagError, ScrewCalibError
from screw_calib.io.decoding import DecodingSink
from screw_calib.io.storage import open_bag
from screw_calib.io.topics import check_topics


def read_with_rosbags(storage: Path, topics: dict[str, str], fast: bool
                      ) -> tuple[dict[str, DecodingSink], dict[str, str]]:
    """
    Check the topics, then read and decode their messages with rosbags' Reader.

    Parameters
    ----------
    storage : Path
        ``resolve_bag_storage`` output.
    topics : dict of str to str
        The IMU topic, then the JointState topic, each with its message type.
    fast : bool
        Decode with the bulk decoders (False: rosbags' generic deserialiser only).

    Returns
    -------
    sinks : dict of str to DecodingSink
        The decoded messages per topic.
    listing : dict of str to str
        Every topic of the bag with its message type(s).

    Raises
    ------
    BagError
        If rosbags cannot open or read the bag, or a topic is missing, mistyped or empty.

    """
    imu_topic, joint_topic = topics
    reader = open_bag(storage)
    try:
        types: dict[str, set[str]] = {}
        counts: dict[str, int] = {}
        for c in reader.connections:
            types.setdefault(c.topic, set()).add(c.msgtype)
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        check_topics(imu_topic, joint_topic, types, counts)
        wanted = [c for c in reader.connections if c.topic in topics]
        sinks = {topic: DecodingSink(msgtype, fast) for topic, msgtype in topics.items()}
        try:
            for connection, _, raw in reader.messages(connections=wanted):
                sinks[connection.topic].append(raw)
        except ScrewCalibError:
            raise
        except Exception as err:  # rosbags' storage readers raise many types on bad data
            raise BagError(f'bag {storage}: cannot read messages ({type(err).__name__}: '
                           f'{err}); is it truncated or corrupt?') from err
    finally:
        reader.close()
    return sinks, {topic: ', '.join(sorted(kinds)) for topic, kinds in types.items()}
