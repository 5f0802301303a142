"""
One live progress line on a terminal (tqdm), silent when quiet or not on a terminal.

tqdm is imported only when the line is shown, so a quiet or piped run never loads it. The line
shows the phase, a bar, and a free-text detail (arm time, counters); ``log`` prints a message
above it without breaking it.

``RunProgress`` is what a run that moves an arm reports into (the commander writes it, the line
reads it): its phases (``RUN_PHASES``: IMU pass, arcs, verification, ...), the step inside the
current one, and the arm time done and planned.
"""

from __future__ import annotations

from dataclasses import dataclass
import os
import sys
import threading
from typing import Any, TextIO

from screw_calib.core.errors import UsageError

#: Shortest interval between two redraws [s].
REDRAW_INTERVAL_S = 0.2
#: Line layouts: phase, bar and share, time in the phase, detail (tqdm's postfix).
BAR_FORMAT = '{desc} |{bar:10}| {percentage:3.0f}% {elapsed}{postfix}'
NO_BAR_FORMAT = '{desc} {elapsed}{postfix}'
#: The same without the time in the phase (for a detail that carries its own times).
BAR_FORMAT_NO_TIME = '{desc} |{bar:10}| {percentage:3.0f}%{postfix}'
NO_BAR_FORMAT_NO_TIME = '{desc}{postfix}'
#: Line width when the terminal reports none [columns].
FALLBACK_COLUMNS = 120
#: Phases of a run in the order they run, with the name the line shows.
RUN_PHASES = {'waiting': 'waiting for the arm', 'home': 'moving to home',
              'imu_pass': 'IMU pass', 'arcs': 'arcs', 'verification': 'verification',
              'identifying': 'identifying', 'writing': 'writing results'}
#: Planned motion phases: their arm time adds up to the run's (a move to home is not counted).
MOTION_PHASES = ('imu_pass', 'arcs', 'verification')


@dataclass(frozen=True)
class ProgressSnapshot:
    """
    A consistent view of a ``RunProgress``.

    Attributes
    ----------
    kind : str
        Current phase (a ``RUN_PHASES`` key).
    step : str
        Detail inside it (``'joint 2 of 6 (joint_2), arc 3 of 6'``), possibly empty.
    index, count : int
        Position of the current phase among the planned motion phases (1-based) and their
        number; 0 and the count when the current phase is not one of them.
    arm_elapsed_s, arm_total_s : float
        Arm time done and planned over all motion phases [s] (0 planned: not known yet).

    """

    kind: str
    step: str
    index: int
    count: int
    arm_elapsed_s: float
    arm_total_s: float

    @property
    def label(self) -> str:
        """
        Return the line's phase text, such as ``'[2/3] joint 2/6 (joint_2), arc 3/6'``.

        ``[i/n]``: the phase among the planned motion phases (when more than one); the arcs
        phase shows its step alone (joint k of n, arc i of m), the others their name first.

        """
        step = self.step.replace(' of ', '/')
        text = step if self.kind == 'arcs' and step else (
            f'{RUN_PHASES[self.kind]}: {step}' if step else RUN_PHASES[self.kind])
        return f'[{self.index}/{self.count}] {text}' if self.index and self.count > 1 else text


class RunProgress:
    """
    Phase, step and arm time of a run, written by the thread that moves the arm.

    The phase API, for a mover (the trajectory commander) to call:

    - ``plan(kind, arm_s)`` before the motion, once per motion phase that will run (an IMU pass,
      the arcs, the verification moves), so that the total arm time is known from the start;
    - ``begin(kind, step='')`` as a phase starts (any ``RUN_PHASES`` kind: a move to home or
      the identification too; a planned phase counts as done once the next one begins);
    - ``step(text)`` for the detail inside the phase (``'joint 2 of 6 (joint_2), arc 3 of 6'``,
      ``'hold 4 of 14'``), and ``at(arm_s)`` with the arm time reached in the phase [s].

    Readers (the progress line) call ``snapshot``. Kinds are the keys of ``RUN_PHASES``; every
    method is thread-safe.

    """

    def __init__(self) -> None:
        """Start in the ``'waiting'`` phase with nothing planned."""
        self._lock = threading.Lock()
        self._planned: dict[str, float] = {}
        self._completed: set[str] = set()
        self._kind = 'waiting'
        self._step = ''
        self._in_phase_s = 0.0

    def plan(self, kind: str, arm_s: float) -> None:
        """Announce a motion phase and its arm time [s] (a second call replaces it)."""
        _check_kind(kind)
        if kind not in MOTION_PHASES:
            raise UsageError(f'kind: plan() takes a motion phase {MOTION_PHASES}, got {kind!r}')
        if not arm_s >= 0.0:
            raise UsageError(f'arm_s: expected a duration >= 0 s, got {arm_s!r}')
        with self._lock:
            self._planned[kind] = float(arm_s)
            # Motion phases keep their run order whatever order they are planned in.
            self._planned = {k: self._planned[k] for k in MOTION_PHASES if k in self._planned}

    def begin(self, kind: str, step: str = '') -> None:
        """Enter phase ``kind`` with its first step (the phase before it counts as done)."""
        _check_kind(kind)
        with self._lock:
            if self._kind in self._planned:
                self._completed.add(self._kind)
            self._kind, self._step, self._in_phase_s = kind, step, 0.0

    def step(self, text: str) -> None:
        """Set the detail of the current phase."""
        with self._lock:
            self._step = text

    def at(self, arm_s: float) -> None:
        """Set the arm time reached in the current phase [s] (clipped to its plan)."""
        with self._lock:
            planned = self._planned.get(self._kind)
            self._in_phase_s = max(0.0, float(arm_s) if planned is None
                                   else min(float(arm_s), planned))

    def snapshot(self) -> ProgressSnapshot:
        """Return the current phase, step and arm times."""
        with self._lock:
            kinds = list(self._planned)
            current = self._kind in self._planned and self._kind not in self._completed
            done = sum(self._planned[k] for k in self._completed if k in self._planned)
            done += self._in_phase_s if current else 0.0
            index = kinds.index(self._kind) + 1 if self._kind in self._planned else 0
            return ProgressSnapshot(self._kind, self._step, index, len(kinds), done,
                                    sum(self._planned.values()))


