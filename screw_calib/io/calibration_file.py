"""Read and write the calibration YAML file (schema in ``screw_calib.core.description.schema``)."""

from __future__ import annotations

import os
from pathlib import Path
import tempfile
from typing import Any, Mapping, Sequence

from screw_calib import __version__
from screw_calib.core.constants import S_PER_NS
from screw_calib.core.description import model_from_dict, model_to_dict
from screw_calib.core.errors import DataError, ModelError
from screw_calib.core.identification import ImuCalibration
from screw_calib.core.kinematics import ArmModel
from screw_calib.core.recording import Recording
import yaml

HEADER = (
    '# screw_calib calibration (schema version 1). Screws in reference_frame (the IMU frame at\n'
    '# home); T(q) = exp([S_1](q_1 - home_1)) ... exp([S_n](q_n - home_n)), S_i = (axis,\n'
    '# point x axis). Units: m, rad.\n'
)


class _CalibrationDumper(yaml.SafeDumper):
    """Safe YAML dumper: flow style for lists of scalars, no anchors or aliases."""

    def ignore_aliases(self, data: Any) -> bool:
        """Never emit aliases."""
        return True


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    """Represent scalar lists such as axes inline (``[0.0, 0.0, 1.0]``), others as blocks."""
    flow = all(isinstance(item, (int, float, bool)) for item in data) and len(data) > 0
    return dumper.represent_sequence('tag:yaml.org,2002:seq', data, flow_style=flow)


_CalibrationDumper.add_representer(list, _represent_list)


def dumps_calibration(model: ArmModel, metadata: Mapping[str, Any] | None = None) -> str:
    """
    Serialise an arm model as calibration YAML text.

    Parameters
    ----------
    model : ArmModel
        The chain.
    metadata : mapping, optional
        Extra entries for ``screw_calib.metadata`` (e.g. ``lag_s``, ``gravity``).

    Returns
    -------
    str
        YAML text with a comment header; floats are written with ``repr`` precision so reading
        it back gives the same model bit for bit.

    """
    data = model_to_dict(model, metadata)
    return HEADER + yaml.dump(data, Dumper=_CalibrationDumper, sort_keys=False,
                              default_flow_style=False, allow_unicode=True, width=99)


def loads_calibration(text: str, source: str = '<string>') -> ArmModel:
    """
    Parse and validate calibration YAML text.

    Parameters
    ----------
    text : str
        YAML document.
    source : str
        Name used in error messages.

    Returns
    -------
    ArmModel
        The validated chain (``metadata`` in ``ArmModel.metadata``).

    Raises
    ------
    ModelError
        If the text is not valid YAML or does not follow schema version 1.

    """
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ModelError(f'{source}: expected valid YAML, got a parse error: {err}') from err
    return model_from_dict(data, source=source)


def read_calibration(path: str | os.PathLike) -> ArmModel:
    """
    Read and validate a calibration file.

    Parameters
    ----------
    path : str or path-like
        The YAML file.

    Returns
    -------
    ArmModel
        The validated chain.

    Raises
    ------
    ModelError
        If the file cannot be read, is not YAML or does not follow schema version 1; the message
        names the file, the joint and the field.

    """
    file_path = Path(path)
    try:
        text = file_path.read_text(encoding='utf-8')
    except (OSError, UnicodeDecodeError) as err:
        raise ModelError(f'{file_path}: cannot read the calibration file: {err}') from err
    return loads_calibration(text, source=str(file_path))


def write_calibration(path: str | os.PathLike, model: ArmModel,
                      metadata: Mapping[str, Any] | None = None) -> Path:
    """
    Write a calibration file atomically (a temporary file renamed over ``path``).

    Parameters
    ----------
    path : str or path-like
        Destination; parent folders are created.
    model : ArmModel
        The chain.
    metadata : mapping, optional
        Extra entries for ``screw_calib.metadata``.

    Returns
    -------
    pathlib.Path
        The path written.

    """
    file_path = Path(path)
    text = dumps_calibration(model, metadata)
    file_path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=file_path.name + '.', suffix='.tmp',
                                         dir=file_path.parent)
    try:
        with os.fdopen(handle, 'w', encoding='utf-8') as stream:
            stream.write(text)
        os.replace(temporary, file_path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise
    return file_path


def read_imu_calibration(path: str | os.PathLike) -> ImuCalibration:
    """
    Read the IMU calibration (``imu.calibration``, from an IMU pass) of a calibration file.

    Raises
    ------
    ModelError
        The file is not a valid calibration file.
    DataError
        It carries no IMU pass calibration (naming the file and what to do).

    """
    model = read_calibration(path)
    section = (model.metadata.get('imu') or {}).get('calibration')
    if not section:
        raise DataError(f'{path}: no imu.calibration section (an IMU calibration comes from a '
                        f'recording with an IMU pass: calibrate, or identify such a bag)')
    return ImuCalibration.from_dict(section, str(path))


def identification_metadata(result: Any, recording: Recording, warnings: Sequence[str],
                            source_bag: str | os.PathLike, imu_topic: str, joint_topic: str,
                            tool: str, accuracy: Any = None) -> dict[str, Any]:
    """
    Metadata of a calibration identified from a bag: where it came from and how it was made.

    Parameters
    ----------
    result : IdentificationResult
        What ``screw_calib.core.identification.identify_recording`` returned.
    recording : Recording
        The recording it was identified from.
    warnings : sequence of str
        Warnings of reading the bag; the result's own are added after them.
    source_bag : str or path-like
        The bag.
    imu_topic, joint_topic : str
        Topics read from it.
    tool : str
        Executable that wrote the file (``'identify'``, ``'calibrate'``).
    accuracy : AccuracyEstimate, optional
        ``screw_calib.core.identification.estimate_accuracy`` of the result: written as the
        ``accuracy`` section, its warnings after the result's.

    Returns
    -------
    dict
        Plain YAML-safe values for ``write_calibration(..., metadata)``.

    """
    duration = float((recording.imu_stamp_ns[-1] - recording.imu_stamp_ns[0]) * S_PER_NS)
    extra_warnings = () if accuracy is None else tuple(accuracy.warnings)
    metadata = {
        'tool': f'screw_calib {__version__} {tool}',
        'method': str(result.method),
        'source_bag': str(source_bag),
        'imu_topic': imu_topic,
        'joint_topic': joint_topic,
        'start_stamp_ns': int(result.start_stamp_ns),
        'duration_s': duration,
        'imu_samples': int(recording.imu_stamp_ns.size),
        'joint_samples': int(recording.joint_stamp_ns.size),
        'lag_s': float(result.lag_s),
        'gravity_detected': bool(result.gravity_detected),
        'gravity_magnitude': float(result.gravity_magnitude),
        'gravity_reference': [float(v) for v in result.gravity_reference],
        'skipped_intervals': [
            {'start_s': float(s.start_s), 'end_s': float(s.end_s),
             'joints': [str(j) for j in s.joints], 'reason': str(s.reason)}
            for s in result.skipped_intervals],
        'warnings': [str(w) for w in tuple(warnings) + tuple(result.warnings)
                     + extra_warnings],
        'order': None if getattr(result, 'order', None) is None else result.order.to_dict(),
        'verification': None if getattr(result, 'verification', None) is None
        else result.verification.to_dict(),
    }
    if accuracy is not None:
        metadata['accuracy'] = accuracy.to_dict()
    return metadata
