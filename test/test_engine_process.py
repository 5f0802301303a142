"""Engine worker process: same screws as in-process, errors carried back, timeouts, recycling."""

from __future__ import annotations

import os
from pathlib import Path
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from screw_calib.core.errors import DataError, EngineError
from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.live import (
    engine_from_identify, EngineProcess, EngineProcessConfig, feed_recording, LiveArcDetector,
    LiveConfig, read_frame, write_frame)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig


@pytest.fixture(scope='module')
def groups() -> list:
    model, base = ranger_mark1()
    protocol = ArcProtocol(repeats=2, periods_s=(0.5, 1.0), rest_s=0.3, hold_s=0.1,
                           settle_s=1.0)
    plan = plan_calibration(model.home, protocol, joints=[0, 1])
    recording = simulate_recording(model, gravity_in_reference(base), plan,
                                   ImuNoiseProfile.bmi088(1),
                                   SimulationConfig(imu_rate_hz=1000, joint_rate_hz=500, seed=3))
    detector = LiveArcDetector(LiveConfig(joint_names=model.names,
                                          home=tuple(model.home.tolist())))
    found = feed_recording(detector, recording)
    assert [g.joint_name for g in found] == ['joint_1', 'joint_2']
    return found


def alive(pid: int) -> bool:
    """Whether ``pid`` is a running (not zombie) process."""
    try:
        state = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()[0]
    except FileNotFoundError:
        return False
    return state != 'Z'


def test_child_gives_the_in_process_screws(groups: list) -> None:
    in_process = engine_from_identify()
    with EngineProcess() as engine:
        pid = engine.pid
        assert pid is not None and pid != os.getpid()
        for group in groups:
            joint = engine(group.recording, group.joint_name)
            reference = in_process(group.recording, group.joint_name)
            assert joint.name == group.joint_name
            # One BLAS thread in the child, maybe several here: rounding may differ.
            np.testing.assert_allclose(joint.axis, reference.axis, atol=1e-12)
            np.testing.assert_allclose(joint.point, reference.point, atol=1e-12)
        assert engine.pid == pid
    assert engine.pid is None
    assert not alive(pid)


def test_child_is_niced_and_single_threaded(groups: list) -> None:
    with EngineProcess(EngineProcessConfig(niceness=7)) as engine:
        engine(groups[0].recording, groups[0].joint_name)
        fields = Path(f'/proc/{engine.pid}/stat').read_text().rsplit(')', 1)[1].split()
        assert int(fields[16]) == os.nice(0) + 7
        environ = Path(f'/proc/{engine.pid}/environ').read_bytes().split(b'\0')
        assert b'OPENBLAS_NUM_THREADS=1' in environ
        # Its own process group and session: a terminal's Ctrl-C does not reach it.
        assert int(fields[2]) != os.getpgrp() and int(fields[3]) != os.getsid(0)


