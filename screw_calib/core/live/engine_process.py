"""
Identification engine in a worker process, so the caller's threads never wait on it.

The live identifier serves tip poses at 1 kHz from a Python thread. Run in a thread of the same
process, the engine holds the GIL for tens of milliseconds at a time and stalls that stream for the
whole identification (about 0.5 s on a loaded machine). ``EngineProcess`` runs
``identify_recording`` in a child Python process instead: the caller sends one
window (a ``Recording`` and a joint name) over a pipe and blocks in ``read`` (GIL released) until
the identified ``Joint`` comes back. The child runs at a lower scheduling priority and with one
BLAS thread, so on a small machine it takes the spare CPU and leaves the serving process alone; its
memory is its own, so the caller's heap does not grow with identification work, and the child is
replaced after ``max_tasks`` windows to bound its own.

Protocol: frames of an 8-byte little-endian length then a pickle, over the child's stdin and
stdout. The child sends ``('ready', pid)`` once its imports are done, then answers each
``('identify', recording, joint_name)`` with ``('ok', joint)`` or ``('error', exception)``.
End of stdin (the parent closed the pipe or died) makes the child exit.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
import json
import math
import os
from pathlib import Path
import pickle
import select
import signal
import struct
import subprocess
import sys
import threading
import time
from typing import Any

from screw_calib.core.constants import GRAVITY_MODES
from screw_calib.core.errors import EngineError, ScrewCalibError
from screw_calib.core.kinematics import Joint
from screw_calib.core.recording import Recording

_HEADER = struct.Struct('<Q')
#: Largest frame accepted from the pipe [bytes] (a 120 s window at 2.5 kHz is ~20 MB).
MAX_FRAME_BYTES = 1 << 30
#: Variables that make numpy's BLAS/OpenMP run one thread in the child.
SINGLE_THREAD_ENV = {'OPENBLAS_NUM_THREADS': '1', 'OMP_NUM_THREADS': '1',
                     'MKL_NUM_THREADS': '1'}
#: Longest wait in ``close()`` for a call in progress to give the child up [s].
CLOSE_TIMEOUT_S = 10.0


@dataclass(frozen=True)
class EngineProcessConfig:
    """
    Settings of the engine worker process.

    Attributes
    ----------
    gravity : str
        Engine gravity model: ``'auto'``, ``'on'`` or ``'off'`` (microgravity).
    timeout_s : float
        Longest wait for one identification (and for the child's start-up) [s].
    niceness : int
        Increment of the child's scheduling niceness (0-19; higher yields more CPU).
    max_tasks : int
        Windows one child identifies before it is replaced by a fresh one.
    imu_calibration : dict or None
        ``ImuCalibration.to_dict()`` of an earlier IMU calibration the child applies.

    """

    gravity: str = 'auto'
    timeout_s: float = 120.0
    niceness: int = 10
    max_tasks: int = 100
    imu_calibration: dict | None = None

    def __post_init__(self) -> None:
        """Check ranges (EngineError names the field)."""
        if self.gravity not in GRAVITY_MODES:
            raise EngineError(f'gravity: expected one of {GRAVITY_MODES}, '
                              f'got {self.gravity!r}')
        if not self.timeout_s > 0.0:
            raise EngineError(f'timeout_s: expected > 0 s, got {self.timeout_s}')
        if not 0 <= self.niceness <= 19:
            raise EngineError(f'niceness: expected 0..19, got {self.niceness}')
        if self.max_tasks < 1:
            raise EngineError(f'max_tasks: expected >= 1, got {self.max_tasks}')


def _wait_fd(poller: select.poll, deadline: float | None) -> None:
    """Wait until ``poller``'s one descriptor is ready; TimeoutError past ``deadline``."""
    if deadline is None:
        poller.poll()
        return
    left = deadline - time.monotonic()
    if left <= 0.0 or not poller.poll(max(1, int(math.ceil(left * 1000.0)))):
        raise TimeoutError


def write_frame(fd: int, payload: object, deadline: float | None = None) -> None:
    """
    Write one length-prefixed pickle frame to a file descriptor.

    Parameters
    ----------
    fd : int
        Pipe to write to; with a ``deadline`` it should be non-blocking
        (``os.set_blocking(fd, False)``) so a stalled reader cannot hold the writer.
    payload : object
        Anything picklable.
    deadline : float, optional
        ``time.monotonic()`` time by which the frame must be written.

    Raises
    ------
    TimeoutError
        If ``deadline`` passes first.
    BrokenPipeError
        If the reader is gone.

    """
    data = pickle.dumps(payload, protocol=pickle.HIGHEST_PROTOCOL)
    view = memoryview(_HEADER.pack(len(data)) + data)
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    while view:
        try:
            written = os.write(fd, view[:1 << 20])
        except BlockingIOError:
            _wait_fd(poller, deadline)
            continue
        view = view[written:]


def _read_exact(fd: int, size: int, deadline: float | None) -> bytes:
    """Read ``size`` bytes from ``fd``; EOFError at end of file, TimeoutError past deadline."""
    chunks: list[bytes] = []
    remaining = size
    poller = select.poll()
    poller.register(fd, select.POLLIN)
    while remaining:
        if deadline is not None:
            _wait_fd(poller, deadline)
        chunk = os.read(fd, min(remaining, 1 << 20))
        if not chunk:
            raise EOFError
        chunks.append(chunk)
        remaining -= len(chunk)
    return b''.join(chunks)


def read_frame(fd: int, deadline: float | None = None) -> Any:
    """
    Read one frame from a file descriptor.

    Parameters
    ----------
    fd : int
        Pipe to read from.
    deadline : float, optional
        ``time.monotonic()`` time by which the frame must have arrived.

    Returns
    -------
    object
        The unpickled payload.

    Raises
    ------
    EOFError
        If the other side closed the pipe.
    TimeoutError
        If ``deadline`` passes first.
    EngineError
        If the frame header announces an implausible length.

    """
    (size,) = _HEADER.unpack(_read_exact(fd, _HEADER.size, deadline))
    if size > MAX_FRAME_BYTES:
        raise EngineError(f'engine pipe: expected a frame of at most {MAX_FRAME_BYTES} bytes, '
                          f'got a header announcing {size}')
    return pickle.loads(_read_exact(fd, size, deadline))


class EngineProcess:
    """
    Identify single-joint windows in a child process; ``engine(recording, joint_name) -> Joint``.

    Instances are callables with the ``screw_calib.core.live.engine.WindowEngine`` signature.
    Calls are serialised (one window at a time). The child starts in the constructor, so its
    imports (about a second) overlap with whatever the caller does next.

    Parameters
    ----------
    config : EngineProcessConfig, optional
        Gravity model, timeout, niceness and recycling.

    """

    def __init__(self, config: EngineProcessConfig | None = None) -> None:
        """Start the child."""
        self.config = config or EngineProcessConfig()
        self._lock = threading.Lock()
        self._child: subprocess.Popen | None = None
        self._ready = False
        self._closed = False
        self._tasks = 0
        self.child_pids: deque[int] = deque(maxlen=16)
        self.restarts = 0
        self._start()

    @property
    def pid(self) -> int | None:
        """Return the running child's process id (None when none runs)."""
        child = self._child
        return child.pid if child is not None and child.poll() is None else None

    def _start(self) -> None:
        if self._closed:
            raise EngineError('engine process: expected an open engine, got one closed')
        env = dict(os.environ)
        env.update(SINGLE_THREAD_ENV)
        # The child imports this very package, wherever the parent found it.
        package_root = str(Path(__file__).resolve().parents[2])
        env['PYTHONPATH'] = os.pathsep.join(
            [package_root] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep)
                              if p and p != package_root])
        command = [sys.executable, '-m', 'screw_calib.core.live.engine_process',
                   '--gravity', self.config.gravity, '--niceness', str(self.config.niceness)]
        if self.config.imu_calibration is not None:
            command += ['--imu-calibration-json', json.dumps(self.config.imu_calibration)]
        try:
            # Its own session: a terminal's Ctrl-C goes to the parent, which then closes the
            # pipe; the child ends on end of stdin (also when the parent dies).
            self._child = subprocess.Popen(command, stdin=subprocess.PIPE,
                                           stdout=subprocess.PIPE, env=env, close_fds=True,
                                           start_new_session=True)
        except OSError as err:
            raise EngineError(f'engine process: could not start {command[:3]}: {err}') from err
        os.set_blocking(self._child.stdin.fileno(), False)
        self._ready = False
        self._tasks = 0
        self.child_pids.append(self._child.pid)

    def _stop_child(self, kill: bool) -> None:
        child, self._child = self._child, None
        if child is None:
            return
        try:
            if child.stdin is not None:
                child.stdin.close()
        except OSError:
            pass
        if kill:
            child.kill()
        try:
            child.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait(timeout=5.0)
        if child.stdout is not None:
            child.stdout.close()

    def _discard_child(self) -> int | None:
        """Kill the failed child (the next call starts a fresh one); return its exit code."""
        code = self._child.poll() if self._child is not None else None
        self._stop_child(kill=True)
        self.restarts += 1
        return code

    def _receive(self, deadline: float, what: str) -> Any:
        try:
            return read_frame(self._child.stdout.fileno(), deadline)
        except TimeoutError as err:
            self._discard_child()
            raise EngineError(f'engine process: expected {what} within '
                              f'{self.config.timeout_s} s, got none (worker killed)') from err
        except Exception as err:  # noqa: BLE001 - EOF, OSError or a frame that does not load
            code = self._discard_child()
            raise EngineError(f'engine process: expected {what}, got the worker gone '
                              f'(exit code {code})') from err

    def __call__(self, recording: Recording, joint_name: str) -> Joint:
        """
        Identify ``joint_name`` from a single-joint window in the child.

        Raises
        ------
        ScrewCalibError
            The engine's own error for this window (DataError, ObservabilityError, ...).
        EngineError
            If the child cannot be started, dies, or does not answer within ``timeout_s``
            (it is then killed; the next call starts a fresh one).

        """
        with self._lock:
            if self._closed:
                raise EngineError('engine process: expected an open engine, got one closed')
            if self._child is None or self._child.poll() is not None:
                if self._child is not None:
                    self._discard_child()
                self._start()
            deadline = time.monotonic() + self.config.timeout_s
            if not self._ready:
                hello = self._receive(deadline, "the worker's ready message")
                if not (isinstance(hello, tuple) and hello[:1] == ('ready',)):
                    self._stop_child(kill=True)
                    raise EngineError(f"engine process: expected ('ready', pid), got {hello!r}")
                self._ready = True
            try:
                write_frame(self._child.stdin.fileno(), ('identify', recording, joint_name),
                            deadline)
            except TimeoutError as err:
                self._discard_child()
                raise EngineError(f'engine process: expected the worker to take the window of '
                                  f'{joint_name} within {self.config.timeout_s} s, got no read '
                                  f'(worker killed)') from err
            except (BrokenPipeError, OSError) as err:
                code = self._discard_child()
                raise EngineError(f'engine process: could not send the window of '
                                  f'{joint_name} (worker exit code {code})') from err
            answer = self._receive(deadline, f'the result for {joint_name}')
            self._tasks += 1
            if self._tasks >= self.config.max_tasks:
                self._stop_child(kill=False)
                try:
                    self._start()
                except EngineError:
                    pass  # closed meanwhile, or it cannot start: the next call says so
        kind = answer[0] if isinstance(answer, tuple) and answer else None
        if kind == 'ok' and isinstance(answer[1], Joint):
            return answer[1]
        if kind == 'error' and isinstance(answer[1], BaseException):
            raise answer[1]
        raise EngineError(f"engine process: expected ('ok', Joint) or ('error', exception), "
                          f'got {answer!r:.200}')

    def close(self) -> None:
        """
        Stop the child; safe to call twice, and from another thread during a call.

        An idle child exits on end of stdin; a busy one is killed, and the call in progress
        raises EngineError at once instead of finishing its window.

        """
        self._closed = True
        if not self._lock.acquire(blocking=False):
            child = self._child
            if child is not None:
                try:
                    child.kill()
                except OSError:
                    pass
            # The call in progress now fails fast and releases the lock.
            if not self._lock.acquire(timeout=CLOSE_TIMEOUT_S):
                return
        try:
            self._stop_child(kill=False)
        finally:
            self._lock.release()

    def __enter__(self) -> EngineProcess:
        """Return self (the child is already started)."""
        return self

    def __exit__(self, *exc: object) -> None:
        """Close the child."""
        self.close()


