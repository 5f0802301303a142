"""
Recorder: gap counting, and the bag after SIGINT/SIGTERM and ~/save holds every message sent.

The test process publishes known numbers of Imu and JointState messages (reliable, as the mock
arm does) to a recorder subprocess over loopback DDS, then stops it with a signal.
"""

from __future__ import annotations

from pathlib import Path
import signal
import time

from live_support import (bag_counts, mcap_counts, node_env, start, stop, wait_for_text,
                          wait_until)
import numpy as np
import pytest
from rclpy.duration import Duration

from screw_calib.nodes.recorder import TopicStats

NS = 1_000_000_000


def test_gap_counting_uses_the_median_step_and_counts_missing_samples() -> None:
    stats = TopicStats()
    stamps = list(range(0, 60 * 1000, 1000))            # 60 samples, 1 us apart
    stamps += [stamps[-1] + 4000, stamps[-1] + 5000]     # a gap with 3 missing samples
    stamps += [stamps[-1]]                                # a repeated stamp
    stats.update(stamps, gap_factor=1.5)
    assert stats.received == 63 and stats.nominal_step_ns == 1000
    assert (stats.gaps, stats.missing, stats.non_increasing) == (1, 3, 1)


class Publisher:
    """Imu + JointState publishers in their own rclpy context (reliable, sensor-data depth)."""

    def __init__(self) -> None:
        import rclpy
        from sensor_msgs.msg import Imu, JointState

        from screw_calib.io.fast_cdr import ImuBatchEncoder, JointStateBatchEncoder
        from screw_calib.nodes.ros import sensor_qos

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=int(node_env()['ROS_DOMAIN_ID']))
        self.node = rclpy.create_node('test_sensor_publisher', context=self.context)
        qos = sensor_qos(10000, reliable=True)
        self.imu = self.node.create_publisher(Imu, '/imu/data_raw', qos)
        self.joints = self.node.create_publisher(JointState, '/joint_states', qos)
        self.imu_cdr = ImuBatchEncoder('imu_link', np.eye(3) * 1e-6, np.eye(3) * 1e-4)
        self.joint_cdr = JointStateBatchEncoder(['j1', 'j2'])
        self.next_ns = 1_700_000_000 * NS

    def wait_for_subscriber(self, timeout_s: float = 120.0) -> None:
        """Wait until both publishers have matched the recorder's subscriptions."""
        wait_until(lambda: bool(self.imu.get_subscription_count()
                                and self.joints.get_subscription_count()), timeout_s,
                   'the recorder to subscribe to /imu/data_raw and /joint_states')

    def wait_delivered(self, timeout_s: float = 60.0) -> None:
        """
        Wait until the recorder's readers acknowledged every message sent (reliable QoS).

        An acknowledged message is in the reader's queue, which the recorder drains into the
        bag before it closes it, so the bag then holds every message sent.

        """
        for publisher in (self.imu, self.joints):
            assert publisher.wait_for_all_acked(Duration(seconds=timeout_s)), (
                f'{publisher.topic_name}: the recorder did not acknowledge every message '
                f'within {timeout_s:g} s')

    def send(self, seconds: float) -> tuple[int, int]:
        """Publish ``seconds`` of 1 kHz IMU and 250 Hz JointState in 10 ms bursts."""
        rng = np.random.default_rng(0)
        imu_count = joint_count = 0
        for _ in range(int(seconds * 100)):
            stamps = self.next_ns + np.arange(10) * (NS // 1000)
            for raw in self.imu_cdr.encode(stamps, rng.normal(size=(10, 3)),
                                           rng.normal(size=(10, 3))):
                self.imu.publish(raw)
            joint_stamps = stamps[::4]
            for raw in self.joint_cdr.encode(joint_stamps,
                                             rng.normal(size=(joint_stamps.size, 2)),
                                             rng.normal(size=(joint_stamps.size, 2))):
                self.joints.publish(raw)
            imu_count += stamps.size
            joint_count += joint_stamps.size
            self.next_ns += 10 * (NS // 1000)
            time.sleep(0.004)
        return imu_count, joint_count

    def close(self) -> None:
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_signal_leaves_a_readable_bag_with_every_message_sent(tmp_path: Path, sig: int) -> None:
    bag = tmp_path / 'bag'
    log = tmp_path / 'recorder.log'
    recorder = start('screw_calib.nodes.recorder',
                     ['--output', str(bag), '--ros-args', '-p', 'reliability:=reliable'], log)
    publisher = Publisher()
    try:
        wait_for_text(log, 'recording to', 120, recorder)
        publisher.wait_for_subscriber()
        imu_sent, joints_sent = publisher.send(2.0)
        publisher.wait_delivered()
        code = stop(recorder, sig)
    finally:
        publisher.close()
        stop(recorder, signal.SIGKILL)
    assert code == 0, log.read_text(encoding='utf-8')
    expected = {'/imu/data_raw': imu_sent, '/joint_states': joints_sent}
    assert bag_counts(bag) == expected
    assert mcap_counts(bag) == expected
    from screw_calib.io.bag_reader import read_recording

    recording = read_recording(bag, joints=('j1', 'j2'))
    assert recording.imu_stamp_ns[0] == 1_700_000_000 * NS
    assert np.all(np.diff(recording.imu_stamp_ns) == NS // 1000)


def test_save_service_closes_the_bag_and_rotates(tmp_path: Path) -> None:
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    bag = tmp_path / 'bag'
    log = tmp_path / 'recorder.log'
    recorder = start('screw_calib.nodes.recorder',
                     ['--output', str(bag), '--ros-args', '-p', 'reliability:=reliable'], log)
    publisher = Publisher()
    try:
        wait_for_text(log, 'recording to', 120, recorder)
        publisher.wait_for_subscriber()
        first = publisher.send(1.0)
        publisher.wait_delivered()
        client = publisher.node.create_client(Trigger, '/recorder/save')
        assert client.wait_for_service(timeout_sec=10.0)
        future = client.call_async(Trigger.Request())
        executor = SingleThreadedExecutor(context=publisher.context)
        executor.add_node(publisher.node)
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        executor.shutdown()
        response = future.result()
        assert response is not None and response.success, response
        assert f'{first[0]} written' in response.message
        # The first bag is complete and readable while the recorder goes on.
        assert bag_counts(bag) == {'/imu/data_raw': first[0], '/joint_states': first[1]}
        wait_for_text(log, 'bag_1', 10, recorder)      # logged once bag_1 is open
        second = publisher.send(1.0)
        publisher.wait_delivered()
        assert stop(recorder, signal.SIGINT) == 0
    finally:
        publisher.close()
        stop(recorder, signal.SIGKILL)
    assert bag_counts(tmp_path / 'bag_1') == {'/imu/data_raw': second[0],
                                              '/joint_states': second[1]}
