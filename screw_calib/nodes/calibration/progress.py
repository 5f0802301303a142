"""The live progress line of ``calibrate`` while the arm moves; the logs held back meanwhile."""

from __future__ import annotations

import threading
from typing import Any, Sequence

from rclpy.logging import LoggingSeverity

from screw_calib.report import REDRAW_INTERVAL_S


def hold_info_logs(nodes: Sequence[Any]) -> Any:
    """Show only warnings and errors of the nodes' loggers; the returned call undoes it."""
    levels = [(node.get_logger(), node.get_logger().get_effective_level()) for node in nodes]
    for logger, level in levels:
        logger.set_level(max(LoggingSeverity(level), LoggingSeverity.WARN))

    def restore() -> None:
        for logger, level in levels:
            logger.set_level(level)
    return restore


class MotionProgress:
    """Feeds the progress line while the arm moves: phase, arm time, message counters."""

    def __init__(self, progress: Any, commander_node: Any, recorder_node: Any) -> None:
        """Keep what to read; the thread starts on ``__enter__``."""
        self.progress = progress
        self.commander = commander_node.commander
        self.recorder = recorder_node
        self.labels = {recorder_node.imu_topic: 'IMU', recorder_node.joint_topic: 'joints'}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='calibrate_progress',
                                        daemon=True)

    def __enter__(self) -> 'MotionProgress':
        """Show the line (if enabled) and start updating it."""
        if self.progress.enabled:
            self.progress.start(self.commander.progress.snapshot().label, total=None)
            self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        """Stop updating and clear the line."""
        if self._thread.is_alive():
            self._stop.set()
            self._thread.join(5.0)
        self.progress.done()

    def _run(self) -> None:
        shown_total = 0.0
        while not self._stop.wait(REDRAW_INTERVAL_S):
            now = self.commander.progress.snapshot()
            total, elapsed = now.arm_total_s, now.arm_elapsed_s
            if total > 0.0 and total != shown_total:
                shown_total = total
                self.progress.start(now.label, total=total)
            parts = [f'arm {elapsed:.0f}/{total:.0f} s ({max(total - elapsed, 0.0):.0f} s '
                     'left)'] if total > 0.0 else []
            stats = dict(getattr(self.recorder, 'stats', {}) or {})
            if stats:
                counts = ' '.join(f'{self.labels.get(topic, topic)} {s.received}'
                                  for topic, s in stats.items())
                parts.append(f'received {counts}, gaps {sum(s.gaps for s in stats.values())}')
            self.progress.update(elapsed, ', '.join(parts), stage=now.label)