def _check_kind(kind: str) -> None:
    if kind not in RUN_PHASES:
        raise UsageError(f'kind: expected one of {tuple(RUN_PHASES)}, got {kind!r}')


class ProgressLine:
    """
    A one-line progress display for a command.

    Parameters
    ----------
    program : str
        Prefix of the line (``'identify'``, ``'calibrate'``).
    stream : TextIO, optional
        Where to draw (default stderr).
    enabled : bool
        False (``--quiet``) keeps it silent; it is also silent when ``stream`` is not a tty.
    show_time : bool
        Show the wall time spent in the phase (off when the detail carries its own times).

    """

    def __init__(self, program: str, stream: TextIO | None = None, enabled: bool = True,
                 show_time: bool = True) -> None:
        """Show the line on ``stream`` when enabled and it is a terminal."""
        self.program = program
        self.formats = ((BAR_FORMAT, NO_BAR_FORMAT) if show_time
                        else (BAR_FORMAT_NO_TIME, NO_BAR_FORMAT_NO_TIME))
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, 'isatty', None)
        self.enabled = bool(enabled and isatty is not None and isatty())
        self.stage = ''
        self._bar: Any = None

    def start(self, stage: str, total: float | None = 1.0) -> None:
        """Begin a phase; ``total`` is the bar's full value (None: no bar, elapsed only)."""
        self.stage = stage
        if not self.enabled:
            return
        if self._bar is None:
            from tqdm import tqdm

            # A terminal that reports no width (some serial consoles) gets a fixed one.
            width = {} if _terminal_columns(self.stream) else {'ncols': FALLBACK_COLUMNS}
            self._bar = tqdm(total=total, file=self.stream, leave=False,
                             dynamic_ncols=not width, mininterval=REDRAW_INTERVAL_S,
                             desc=f'{self.program}: {stage}',
                             bar_format=self.formats[0 if total else 1], **width)
            return
        self._bar.set_description_str(f'{self.program}: {stage}', refresh=False)
        self._bar.set_postfix_str('', refresh=False)
        self._bar.bar_format = self.formats[0 if total else 1]
        self._bar.reset(total=total)

    def __call__(self, fraction: float) -> None:
        """Show the completed fraction in [0, 1] of the current phase (an engine callback)."""
        self.update(max(0.0, min(1.0, float(fraction))))

    def update(self, done: float, detail: str = '', stage: str | None = None) -> None:
        """Set the phase's progress (in units of ``total``), the detail text, or a new name."""
        if stage is not None:
            self.stage = stage
        bar = self._bar
        if not self.enabled or bar is None:
            return
        bar.n = min(done, bar.total) if bar.total else done
        bar.set_description_str(f'{self.program}: {self.stage}', refresh=False)
        bar.set_postfix_str(detail, refresh=False)
        bar.refresh()

    def log(self, message: str) -> None:
        """Print a message line (above the progress line when it is shown)."""
        if self.enabled and self._bar is not None:
            self._bar.write(message, file=self.stream)
        else:
            print(message, file=self.stream)

    def done(self) -> None:
        """Clear and close the line."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def _terminal_columns(stream: TextIO) -> int:
    """Width of the terminal behind ``stream`` [columns]; 0 when unknown."""
    try:
        return os.get_terminal_size(stream.fileno()).columns
    except (AttributeError, OSError, ValueError):
        return 0
