"""
Calibration file schema (version 1): plain-python dictionaries to and from ``ArmModel``.

The YAML file (written and read by the io layer, ``calibration_file``) holds exactly the
mapping produced here::

    screw_calib:
      version: 1
      reference_frame: imu_home   # the IMU frame at the home pose; T(home) = identity
      imu_frame: imu_link
      joints:                     # chain order, base first
        - name: joint_1
          type: revolute          # or prismatic
          axis: [0.0, 0.0, 1.0]   # unit vector in reference_frame
          point: [0.1, 0.2, 0.0]  # [m] foot of the perpendicular from the reference origin
          home: 0.0               # joint position at home [rad or m]
          limits: {lower: -3.1, upper: 3.1}       # optional [rad or m]
          axis_std_deg: 0.01      # optional quality fields written by the identifier
          point_std_mm: 0.1
          residual_rms: 0.02
          arcs: 6
          samples: 6000
          gyro_scale: 1.0         # gyro rad per encoder rad the lever arm was fitted with
          downweighted_rows: 0    # point-fit rows set aside (bursts)
          warnings: []
      metadata: {lag_s: 0.002}    # optional, free-form (numbers, strings, lists, mappings)
      imu:                        # optional: IMU terms estimated with the joints (null = not
        lag_offset_s: 0.002       # estimated); every result is in the accelerometer's frame
        lag_drift: 3.0e-4         # [s/s] IMU clock-rate error
        lag_drift_std: 2.0e-6
        drift_applied: true
        accel_delay_s: 1.6e-3     # [s] accelerometer late against the gyro (its filter)
        accel_delay_std_s: 1.0e-4
        accel_delay_applied: true
        accel_matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]  # raw = M f + b
        accel_matrix_std: [[...]]  # same shape
        gyro_matrix: [[...]]      # raw gyro = M_g omega + b_g, omega in the accel frame
        gyro_matrix_std: [[...]]
        matrices_applied: false   # the matrices are identity unless applied
        matrix_terms: []          # applied: [gyro rotation, gyro scale, gyro cross-axis,
                                  # accelerometer matrix], the largest nested set significant
        significance_f: 1.2       # F of the terms left unapplied, together
        accel_scale_from_gravity: 1.0003   # rest |accel| / gravity_magnitude
        unobservable: [...]       # terms the motion left unobservable, with the motion to fix it
        calibration:              # optional: the IMU pass (multi-position calibration)
          accel_matrix: [[...]]   # symmetric, raw = M f + b; gyro_matrix: raw = M_g omega + b_g
          gyro_matrix: [[...]]
          accel_matrix_std: [[...]]
          gyro_matrix_std: [[...]]
          accel_bias: [...]       # [m/s^2] during the pass; gyro_bias [rad/s]; *_std beside
          orientation_spread: 0.52  # smallest singular value of the gravity directions / sqrt(K)
          orientations: 15
          pass_interval_s: [0.6, 48.3]
          calibrated_at: '2026-12-17T12:00:00+00:00'
          residual_rms: 0.0017    # gravity-magnitude residual [m/s^2]
          source: pass            # or the file it was loaded from
      accuracy:                   # optional: estimated accuracy of T(q) (no ground truth needed)
        tip_rms_mm: 0.4           # estimated RMS tip position error over the workspace sample
        basis: [...]              # how it was formed: covariance, residual and verification terms
        tip_sigma_rms_mm: 0.2     # tip 1-sigma of the propagated covariance over the sample: RMS
        tip_sigma_p95_mm: 0.3     # and 95th percentile
        per_joint_mm: {joint_1: 0.1}   # each joint's share of tip_rms_mm (root sum square)
        poses: 200                # workspace sample: uniform within home +- spread_rad per joint
        spread_rad: 0.5
        residual_inflation: 1.3   # factor on the propagated 1-sigma from the fit residuals
        verification_ratio: 1.1   # verification misfit / covariance prediction (null: no motion)
        misfit_joints: []         # joints the verification misfit points at
      order:                      # optional: where the chain order came from
        joints: [joint_1, ...]    # the order used, base first
        source: data              # data | joint_state (not checked) | given (--joints)
        confidence: 1.0           # share of the best order among those the data allow (null:
        best: {order: [...], rate_residual_rms: 0.002, specific_force_residual_rms: 0.015}
        runner_up: {...}          # the data did not decide), given: {...}, note, warnings
      verification:               # optional: the model against motion it was not fitted on
        holds: 4                  # holds away from home, multi-joint moves
        moves: 5
        orientation_error_deg_rms: 0.01   # gravity direction at the holds [deg]
        orientation_error_deg_max: 0.02
        rate_residual_rms: 0.002          # along the moves [rad/s]
        specific_force_residual_rms: 0.015  # [m/s^2]
        per_hold: [...]           # start_s, end_s, orientation_error_deg
        per_move: [...]           # start_s, end_s, joints, both residuals

Reading validates everything and raises ``ModelError`` naming the joint and the field; an axis
whose norm is off by more than 1e-6 is rejected, never silently normalised. Floats pass through
unchanged, so a model written and read back is bit-for-bit identical.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from screw_calib.core.errors import ModelError
from screw_calib.core.kinematics import ArmModel, Joint, JOINT_TYPES, JointQuality, UNIT_TOLERANCE

SCHEMA_VERSION = 1
ROOT_KEY = 'screw_calib'
#: Optional free-form sections, written from and read back into ``ArmModel.metadata``.
RESULT_SECTIONS = ('order', 'verification')
TOP_LEVEL_KEYS = ('version', 'reference_frame', 'imu_frame', 'joints', 'metadata', 'imu',
                  'accuracy') + RESULT_SECTIONS
#: Keys of the optional ``imu`` section and their kinds.
IMU_MATRIX_KEYS = ('accel_matrix', 'accel_matrix_std', 'gyro_matrix', 'gyro_matrix_std')
IMU_NUMBER_KEYS = ('lag_offset_s', 'lag_drift', 'lag_drift_std', 'significance_f',
                   'accel_scale_from_gravity', 'accel_delay_s', 'accel_delay_std_s')
IMU_FLAG_KEYS = ('drift_applied', 'matrices_applied', 'accel_delay_applied')
IMU_KEYS = IMU_NUMBER_KEYS + IMU_FLAG_KEYS + IMU_MATRIX_KEYS + ('unobservable', 'matrix_terms',
                                                                'calibration')
#: Keys of ``imu.calibration`` (the IMU pass: ``core.identification.ImuCalibration``).
PASS_MATRIX_KEYS = ('accel_matrix', 'gyro_matrix', 'accel_matrix_std', 'gyro_matrix_std')
PASS_VECTOR_KEYS = ('accel_bias', 'gyro_bias', 'accel_bias_std', 'gyro_bias_std')
PASS_NUMBER_KEYS = ('orientation_spread', 'residual_rms')
PASS_KEYS = PASS_MATRIX_KEYS + PASS_VECTOR_KEYS + PASS_NUMBER_KEYS + (
    'orientations', 'pass_interval_s', 'calibrated_at', 'source')
#: Keys of the optional ``accuracy`` section and their kinds (null = not estimated).
ACCURACY_NUMBER_KEYS = ('tip_rms_mm', 'tip_sigma_rms_mm', 'tip_sigma_p95_mm', 'spread_rad',
                        'residual_inflation', 'verification_ratio')
ACCURACY_KEYS = ACCURACY_NUMBER_KEYS + ('basis', 'per_joint_mm', 'poses', 'misfit_joints')
REQUIRED_TOP_LEVEL_KEYS = ('version', 'reference_frame', 'imu_frame', 'joints')
JOINT_KEYS = ('name', 'type', 'axis', 'point', 'home', 'limits')
REQUIRED_JOINT_KEYS = ('name', 'type', 'axis', 'point', 'home')
FLOAT_QUALITY_KEYS = ('axis_std_deg', 'point_std_mm', 'residual_rms', 'gyro_scale')
INT_QUALITY_KEYS = ('arcs', 'samples', 'downweighted_rows')
QUALITY_KEYS = FLOAT_QUALITY_KEYS + INT_QUALITY_KEYS + ('warnings',)


def model_to_dict(model: ArmModel, metadata: Mapping[str, Any] | None = None) -> dict:
    """
    Convert an arm model to the version-1 calibration mapping.

    Parameters
    ----------
    model : ArmModel
        The chain to store.
    metadata : mapping, optional
        Extra free-form entries stored under ``screw_calib.metadata``; merged over (and taking
        precedence over) ``model.metadata``.

    Returns
    -------
    dict
        ``{'screw_calib': {...}}`` with plain python types only (float, int, str, list, dict),
        ready for ``yaml.safe_dump``.

    Raises
    ------
    ModelError
        If ``model`` is not an ``ArmModel`` or the metadata holds a value that cannot be stored.

    """
    if not isinstance(model, ArmModel):
        raise ModelError(f'model: expected an ArmModel, got {type(model).__name__}')
    joints = []
    for joint in model.joints:
        entry: dict[str, Any] = {
            'name': joint.name,
            'type': joint.type,
            'axis': [float(x) for x in joint.axis],
            'point': [float(x) for x in joint.point],
            'home': float(joint.home),
        }
        if math.isfinite(joint.lower) or math.isfinite(joint.upper):
            entry['limits'] = {'lower': float(joint.lower), 'upper': float(joint.upper)}
        quality = joint.quality
        if quality is not None:
            for key in FLOAT_QUALITY_KEYS:
                value = float(getattr(quality, key))
                if not math.isnan(value):
                    entry[key] = value
            for key in INT_QUALITY_KEYS:
                entry[key] = int(getattr(quality, key))
            entry['warnings'] = [str(text) for text in quality.warnings]
        joints.append(entry)
    body: dict[str, Any] = {
        'version': SCHEMA_VERSION,
        'reference_frame': model.reference_frame,
        'imu_frame': model.imu_frame,
        'joints': joints,
    }
    merged = dict(model.metadata or {})
    merged.update(metadata or {})
    imu = merged.pop('imu', None)
    accuracy = merged.pop('accuracy', None)
    sections = {key: merged.pop(key, None) for key in RESULT_SECTIONS}
    if merged:
        body['metadata'] = _plain(merged, 'metadata')
    if imu is not None:
        body['imu'] = _imu_section(_plain(imu, 'imu'), 'imu')
    if accuracy is not None:
        body['accuracy'] = _accuracy_section(_plain(accuracy, 'accuracy'), 'accuracy')
    for key, value in sections.items():
        if value is None:
            continue
        section = _plain(value, key)
        if not isinstance(section, dict):
            raise ModelError(f'{key}: expected a mapping, got {_describe(section)}')
        body[key] = section
    return {ROOT_KEY: body}


def model_from_dict(data: Any, source: str = 'calibration') -> ArmModel:
    """
    Validate a version-1 calibration mapping and build the arm model.

    Parameters
    ----------
    data : mapping
        ``{'screw_calib': {...}}`` as loaded from YAML.
    source : str
        Where the data came from (a file name), used as the prefix of error messages.

    Returns
    -------
    ArmModel
        The chain, with ``JointQuality`` attached to joints that carry quality fields and the
        ``metadata`` mapping (empty if absent) in ``ArmModel.metadata``.

    Raises
    ------
    ModelError
        Unknown version, missing or unknown fields, wrong types, a non-unit axis, or anything
        else that makes the file unusable; the message names the joint and the field.

    """
    if not isinstance(data, Mapping) or ROOT_KEY not in data:
        raise ModelError(f'{source}: expected a mapping with top-level key {ROOT_KEY!r}, '
                         f'got {_describe(data)}')
    extra_roots = sorted(str(k) for k in data if k != ROOT_KEY)
    if extra_roots:
        raise ModelError(f'{source}: expected only the top-level key {ROOT_KEY!r}, '
                         f'got also {extra_roots}')
    body = data[ROOT_KEY]
    if not isinstance(body, Mapping):
        raise ModelError(f'{source}: field {ROOT_KEY}: expected a mapping, got {_describe(body)}')
    if 'version' not in body:
        raise ModelError(f'{source}: field {ROOT_KEY}.version: missing (expected '
                         f'{SCHEMA_VERSION})')
    version = body['version']
    if isinstance(version, bool) or not isinstance(version, int) or version != SCHEMA_VERSION:
        raise ModelError(f'{source}: field {ROOT_KEY}.version: expected {SCHEMA_VERSION} '
                         f'(the only schema this reader knows), got {version!r}')
    _check_keys(body, TOP_LEVEL_KEYS, REQUIRED_TOP_LEVEL_KEYS, f'{source}: {ROOT_KEY}')
    reference_frame = _string(body['reference_frame'], f'{source}: field reference_frame')
    imu_frame = _string(body['imu_frame'], f'{source}: field imu_frame')
    entries = body['joints']
    if not isinstance(entries, list) or not entries:
        raise ModelError(f'{source}: field joints: expected a non-empty list of joints, '
                         f'got {_describe(entries)}')
    joints = tuple(_joint_from_dict(entry, index, source) for index, entry in enumerate(entries))
    metadata = body.get('metadata', {})
    if metadata is None:
        metadata = {}
    if not isinstance(metadata, Mapping):
        raise ModelError(f'{source}: field metadata: expected a mapping, got '
                         f'{_describe(metadata)}')
    for key in metadata:
        if not isinstance(key, str):
            raise ModelError(f'{source}: field metadata: expected string keys, got {key!r}')
    metadata = dict(metadata)
    if body.get('imu') is not None:
        metadata['imu'] = _imu_section(body['imu'], f'{source}: field imu')
    if body.get('accuracy') is not None:
        metadata['accuracy'] = _accuracy_section(body['accuracy'], f'{source}: field accuracy')
    for key in RESULT_SECTIONS:
        if body.get(key) is not None:
            if not isinstance(body[key], Mapping):
                raise ModelError(f'{source}: field {key}: expected a mapping, got '
                                 f'{_describe(body[key])}')
            metadata[key] = dict(body[key])
    try:
        return ArmModel(joints, reference_frame=reference_frame, imu_frame=imu_frame,
                        metadata=metadata)
    except ModelError as err:
        raise ModelError(f'{source}: {err}') from err


def _joint_from_dict(entry: Any, index: int, source: str) -> Joint:
    """Validate one joint entry and build the ``Joint``."""
    if not isinstance(entry, Mapping):
        raise ModelError(f'{source}: joints[{index}]: expected a mapping, got {_describe(entry)}')
    raw_name = entry.get('name')
    if not isinstance(raw_name, str) or not raw_name:
        raise ModelError(f'{source}: joints[{index}] field name: expected a non-empty string, '
                         f'got {raw_name!r}')
    label = f'{source}: joint {raw_name!r}'
    _check_keys(entry, JOINT_KEYS + QUALITY_KEYS, REQUIRED_JOINT_KEYS, label)
    joint_type = entry['type']
    if joint_type not in JOINT_TYPES:
        raise ModelError(f'{label} field type: expected one of {list(JOINT_TYPES)}, '
                         f'got {joint_type!r}')
    axis = _vector3(entry['axis'], f'{label} field axis')
    norm = math.sqrt(sum(x * x for x in axis))
    if abs(norm - 1.0) > UNIT_TOLERANCE:
        raise ModelError(f'{label} field axis: expected a unit vector (|norm - 1| <= '
                         f'{UNIT_TOLERANCE:g}), got norm {norm:.9g}')
    point = _vector3(entry['point'], f'{label} field point')
    home = _number(entry['home'], f'{label} field home')
    if not math.isfinite(home):
        raise ModelError(f'{label} field home: expected a finite number, got {home!r}')
    lower, upper = -math.inf, math.inf
    if 'limits' in entry:
        limits = entry['limits']
        if not isinstance(limits, Mapping):
            raise ModelError(f'{label} field limits: expected a mapping with lower and upper, '
                             f'got {_describe(limits)}')
        _check_keys(limits, ('lower', 'upper'), ('lower', 'upper'), f'{label} field limits')
        lower = _number(limits['lower'], f'{label} field limits.lower')
        upper = _number(limits['upper'], f'{label} field limits.upper')
        if math.isnan(lower) or math.isnan(upper) or lower > upper:
            raise ModelError(f'{label} field limits: expected lower <= upper, '
                             f'got lower {lower!r}, upper {upper!r}')
    quality = None
    if any(key in entry for key in QUALITY_KEYS):
        values: dict[str, Any] = {}
        for key in FLOAT_QUALITY_KEYS:
            if key in entry:
                values[key] = _number(entry[key], f'{label} field {key}')
        for key in INT_QUALITY_KEYS:
            if key in entry:
                value = entry[key]
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise ModelError(f'{label} field {key}: expected a non-negative integer, '
                                     f'got {value!r}')
                values[key] = value
        if 'warnings' in entry:
            warnings = entry['warnings']
            if warnings is None:
                warnings = []
            if not isinstance(warnings, list) or not all(isinstance(w, str) for w in warnings):
                raise ModelError(f'{label} field warnings: expected a list of strings, '
                                 f'got {warnings!r}')
            values['warnings'] = tuple(warnings)
        quality = JointQuality(**values)
    try:
        return Joint(name=raw_name, type=joint_type, axis=np.array(axis), point=np.array(point),
                     home=home, lower=lower, upper=upper, quality=quality)
    except ModelError as err:
        raise ModelError(f'{source}: {err}') from err


def _imu_section(section: Any, label: str) -> dict:
    """Validate the ``imu`` section (keys of ``IMU_KEYS``; null marks a term not estimated)."""
    if not isinstance(section, Mapping):
        raise ModelError(f'{label}: expected a mapping, got {_describe(section)}')
    _check_keys(section, IMU_KEYS, (), label)
    out: dict[str, Any] = {}
    for key, value in section.items():
        where = f'{label}.{key}'
        if key in IMU_FLAG_KEYS:
            if not isinstance(value, bool):
                raise ModelError(f'{where}: expected true or false, got {_describe(value)}')
            out[key] = value
        elif key in IMU_NUMBER_KEYS:
            out[key] = None if value is None else _number(value, where)
        elif key in IMU_MATRIX_KEYS:
            out[key] = _nullable_matrix3(value, where)
        elif key == 'calibration':
            out[key] = None if value is None else _pass_section(value, where)
        else:
            out[key] = _string_list(value, where)
    return out


def _accuracy_section(section: Any, label: str) -> dict:
    """Validate the ``accuracy`` section (keys of ``ACCURACY_KEYS``, ``tip_rms_mm`` required)."""
    if not isinstance(section, Mapping):
        raise ModelError(f'{label}: expected a mapping, got {_describe(section)}')
    _check_keys(section, ACCURACY_KEYS, ('tip_rms_mm',), label)
    out: dict[str, Any] = {}
    for key, value in section.items():
        where = f'{label}.{key}'
        if key in ACCURACY_NUMBER_KEYS:
            number = None if value is None else _number(value, where)
            if number is not None and not number >= 0.0:
                raise ModelError(f'{where}: expected a number >= 0, got {value!r}')
            out[key] = number
        elif key == 'poses':
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ModelError(f'{where}: expected an integer >= 1, got {_describe(value)}')
            out[key] = value
        elif key == 'per_joint_mm':
            if not isinstance(value, Mapping):
                raise ModelError(f'{where}: expected a mapping of joint name to mm, got '
                                 f'{_describe(value)}')
            out[key] = {_string(name, where): _number(mm, f'{where}.{name}')
                        for name, mm in value.items()}
        else:
            out[key] = _string_list(value, where)
    return out


def _pass_section(section: Any, label: str) -> dict:
    """Validate ``imu.calibration`` (keys of ``PASS_KEYS``; null marks a term not known)."""
    if not isinstance(section, Mapping):
        raise ModelError(f'{label}: expected a mapping, got {_describe(section)}')
    _check_keys(section, PASS_KEYS, ('accel_matrix', 'gyro_matrix'), label)
    out: dict[str, Any] = {}
    for key, value in section.items():
        where = f'{label}.{key}'
        if key in PASS_MATRIX_KEYS:
            out[key] = _nullable_matrix3(value, where)
        elif key in PASS_VECTOR_KEYS + ('pass_interval_s',):
            size = 2 if key == 'pass_interval_s' else 3
            if not isinstance(value, list) or len(value) != size:
                raise ModelError(f'{where}: expected a list of {size} numbers, got '
                                 f'{_describe(value)}')
            out[key] = [None if x is None else _number(x, where) for x in value]
        elif key in PASS_NUMBER_KEYS:
            out[key] = None if value is None else _number(value, where)
        elif key == 'orientations':
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ModelError(f'{where}: expected an integer >= 0, got {_describe(value)}')
            out[key] = value
        else:
            if not isinstance(value, str):
                raise ModelError(f'{where}: expected a string, got {_describe(value)}')
            out[key] = value
    return out


def _nullable_matrix3(value: Any, label: str) -> list[list[float | None]]:
    """Return a 3x3 list of numbers, each of which may be null (a term not known)."""
    if not isinstance(value, list) or len(value) != 3 or not all(
            isinstance(row, list) and len(row) == 3 for row in value):
        raise ModelError(f'{label}: expected a 3x3 list of numbers, got {_describe(value)}')
    return [[None if x is None else _number(x, label) for x in row] for row in value]


def _string_list(value: Any, label: str) -> list[str]:
    """Return ``value`` as a list if it is a list of strings."""
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise ModelError(f'{label}: expected a list of strings, got {_describe(value)}')
    return list(value)


def _check_keys(mapping: Mapping, allowed: tuple[str, ...], required: tuple[str, ...],
                label: str) -> None:
    """Raise ``ModelError`` for missing or unknown keys of a mapping."""
    missing = [key for key in required if key not in mapping]
    if missing:
        raise ModelError(f'{label}: missing field {missing[0]!r} (required: {list(required)})')
    unknown = sorted(str(key) for key in mapping if key not in allowed)
    if unknown:
        raise ModelError(f'{label}: unknown field {unknown[0]!r} (expected only '
                         f'{list(allowed)})')


def _number(value: Any, label: str) -> float:
    """Return ``value`` as a float if it is a real number (not a bool or a string)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelError(f'{label}: expected a number, got {_describe(value)}')
    return float(value)