def _serve(gravity: str, request_fd: int, answer_fd: int,
           imu_calibration: dict | None = None) -> int:
    """Child loop: answer identify requests until the request pipe ends."""
    from screw_calib.core.identification import ImuCalibration
    from screw_calib.core.live.engine import engine_from_identify

    calibration = None if imu_calibration is None else ImuCalibration.from_dict(
        imu_calibration, imu_calibration.get('source') or 'imu_calibration')
    engine = engine_from_identify(gravity=gravity, imu_calibration=calibration)
    try:
        write_frame(answer_fd, ('ready', os.getpid()))
        while True:
            try:
                request = read_frame(request_fd)
            except EOFError:
                return 0
            if not (isinstance(request, tuple) and len(request) == 3
                    and request[0] == 'identify'):
                write_frame(answer_fd, ('error', EngineError(
                    f"engine process: expected ('identify', Recording, joint name), got "
                    f'{request!r:.200}')))
                continue
            _, recording, joint_name = request
            try:
                answer: tuple = ('ok', engine(recording, joint_name))
            except ScrewCalibError as err:
                answer = ('error', err)
            except Exception as err:  # noqa: BLE001 - report anything to the parent
                answer = ('error', EngineError(f'engine process: unexpected {err!r}'))
            try:
                pickle.dumps(answer)
            except Exception:  # noqa: BLE001 - an exception that does not pickle
                answer = ('error', EngineError(f'{type(answer[1]).__name__}: {answer[1]}'))
            write_frame(answer_fd, answer)
    except BrokenPipeError:
        return 0  # the parent is gone: nobody wants the answer


def main(argv: list[str] | None = None) -> int:
    """Child entry point (``python -m screw_calib.core.live.engine_process``)."""
    import argparse

    parser = argparse.ArgumentParser(description='screw_calib engine worker (pipe protocol)')
    parser.add_argument('--gravity', choices=GRAVITY_MODES, default='auto')
    parser.add_argument('--niceness', type=int, default=0)
    parser.add_argument('--imu-calibration-json', default=None)
    options = parser.parse_args(argv)
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when this ends
    if options.niceness:
        try:
            os.nice(options.niceness)
        except OSError:
            pass
    # Frames go to a private copy of fd 1; fd 1 itself (print, C libraries) goes to stderr,
    # so nothing else can land in the frame stream.
    sys.stdout.flush()
    answer_fd = os.dup(1)
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    earlier = None if options.imu_calibration_json is None else json.loads(
        options.imu_calibration_json)
    return _serve(options.gravity, sys.stdin.fileno(), answer_fd, earlier)


if __name__ == '__main__':
    sys.exit(main())
