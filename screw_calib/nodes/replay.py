"""
Replay a recorded rosbag2 folder (MCAP or sqlite3) on its topics, with its timing.

``replay BAG [--rate R] [--topics T ...] [--clock]`` publishes the bag's ``sensor_msgs/Imu``
and ``sensor_msgs/JointState`` messages (or the ``--topics`` given) as they were recorded:

- Messages are sent as the raw CDR stored in the bag (``Publisher.publish(bytes)``), never
  deserialised, so header stamps and values arrive bit for bit.
- Timing: the bag's receive timestamps (as ``ros2 bag play``), scaled by ``R`` (2 = twice as
  fast); ``R = 0``: as fast as the subscribers keep up.
- QoS: reliable publishers. With ``R > 0`` they keep the last 1000 messages per topic (a
  reliable subscriber that keeps up loses nothing; one that falls more than its queue behind
  may). With ``R = 0`` they keep all: a publish blocks while DDS holds too many messages not
  yet acknowledged by the reliable subscribers (a refused publish is retried up to
  ``--wait-timeout``), so a reliable keep-all subscriber (``identifier --reliable``) gets
  every message however slow it is. A reliable keep-last subscriber acknowledges on arrival
  and may drop from its own queue if it falls more than its depth behind. Best-effort
  (sensor-data) subscribers get no delivery guarantee at any rate.
- Speed at ``R = 0`` (loopback profile, 2 shared cores, measured with the replay alone
  publishing about 60 000 messages/s): the subscriber sets the pace. Sample bag (8252
  messages): live identifier 3.0 s, a Python keep-all subscriber with one executor callback
  per message 2.4-4.5 s. The final acknowledgement wait ends with a periodic DDS heartbeat:
  with Fast DDS's default period (3 s) it took 1.5-2.6 s, with the 100 ms the project's
  profile sets 0.1-1.2 s. A 100 s, 1 kHz bag (126 002 messages) into ``identifier --live
  --reliable``: 17.6 s with 3 s heartbeats, 10.5 s with 100 ms. With 3 s heartbeats the
  same sample bag 8 times over (66 016 messages) took 78-90 s (740-840 messages/s, stalls up
  to 1.9 s) into the per-callback subscriber, seemingly because once a slow subscriber's
  queue is full the repairs wait for heartbeats. Waiting for acknowledgements between
  windows of messages pays that heartbeat every window: measured 143 messages/s with
  256-message windows, 343 with 1024, 917 with 1000-message windows over a transient-local
  keep-last queue (3 s heartbeats), so it is not used.
- At the end the replay waits until every reliable subscriber acknowledged everything.
- ``--clock`` drives ``/clock`` from the bag timestamps so ``use_sim_time`` nodes follow.

Memory stays bounded: the bag is streamed message by message.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
import sys
import time
from typing import Any

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from screw_calib.core.constants import NS_PER_S
from screw_calib.core.errors import (
    BagError, DeliveryError, exit_code_for, exit_code_help, ExitCode, HelpFormatter,
    ScrewCalibError, UsageError)
from screw_calib.io import (
    describe_topics, IMU_TYPE, JOINT_STATE_TYPE, open_bag, rclpy_message_types, time_from_stamp_ns)
from screw_calib.nodes.ros import lossless_qos, parse_cli

DEFAULT_TYPES = (IMU_TYPE, JOINT_STATE_TYPE)
#: A sleep shorter than this is not worth it: publish now [s].
MIN_SLEEP_S = 2e-4


@dataclass(frozen=True)
class ReplayOptions:
    """
    What and how to replay.

    Attributes
    ----------
    bag : Path
        rosbag2 folder (or a single .mcap/.db3 file).
    rate : float
        Time scale (1 = recorded speed); 0 = as fast as reliable subscribers acknowledge.
    topics : tuple of str
        Topics to publish; empty: every Imu and JointState topic of the bag.
    clock : bool
        Publish ``/clock`` from the bag timestamps.
    clock_rate_hz : float
        ``/clock`` messages per second of bag time.
    wait_subscribers : int
        Subscribers each topic must have before the replay starts.
    wait_timeout_s : float
        Longest wait for subscribers, and for acknowledgements at ``rate = 0`` [s].
    start_delay_s : float
        Pause after the publishers are created, for discovery [s].

    """

    bag: Path
    rate: float = 1.0
    topics: tuple[str, ...] = ()
    clock: bool = False
    clock_rate_hz: float = 100.0
    wait_subscribers: int = 0
    wait_timeout_s: float = 30.0
    start_delay_s: float = 0.5

    def __post_init__(self) -> None:
        """Check the ranges; errors name the option."""
        if not (self.rate >= 0.0 and self.rate < float('inf')):
            raise UsageError(f'--rate: expected a finite number >= 0, got {self.rate}')
        if not self.clock_rate_hz > 0.0:
            raise UsageError(f'--clock-rate: expected > 0 Hz, got {self.clock_rate_hz}')
        if self.wait_subscribers < 0 or self.wait_timeout_s <= 0.0 or self.start_delay_s < 0.0:
            raise UsageError('--wait-subscribers >= 0, --wait-timeout > 0 and --start-delay >= 0 '
                             f'expected, got {self.wait_subscribers}, {self.wait_timeout_s}, '
                             f'{self.start_delay_s}')


@dataclass
class ReplayStats:
    """
    What a replay did.

    Attributes
    ----------
    published : dict of str to int
        Messages published per topic.
    bag_span_s : float
        Bag time from the first to the last published message [s].
    wall_s : float
        Wall time from the first message to the end of the acknowledgement wait [s].
    acknowledged : bool
        Every reliable subscriber acknowledged every message within ``wait_timeout_s``.
    retries : int
        Publishes refused by DDS (full keep-all queue) and retried.
    ack_wait_s : float
        Part of ``wall_s`` spent in the final acknowledgement wait [s].

    """

    published: dict[str, int]
    bag_span_s: float
    wall_s: float
    acknowledged: bool
    retries: int = 0
    ack_wait_s: float = 0.0


class ReplayNode(Node):
    """
    Publishes a bag's messages on their topics (see the module docstring).

    Parameters
    ----------
    options : ReplayOptions
        What to replay and how.
    **kwargs
        Passed to ``rclpy.node.Node``.

    Raises
    ------
    BagError
        Missing, unreadable or corrupt bag; a requested topic not in it; no Imu/JointState.

    """

    def __init__(self, options: ReplayOptions, **kwargs: Any) -> None:
        """Open the bag and create one publisher per replayed topic."""
        self.reader = open_bag(options.bag)
        super().__init__('replay', **kwargs)
        self.options = options
        topics = {c.topic: c.msgtype for c in self.reader.connections}
        if options.topics:
            missing = [t for t in options.topics if t not in topics]
            if missing:
                self.reader.close()
                raise BagError(f'--topics: {missing} not found in the bag {options.bag}; '
                               f'{describe_topics(topics)}')
            chosen = {t: topics[t] for t in options.topics}
        else:
            chosen = {t: kind for t, kind in topics.items() if kind in DEFAULT_TYPES}
            if not chosen:
                self.reader.close()
                raise BagError(f'bag {options.bag}: expected {" or ".join(DEFAULT_TYPES)} '
                               f'topics, got none; {describe_topics(topics)}')
        qos = lossless_qos(keep_all=options.rate == 0.0)
        self.publishers_by_topic = {
            topic: self.create_publisher(rclpy_message_types(kind), topic, qos)
            for topic, kind in sorted(chosen.items())}
        self.connections = [c for c in self.reader.connections if c.topic in chosen]
        self.clock_pub = None
        if options.clock:
            self.clock_pub = self.create_publisher(Clock, '/clock', 10)

    def _wait_for_subscribers(self) -> None:
        needed = self.options.wait_subscribers
        if needed <= 0:
            return
        deadline = time.monotonic() + self.options.wait_timeout_s
        while True:
            short = {t: p.get_subscription_count() for t, p in self.publishers_by_topic.items()
                     if p.get_subscription_count() < needed}
            if not short:
                return
            if time.monotonic() > deadline:
                raise DeliveryError(f'--wait-subscribers {needed}: after '
                                    f'{self.options.wait_timeout_s:g} s only {short} '
                                    'subscribers')
            time.sleep(0.02)

    def _wait_acked(self) -> bool:
        timeout = Duration(nanoseconds=int(self.options.wait_timeout_s * NS_PER_S))
        return all(p.wait_for_all_acked(timeout) for p in self.publishers_by_topic.values())

    def _publish_clock(self, stamp_ns: int) -> None:
        self.clock_pub.publish(Clock(clock=time_from_stamp_ns(stamp_ns)))

    def play(self) -> ReplayStats:
        """
        Publish every selected message; return counts and timing.

        Raises
        ------
        BagError
            If the bag cannot be read to the end.
        DeliveryError
            If subscribers do not show up (with ``wait_subscribers``) or accept nothing for
            ``wait_timeout_s``.

        """
        options = self.options
        self._wait_for_subscribers()
        time.sleep(options.start_delay_s)
        counts = {topic: 0 for topic in self.publishers_by_topic}
        publishers = [(c, self.publishers_by_topic[c.topic]) for c in self.connections]
        by_id = {id(c): p for c, p in publishers}
        clock_step_ns = int(NS_PER_S / options.clock_rate_hz)
        next_clock_ns = None
        first_ns = last_ns = None
        wall_start = time.monotonic()
        self.retries = 0
        context = self.context
        try:
            for connection, stamp_ns, raw in self.reader.messages(connections=self.connections):
                if not context.ok():
                    break
                if first_ns is None:
                    first_ns = stamp_ns
                    wall_start = time.monotonic()
                last_ns = stamp_ns
                if options.rate > 0.0:
                    due = wall_start + (stamp_ns - first_ns) / NS_PER_S / options.rate
                    ahead = due - time.monotonic()
                    if ahead > MIN_SLEEP_S:
                        time.sleep(ahead)
                if self.clock_pub is not None and (next_clock_ns is None
                                                   or stamp_ns >= next_clock_ns):
                    self._publish_clock(stamp_ns)
                    next_clock_ns = stamp_ns + clock_step_ns
                self._publish(by_id[id(connection)], bytes(raw), connection.topic)
                counts[connection.topic] += 1
        except ScrewCalibError:
            raise
        except Exception as err:  # rosbags' storage readers raise many types on corrupt data
            raise BagError(f'bag {options.bag}: cannot read messages ({type(err).__name__}: '
                           f'{err}); is it truncated or corrupt?') from err
        if self.clock_pub is not None and last_ns is not None:
            self._publish_clock(last_ns)
        ack_start = time.monotonic()
        acknowledged = context.ok() and self._wait_acked()
        end = time.monotonic()
        span = 0.0 if first_ns is None else (last_ns - first_ns) / NS_PER_S
        return ReplayStats(counts, span, end - wall_start, acknowledged, self.retries,
                           end - ack_start)

    def _publish(self, publisher: Any, raw: bytes, topic: str) -> None:
        """Publish, retrying while a reliable subscriber's full queue makes DDS refuse it."""
        deadline = None
        while True:
            try:
                publisher.publish(raw)
                return
            except rclpy_implementation.RCLError as err:
                now = time.monotonic()
                deadline = deadline or now + self.options.wait_timeout_s
                if now > deadline or not self.context.ok():
                    raise DeliveryError(f'{topic}: subscribers accepted nothing for '
                                        f'{self.options.wait_timeout_s:g} s ({err})') from err
                self.retries += 1
                time.sleep(0.001)

    def destroy_node(self) -> None:
        """Close the bag, then destroy the node."""
        self.reader.close()
        super().destroy_node()


