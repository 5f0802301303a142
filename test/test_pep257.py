"""
ament_pep257 over the source tree, as the ament_python package template runs it.

Run from the package root with explicit paths: ament_pep257 skips only folders starting with
'.' or '_', so '.' would descend into colcon's build/, install/ and log/.

"""

from pathlib import Path

from ament_pep257.main import main
import pytest

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
PATHS = ['screw_calib', 'test', 'benchmarks', 'setup.py']


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(PACKAGE_ROOT)
    rc = main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'
