"""The core layer imports nothing but numpy, scipy and the standard library."""

import ast
from pathlib import Path
import sys

CORE = Path(__file__).resolve().parents[1] / 'screw_calib' / 'core'
ALLOWED_THIRD_PARTY = {'numpy', 'scipy'}


def imported_top_level_modules(path: Path) -> set[str]:
    """Return the top-level module names a source file imports."""
    tree = ast.parse(path.read_text(encoding='utf-8'))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split('.')[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split('.')[0])
    return names


def test_core_imports_only_numpy_scipy_and_stdlib():
    offenders = {}
    for path in sorted(CORE.rglob('*.py')):
        bad = {name for name in imported_top_level_modules(path)
               if name not in ALLOWED_THIRD_PARTY and name != 'screw_calib'
               and name not in sys.stdlib_module_names}
        if bad:
            offenders[path.name] = sorted(bad)
    assert offenders == {}


def test_core_imports_no_screw_calib_io_or_nodes():
    offenders = {}
    for path in sorted(CORE.rglob('*.py')):
        source = path.read_text(encoding='utf-8')
        for layer in ('screw_calib.io', 'screw_calib.nodes', 'screw_calib.commands'):
            if layer in source:
                offenders.setdefault(path.name, []).append(layer)
    assert offenders == {}


def test_checker_detects_a_forbidden_import(tmp_path):
    sample = tmp_path / 'bad.py'
    sample.write_text('import rclpy\nfrom rosbags.rosbag2 import Reader\nimport numpy\n')
    assert imported_top_level_modules(sample) - ALLOWED_THIRD_PARTY - set(
        sys.stdlib_module_names) == {'rclpy', 'rosbags'}
