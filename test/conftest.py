"""Shared pytest set-up: every node a test starts stays on loopback, in its own DDS domain."""

from __future__ import annotations

import os
from pathlib import Path
import random

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
LOOPBACK_PROFILE = PROJECT_ROOT / 'config' / 'fastdds_loopback.xml'

# Set before any test imports rclpy, and inherited by every subprocess the tests start.
os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(LOOPBACK_PROFILE)
os.environ['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
# SCREW_CALIB_TEST_DOMAIN_ID pins the domain (a developer working in an assigned range).
os.environ['ROS_DOMAIN_ID'] = (os.environ.get('SCREW_CALIB_TEST_DOMAIN_ID')
                               or str(random.SystemRandom().randint(110, 200)))


@pytest.fixture(scope='session')
def project_root() -> Path:
    """Return the repository root."""
    return PROJECT_ROOT
