"""
One live progress line on a terminal (tqdm), silent when quiet or not on a terminal.

tqdm is imported only when the line is shown, so a quiet or piped run never loads it. The line
shows the phase, a bar, and a free-text detail (arm time, counters); ``log`` prints a message
above it without breaking it.
"""

from __future__ import annotations

import os
import sys
from typing import Any, TextIO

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