def _vector3(value: Any, label: str) -> list[float]:
    """Return ``value`` as three finite floats."""
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ModelError(f'{label}: expected a list of 3 numbers, got {_describe(value)}')
    numbers = [_number(x, label) for x in value]
    if not all(math.isfinite(x) for x in numbers):
        raise ModelError(f'{label}: expected finite numbers, got {numbers}')
    return numbers


def _string(value: Any, label: str) -> str:
    """Return ``value`` if it is a non-empty string."""
    if not isinstance(value, str) or not value:
        raise ModelError(f'{label}: expected a non-empty string, got {_describe(value)}')
    return value


def _plain(value: Any, label: str) -> Any:
    """Convert metadata values (numpy scalars and arrays included) to plain python types."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, np.ndarray):
        return _plain(value.tolist(), label)
    if isinstance(value, Mapping):
        out = {}
        for key, item in value.items():
            if not isinstance(key, str):
                raise ModelError(f'{label}: expected string keys, got {key!r}')
            out[key] = _plain(item, f'{label}.{key}')
        return out
    if isinstance(value, (list, tuple)):
        return [_plain(item, f'{label}[{i}]') for i, item in enumerate(value)]
    raise ModelError(f'{label}: expected numbers, strings, lists or mappings, '
                     f'got {type(value).__name__}')


def _describe(value: Any) -> str:
    """Short description of a value for error messages."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + '...'
    return f'{type(value).__name__} {text}'
