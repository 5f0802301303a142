"""URDF export: an independent URDF library (yourdfpy) reproduces the core's T(q) to 1e-9."""

import dataclasses
import io
import math
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from screw_calib.core.description import link_sketch, urdf_from_model
from screw_calib.core.errors import ModelError
from screw_calib.core.kinematics import (
    ArmModel, Joint, matrix_from_rpy, ranger_mark1, rpy_from_matrix, seven_dof_arm,
    thesis_table_5_1_arm, tip_pose_from_joints)
import yourdfpy


def mixed_model() -> ArmModel:
    """Ranger Mark I with one joint made prismatic, limits on some joints, home offsets."""
    model, _ = ranger_mark1()
    joints = list(model.joints)
    joints[3] = Joint('slide', 'prismatic', joints[3].axis, np.zeros(3), home=0.07,
                      lower=-0.5, upper=0.6)
    joints[1] = dataclasses.replace(joints[1], lower=-2.0, upper=3.0)
    joints[5] = dataclasses.replace(joints[5], home=-1.3)
    return ArmModel(tuple(joints), reference_frame='base_ref', imu_frame='imu')


def load(text: str, tmp_path) -> yourdfpy.URDF:
    """Write the URDF to a file and load it with yourdfpy (no meshes)."""
    path = tmp_path / 'arm.urdf'
    path.write_text(text, encoding='utf-8')
    return yourdfpy.URDF.load(str(path), load_meshes=False)


def random_positions_within_limits(model: ArmModel, rng, count: int) -> np.ndarray:
    """Random encoder positions around home, inside the limits."""
    q = model.home + rng.uniform(-1.5, 1.5, (count, model.dof))
    return np.clip(q, model.lower, model.upper)


@pytest.mark.parametrize('make', [lambda: ranger_mark1()[0], lambda: seven_dof_arm()[0],
                                  thesis_table_5_1_arm, mixed_model])
def test_yourdfpy_fk_equals_core_fk(tmp_path, make):
    model = make()
    robot = load(urdf_from_model(model), tmp_path)
    assert set(robot.actuated_joint_names) == set(model.names)
    rng = np.random.default_rng(20)
    for q in random_positions_within_limits(model, rng, 20):
        robot.update_cfg(dict(zip(model.names, q)))
        pose = robot.get_transform(frame_to=model.imu_frame, frame_from=model.reference_frame)
        np.testing.assert_allclose(pose, tip_pose_from_joints(model, q), rtol=0, atol=1e-9)


def test_home_encoder_positions_give_identity(tmp_path):
    model, _ = ranger_mark1()   # home pose (0, 0.63, 1.2109, 0, 2.2, 0): offsets matter
    robot = load(urdf_from_model(model), tmp_path)
    robot.update_cfg(dict(zip(model.names, model.home)))
    np.testing.assert_allclose(robot.get_transform('imu_link', 'imu_home'), np.eye(4),
                               atol=1e-12)
    robot.update_cfg(dict(zip(model.names, np.zeros(model.dof))))
    assert np.abs(robot.get_transform('imu_link', 'imu_home') - np.eye(4)).max() > 0.1


def test_joint_types_limits_and_names():
    root = ElementTree.fromstring(urdf_from_model(mixed_model(), robot_name='ranger').split(
        '\n', 1)[1])
    assert root.tag == 'robot' and root.get('name') == 'ranger'
    joints = {j.get('name'): j for j in root.iter('joint')}
    assert list(joints) == ['joint_1', 'joint_2', 'joint_3', 'slide', 'joint_5', 'joint_6',
                            'imu_joint']
    assert joints['joint_1'].get('type') == 'continuous'
    assert joints['joint_1'].find('limit') is None
    assert joints['joint_2'].get('type') == 'revolute'
    assert float(joints['joint_2'].find('limit').get('upper')) == 3.0
    assert joints['slide'].get('type') == 'prismatic'
    assert float(joints['slide'].find('limit').get('lower')) == -0.5
    assert joints['imu_joint'].get('type') == 'fixed'
    assert joints['imu_joint'].find('child').get('link') == 'imu'
    links = [link.get('name') for link in root.iter('link')]
    assert links == ['base_ref'] + [f'link_{i}' for i in range(1, 7)] + ['imu']
    chain = [(j.find('parent').get('link'), j.find('child').get('link')) for j in joints.values()]
    assert chain == list(zip(links[:-1], links[1:]))


def test_unbounded_prismatic_gets_a_finite_limit(tmp_path):
    joint = Joint('slide', 'prismatic', np.array([0.0, 0.0, 1.0]), np.zeros(3), home=0.2)
    model = ArmModel((joint,))
    robot = load(urdf_from_model(model), tmp_path)
    robot.update_cfg({'slide': 1.2})
    np.testing.assert_allclose(robot.get_transform('imu_link', 'imu_home')[:3, 3], [0, 0, 1.0],
                               atol=1e-12)


def test_name_collisions_are_rejected():
    model = dataclasses.replace(thesis_table_5_1_arm(), imu_frame='link_5')
    with pytest.raises(ModelError, match='unique'):
        urdf_from_model(model)
    renamed = ArmModel((dataclasses.replace(thesis_table_5_1_arm().joints[0],
                                            name='imu_link_joint'),))
    with pytest.raises(ModelError, match='reserved'):
        urdf_from_model(renamed)


@pytest.mark.parametrize('rpy', [(0.3, -0.2, 1.1), (-2.9, 1.2, -0.4), (0.5, math.pi / 2, 0.2),
                                 (0.1, -math.pi / 2 + 1e-9, 0.7), (3.0, 0.0, -3.0)])
def test_rpy_from_matrix_recomposes_the_matrix(rpy):
    rotation = matrix_from_rpy(*rpy)
    np.testing.assert_allclose(matrix_from_rpy(*rpy_from_matrix(rotation)), rotation,
                               rtol=0, atol=1e-14)


def test_urdf_is_loadable_from_bytes():
    text = urdf_from_model(thesis_table_5_1_arm())
    robot = yourdfpy.URDF.load(io.BytesIO(text.encode('utf-8')), load_meshes=False)
    assert robot.base_link == 'imu_home'


def visual_endpoints(robot: yourdfpy.URDF, reference: str) -> np.ndarray:
    """End points of every visual cylinder, in the reference frame at the current pose."""
    ends = []
    for link in robot.robot.links:
        pose = robot.get_transform(link.name, reference)
        for visual in link.visuals:
            half = 0.5 * visual.geometry.cylinder.length
            for sign in (-1.0, 1.0):
                ends.append((pose @ visual.origin @ np.array([0.0, 0.0, sign * half, 1.0]))[:3])
    return np.array(ends)


@pytest.mark.parametrize('make', [lambda: ranger_mark1()[0], mixed_model])
def test_visuals_follow_the_link_sketch_at_any_pose(tmp_path, make):
    model = make()
    robot = load(urdf_from_model(model), tmp_path)
    rng = np.random.default_rng(8)
    for q in random_positions_within_limits(model, rng, 3):
        robot.update_cfg(dict(zip(model.names, q)))
        ends = visual_endpoints(robot, model.reference_frame)
        for point in link_sketch(model, q).points:
            assert np.min(np.linalg.norm(ends - point, axis=1)) < 1e-9
    bare = load(urdf_from_model(model, visuals=False), tmp_path)
    assert all(not link.visuals for link in bare.robot.links)
