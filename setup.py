"""ament_python / pip build script for screw_calib."""

from glob import glob
import os
import re

from setuptools import find_packages, setup

PACKAGE = 'screw_calib'
HERE = os.path.dirname(os.path.abspath(__file__))


def package_xml_version() -> str:
    """Read the version from package.xml so both manifests always agree."""
    with open(os.path.join(HERE, 'package.xml'), encoding='utf-8') as stream:
        match = re.search(r'<version>([^<]+)</version>', stream.read())
    if match is None:
        raise RuntimeError('package.xml: expected a <version> element, found none')
    return match.group(1).strip()


EXECUTABLES = {
    'calibrate': 'screw_calib.nodes.calibrate:main',
    'identify': 'screw_calib.commands.identify:main',
    'mock_arm': 'screw_calib.nodes.mock_arm:main',
    'trajectory_commander': 'screw_calib.nodes.trajectory_commander:main',
    'recorder': 'screw_calib.nodes.recorder:main',
    'identifier': 'screw_calib.nodes.identifier:main',
    'replay': 'screw_calib.nodes.replay:main',
}

setup(
    name=PACKAGE,
    version=package_xml_version(),
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        ('share/' + PACKAGE + '/config', sorted(glob('config/*'))),
    ],
    install_requires=['setuptools', 'numpy', 'scipy', 'rosbags', 'mcap', 'PyYAML', 'tqdm'],
    extras_require={
        'test': ['pytest', 'modern_robotics', 'yourdfpy', 'mcap-ros2-support'],
    },
    zip_safe=True,
    maintainer='screw_calib developers',
    maintainer_email='screw_calib@example.com',
    description='Identify serial-arm screw axes from one tip IMU; serve FK, Jacobian, tip poses.',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={
        'console_scripts': [f'{name} = {target}' for name, target in EXECUTABLES.items()]
        + ['screw-calib = screw_calib.cli:main'],
    },
)
