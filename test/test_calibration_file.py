"""Calibration file schema v1: exact round trips and validation errors naming joint and field."""

import copy
import dataclasses
import math

import numpy as np
import pytest

from screw_calib.core.description import model_from_dict, model_to_dict
from screw_calib.core.errors import ModelError
from screw_calib.core.kinematics import (
    ArmModel, Joint, JointQuality, ranger_mark1, thesis_table_5_1_arm, tip_pose_from_joints)
from screw_calib.io.calibration_file import (
    dumps_calibration, loads_calibration, read_calibration, write_calibration)
import yaml

ISSUE_EXAMPLE = """
screw_calib:
  version: 1
  reference_frame: imu_home   # the IMU frame at the home pose; T(home) = identity
  imu_frame: imu_link
  joints:                      # chain order, base first
    - name: joint_1
      type: revolute           # or prismatic
      axis: [0.0, 0.0, 1.0]
      point: [0.1, 0.2, 0.0]   # [m]
      home: 0.0                # joint position at home [rad or m]
"""


def assert_models_identical(a: ArmModel, b: ArmModel) -> None:
    """Bit-for-bit equality of every stored field."""
    assert (a.reference_frame, a.imu_frame, a.names) == (b.reference_frame, b.imu_frame, b.names)
    for ja, jb in zip(a.joints, b.joints):
        assert ja.type == jb.type
        assert np.array_equal(ja.axis, jb.axis), ja.name
        assert np.array_equal(ja.point, jb.point), ja.name
        assert (ja.home, ja.lower, ja.upper) == (jb.home, jb.lower, jb.upper)
        if ja.quality is None:
            assert jb.quality is None
        else:
            qa, qb = dataclasses.asdict(ja.quality), dataclasses.asdict(jb.quality)
            for key in qa:
                if isinstance(qa[key], float) and math.isnan(qa[key]):
                    assert math.isnan(qb[key])
                else:
                    assert qa[key] == qb[key], key


def random_model(seed: int) -> ArmModel:
    """Build a random chain with limits, quality, a prismatic joint and metadata."""
    rng = np.random.default_rng(seed)
    joints = []
    for i in range(6):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        kind = 'prismatic' if i == 2 else 'revolute'
        quality = None
        if i % 2 == 0:
            quality = JointQuality(axis_std_deg=float(rng.uniform(0, 0.1)),
                                   point_std_mm=float(rng.uniform(0, 1)),
                                   residual_rms=math.nan if i == 4 else 0.0123,
                                   arcs=6, samples=int(rng.integers(1000, 9000)),
                                   warnings=('IMU near the axis',) if i == 0 else ())
        lower, upper = (-math.inf, math.inf) if i == 1 else sorted(rng.uniform(-3, 3, 2))
        joints.append(Joint(f'j{i}', kind, axis, rng.normal(size=3) * 0.5,
                            home=float(rng.uniform(-1, 1)), lower=lower, upper=upper,
                            quality=quality))
    return ArmModel(tuple(joints), reference_frame='imu_home', imu_frame='imu_link',
                    metadata={'lag_s': 0.0021, 'gravity': [0.0, -1.2, -9.7], 'method': 'ls'})


def test_issue_example_is_read():
    model = loads_calibration(ISSUE_EXAMPLE)
    assert model.names == ('joint_1',)
    assert np.array_equal(model.joints[0].axis, [0.0, 0.0, 1.0])
    assert np.array_equal(model.joints[0].point, [0.1, 0.2, 0.0])
    assert model.joints[0].quality is None
    np.testing.assert_allclose(model.screws[0], [0, 0, 1, 0.2, -0.1, 0])