#: Exit codes of ``replay``.
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.BAG, ExitCode.NOT_DELIVERED,
              ExitCode.INTERRUPTED, ExitCode.INTERNAL)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options."""
    parser = argparse.ArgumentParser(
        prog='replay', formatter_class=HelpFormatter,
        description="Publish a rosbag2 folder's Imu and JointState messages (raw CDR, header "
                    'stamps untouched) on their topics with their recorded timing.',
        epilog=exit_code_help(EXIT_CODES, {
            ExitCode.OK: 'the whole bag published and acknowledged by the reliable '
                         'subscribers'}))
    parser.add_argument('bag', type=Path, help='rosbag2 folder (MCAP or sqlite3)')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='time scale: 1 = recorded speed, 2 = twice as fast, 0 = as fast as '
                             'the subscribers keep up (default 1)')
    parser.add_argument('--topics', nargs='+', default=[],
                        help='topics to publish (default: every Imu and JointState topic)')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the bag timestamps (for use_sim_time nodes)')
    parser.add_argument('--clock-rate', type=float, default=100.0,
                        help='/clock messages per second of bag time (default 100)')
    parser.add_argument('--wait-subscribers', type=int, default=0,
                        help='subscribers every topic needs before starting (default 0)')
    parser.add_argument('--wait-timeout', type=float, default=30.0,
                        help='longest wait for subscribers / acknowledgements [s] (default 30)')
    parser.add_argument('--start-delay', type=float, default=0.5,
                        help='pause for discovery before the first message [s] (default 0.5)')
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
    parser = build_parser()
    parsed = parse_cli(parser, argv)
    try:
        options = ReplayOptions(bag=parsed.bag, rate=parsed.rate, topics=tuple(parsed.topics),
                                clock=parsed.clock, clock_rate_hz=parsed.clock_rate,
                                wait_subscribers=parsed.wait_subscribers,
                                wait_timeout_s=parsed.wait_timeout,
                                start_delay_s=parsed.start_delay)
    except UsageError as err:
        parser.error(str(err))
    rclpy.init(args=argv)
    node = None
    code = ExitCode.OK
    try:
        node = ReplayNode(options)
        stats = node.play()
        listing = ', '.join(f'{topic}: {count}' for topic, count in stats.published.items())
        print(f'replay: published {listing} ({stats.bag_span_s:.2f} s of bag in '
              f'{stats.wall_s:.2f} s, of which {stats.ack_wait_s:.2f} s waiting for '
              f'acknowledgements; {stats.retries} publish retries)')
        if not stats.acknowledged:
            print('replay: error: not every message was acknowledged by the subscribers',
                  file=sys.stderr)
            code = ExitCode.NOT_DELIVERED
    except (KeyboardInterrupt, ExternalShutdownException):
        code = ExitCode.INTERRUPTED
    except ScrewCalibError as err:
        print(f'replay: error: {err}', file=sys.stderr)
        code = exit_code_for(err)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
