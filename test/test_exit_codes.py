"""One exit-code table for every executable: the codes, the error mapping, the --help texts."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import pytest

from screw_calib.commands import identify
from screw_calib.core.errors import (
    BagError, DataError, DeliveryError, EngineError, exit_code_for, EXIT_CODE_MEANINGS, ExitCode,
    ModelError, ObservabilityError, PlanningError, ShapeError, UsageError)
from screw_calib.io.fast_cdr import FastPathError
from screw_calib.nodes import (
    calibrate, identifier, mock_arm, recorder, replay, trajectory_commander)
from screw_calib.nodes.commander import EXIT_CODE_BY_OUTCOME, Outcome

PARSERS = {
    'identify': (identify.build_parser, identify.EXIT_CODES),
    'calibrate': (calibrate.build_parser, calibrate.EXIT_CODES),
    'mock_arm': (mock_arm.build_parser, mock_arm.EXIT_CODES),
    'trajectory_commander': (trajectory_commander.build_parser,
                             trajectory_commander.EXIT_CODES),
    'recorder': (recorder.build_parser, recorder.EXIT_CODES),
    'identifier': (identifier.build_parser, identifier.EXIT_CODES),
    'replay': (replay.build_parser, replay.EXIT_CODES),
}


def test_every_code_is_distinct_and_explained() -> None:
    values = [int(code) for code in ExitCode]
    assert len(set(values)) == len(values)
    assert set(EXIT_CODE_MEANINGS) == set(ExitCode)
    assert all(EXIT_CODE_MEANINGS[code] for code in ExitCode)


@pytest.mark.parametrize('error, code', [
    (BagError('x'), ExitCode.BAG),
    (FastPathError('x'), ExitCode.BAG),
    (DataError('x'), ExitCode.DATA),
    (ObservabilityError('x'), ExitCode.DATA),
    (ModelError('x'), ExitCode.MODEL),
    (PlanningError('x'), ExitCode.PLAN_REFUSED),
    (UsageError('x'), ExitCode.USAGE),
    (DeliveryError('x'), ExitCode.NOT_DELIVERED),
    (PermissionError('x'), ExitCode.OUTPUT),
    (KeyboardInterrupt(), ExitCode.INTERRUPTED),
    (ShapeError('x'), ExitCode.INTERNAL),
    (EngineError('x'), ExitCode.INTERNAL),
    (RuntimeError('x'), ExitCode.INTERNAL),
])
def test_errors_map_to_their_codes(error: BaseException, code: ExitCode) -> None:
    assert exit_code_for(error) is code


@pytest.mark.parametrize('name', sorted(PARSERS))
def test_help_lists_exactly_the_codes_of_the_executable(name: str) -> None:
    build_parser, codes = PARSERS[name]
    parser = build_parser()
    assert isinstance(parser, argparse.ArgumentParser)
    text = parser.format_help()
    listed = [line.split()[0] for line in text.split('exit codes:\n', 1)[1].splitlines()
              if line.startswith('  ') and line.split()[0].isdigit()]
    assert listed == [str(int(code)) for code in sorted(set(codes))]
    for code in codes:
        meaning = EXIT_CODE_MEANINGS[code].split(':')[0]
        assert f'  {int(code):<4} {meaning}' in text, (name, code)


def test_calibrate_exits_with_the_commanders_codes() -> None:
    outcomes = EXIT_CODE_BY_OUTCOME
    assert set(outcomes) == set(Outcome)
    assert set(outcomes.values()) <= set(calibrate.EXIT_CODES)
    assert set(outcomes.values()) <= set(trajectory_commander.EXIT_CODES)


def test_the_harness_refuses_a_process_outside_the_loopback_profile() -> None:
    """The conftest checks the environment of every process a test starts."""
    for name, value in (('FASTRTPS_DEFAULT_PROFILES_FILE', ''), ('ROS_DOMAIN_ID', '0'),
                        ('RMW_IMPLEMENTATION', 'rmw_cyclonedds_cpp')):
        with pytest.raises(AssertionError, match=name):
            subprocess.run([sys.executable, '-c', 'pass'], env={**os.environ, name: value},
                           check=True, timeout=60)
    shown = subprocess.run(
        [sys.executable, '-c', "import os; print(os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'], "
         "os.environ['ROS_DOMAIN_ID'])"], capture_output=True, text=True, check=True,
        timeout=60).stdout.split()
    assert shown == [os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'], os.environ['ROS_DOMAIN_ID']]
    assert shown[0].endswith('fastdds_loopback.xml')


def test_calibrate_fails_on_verification_only_when_asked() -> None:
    assert ExitCode.VERIFICATION_FAILED in calibrate.EXIT_CODES
    asked = calibrate.parse_options(['calibrate', '--fail-on-verification', '-o', 'out'])
    assert asked.fail_on_verification
    assert not calibrate.parse_options(['calibrate', '-o', 'out']).fail_on_verification
