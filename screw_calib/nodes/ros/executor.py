"""
Process life of a node: rclpy start-up, orderly shutdown on signals, executors.

``run_node`` spins one node in the main thread; ``BackgroundExecutor`` spins nodes in a thread
while the main thread runs a long task (the calibration motion), and stops so that no callback
outlives the nodes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import signal
import sys
import threading
import time
from typing import Any

import rclpy
from rclpy.executors import (
    ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor)
from rclpy.signals import SignalHandlerOptions

from screw_calib.nodes.ros.cli_args import ros_argv, ROS_PACKAGE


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
        self.event = threading.Event()
        self.signal_name = ''
        self._previous = {}
        for number in (signal.SIGINT, signal.SIGTERM):
            self._previous[number] = signal.signal(number, self._handle)

    def _handle(self, number: int, _frame: Any) -> None:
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
        for number, handler in self._previous.items():
            signal.signal(number, handler)


def init_rclpy(argv: Sequence[str], config_file: str | None) -> ShutdownRequest:
    """``rclpy.init`` with the default parameter file and the orderly-shutdown signal handlers."""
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
