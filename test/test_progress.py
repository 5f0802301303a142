"""The live progress line: drawn on a terminal, silent with --quiet or when not a terminal."""

from __future__ import annotations

import fcntl
import io
import os
from pathlib import Path
import pty
import select
import struct
import subprocess
import sys
import termios
import time

import pytest

from screw_calib.core.errors import UsageError
from screw_calib.report import ProgressLine, RunProgress

SAMPLE_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'ranger_mark1_sample'


class TerminalLike(io.StringIO):
    """A text stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


def test_line_shows_phase_share_and_detail_on_a_terminal():
    stream = TerminalLike()
    line = ProgressLine('calibrate', stream)
    line.start('joint 1 of 6 (joint_1)', total=60.0)
    line.update(15.0, 'arm 15.0/60.0 s', stage='joint 1, arc 2')
    line.done()
    text = stream.getvalue()
    assert 'calibrate: joint 1, arc 2' in text
    assert ' 25%' in text and 'arm 15.0/60.0 s' in text
    assert '\n' not in text.rstrip('\n')        # one line, redrawn with carriage returns


def test_line_is_silent_when_quiet_or_not_a_terminal():
    for stream, enabled in ((TerminalLike(), False), (io.StringIO(), True)):
        line = ProgressLine('identify', stream, enabled)
        line.start('identifying')
        line(0.5)
        line.done()
        assert stream.getvalue() == ''
        assert not line.enabled


def run_in_terminal(args: list[str], timeout_s: float = 300.0) -> tuple[int, str]:
    """Run a command with stdout and stderr on a pseudo-terminal; return (code, output)."""
    pid, fd = pty.fork()
    if pid == 0:                                     # child: a 120-column terminal, then exec
        fcntl.ioctl(1, termios.TIOCSWINSZ, struct.pack('HHHH', 40, 120, 0, 0))
        os.execv(args[0], args)
    output = b''
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], max(deadline - time.monotonic(), 0.0))
        if not ready:
            break
        try:
            chunk = os.read(fd, 65536)
        except OSError:                              # the child closed the terminal
            break
        if not chunk:
            break
        output += chunk
    _, status = os.waitpid(pid, 0)
    os.close(fd)
    return os.waitstatus_to_exitcode(status), output.decode(errors='replace')


def test_identify_draws_the_line_on_a_terminal_only(tmp_path):
    command = [sys.executable, '-m', 'screw_calib.commands.identify', str(SAMPLE_BAG), '-o',
               str(tmp_path / 'c.yaml')]
    code, shown = run_in_terminal(command)
    assert code == 0, shown
    assert 'identify: reading bag' in shown and 'identify: identifying' in shown
    assert '100%' in shown
    code, quiet = run_in_terminal(command + ['--quiet'])
    assert code == 0, quiet
    assert 'identify:' not in quiet and '\r' not in quiet.replace('\r\n', '\n')
    piped = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert piped.returncode == 0, piped.stderr
    assert '\r' not in piped.stderr and 'identify: identifying' not in piped.stderr


class FakeCommander:
    """What MotionProgress reads from the trajectory commander: its RunProgress."""

    def __init__(self) -> None:
        self.progress = RunProgress()
        self.progress.plan('arcs', 60.0)
        self.progress.begin('arcs', 'joint 2 of 6 (joint_2), arc 3 of 6')
        self.progress.at(10.0)


class FakeStats:
    """A recorder's per-topic counters."""

    def __init__(self, received: int, gaps: int) -> None:
        self.received = received
        self.gaps = gaps


def test_calibrate_line_shows_phase_arm_time_and_counters():
    from screw_calib.nodes.calibration.progress import MotionProgress

    commander_node = type('Node', (), {'commander': FakeCommander()})()
    recorder_node = type('Recorder', (), {
        'imu_topic': '/imu/data_raw', 'joint_topic': '/joint_states',
        'stats': {'/imu/data_raw': FakeStats(1200, 1), '/joint_states': FakeStats(300, 0)}})()
    stream = TerminalLike()
    line = ProgressLine('calibrate', stream, show_time=False)
    expected = 'arm 10/60 s (50 s left), received IMU 1200 joints 300, gaps 1'
    with MotionProgress(line, commander_node, recorder_node):
        deadline = time.monotonic() + 30.0
        while expected not in stream.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)
    text = stream.getvalue()
    assert expected in text
    assert 'calibrate: joint 2/6 (joint_2), arc 3/6 |' in text and ' 17%' in text


def test_run_progress_counts_arm_time_over_the_planned_phases_in_run_order():
    run = RunProgress()
    assert run.snapshot().label == 'waiting for the arm'
    run.plan('verification', 20.0)             # planned in any order, shown in run order
    run.plan('arcs', 100.0)
    run.plan('imu_pass', 40.0)
    run.begin('home')
    home = run.snapshot()
    assert (home.label, home.arm_elapsed_s, home.arm_total_s) == ('moving to home', 0.0, 160.0)
    run.begin('imu_pass', 'hold 1 of 14')
    run.at(12.5)
    run.step('hold 4 of 14')
    now = run.snapshot()
    assert now.label == '[1/3] IMU pass: hold 4/14' and now.arm_elapsed_s == 12.5
    run.begin('arcs', 'joint 1 of 6 (joint_1)')
    run.at(500.0)                               # clipped to the phase's plan
    now = run.snapshot()
    assert now.label == '[2/3] joint 1/6 (joint_1)' and now.arm_elapsed_s == 140.0
    run.begin('verification', 'move 2 of 4')
    run.at(5.0)
    assert run.snapshot().label == '[3/3] verification: move 2/4'
    assert run.snapshot().arm_elapsed_s == 145.0
    run.begin('identifying')
    done = run.snapshot()
    assert (done.label, done.arm_elapsed_s, done.arm_total_s) == ('identifying', 160.0, 160.0)


def test_run_progress_names_a_wrong_phase_or_duration():
    run = RunProgress()
    with pytest.raises(UsageError, match="kind: expected one of .* got 'arc'"):
        run.begin('arc')
    with pytest.raises(UsageError, match="plan\\(\\) takes a motion phase .* got 'home'"):
        run.plan('home', 3.0)
    with pytest.raises(UsageError, match='arm_s: expected a duration >= 0 s, got -1.0'):
        run.plan('arcs', -1.0)
