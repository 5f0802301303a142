"""ROS packaging: manifests agree, every runtime import is declared, colcon builds and runs it."""

import ast
import os
from pathlib import Path
import re
import shutil
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ElementTree

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIR = ROOT / 'screw_calib'
VENV_BIN = Path(sys.executable).parent

#: Python top-level module -> rosdep key that provides it.
ROSDEP_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'python3-mcap-ros2-support-pip',
    'setuptools': 'python3-setuptools',
    'pkg_resources': 'python3-setuptools',
    'rclpy': 'rclpy',
    'lz4': 'python3-lz4',
    'tqdm': 'python3-tqdm',
    # backports.zstd is installed by rosbags (a dependency of it), used only where Python < 3.14.
    'backports': 'python3-rosbags-pip',
    'ament_index_python': 'ament_index_python',
}
IMPORT_ERRORS = {'ImportError', 'ModuleNotFoundError'}
#: ROS interface and client packages are their own rosdep keys.
ROS_PACKAGE = re.compile(r'^(rclpy|[a-z0-9_]+_(msgs|srvs|interfaces)|std_srvs)$')


def manifest() -> ElementTree.Element:
    """Parse package.xml."""
    return ElementTree.parse(ROOT / 'package.xml').getroot()


def optional_import_nodes(tree: ast.AST) -> set[int]:
    """Ids of imports in the body of a ``try`` that catches ImportError (optional imports)."""
    optional = set()
    for node in ast.walk(tree):
        if not isinstance(node, ast.Try):
            continue
        caught = set()
        for handler in node.handlers:
            kinds = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
            caught |= {kind.id for kind in kinds if isinstance(kind, ast.Name)}
        if caught & IMPORT_ERRORS:
            for statement in node.body:
                optional |= {id(n) for n in ast.walk(statement)
                             if isinstance(n, (ast.Import, ast.ImportFrom))}
    return optional


def runtime_imports(package: Path) -> dict[str, set[str]]:
    """
    Top-level third-party modules imported anywhere in the package (also inside functions).

    Imports guarded by ``try: ... except ImportError`` are optional and left out (their
    fallback in the handler is not).
    """
    found: dict[str, set[str]] = {}
    for path in sorted(package.rglob('*.py')):
        tree = ast.parse(path.read_text(encoding='utf-8'))
        optional = optional_import_nodes(tree)
        for node in ast.walk(tree):
            if id(node) in optional:
                continue
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split('.')[0]
                if top != 'screw_calib' and top not in sys.stdlib_module_names:
                    found.setdefault(top, set()).add(str(path.relative_to(package.parent)))
    return found


def rosdep_key(module: str) -> str | None:
    """Return the rosdep key of a Python module, or None if unknown."""
    if module in ROSDEP_KEYS:
        return ROSDEP_KEYS[module]
    return module if ROS_PACKAGE.match(module) else None


def test_manifest_format_build_type_and_version_match_setup_py():
    root = manifest()
    assert root.tag == 'package' and root.get('format') == '3'
    assert root.findtext('name') == 'screw_calib'
    assert root.find('export').findtext('build_type') == 'ament_python'
    version = root.findtext('version').strip()
    assert re.fullmatch(r'\d+\.\d+\.\d+', version)
    result = subprocess.run([sys.executable, 'setup.py', '--version'], cwd=ROOT,
                            capture_output=True, text=True, timeout=60, check=True)
    assert result.stdout.strip().splitlines()[-1] == version


def test_every_runtime_import_has_an_exec_depend():
    declared = {e.text.strip() for e in manifest().iter('exec_depend')}
    declared |= {e.text.strip() for e in manifest().iter('depend')}
    imports = runtime_imports(PACKAGE_DIR)
    assert {'numpy', 'rclpy', 'yaml'} <= set(imports)      # the scan does see the package
    unknown = {m: sorted(f) for m, f in imports.items() if rosdep_key(m) is None}
    assert unknown == {}, f'add a rosdep key for these imports to ROSDEP_KEYS: {unknown}'
    missing = {rosdep_key(m): sorted(f) for m, f in imports.items()
               if rosdep_key(m) not in declared}
    assert missing == {}, f'package.xml lacks <exec_depend> for {missing}'