@pytest.mark.parametrize('seed', range(5))
def test_random_model_round_trip_is_bit_exact(tmp_path, seed):
    model = random_model(seed)
    path = write_calibration(tmp_path / 'sub' / 'calibration.yaml', model)
    again = read_calibration(path)
    assert_models_identical(model, again)
    assert again.metadata == model.metadata
    assert dumps_calibration(again) == path.read_text(encoding='utf-8')
    q = np.random.default_rng(seed).uniform(-1, 1, (10, 6))
    assert np.array_equal(tip_pose_from_joints(model, q), tip_pose_from_joints(again, q))


def test_reference_arms_round_trip_and_metadata_argument():
    for model in (ranger_mark1()[0], thesis_table_5_1_arm()):
        again = loads_calibration(dumps_calibration(model, {'lag_s': np.float64(0.003)}))
        assert_models_identical(model, again)
        assert again.metadata == {'lag_s': 0.003}


def test_file_layout_matches_the_schema():
    model = random_model(0)
    data = yaml.safe_load(dumps_calibration(model))
    body = data['screw_calib']
    assert list(body) == ['version', 'reference_frame', 'imu_frame', 'joints', 'metadata']
    assert body['version'] == 1
    first = body['joints'][0]
    assert list(first)[:5] == ['name', 'type', 'axis', 'point', 'home']
    assert set(first['limits']) == {'lower', 'upper'}
    assert first['warnings'] == ['IMU near the axis']
    assert 'limits' not in body['joints'][1]
    assert 'residual_rms' not in body['joints'][4]   # NaN quality figures are left out


def valid_dict() -> dict:
    """Return a valid two-joint mapping to corrupt."""
    return model_to_dict(random_model(1))


def corrupt(path: tuple, value=None, delete=False) -> dict:
    """Return a copy of ``valid_dict`` with one entry replaced or deleted."""
    data = copy.deepcopy(valid_dict())
    target = data
    for key in path[:-1]:
        target = target[key]
    if delete:
        del target[path[-1]]
    else:
        target[path[-1]] = value
    return data


JOINTS = ('screw_calib', 'joints')


@pytest.mark.parametrize('data, words', [
    (corrupt(('screw_calib', 'version'), 2), ['version', 'expected 1', 'got 2']),
    (corrupt(('screw_calib', 'version'), '1'), ['version']),
    (corrupt(('screw_calib', 'version'), delete=True), ['version', 'missing']),
    (corrupt(JOINTS + (1, 'axis'), [0.0, 0.0, 1.01]), ["'j1'", 'axis', 'unit', '1.01']),
    (corrupt(JOINTS + (1, 'axis'), [0.0, 0.0]), ["'j1'", 'axis', '3 numbers']),
    (corrupt(JOINTS + (1, 'axis'), ['0', 0.0, 1.0]), ["'j1'", 'axis', 'number']),
    (corrupt(JOINTS + (1, 'axis'), [math.nan, 0.0, 1.0]), ["'j1'", 'axis', 'finite']),
    (corrupt(JOINTS + (2, 'point'), 'origin'), ["'j2'", 'point']),
    (corrupt(JOINTS + (3, 'home'), delete=True), ["'j3'", 'home', 'missing']),
    (corrupt(JOINTS + (3, 'home'), True), ["'j3'", 'home', 'number']),
    (corrupt(JOINTS + (3, 'type'), 'spherical'), ["'j3'", 'type', 'spherical']),
    (corrupt(JOINTS + (0, 'arcs'), 2.5), ["'j0'", 'arcs', 'integer']),
    (corrupt(JOINTS + (0, 'warnings'), 'bad'), ["'j0'", 'warnings']),
    (corrupt(JOINTS + (0, 'axis_std'), 0.1), ["'j0'", 'unknown', 'axis_std']),
    (corrupt(JOINTS + (0, 'limits'), {'lower': 1.0, 'upper': -1.0}), ["'j0'", 'limits']),
    (corrupt(JOINTS + (0, 'limits'), {'lower': 1.0}), ["'j0'", 'limits', 'upper']),
    (corrupt(JOINTS + (0, 'name'), ''), ['joints[0]', 'name']),
    (corrupt(JOINTS + (1, 'name'), 'j0'), ['duplicates', 'j0']),
    (corrupt(('screw_calib', 'joints'), []), ['joints', 'non-empty']),
    (corrupt(('screw_calib', 'imu_frame'), 7), ['imu_frame']),
    (corrupt(('screw_calib', 'reference_frame'), delete=True), ['reference_frame', 'missing']),
    (corrupt(('screw_calib', 'lag_s'), 0.1), ['unknown', 'lag_s']),
    (corrupt(('screw_calib', 'metadata'), [1, 2]), ['metadata', 'mapping']),
    ({'calibration': {}}, ['screw_calib']),
    ([1, 2], ['screw_calib']),
])
def test_invalid_calibration_is_rejected_with_joint_and_field(data, words):
    with pytest.raises(ModelError) as info:
        model_from_dict(data, source='cal.yaml')
    message = str(info.value)
    assert message.startswith('cal.yaml')
    for word in words:
        assert word in message


