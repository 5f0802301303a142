"""
The layers import only downwards, and across a boundary only through public names.

Layers, bottom up: ``core`` (numpy, scipy and the standard library only), ``io`` (bags,
messages, files), then ``nodes`` and ``commands``, which import io as
``from screw_calib.io import <a name of its __all__>``. Each core sub-package
(``screw_calib/core/<name>/``) is used from outside through its ``__init__`` and the names in its
``__all__``; no module takes an underscore name from another sub-package or layer. Every rule is
read from the source with ``ast`` (function-local and relative imports included) and has a
self-test on a small planted tree, so a rule that stops catching anything fails too.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
import sys
from typing import Callable

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / 'screw_calib'
ALLOWED_THIRD_PARTY_IN_CORE = {'numpy', 'scipy'}
#: Top-level ROS modules besides the ``*_msgs`` packages.
ROS_MODULES = {'rclpy', 'rosbags', 'mcap', 'mcap_ros2', 'rosbag2_py', 'rosidl_runtime_py',
               'rosidl_parser', 'builtin_interfaces', 'rmw', 'launch', 'launch_ros'}


@dataclass(frozen=True)
class ImportEdge:
    """One imported name (or module) as written in a source file."""

    path: Path          # the importing file
    line: int
    source: str         # dotted name of the importing module
    target: str         # dotted name of the module imported from
    name: str | None    # the name taken from ``target`` (None: ``import target``)

    @property
    def where(self) -> str:
        """Return ``file:line`` (relative to the package's parent) for messages."""
        return f'{self.path.as_posix()}:{self.line}'

    def modules(self) -> tuple[str, ...]:
        """Return ``target`` and ``target.name`` (``from pkg import module`` names a module)."""
        return (self.target,) if self.name is None else (self.target, f'{self.target}.{self.name}')


def module_name(path: Path, package: Path) -> str:
    """Return the dotted name of ``path`` inside ``package`` (``__init__``: the package)."""
    parts = list(path.relative_to(package.parent).with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def is_module(dotted: str, package: Path) -> bool:
    """Tell whether ``dotted`` is a module or package of the tree rooted at ``package``."""
    parts = dotted.split('.')
    if parts[0] != package.name:
        return False
    base = package.parent.joinpath(*parts)
    return base.with_suffix('.py').is_file() or (base / '__init__.py').is_file()


def import_edges(path: Path, package: Path) -> list[ImportEdge]:
    """List every import of a file, and every ``module._name`` read through an imported module."""
    source = module_name(path, package)
    is_package = path.name == '__init__.py'
    tree = ast.parse(path.read_text(encoding='utf-8'), filename=str(path))
    edges = []
    bound: dict[str, str] = {}      # local name -> module of the tree it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                edges.append(ImportEdge(path, node.lineno, source, alias.name, None))
                local = alias.asname or alias.name.split('.')[0]
                bound[local] = alias.name if alias.asname else local
        elif isinstance(node, ast.ImportFrom):
            target = node.module or ''
            if node.level:
                anchor = source.split('.')
                anchor = anchor[:len(anchor) - node.level + (1 if is_package else 0)]
                target = '.'.join(anchor + ([target] if target else []))
            for alias in node.names:
                edges.append(ImportEdge(path, node.lineno, source, target, alias.name))
                if is_module(f'{target}.{alias.name}', package):
                    bound[alias.asname or alias.name] = f'{target}.{alias.name}'
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, (ast.Name, ast.Attribute)):
            chain = dotted_chain(node.value)
            if chain is None or chain.split('.')[0] not in bound:
                continue
            head, _, rest = chain.partition('.')
            module = bound[head] + (f'.{rest}' if rest else '')
            if is_module(module, package) and is_private(node.attr):
                edges.append(ImportEdge(path, node.lineno, source, module, node.attr))
    return edges


def dotted_chain(node: ast.expr) -> str | None:
    """Return ``a.b.c`` for a chain of attribute reads on a name, else None."""
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        inner = dotted_chain(node.value)
        return None if inner is None else f'{inner}.{node.attr}'
    return None


def is_private(name: str) -> bool:
    """Tell whether ``name`` is private: a leading underscore, not a dunder (``__version__``)."""
    return name.startswith('_') and not (name.startswith('__') and name.endswith('__'))


def tree_edges(package: Path) -> list[ImportEdge]:
    """List the import edges of every module of the tree (paths relative to its parent)."""
    edges = []
    for path in sorted(package.rglob('*.py')):
        for edge in import_edges(path, package):
            edges.append(ImportEdge(path.relative_to(package.parent), edge.line, edge.source,
                                    edge.target, edge.name))
    return edges


def layer_of(module: str) -> str:
    """Return ``core``, ``io``, ``nodes``, ``commands``, ... (the second dotted name)."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else ''


def unit_of(module: str) -> str:
    """Return the unit private names stay inside: a core sub-package or module, or a layer."""
    parts = module.split('.')
    return '.'.join(parts[:3] if parts[1:2] == ['core'] else parts[:2])


def core_subpackages(package: Path) -> dict[str, set[str]]:
    """Map ``screw_calib.core.<name>`` of each core sub-package to its ``__all__``."""
    public = {}
    for init in sorted((package / 'core').glob('*/__init__.py')):
        public[module_name(init, package)] = declared_all(init)
    return public


def declared_all(init: Path) -> set[str]:
    """Return the names of a module's ``__all__`` (empty if it declares none)."""
    for node in ast.parse(init.read_text(encoding='utf-8')).body:
        if isinstance(node, ast.Assign) and any(
                isinstance(t, ast.Name) and t.id == '__all__' for t in node.targets):
            return {elt.value for elt in node.value.elts if isinstance(elt, ast.Constant)}
    return set()


def is_ros_module(top_level: str) -> bool:
    """Tell whether a top-level module is ROS: client library, bag reader or messages."""
    return top_level in ROS_MODULES or top_level.endswith('_msgs')


# ---- the rules: each returns 'file:line: what' per violation ------------------------------


def core_foreign_imports(package: Path) -> list[str]:
    """List core imports other than numpy, scipy, the standard library and the package."""
    found = []
    for edge in tree_edges(package):
        top = edge.target.split('.')[0]
        if layer_of(edge.source) == 'core' and not (
                top in ALLOWED_THIRD_PARTY_IN_CORE or top == package.name
                or top in sys.stdlib_module_names):
            kind = 'ROS module' if is_ros_module(top) else 'module outside numpy/scipy/stdlib'
            found.append(f'{edge.where}: core imports {kind} {edge.target}')
    return found


def upward_imports(package: Path, layer: str, forbidden: tuple[str, ...]) -> list[str]:
    """List imports by modules of ``layer`` of any module of the ``forbidden`` layers."""
    found = []
    for edge in tree_edges(package):
        if layer_of(edge.source) != layer:
            continue
        for module in edge.modules():
            if module.split('.')[0] == package.name and layer_of(module) in forbidden:
                found.append(f'{edge.where}: {layer} imports {module}')
                break
    return found


def core_upward_imports(package: Path) -> list[str]:
    """List core imports of io, nodes, commands or cli."""
    return upward_imports(package, 'core', ('io', 'nodes', 'commands', 'cli'))


def io_upward_imports(package: Path) -> list[str]:
    """List io imports of nodes, commands or cli."""
    return upward_imports(package, 'io', ('nodes', 'commands', 'cli'))


def through_public_api(package: Path, packages: dict[str, set[str]],
                       users: Callable[[str], bool]) -> list[str]:
    """List imports by ``users`` of ``packages`` other than a name of the package's ``__all__``."""
    found = []
    for edge in tree_edges(package):
        if not users(edge.source):
            continue
        for api, public in packages.items():
            if unit_of(edge.source) == unit_of(api):
                continue
            if edge.target.startswith(f'{api}.'):
                message = f'{edge.where}: imports {edge.target}; use {api}'
            elif edge.target == api and edge.name is not None and edge.name not in public:
                message = f'{edge.where}: {edge.name} is not in {api}.__all__'
            else:
                continue
            if message not in found:            # one line importing several names
                found.append(message)
    return found


def subpackage_bypasses(package: Path) -> list[str]:
    """List imports of a core sub-package from outside it not through its ``__all__``."""
    return through_public_api(package, core_subpackages(package), lambda source: True)


def private_imports(package: Path) -> list[str]:
    """List underscore names taken from a module of another core sub-package or layer."""
    found = []
    for edge in tree_edges(package):
        if not edge.target.startswith(f'{package.name}.') and edge.target != package.name:
            continue
        if unit_of(edge.target) == unit_of(edge.source):
            continue
        private = [part for part in edge.target.split('.') if is_private(part)]
        if edge.name is not None and is_private(edge.name):
            private.append(edge.name)
        if private:
            found.append(f'{edge.where}: {edge.source} uses {private[-1]} of {edge.target}')
    return found


def io_bypasses(package: Path) -> list[str]:
    """List imports of io by nodes and commands not as ``from screw_calib.io import <__all__>``."""
    io = f'{package.name}.io'
    return through_public_api(package, {io: declared_all(package / 'io' / '__init__.py')},
                              lambda source: layer_of(source) in ('nodes', 'commands'))


RULES = [core_foreign_imports, core_upward_imports, io_upward_imports, subpackage_bypasses,
         private_imports]


@pytest.mark.parametrize('rule', RULES, ids=lambda rule: rule.__name__)
def test_package_keeps_the_rule(rule: Callable[[Path], list[str]]) -> None:
    assert rule(PACKAGE) == []


def test_every_core_subpackage_declares_its_public_api() -> None:
    public = core_subpackages(PACKAGE)
    assert len(public) >= 8 and all(public.values()), public


# ---- self-tests: a clean planted tree passes, each planted violation is caught --------------


CLEAN_TREE = {
    '__init__.py': "__version__ = '1'\n",
    'core/__init__.py': '',
    'core/errors.py': 'class ModelError(Exception):\n    pass\n',
    'core/kinematics/__init__.py': (
        'from screw_calib.core.kinematics.chain import _helper, ArmModel\n'
        "__all__ = ['ArmModel']\n"),
    'core/kinematics/chain.py': (
        'import math\n\nimport numpy as np\n\nfrom screw_calib.core.errors import ModelError\n\n\n'
        'def _helper():\n    return np.zeros(3) + math.pi\n\n\n'
        'class ArmModel:\n    error = ModelError\n'),
    'core/identification/__init__.py': (
        'from screw_calib.core.identification.engine import identify\n'
        "__all__ = ['identify']\n"),
    'core/identification/engine.py': (
        'from screw_calib.core.identification import checks\n'
        'from screw_calib.core.kinematics import ArmModel\n\n\n'
        'def identify():\n    return checks._check(), ArmModel\n'),
    'core/identification/checks.py': 'def _check():\n    return True\n',
    'io/__init__.py': "from screw_calib.io.reader import read\n__all__ = ['read']\n",
    'io/reader.py': (
        'import rosbags\n\nfrom screw_calib.core.kinematics import ArmModel\n\n\n'
        'def read():\n    return rosbags, ArmModel\n'),
    'nodes/__init__.py': '',
    'nodes/common.py': 'def _qos():\n    return 1\n',
    'nodes/node.py': (
        'import rclpy\nfrom sensor_msgs.msg import Imu\n\n'
        'from screw_calib import __version__\nfrom screw_calib.core import kinematics\n'
        'from screw_calib.io import read\nfrom screw_calib.nodes.common import _qos\n\n\n'
        'def run():\n    return rclpy, Imu, __version__, kinematics.ArmModel, read, _qos\n'),
    'commands/__init__.py': '',
    'commands/identify.py': (
        'from screw_calib.io import read\n\n\ndef _metadata():\n    return read\n'),
}

PLANTED = [
    ('core/kinematics/chain.py', 'import rclpy\n', core_foreign_imports, 'ROS module rclpy'),
    ('core/kinematics/chain.py', 'from sensor_msgs.msg import Imu\n', core_foreign_imports,
     'ROS module sensor_msgs.msg'),
    ('core/errors.py', 'from rosbags.rosbag2 import Reader\n', core_foreign_imports,
     'ROS module rosbags.rosbag2'),
    ('core/identification/engine.py', 'def f():\n    import mcap.reader\n',
     core_foreign_imports, 'ROS module mcap.reader'),
    ('core/errors.py', 'import yaml\n', core_foreign_imports, 'outside numpy/scipy/stdlib yaml'),
    ('core/identification/engine.py', 'from screw_calib.io.reader import read\n',
     core_upward_imports, 'core imports screw_calib.io.reader'),
    ('core/kinematics/chain.py', 'from screw_calib import nodes\n', core_upward_imports,
     'core imports screw_calib.nodes'),
    ('core/errors.py', 'def f():\n    import screw_calib.commands.identify\n',
     core_upward_imports, 'core imports screw_calib.commands.identify'),
    ('io/reader.py', 'from screw_calib.nodes.node import run\n', io_upward_imports,
     'io imports screw_calib.nodes.node'),
    ('io/__init__.py', 'from screw_calib.commands import identify\n', io_upward_imports,
     'io imports screw_calib.commands'),
    ('io/reader.py', 'from screw_calib.core.kinematics.chain import ArmModel\n',
     subpackage_bypasses, 'imports screw_calib.core.kinematics.chain; use '
     'screw_calib.core.kinematics'),
    ('core/identification/engine.py', 'import screw_calib.core.kinematics.chain\n',
     subpackage_bypasses, 'use screw_calib.core.kinematics'),
    ('nodes/node.py', 'from screw_calib.core.kinematics import _helper\n', subpackage_bypasses,
     '_helper is not in screw_calib.core.kinematics.__all__'),
    ('nodes/node.py', 'from screw_calib.commands.identify import _metadata\n', private_imports,
     'uses _metadata of screw_calib.commands.identify'),
    ('nodes/node.py', 'def f():\n    from screw_calib.commands.identify import _metadata\n',
     private_imports, 'uses _metadata of screw_calib.commands.identify'),
    ('nodes/node.py', 'from screw_calib.commands import identify\nidentify._metadata()\n',
     private_imports, 'uses _metadata of screw_calib.commands.identify'),
    ('io/reader.py', 'from screw_calib.core.kinematics.chain import _helper\n',
     private_imports, 'uses _helper of screw_calib.core.kinematics.chain'),
    ('core/identification/engine.py', 'from screw_calib.core.kinematics import chain\n'
     'chain._helper()\n', private_imports, 'uses _helper of screw_calib.core.kinematics.chain'),
    ('commands/identify.py', 'from screw_calib.nodes.common import _qos\n', private_imports,
     'uses _qos of screw_calib.nodes.common'),
    ('core/identification/engine.py', 'from ..kinematics.chain import _helper\n',
     private_imports, 'uses _helper of screw_calib.core.kinematics.chain'),
    ('io/__init__.py', 'from .reader import _parse\nfrom ..nodes import common\n',
     io_upward_imports, 'io imports screw_calib.nodes'),
    ('nodes/node.py', 'from screw_calib.io.reader import read\n', io_bypasses,
     'imports screw_calib.io.reader; use screw_calib.io'),
    ('commands/identify.py', 'import screw_calib.io.reader\n', io_bypasses,
     'use screw_calib.io'),
    ('nodes/node.py', 'from screw_calib.io import reader\n', io_bypasses,
     'reader is not in screw_calib.io.__all__'),
]


def plant(root: Path, files: dict[str, str]) -> Path:
    """Write a tree of ``screw_calib`` modules under ``root``; return the package folder."""
    package = root / 'screw_calib'
    for name, text in files.items():
        path = package / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding='utf-8')
    return package


@pytest.mark.parametrize('rule', RULES + [io_bypasses], ids=lambda rule: rule.__name__)
def test_planted_clean_tree_passes(tmp_path: Path, rule: Callable[[Path], list[str]]) -> None:
    assert rule(plant(tmp_path, CLEAN_TREE)) == []


@pytest.mark.parametrize('file, added, rule, expected', PLANTED,
                         ids=[f'{rule.__name__}-{i}' for i, (_, _, rule, _) in enumerate(PLANTED)])
def test_planted_violation_is_caught(tmp_path: Path, file: str, added: str,
                                     rule: Callable[[Path], list[str]], expected: str) -> None:
    files = dict(CLEAN_TREE)
    files[file] = files[file] + added
    found = rule(plant(tmp_path, files))
    assert len(found) == 1 and found[0].startswith(f'screw_calib/{file}:'), found
    assert expected in found[0], found