def test_import_scan_sees_imports_inside_functions(tmp_path):
    sample = tmp_path / 'pkg'
    sample.mkdir()
    (sample / 'a.py').write_text(
        'import os\n\ndef f():\n    from sensor_msgs.msg import Imu\n    import numpy.linalg\n'
        'try:\n    import fancy\nexcept ImportError:\n    import plain\n', encoding='utf-8')
    assert set(runtime_imports(sample)) == {'sensor_msgs', 'numpy', 'plain'}
    assert rosdep_key('sensor_msgs') == 'sensor_msgs'
    assert rosdep_key('torch') is None


def copy_package(destination: Path) -> None:
    """Copy what colcon needs of the package (no venv, caches or build trees)."""
    destination.mkdir(parents=True)
    for name in ('setup.py', 'setup.cfg', 'package.xml'):
        shutil.copy2(ROOT / name, destination / name)
    ignore = shutil.ignore_patterns('__pycache__', '*.pyc', '*.egg-info')
    for name in ('screw_calib', 'resource', 'config'):
        shutil.copytree(ROOT / name, destination / name, ignore=ignore)


@pytest.mark.skipif(not (VENV_BIN / 'colcon').exists(), reason='colcon is not installed')
def test_colcon_build_installs_runnable_executables(tmp_path):
    workspace = tmp_path / 'ws'
    copy_package(workspace / 'src' / 'screw_calib')
    env = dict(os.environ)
    env['PATH'] = f'{VENV_BIN}{os.pathsep}{env.get("PATH", "")}'
    env.pop('PYTHONPATH', None)
    build = subprocess.run([str(VENV_BIN / 'colcon'), 'build', '--event-handlers',
                            'console_direct-'], cwd=workspace, env=env, capture_output=True,
                           text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    lib = workspace / 'install' / 'screw_calib' / 'lib' / 'screw_calib'
    for name in ('calibrate', 'identify', 'mock_arm', 'trajectory_commander', 'recorder',
                 'identifier', 'replay'):
        assert (lib / name).is_file(), name
    share = workspace / 'install' / 'screw_calib' / 'share'
    assert (share / 'screw_calib' / 'package.xml').is_file()
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'screw_calib').is_file()
    assert any((share / 'screw_calib' / 'config').glob('*.yaml'))
    script = (
        'source install/local_setup.bash && '
        'install/screw_calib/lib/screw_calib/calibrate --help && echo ==== && '
        'install/screw_calib/lib/screw_calib/identify --help && echo ==== && '
        'python -c "import screw_calib; print(screw_calib.__file__)"')
    run = subprocess.run(['bash', '-c', script], cwd=workspace, env=env, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0, run.stdout + run.stderr
    calibrate_help, identify_help, module_path = run.stdout.split('====\n')
    assert calibrate_help.startswith('usage: calibrate')
    assert identify_help.startswith('usage: identify')
    # The executables run the installed copy, not the source tree.
    assert str(workspace / 'install') in module_path

    # The live identifier's engine worker starts from the installed tree too (a child Python
    # running ``-m screw_calib.core.live.engine_process``): it imports, then waits on its pipe.
    identifier = subprocess.Popen(
        ['bash', '-c', 'source install/local_setup.bash && '
                       'exec install/screw_calib/lib/screw_calib/identifier --live'],
        cwd=workspace, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        worker, waiting = None, False
        deadline = time.monotonic() + 60.0
        while not waiting and time.monotonic() < deadline and identifier.poll() is None:
            time.sleep(0.1)
            worker = worker or engine_child_of(identifier.pid)
            if worker is not None:
                try:
                    waiting = 'pipe' in Path(f'/proc/{worker}/wchan').read_text()
                except FileNotFoundError:
                    break  # the worker died: its import failed
        assert waiting, f'no engine worker waiting on its pipe (worker {worker})'
        environ = Path(f'/proc/{worker}/environ').read_bytes().split(b'\0')
        path = next(e for e in environ if e.startswith(b'PYTHONPATH=')).decode()
        assert path.split('=', 1)[1].startswith(str(workspace / 'install'))
    finally:
        identifier.send_signal(signal.SIGINT)
        out, err = identifier.communicate(timeout=30)
    assert identifier.returncode == 0, out + err
    assert 'Traceback' not in err, err
    assert worker is not None and not Path(f'/proc/{worker}').exists()


def engine_child_of(pid: int) -> int | None:
    """Process id of the engine worker child of ``pid``, or None."""
    for entry in Path('/proc').iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / 'stat').read_text()
            cmdline = (entry / 'cmdline').read_bytes()
        except OSError:
            continue
        if int(stat.rsplit(')', 1)[1].split()[1]) == pid and \
                b'screw_calib.core.live.engine_process' in cmdline:
            return int(entry.name)
    return None