def test_axis_slightly_off_unit_is_accepted_but_clearly_wrong_is_not():
    ok = corrupt(JOINTS + (1, 'axis'), [0.0, 0.0, 1.0 + 5e-7])
    assert model_from_dict(ok).joints[1].axis[2] == pytest.approx(1.0, abs=1e-12)
    with pytest.raises(ModelError, match='unit'):
        model_from_dict(corrupt(JOINTS + (1, 'axis'), [0.0, 0.0, 1.0 + 2e-6]))


def test_file_errors_name_the_file(tmp_path):
    missing = tmp_path / 'missing.yaml'
    with pytest.raises(ModelError, match='missing.yaml'):
        read_calibration(missing)
    broken = tmp_path / 'broken.yaml'
    broken.write_text('screw_calib: [unclosed\n', encoding='utf-8')
    with pytest.raises(ModelError, match='broken.yaml.*YAML'):
        read_calibration(broken)


def test_unstorable_metadata_is_rejected():
    with pytest.raises(ModelError, match='metadata.when'):
        model_to_dict(thesis_table_5_1_arm(), {'when': object()})


ACCURACY_SECTION = {
    'tip_rms_mm': 0.41, 'basis': ['propagated covariance', 'fit residuals'],
    'tip_sigma_rms_mm': 0.2, 'tip_sigma_p95_mm': 0.33, 'per_joint_mm': {'j0': 0.3, 'j1': 0.28},
    'poses': 200, 'spread_rad': 0.5, 'residual_inflation': 2.05, 'verification_ratio': None,
    'misfit_joints': []}


def test_accuracy_section_round_trips_at_the_top_level():
    model = random_model(2)
    text = dumps_calibration(model, {'accuracy': ACCURACY_SECTION})
    body = yaml.safe_load(text)['screw_calib']
    assert body['accuracy'] == ACCURACY_SECTION
    assert 'accuracy' not in body['metadata']
    assert loads_calibration(text).metadata['accuracy'] == ACCURACY_SECTION


@pytest.mark.parametrize('change, words', [
    ({'tip_rms_mm': -1.0}, ['accuracy.tip_rms_mm', '>= 0']),
    ({'tip_rms_mm': 'small'}, ['accuracy.tip_rms_mm', 'number']),
    ({'per_joint_mm': [0.3]}, ['accuracy.per_joint_mm', 'mapping']),
    ({'basis': 'covariance'}, ['accuracy.basis', 'list of strings']),
    ({'poses': 0}, ['accuracy.poses', 'integer >= 1']),
    ({'tip_rms': 1.0}, ['accuracy', "unknown field 'tip_rms'"]),
])
def test_bad_accuracy_section_is_named(change, words):
    data = valid_dict()
    data['screw_calib']['accuracy'] = {**ACCURACY_SECTION, **change}
    with pytest.raises(ModelError) as info:
        model_from_dict(data, source='calib.yaml')
    for word in words:
        assert word in str(info.value)
