"""
``calibrate`` exits without rclpy's "exception was never retrieved" noise.

Cause (rclpy 7.1.6, Jazzy): ``Executor.shutdown`` called from another thread while a
``MultiThreadedExecutor`` spins neither waits for the callbacks already handed to its worker
pool nor stops them; it destroys the executor guard condition that each callback handler
triggers after taking its message. A handler that starts after that raises ``InvalidHandle:
cannot use Destroyable because destruction was requested``; the spin loop is gone, nobody
retrieves the exception, and the task prints it when collected. ``BackgroundExecutor.stop``
ends the spin loop, waits for the handed callbacks, and only then shuts the executor down.

The first test forces the race (every worker busy, one more callback queued at ``stop``); the
others run the real ``calibrate --mock`` process through an abort and through serving (the
session's ``served_calibration``, whose results test_live_calibration.py judges).
"""

from __future__ import annotations

import gc
from pathlib import Path
import subprocess
import sys
import threading
import time

from live_support import node_env, PROJECT_ROOT, ServedCalibration
import pytest
import rclpy
from screw_calib.core.errors import ExitCode
from screw_calib.nodes.ros import BackgroundExecutor

NOISE = ('never retrieved', 'Destroyable', 'Traceback')
#: Workers of the executor under test; one more timer than workers keeps a handler queued.
WORKERS = 3
CALLBACK_S = 0.3


def _noise(text: str) -> list[str]:
    return [line for line in text.splitlines() if any(word in line for word in NOISE)]


def test_stop_waits_for_queued_callbacks_before_the_executor_goes(
        capfd: pytest.CaptureFixture[str]) -> None:
    from rclpy.callback_groups import ReentrantCallbackGroup
    from rclpy.node import Node

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(node_env()['ROS_DOMAIN_ID']))
    node = None
    started: list[int] = []
    finished: list[int] = []
    lock = threading.Lock()
    all_busy = threading.Event()

    def slow(index: int) -> None:
        with lock:
            started.append(index)
            if len(started) >= WORKERS:
                all_busy.set()
        time.sleep(CALLBACK_S)
        with lock:
            finished.append(index)

    try:
        node = Node('calibrate_exit_probe', context=context, start_parameter_services=False)
        group = ReentrantCallbackGroup()
        for index in range(WORKERS + 1):
            node.create_timer(0.005, lambda i=index: slow(i), callback_group=group)
        background = BackgroundExecutor(WORKERS, context=context)
        background.add_node(node)
        background.start()
        assert all_busy.wait(10.0), 'the timers never occupied every worker'
        time.sleep(0.05)   # the spin loop hands the next ready timer to the (full) pool
        background.stop()
        with lock:
            assert sorted(finished) == sorted(started), (
                f'stop returned while callbacks ran: started {started}, finished {finished}')
        node.destroy_node()
        node = None
        del background
        gc.collect()
    finally:
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
    gc.collect()
    err = capfd.readouterr().err
    assert not _noise(err), err


def test_single_threaded_stop_lets_the_spin_thread_finish_before_the_guard_goes(
        capfd: pytest.CaptureFixture[str]) -> None:
    """
    num_threads=1 (the trajectory commander): the spin thread is stalled mid-cycle at ``stop``.

    A callback group that blocks in ``can_execute`` (called by the spin thread while it builds
    the wait set and picks ready entities) holds the spin thread between its shutdown check
    and its next use of the executor guard until ``stop`` has been called. Shutting the
    executor down first (the old ``stop_background``) destroys the guard under it: the thread
    dies with a traceback (AttributeError on the guard set to None, or InvalidHandle).

    """
    from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    class StallOnce(MutuallyExclusiveCallbackGroup):

        def __init__(self) -> None:
            super().__init__()
            self.armed = threading.Event()
            self.stalled = threading.Event()
            self.release = threading.Event()

        def can_execute(self, entity: object) -> bool:
            if (self.armed.is_set() and not self.stalled.is_set()
                    and threading.current_thread().name == 'ros-executor'):
                self.stalled.set()
                self.release.wait(10.0)     # set just before stop()
                time.sleep(0.2)             # a shutdown-first stop has destroyed the guard
            return super().can_execute(entity)

    # pytest turns an exception that ends a thread into a warning, not stderr: collect them.
    thread_errors: list[str] = []
    previous_hook = threading.excepthook
    threading.excepthook = lambda args: thread_errors.append(
        f'{args.thread.name if args.thread else "?"}: {args.exc_type.__name__}: '
        f'{args.exc_value}')
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(node_env()['ROS_DOMAIN_ID']))
    node = None
    ticks: list[float] = []
    try:
        node = Node('commander_exit_probe', context=context, start_parameter_services=False)
        group = StallOnce()
        node.create_timer(0.01, lambda: ticks.append(time.monotonic()), callback_group=group)
        background = BackgroundExecutor(1, context=context)
        assert isinstance(background.executor, SingleThreadedExecutor)
        background.add_node(node)
        background.start()
        deadline = time.monotonic() + 10.0
        while not ticks and time.monotonic() < deadline:
            time.sleep(0.01)
        assert ticks, 'the timer never ran'
        group.armed.set()
        assert group.stalled.wait(10.0), 'the spin thread never asked the callback group'
        group.release.set()
        background.stop()
        assert background._thread is not None and not background._thread.is_alive()
        count = len(ticks)
        time.sleep(0.1)
        assert len(ticks) == count, 'a callback ran after stop'
        node.destroy_node()
        node = None
        del background
        gc.collect()
    finally:
        threading.excepthook = previous_hook
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
    gc.collect()
    assert not thread_errors, thread_errors
    err = capfd.readouterr().err
    assert not _noise(err), err


def test_thread_count_below_one_is_refused() -> None:
    with pytest.raises(ValueError, match='num_threads: expected 1 or more, got 0'):
        BackgroundExecutor(0)


def _calibrate(tmp_path: Path, args: list[str]) -> tuple[subprocess.Popen, Path, Path]:
    out = tmp_path / 'stdout.txt'
    err = tmp_path / 'stderr.txt'
    process = subprocess.Popen(
        [sys.executable, '-m', 'screw_calib.nodes.calibrate', '--mock', '--output',
         str(tmp_path / 'out'), *args], stdout=open(out, 'w', encoding='utf-8'),
        stderr=open(err, 'w', encoding='utf-8'), env=node_env(), cwd=PROJECT_ROOT)
    return process, out, err


def _finish(process: subprocess.Popen, timeout_s: float) -> int:
    try:
        return process.wait(timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(10)
        raise


def test_abort_exit_is_quiet(tmp_path: Path) -> None:
    """A plan refused by the limits (PLAN_REFUSED) after the nodes spun with the mock's /clock."""
    process, _, err = _calibrate(tmp_path, ['--exit-after-calibration', '--set',
                                            'max_velocity=[0.1, 0.1, 0.1, 0.1, 0.1, 0.1]'])
    code = _finish(process, 300)
    text = err.read_text(encoding='utf-8')
    assert code == ExitCode.PLAN_REFUSED, text[-3000:]
    assert 'REFUSED_LIMITS' in text
    assert not _noise(text), text[-3000:]


def test_serving_exit_is_quiet(served_calibration: ServedCalibration) -> None:
    """Calibrate, serve tip poses, stop with SIGINT while serving: exit 0, clean output."""
    text = served_calibration.log.read_text(encoding='utf-8')
    assert served_calibration.code == ExitCode.OK, text[-3000:]
    assert 'serving tip poses' in text and 'calibrate: results in' in text
    assert not _noise(text), text[-3000:]
