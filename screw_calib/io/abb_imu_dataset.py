"""
Convert the ABB + consumer-IMU recordings (``shared/real/abb_imu_dataset``) to ``Recording``.

Each ``.mat`` file (MATLAB v5, read with ``scipy.io.loadmat``) holds the host-stamped samples of
one IMU carried on an ABB robot's tool while the robot turns it about base y, then z, then x
(README beside the data). The conversion gives

- IMU samples in SI units (gyro [rad/s], specific force [m/s^2]) stamped with the host receipt
  time ``MATLABtime``;
- encoder samples of three virtual revolute joints ``rot_y``, ``rot_z``, ``rot_x``: the signed
  angle of the tool rotation about each base axis since the first sample, from the robot's own
  ~13 Hz reports only (``TokenPosition``: the IMU sample at which a report landed, on the host
  clock; the samples between are the dataset's interpolation and are not used);
- the truth of each virtual joint: the base axis, and a point on it fitted from the tool
  positions (``p(t) - R(t) p(0) = (I - R(t)) c``).

``ABBquaternion`` (w, x, y, z) is the inverse of the tool orientation in the base frame: its
conjugate is used. Robot reports that are no rotation about one base axis (more than
``GLITCH_TOLERANCE_RAD`` off it) are left out as glitches.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
import sys

import numpy as np
from numpy.typing import NDArray
from scipy.io import loadmat

from screw_calib.core.constants import NS_PER_S, STANDARD_GRAVITY
from screw_calib.core.errors import DataError
from screw_calib.core.kinematics import (
    FloatArray, matrix_from_quaternion, rotation_vector_from_matrix)
from screw_calib.core.recording import Recording
from screw_calib.io.bag_writer import write_recording

#: Folder of the dataset below a ``shared`` directory.
DATASET_SUBPATH = Path('real') / 'abb_imu_dataset'
#: Recording folders and the robot tool speed of each [mm/s].
SPEED_FOLDERS = {'eV50p': 150.0, 'V_800': 800.0}
#: Sensor files per folder; the gyro unit of each (LSM9DS0 in rad/s, the MPUs in deg/s).
SENSOR_GYRO_UNITS = {'LSM9DS0': 'rad/s', 'MPU6500RM3100': 'deg/s', 'MPU6050RM3100': 'deg/s',
                     'MPU9150': 'deg/s'}
#: Virtual joints in the order the robot moves them, and their axes in the robot base frame.
JOINT_NAMES = ('rot_y', 'rot_z', 'rot_x')
BASE_AXES = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
#: A robot report more than this off a rotation about one base axis is a glitch [rad].
GLITCH_TOLERANCE_RAD = np.radians(1.0)
#: Reports with a larger rotation than this about a base axis belong to its joint's phase [rad].
PHASE_ANGLE_RAD = np.radians(2.0)
#: Stamp of dataset time 0 [ns].
START_STAMP_NS = 1_700_000_000 * NS_PER_S
#: Margin around a joint's phase for ``phase_turn`` [s]; faster gyro samples than
#: ``TURNING_RATE_RAD_S`` give the phase's rotation direction; samples within
#: ``FLAT_TOP_FRACTION`` of its peak rate make its flat top.
PHASE_MARGIN_S = 1.0
TURNING_RATE_RAD_S = 0.3
FLAT_TOP_FRACTION = 0.01
VARIABLES = ('MATLABtime', 'SENSgyro', 'SENSacc', 'ABBposition', 'ABBquaternion',
             'TokenPosition')


@dataclass(frozen=True)
class DatasetTruth:
    """
    The robot's account of the three virtual joints, in the robot base frame.

    Attributes
    ----------
    joint_names : tuple of str
        ``JOINT_NAMES``.
    axes : numpy.ndarray, shape (3, 3)
        Unit axis of each joint (rows): base y, z, x.
    points : numpy.ndarray, shape (3, 3)
        A point on each joint's axis [m]: the fitted rotation centre of its phase, the point of
        the line nearest ``centre``.
    centre : numpy.ndarray, shape (3,)
        Rotation centre fitted from all three phases at once [m] (where the axes meet).
    fit_residual_mm : numpy.ndarray, shape (3,)
        RMS residual of each phase's fixed-centre fit [mm].
    tool_start : numpy.ndarray, shape (3,)
        Tool centre point at the first sample [m].

    """

    joint_names: tuple[str, ...]
    axes: FloatArray
    points: FloatArray
    centre: FloatArray
    fit_residual_mm: FloatArray
    tool_start: FloatArray


@dataclass(frozen=True)
class DatasetRecording:
    """
    One converted file: the recording, the truth and what the conversion left out.

    Attributes
    ----------
    source : Path
        The ``.mat`` file.
    sensor : str
        Sensor name (the file stem).
    folder : str
        Recording folder (a key of ``SPEED_FOLDERS``).
    recording : Recording
        IMU in SI units and the three virtual joints.
    truth : DatasetTruth
        Axes and points of the virtual joints.
    nonfinite_rows : numpy.ndarray of int, shape (K,)
        Indices of IMU rows with a NaN/Inf value in the file.
    nonincreasing_rows : numpy.ndarray of int, shape (L,)
        Indices of IMU rows whose stamp is not later than the last earlier kept stamp.
    glitch_reports : int
        Robot reports left out as no rotation about one base axis.
    cleaned : bool
        True if the rows above were left out of ``recording`` (``clean=True``).

    """

    source: Path
    sensor: str
    folder: str
    recording: Recording
    truth: DatasetTruth
    nonfinite_rows: NDArray[np.intp]
    nonincreasing_rows: NDArray[np.intp]
    glitch_reports: int
    cleaned: bool

    @property
    def label(self) -> str:
        """``'folder/sensor'``, e.g. ``'V_800/MPU9150'``."""
        return f'{self.folder}/{self.sensor}'


def locate_dataset(start: str | Path) -> Path | None:
    """
    Find ``shared/real/abb_imu_dataset`` beside ``start`` or beside any of its parents.

    Parameters
    ----------
    start : str or Path
        A path inside the repository (e.g. a test file).

    Returns
    -------
    Path or None
        The dataset folder, or None when no parent has it (a clone outside the workspace).

    """
    for parent in Path(start).resolve().parents:
        candidate = parent / 'shared' / DATASET_SUBPATH
        if candidate.is_dir():
            return candidate
    return None


def dataset_files(root: str | Path) -> list[Path]:
    """
    List the ``.mat`` recordings under a dataset folder, by folder and sensor.

    Raises
    ------
    DataError
        If ``root`` holds none of the expected folders and files.

    """
    root = Path(root)
    files = [root / folder / f'{sensor}.mat' for folder in SPEED_FOLDERS
             for sensor in SENSOR_GYRO_UNITS if (root / folder / f'{sensor}.mat').is_file()]
    if not files:
        raise DataError(f'root: expected folders {sorted(SPEED_FOLDERS)} of .mat files in '
                        f'{root}, got none')
    return files


def rotations_from_quaternions(quaternions_wxyz: FloatArray) -> FloatArray:
    """Rotation matrices of quaternions given as w, x, y, z (the dataset's order), (N, 3, 3)."""
    return matrix_from_quaternion(np.roll(np.asarray(quaternions_wxyz, dtype=np.float64), -1,
                                          axis=-1))


def fit_rotation_centre(rotations: FloatArray,
                        positions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """
    Least-squares centre of a rotation of a point about a fixed centre.

    Solves ``p_k - R_k p_0 = (I - R_k) c`` for ``c`` (minimum norm: for one fixed axis the
    component along it is not observable).

    Parameters
    ----------
    rotations : numpy.ndarray, shape (K, 3, 3)
        Rotations since sample 0 (``R_0 = I``).
    positions : numpy.ndarray, shape (K, 3)
        The point's positions.

    Returns
    -------
    centre : numpy.ndarray, shape (3,)
    residuals : numpy.ndarray, shape (K, 3)
        ``p_k - R_k p_0 - (I - R_k) c``.

    """
    rotations = np.asarray(rotations, dtype=np.float64)
    positions = np.asarray(positions, dtype=np.float64)
    matrix = np.eye(3) - rotations
    rhs = positions - np.einsum('kij,j->ki', rotations, positions[0])
    centre = np.linalg.lstsq(matrix.reshape(-1, 3), rhs.reshape(-1), rcond=None)[0]
    return centre, rhs - np.einsum('kij,j->ki', matrix, centre)


def joint_angles(relative_rotations: FloatArray) -> tuple[FloatArray, NDArray[np.bool_]]:
    """
    Signed angles about base y, z and x of rotations that each turn about one base axis.

    Parameters
    ----------
    relative_rotations : numpy.ndarray, shape (K, 3, 3)
        Tool rotations since the start, in the base frame, in time order (dense enough that a
        joint turns by less than pi between two of them).

    Returns
    -------
    angles : numpy.ndarray, shape (K, 3)
        Angles [rad] about ``BASE_AXES`` (columns in ``JOINT_NAMES`` order), unwrapped in time
        so a half turn past pi stays continuous.
    glitch : numpy.ndarray of bool, shape (K,)
        Rotations more than ``GLITCH_TOLERANCE_RAD`` off every single base axis.

    """
    vectors = rotation_vector_from_matrix(relative_rotations)
    projections = vectors @ BASE_AXES.T
    dominant = np.argmax(np.abs(projections), axis=1)
    along = projections[np.arange(dominant.size), dominant]
    off_axis = np.linalg.norm(vectors - along[:, None] * BASE_AXES[dominant], axis=1)
    glitch = off_axis > GLITCH_TOLERANCE_RAD
    angles = np.unwrap(projections[~glitch], axis=0)
    full = np.full(projections.shape, np.nan)
    full[~glitch] = angles
    return full, glitch


def _truth(rotations: FloatArray, positions: FloatArray, angles: FloatArray) -> DatasetTruth:
    """Axes, per-phase centres and the common centre from the robot reports (base frame, m)."""
    centre, _ = fit_rotation_centre(rotations, positions)
    points = np.empty((3, 3))
    residual = np.empty(3)
    dominant = np.argmax(np.abs(angles), axis=1)
    for joint, axis in enumerate(BASE_AXES):
        phase = (dominant == joint) & (np.abs(angles[:, joint]) > PHASE_ANGLE_RAD)
        if np.count_nonzero(phase) < 3:
            raise DataError(f'{JOINT_NAMES[joint]}: expected at least 3 robot reports turned '
                            f'about base axis {axis}, got {np.count_nonzero(phase)}')
        rows = np.concatenate([[0], np.flatnonzero(phase)])
        line_point, residuals = fit_rotation_centre(rotations[rows], positions[rows])
        # The point of the fitted line nearest the common centre.
        points[joint] = line_point + axis * np.dot(centre - line_point, axis)
        residual[joint] = 1e3 * np.sqrt(np.mean(np.sum(residuals[1:] ** 2, axis=1)))
    return DatasetTruth(JOINT_NAMES, BASE_AXES.copy(), points, centre, residual,
                        positions[0].copy())


def _row_vector(data: dict, name: str, source: Path) -> FloatArray:
    """``data[name]`` as a float array, shape (N,) or (3|4, N) -> (N, 3|4)."""
    if name not in data:
        raise DataError(f'{source}: expected variable {name!r}, got {sorted(data)}')
    value = np.asarray(data[name], dtype=np.float64)
    return value.ravel() if value.shape[0] == 1 else value.T


def load_dataset_file(path: str | Path, clean: bool = True) -> DatasetRecording:
    """
    Convert one ``.mat`` file of the dataset.

    Parameters
    ----------
    path : str or Path
        ``<root>/<folder>/<sensor>.mat``.
    clean : bool
        Leave out IMU rows with NaN/Inf values and rows whose stamp is not later than the last
        kept one (the recording then passes ``Recording.validate``). False keeps every row as
        recorded (for the engine's own bad-input handling); robot reports landing on a row with
        an out-of-order stamp are left out either way.

    Returns
    -------
    DatasetRecording

    Raises
    ------
    DataError
        If the file lacks a variable, the sensor is unknown, or a phase has too few reports.

    """
    source = Path(path)
    sensor, folder = source.stem, source.parent.name
    if sensor not in SENSOR_GYRO_UNITS:
        raise DataError(f'path: expected one of {sorted(SENSOR_GYRO_UNITS)} (.mat), got '
                        f'{source.name}')
    data = loadmat(source, variable_names=VARIABLES)
    times = _row_vector(data, 'MATLABtime', source)
    gyro = _row_vector(data, 'SENSgyro', source)
    if SENSOR_GYRO_UNITS[sensor] == 'deg/s':
        gyro = np.radians(gyro)
    accel = _row_vector(data, 'SENSacc', source) * STANDARD_GRAVITY
    positions = _row_vector(data, 'ABBposition', source) * 1e-3
    quaternions = _row_vector(data, 'ABBquaternion', source)
    tokens = np.round(_row_vector(data, 'TokenPosition', source)).astype(np.int64) - 1
    count = times.size
    nonfinite = np.flatnonzero(~np.isfinite(np.hstack([gyro, accel, times[:, None]])).all(
        axis=1))
    # A row is in order when its stamp is later than every earlier row's.
    running_max = np.maximum.accumulate(np.where(np.isfinite(times), times, -np.inf))
    in_order = np.ones(count, dtype=bool)
    in_order[1:] = times[1:] > running_max[:-1]
    nonincreasing = np.flatnonzero(~in_order)
    keep = np.ones(count, dtype=bool)
    if clean:
        keep[nonfinite] = False
        keep[nonincreasing] = False
    # Robot reports: at the IMU row where each landed, on rows with a usable stamp.
    tokens = tokens[(tokens >= 0) & (tokens < count)]
    tokens = tokens[in_order[tokens] & np.isfinite(times[tokens])]
    tokens = np.unique(tokens)
    tool = rotations_from_quaternions(quaternions[tokens]).transpose(0, 2, 1)
    relative = tool @ tool[0].T
    angles, glitch = joint_angles(relative)
    truth = _truth(relative[~glitch], positions[tokens][~glitch], angles[~glitch])
    good = tokens[~glitch]
    stamps = START_STAMP_NS + np.round(np.nan_to_num(times) * NS_PER_S).astype(np.int64)
    recording = Recording(
        imu_stamp_ns=stamps[keep], gyro=gyro[keep], accel=accel[keep],
        joint_stamp_ns=stamps[good], joint_names=JOINT_NAMES,
        joint_positions=angles[~glitch], imu_frame=sensor.lower())
    return DatasetRecording(source, sensor, folder, recording, truth, nonfinite, nonincreasing,
                            int(np.count_nonzero(glitch)), bool(clean))


@dataclass(frozen=True)
class PhaseTurn:
    """
    How the gyro turned during one virtual joint's phase, against the robot (``phase_turn``).

    Attributes
    ----------
    gyro_per_robot_radian : float
        The gyro's rate along the phase's rotation direction, integrated in absolute value,
        per radian of robot travel (sum of ``|dq|``): the gyro scale, and short of it by the
        angle a clip cuts off.
    peak_rad_s : float
        Largest ``|rate|`` along that direction [rad/s].
    flat_top_samples : int
        Samples within ``FLAT_TOP_FRACTION`` of the peak.

    """

    gyro_per_robot_radian: float
    peak_rad_s: float
    flat_top_samples: int


def phase_turn(recording: Recording, joint: int) -> PhaseTurn:
    """
    Compare the gyro with the robot over one joint's phase (``PHASE_MARGIN_S`` either side).

    Parameters
    ----------
    recording : Recording
        A converted recording (``load_dataset_file``).
    joint : int
        Column in ``JOINT_NAMES``.

    Returns
    -------
    PhaseTurn

    """
    t = recording.imu_stamp_ns * 1e-9
    t_robot = recording.joint_stamp_ns * 1e-9
    q = recording.joint_positions[:, joint]
    moving = np.flatnonzero(np.abs(q) > PHASE_ANGLE_RAD)
    start, end = t_robot[moving[0]] - PHASE_MARGIN_S, t_robot[moving[-1]] + PHASE_MARGIN_S
    phase = (t >= start) & (t <= end)
    gyro = recording.gyro[phase]
    turning = gyro[np.linalg.norm(gyro, axis=1) > TURNING_RATE_RAD_S]
    rate = gyro @ np.linalg.svd(turning, full_matrices=False)[2][0]
    angle = float(np.abs(0.5 * (rate[1:] + rate[:-1]) * np.diff(t[phase])).sum())
    robot = (t_robot >= start) & (t_robot <= end)
    peak = float(np.abs(rate).max())
    return PhaseTurn(gyro_per_robot_radian=angle / float(np.abs(np.diff(q[robot])).sum()),
                     peak_rad_s=peak,
                     flat_top_samples=int(np.sum(np.abs(rate) >= (1 - FLAT_TOP_FRACTION) * peak)))


def write_dataset_bag(path: str | Path, bag: str | Path, clean: bool = True,
                      storage: str = 'mcap') -> DatasetRecording:
    """
    Convert one ``.mat`` file and write it as a rosbag2 bag (``/imu/data_raw``, ``/joint_states``).

    Parameters
    ----------
    path : str or Path
        The ``.mat`` file.
    bag : str or Path
        Bag folder to create (must not exist).
    clean : bool
        As ``load_dataset_file``.
    storage : {'mcap', 'sqlite3'}
        Storage plugin.

    Returns
    -------
    DatasetRecording
        What was written.

    """
    converted = load_dataset_file(path, clean=clean)
    write_recording(converted.recording, bag, storage=storage)
    return converted


def main(argv: Sequence[str] | None = None) -> int:
    """Command line: ``python -m screw_calib.io.abb_imu_dataset FILE.mat BAG``."""
    parser = argparse.ArgumentParser(description='Convert one abb_imu_dataset .mat file to a '
                                                 'rosbag2 bag of Imu and JointState messages.')
    parser.add_argument('source', help='.mat file of the dataset')
    parser.add_argument('bag', help='bag folder to create')
    parser.add_argument('--raw', action='store_true',
                        help='keep NaN rows and out-of-order stamps as recorded')
    args = parser.parse_args(argv)
    converted = write_dataset_bag(args.source, args.bag, clean=not args.raw)
    truth = converted.truth
    print(f'{converted.label}: {converted.recording.imu_stamp_ns.size} IMU samples, '
          f'{converted.recording.joint_stamp_ns.size} robot reports, '
          f'{converted.nonfinite_rows.size} NaN rows, {converted.nonincreasing_rows.size} '
          f'out-of-order stamps, {converted.glitch_reports} glitches; centre '
          f'{np.round(1e3 * truth.centre, 2).tolist()} mm')
    return 0


if __name__ == '__main__':
    sys.exit(main())
