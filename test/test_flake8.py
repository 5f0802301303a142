"""
ament_flake8 over the source tree, as the ament_python package template runs it.

Run from the package root with explicit paths: ament_flake8 skips only folders starting with
'.' or '_' (and AMENT_IGNORE), so '.' would descend into colcon's build/, install/ and log/.

"""

from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
PATHS = ['screw_calib', 'test', 'benchmarks', 'setup.py']


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(PACKAGE_ROOT)
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
