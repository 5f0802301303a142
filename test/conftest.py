"""
Shared pytest set-up: every process a test starts stays on loopback, in its own DDS domain.

The loopback policy belongs to the test harness, not to the shipped nodes: the environment is
set here before any test imports rclpy, every child process inherits it, and every process a
test starts (``subprocess.Popen``, so ``subprocess.run`` too) is checked for it before it runs.
The test process itself loads numpy and scipy with one BLAS thread.
"""

from __future__ import annotations

from collections.abc import Mapping
import os
from pathlib import Path
import random
import subprocess
from typing import Any

import pytest

from screw_calib.commands.identify import single_threaded_blas

PROJECT_ROOT = Path(__file__).resolve().parents[1]
LOOPBACK_PROFILE = PROJECT_ROOT / 'config' / 'fastdds_loopback.xml'
RMW_IMPLEMENTATION = 'rmw_fastrtps_cpp'

# SCREW_CALIB_TEST_DOMAIN_ID pins the domain (a developer working in an assigned range).
TEST_DOMAIN_ID = (os.environ.get('SCREW_CALIB_TEST_DOMAIN_ID')
                  or str(random.SystemRandom().randint(110, 200)))

# Set before any test imports rclpy, and inherited by every subprocess the tests start.
os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(LOOPBACK_PROFILE)
os.environ['RMW_IMPLEMENTATION'] = RMW_IMPLEMENTATION
os.environ['ROS_DOMAIN_ID'] = TEST_DOMAIN_ID


def dds_environment_problems(env: Mapping[str, str]) -> list[str]:
    """Say how ``env`` departs from the loopback profile and the test domain (empty: it agrees)."""
    expected = {'FASTRTPS_DEFAULT_PROFILES_FILE': str(LOOPBACK_PROFILE),
                'RMW_IMPLEMENTATION': RMW_IMPLEMENTATION, 'ROS_DOMAIN_ID': TEST_DOMAIN_ID}
    return [f'{name}: expected {value!r}, got {env.get(name)!r}'
            for name, value in expected.items() if env.get(name) != value]


class LoopbackPopen(subprocess.Popen):
    """``subprocess.Popen`` that refuses to start a process outside the loopback test set-up."""

    def __init__(self, args: Any, *positional: Any, **options: Any) -> None:
        """Check the child's environment, then start it."""
        env = options.get('env')
        problems = dds_environment_problems(os.environ if env is None else env)
        if problems:
            raise AssertionError(f'a test started {args!r} outside the loopback DDS set-up: '
                                 + '; '.join(problems))
        super().__init__(args, *positional, **options)


subprocess.Popen = LoopbackPopen  # type: ignore[misc]

# numpy's and scipy's OpenBLAS read their thread count once, when they load: the tests run the
# engine on one BLAS thread, as ``identify`` and the live engine's child process run it (on 2
# shared cores the worker threads of the small products cost several times their CPU). The
# variable is gone again afterwards: the processes the tests start get the usual environment.
with single_threaded_blas():
    import numpy  # noqa: F401
    import scipy.linalg  # noqa: F401


@pytest.fixture(autouse=True)
def loopback_environment() -> None:
    """Fail a test that starts with the loopback set-up changed (in-process nodes use it)."""
    problems = dds_environment_problems(os.environ)
    assert not problems, problems


@pytest.fixture(scope='session')
def project_root() -> Path:
    """Return the repository root."""
    return PROJECT_ROOT


@pytest.fixture(scope='session')
def served_calibration(tmp_path_factory: pytest.TempPathFactory) -> Any:
    """
    One reduced ``calibrate --mock`` run, served and stopped by SIGINT (live_support).

    Shared by the tests that judge its results and its exit, so the run is made once.
    """
    from live_support import calibrate_serve_and_interrupt

    return calibrate_serve_and_interrupt(tmp_path_factory.mktemp('served_calibration'))