def test_the_child_ends_when_its_parent_is_killed() -> None:
    parent = subprocess.Popen(
        [sys.executable, '-c',
         'import sys, time\n'
         'from screw_calib.core.live.engine_process import EngineProcess\n'
         'engine = EngineProcess()\n'
         'print(engine.pid, flush=True)\n'
         'time.sleep(60)\n'],
        stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert alive(child)
    finally:
        parent.kill()
        parent.wait(timeout=10)
    deadline = time.monotonic() + 30.0  # end of stdin, once its own imports are done
    while alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not alive(child), f'engine child {child} outlived its killed parent'


def test_engine_errors_come_back_with_their_type_and_message(groups: list) -> None:
    recording = groups[0].recording
    still = Recording(recording.imu_stamp_ns, recording.gyro, recording.accel,
                      recording.joint_stamp_ns, recording.joint_names,
                      np.repeat(recording.joint_positions[:1], recording.joint_stamp_ns.size,
                                axis=0))
    with EngineProcess() as engine:
        with pytest.raises(DataError) as remote:
            engine(still, 'joint_1')
        with pytest.raises(DataError) as local:
            engine_from_identify()(still, 'joint_1')
        assert type(remote.value) is type(local.value)
        assert str(remote.value) == str(local.value)
        # The child survives an engine error and serves the next window.
        pid = engine.pid
        assert engine(groups[1].recording, 'joint_2').name == 'joint_2'
        assert engine.pid == pid and engine.restarts == 0


def test_a_killed_child_is_replaced_on_the_next_call(groups: list) -> None:
    with EngineProcess() as engine:
        engine(groups[0].recording, 'joint_1')
        first = engine.pid
        os.kill(first, 9)
        deadline = time.monotonic() + 5.0
        while alive(first) and time.monotonic() < deadline:
            time.sleep(0.01)
        joint = engine(groups[1].recording, 'joint_2')
        assert joint.name == 'joint_2'
        assert engine.restarts == 1 and engine.pid != first


def test_timeout_kills_the_child_and_names_the_wait(groups: list) -> None:
    # 10 ms is far shorter than the child's start-up (imports): the wait must give up.
    with EngineProcess(EngineProcessConfig(timeout_s=0.01)) as engine:
        pid = engine.pid
        with pytest.raises(EngineError, match=r'within 0\.01 s'):
            engine(groups[0].recording, 'joint_1')
        assert engine.restarts == 1 and engine.pid is None
        assert not alive(pid)


def test_close_during_a_call_ends_it_at_once(groups: list) -> None:
    engine = EngineProcess()
    outcome: list[BaseException | object] = []

    def call() -> None:
        try:
            outcome.append(engine(groups[1].recording, 'joint_2'))
        except EngineError as err:
            outcome.append(err)

    # The first call waits for the child's imports (a few hundred ms): close meanwhile.
    worker = threading.Thread(target=call)
    worker.start()
    deadline = time.monotonic() + 5.0
    while not engine._lock.locked() and time.monotonic() < deadline:
        time.sleep(0.001)
    pid = engine.pid
    engine.close()
    worker.join(timeout=10.0)
    assert not worker.is_alive()
    assert len(outcome) == 1 and isinstance(outcome[0], EngineError)
    assert not alive(pid)
    with pytest.raises(EngineError, match='closed'):
        engine(groups[0].recording, 'joint_1')


def test_children_are_recycled_after_max_tasks(groups: list) -> None:
    with EngineProcess(EngineProcessConfig(max_tasks=1)) as engine:
        engine(groups[0].recording, 'joint_1')
        engine(groups[1].recording, 'joint_2')
        assert len(engine.child_pids) == 3  # one per task, and the next one already started
        assert len(set(engine.child_pids)) == 3
        assert not any(alive(pid) for pid in list(engine.child_pids)[:2])


def test_config_ranges_are_checked() -> None:
    with pytest.raises(EngineError, match='gravity'):
        EngineProcessConfig(gravity='maybe')
    with pytest.raises(EngineError, match='timeout_s'):
        EngineProcessConfig(timeout_s=0.0)
    with pytest.raises(EngineError, match='niceness'):
        EngineProcessConfig(niceness=25)
    with pytest.raises(EngineError, match='max_tasks'):
        EngineProcessConfig(max_tasks=0)


def test_frames_round_trip_and_bad_lengths_are_refused() -> None:
    read_fd, write_fd = os.pipe()
    write_frame(write_fd, ('ok', np.arange(5)))
    os.write(write_fd, (2**62).to_bytes(8, 'little'))
    os.close(write_fd)
    kind, values = read_frame(read_fd, time.monotonic() + 5.0)
    assert kind == 'ok' and values.tolist() == [0, 1, 2, 3, 4]
    with pytest.raises(EngineError, match='frame of at most'):
        read_frame(read_fd, time.monotonic() + 5.0)
    with pytest.raises(EOFError):
        read_frame(read_fd, time.monotonic() + 5.0)
    os.close(read_fd)


def test_waits_on_a_silent_pipe_end_at_their_deadline() -> None:
    read_fd, write_fd = os.pipe()
    os.set_blocking(write_fd, False)
    try:
        # Far more than a pipe holds (64 KiB here), and nobody reads.
        with pytest.raises(TimeoutError):
            write_frame(write_fd, np.zeros(1_000_000), time.monotonic() + 0.2)
    finally:
        os.close(read_fd)
        os.close(write_fd)
    read_fd, write_fd = os.pipe()
    try:
        # Open but silent: the reader gives up at its deadline.
        with pytest.raises(TimeoutError):
            read_frame(read_fd, time.monotonic() + 0.05)
    finally:
        os.close(read_fd)
        os.close(write_fd)
