"""What a ``calibrate`` run is told (its options, the commander overrides); its error type."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

from screw_calib.core.errors import ExitCode, UsageError

#: With --mock the simulated arm shares the machine with everything else: a busy machine can
#: stall simulated time for seconds, which is not an arm fault. A longer watchdog and start
#: lead avoid false aborts (``--set`` overrides them; a real arm uses config/calibrate.yaml).
MOCK_COMMANDER_DEFAULTS = {'watchdog_timeout_s': 10.0, 'start_lead_s': 2.0}


class CalibrateError(Exception):
    """A failure of the pipeline with its exit code."""

    def __init__(self, code: ExitCode, message: str) -> None:
        """Keep the exit code."""
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class CalibrateOptions:
    """Command-line options of ``calibrate``."""

    mock: bool
    output: Path
    exit_after_calibration: bool
    time_scale: float
    gravity: tuple[float, float, float] | None
    identify_gravity: str
    method: str
    topics_timeout_s: float
    mock_params: tuple[str, ...]
    commander_params: tuple[str, ...]
    overwrite: bool = False
    quiet: bool = False
    fail_on_verification: bool = False
    imu_pass: bool = True


def _yaml_value(text: str) -> Any:
    import yaml  # for --set values only: --help and usage errors start without it
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise UsageError(f'--set: cannot parse value {text!r}: {err}') from err


def commander_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings to parameter values (YAML syntax: ``periods_s=[1.0, 2.0]``)."""
    overrides: dict[str, Any] = {}
    for item in items:
        name, text = item.split('=', 1)
        value = _yaml_value(text)
        if isinstance(value, list):
            value = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v
                     for v in value]
        overrides[name.strip()] = value
    return overrides
