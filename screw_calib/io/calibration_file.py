"""Read and write the calibration YAML file (schema in ``screw_calib.core.description.schema``)."""

from __future__ import annotations

import os
from pathlib import Path
import tempfile
from typing import Any, Mapping

from screw_calib.core.description import model_from_dict, model_to_dict
from screw_calib.core.errors import ModelError
from screw_calib.core.kinematics import ArmModel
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
