"""The mock arm as a child process of ``calibrate --mock``."""

from __future__ import annotations

import os
from pathlib import Path
import signal
import subprocess
import sys

from screw_calib.nodes.calibration.options import CalibrateOptions


class MockArmProcess:
    """``mock_arm`` as a child process of the same Python, logging to a file."""

    def __init__(self, options: CalibrateOptions, output: Path) -> None:
        """Start it (publishing /clock at ``options.time_scale``, ground truth to a file)."""
        self.log_path = output / 'mock_arm.log'
        self.truth_path = output / 'ground_truth.yaml'
        command = [sys.executable, '-m', 'screw_calib.nodes.mock_arm', '--ros-args',
                   '-p', 'publish_clock:=true', '-p', f'time_scale:={options.time_scale!r}',
                   '-p', f'ground_truth_file:={self.truth_path}']
        if options.gravity is not None:
            command += ['-p', 'gravity:=[' + ', '.join(repr(float(g)) for g in options.gravity)
                        + ']']
        for item in options.mock_params:
            command += ['-p', item]
        self._log = open(self.log_path, 'w', encoding='utf-8')
        self.process = subprocess.Popen(command, stdout=self._log, stderr=subprocess.STDOUT,
                                        env=dict(os.environ))

    def alive(self) -> bool:
        """Return True while the child runs."""
        return self.process.poll() is None

    def log_tail(self, lines: int = 15) -> str:
        """Return the last lines of its log."""
        self._log.flush()
        try:
            text = self.log_path.read_text(encoding='utf-8', errors='replace')
        except OSError:
            return ''
        return '\n'.join(text.splitlines()[-lines:])

    def stop(self, timeout_s: float = 10.0) -> int | None:
        """SIGINT, then SIGKILL after ``timeout_s``; returns the exit code."""
        if self.alive():
            self.process.send_signal(signal.SIGINT)
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout_s)
        self._log.close()
        return self.process.returncode
