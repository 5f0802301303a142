"""
Multi-position IMU calibration from the holds and rotations of any recording (the IMU pass).

Found from the data alone: a *hold* is a run of encoder samples with every joint still (at least
``MIN_HOLD_S``, trimmed by ``TRIM_S`` at both ends for the sensor filters and the controller).
A recording qualifies when its holds see gravity from ``MIN_ORIENTATIONS`` distinct directions
with ``orientation_spread >= MIN_SPREAD``; order, timing and the generator do not matter.

- **Accelerometer** (``accel_raw = M_a f + b_a``, ``M_a`` symmetric: the orthonormal frame
  nearest the sensing axes is the reference, as in ``sensor_terms``): the gravity magnitude at
  every distinct orientation equals ``gravity_magnitude`` (Tedaldi, Pretto and Menegatti 2014,
  with a symmetric instead of a triangular misalignment model), 9 unknowns, Levenberg-Marquardt.
- **Gyro** (``gyro_raw = M_g omega + b_g(t)``, ``M_g`` a full 3x3 in the accelerometer frame:
  scale, cross-axis and the triad rotation, the Kalibr scale-misalignment model): the bias at
  each hold is measured (it carries the g-sensitivity and the drift), linear in time between
  holds. Between consecutive holds the corrected gyro is integrated and must turn the
  corrected gravity direction of one hold onto the next (Tedaldi's residual; it sees two of the
  three rotation components). Where a single joint moved, the encoders add what imu_tk does not
  have: the rotation angle itself, ``|M_g^-1 int (gyro - b_g) dt| = |dq|`` (one joint's axis is
  fixed in the IMU frame, so the integral is the axis times the angle, exactly).

In microgravity the holds carry no reference and the gravity directions no rotation: the pass
is refused with that reason and the recording is identified as without a pass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import datetime
import math

import numpy as np

from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.errors import DataError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.planning import MIN_ORIENTATIONS, MIN_SPREAD, orientation_spread
from screw_calib.core.recording import median_period_s, Recording

#: Shortest run of still encoders that counts as a hold [s] (before trimming).
MIN_HOLD_S = 0.6
#: Trimmed from both ends of a hold [s]: sensor low-pass filters and controller settling.
TRIM_S = 0.15
#: Joint speed under which a joint is still [rad/s] (over ``RATE_SPAN_S``).
STILL_RATE = 0.01
RATE_SPAN_S = 0.05
#: Holds whose gravity directions are closer than this are one orientation [rad].
SAME_ORIENTATION_RAD = math.radians(3.0)
#: Holds farther than this from the most held direction belong to the pass [rad].
PASS_ORIENTATION_RAD = math.radians(25.0)
#: Longest motion between two holds of one pass [s]: the arcs between a pass and later holds
#: away from home (a verification motion) take longer.
MAX_PASS_GAP_S = 15.0
#: Accelerometer magnitude under which a hold sees no gravity [m/s^2].
MICROGRAVITY_MS2 = 0.5
#: A hold's gyro, averaged over ``RATE_SPAN_S`` pieces, stays within this of its mean
#: [rad/s]: the IMU is still too (encoders of joints left out of the recording cannot say).
GYRO_STILL = 0.01
#: Samples per integration chunk of the gyro (first-order rotation increments).
CHUNK = 10
#: A move is one joint's when the integrated gyro pieces add up to this share of their summed
#: lengths and the angle to within this fraction of the encoder's (uncalibrated gyro: 1-3 %).
SINGLE_AXIS_RATIO = 0.995
SINGLE_AXIS_ANGLE_TOLERANCE = 0.05
#: A joint moved between two holds when it changed by more than this [rad].
MOVED_RAD = 1e-3


@dataclass(frozen=True)
class Hold:
    """One still interval: mean sensor outputs and where the joints stood."""

    start_s: float
    end_s: float
    accel: FloatArray
    gyro: FloatArray
    positions: FloatArray
    samples: int


@dataclass(frozen=True)
class ImuCalibration:
    """
    IMU intrinsics from a multi-position pass (all in the accelerometer's frame).

    Attributes
    ----------
    accel_matrix, gyro_matrix : numpy.ndarray, shape (3, 3)
        ``accel_raw = accel_matrix f + accel_bias`` (symmetric),
        ``gyro_raw = gyro_matrix omega + gyro_bias``.
    accel_matrix_std, gyro_matrix_std : numpy.ndarray, shape (3, 3)
        Standard deviations of the entries.
    accel_bias, gyro_bias : numpy.ndarray, shape (3,)
        Biases during the pass [m/s^2], [rad/s] (the arcs' fit estimates its own).
    accel_bias_std, gyro_bias_std : numpy.ndarray, shape (3,)
        Their standard deviations.
    orientation_spread : float
        ``orientation_spread`` of the distinct gravity directions used.
    orientations : int
        Distinct held orientations used.
    pass_interval_s : tuple of float
        Start and end of the pass [s since the first IMU stamp]: the middle of its first and
        of its last hold, at rest (NaN for a loaded one).
    calibrated_at : str
        UTC time of the recording's first IMU stamp, ISO 8601.
    residual_rms : float
        Gravity-magnitude residual over the orientations [m/s^2].
    source : str
        ``'pass'`` (this recording) or the file it was loaded from.

    """

    accel_matrix: FloatArray
    gyro_matrix: FloatArray
    accel_bias: FloatArray
    gyro_bias: FloatArray
    accel_matrix_std: FloatArray = field(default_factory=lambda: np.full((3, 3), math.nan))
    gyro_matrix_std: FloatArray = field(default_factory=lambda: np.full((3, 3), math.nan))
    accel_bias_std: FloatArray = field(default_factory=lambda: np.full(3, math.nan))
    gyro_bias_std: FloatArray = field(default_factory=lambda: np.full(3, math.nan))
    orientation_spread: float = math.nan
    orientations: int = 0
    pass_interval_s: tuple[float, float] = (math.nan, math.nan)
    calibrated_at: str = ''
    residual_rms: float = math.nan
    source: str = 'pass'

    def to_dict(self) -> dict:
        """Plain-type form for the calibration file's ``imu:`` section (``calibration:``)."""
        def plain(value) -> object:
            array = np.asarray(value, dtype=float)
            return [plain(v) for v in array] if array.ndim else (
                None if not math.isfinite(float(array)) else float(array))
        return {'accel_matrix': plain(self.accel_matrix), 'gyro_matrix': plain(self.gyro_matrix),
                'accel_matrix_std': plain(self.accel_matrix_std),
                'gyro_matrix_std': plain(self.gyro_matrix_std),
                'accel_bias': plain(self.accel_bias), 'gyro_bias': plain(self.gyro_bias),
                'accel_bias_std': plain(self.accel_bias_std),
                'gyro_bias_std': plain(self.gyro_bias_std),
                'orientation_spread': plain(self.orientation_spread),
                'orientations': int(self.orientations),
                'pass_interval_s': [plain(v) for v in self.pass_interval_s],
                'calibrated_at': self.calibrated_at, 'residual_rms': plain(self.residual_rms),
                'source': self.source}

    @classmethod
    def from_dict(cls, data: dict, source: str) -> 'ImuCalibration':
        """Read the ``to_dict`` form back; raise ``DataError`` naming a missing or bad entry."""
        def array(key: str, shape: tuple, required: bool = True) -> FloatArray:
            if key not in data or data[key] is None:
                if required:
                    raise DataError(f'{source}: imu calibration: expected {key!r}, got none')
                return np.full(shape, math.nan)
            value = np.array(data[key], dtype=float)
            if value.shape != shape:
                raise DataError(f'{source}: imu calibration {key!r}: expected shape {shape}, '
                                f'got {value.shape}')
            return value
        accel, gyro = array('accel_matrix', (3, 3)), array('gyro_matrix', (3, 3))
        for key, value in (('accel_matrix', accel), ('gyro_matrix', gyro)):
            if not np.all(np.isfinite(value)) or abs(np.linalg.det(value) - 1.0) > 0.2:
                raise DataError(f'{source}: imu calibration {key!r}: expected a finite matrix '
                                f'near identity, got {value.tolist()}')
        spread, residual = data.get('orientation_spread'), data.get('residual_rms')
        return cls(accel_matrix=accel, gyro_matrix=gyro,
                   accel_bias=array('accel_bias', (3,), False),
                   gyro_bias=array('gyro_bias', (3,), False),
                   accel_matrix_std=array('accel_matrix_std', (3, 3), False),
                   gyro_matrix_std=array('gyro_matrix_std', (3, 3), False),
                   accel_bias_std=array('accel_bias_std', (3,), False),
                   gyro_bias_std=array('gyro_bias_std', (3,), False),
                   orientation_spread=math.nan if spread is None else float(spread),
                   orientations=int(data.get('orientations') or 0),
                   calibrated_at=str(data.get('calibrated_at') or ''),
                   residual_rms=math.nan if residual is None else float(residual), source=source)


def apply_imu_calibration(recording: Recording, calibration: ImuCalibration) -> Recording:
    """Return the recording through the inverse matrices (biases stay for the arcs' fit)."""
    return Recording(imu_stamp_ns=recording.imu_stamp_ns,
                     gyro=recording.gyro @ np.linalg.inv(calibration.gyro_matrix).T,
                     accel=recording.accel @ np.linalg.inv(calibration.accel_matrix).T,
                     joint_stamp_ns=recording.joint_stamp_ns, joint_names=recording.joint_names,
                     joint_positions=recording.joint_positions, imu_frame=recording.imu_frame)


def crop_recording(recording: Recording, start_s: float, end_s: float) -> Recording:
    """Return the samples with ``start_s <= t < end_s`` [s since the first IMU stamp]."""
    origin = int(recording.imu_stamp_ns[0])
    imu_t = (recording.imu_stamp_ns - origin) * 1e-9
    joint_t = (recording.joint_stamp_ns - origin) * 1e-9
    imu = (imu_t >= start_s) & (imu_t < end_s)
    joint = (joint_t >= start_s) & (joint_t < end_s)
    return Recording(imu_stamp_ns=recording.imu_stamp_ns[imu], gyro=recording.gyro[imu],
                     accel=recording.accel[imu], joint_stamp_ns=recording.joint_stamp_ns[joint],
                     joint_names=recording.joint_names,
                     joint_positions=recording.joint_positions[joint],
                     imu_frame=recording.imu_frame)


def find_holds(recording: Recording) -> list[Hold]:
    """Every still interval of the encoders with its mean IMU outputs, in time order."""
    origin = int(recording.imu_stamp_ns[0])
    imu_t = (recording.imu_stamp_ns - origin) * 1e-9
    joint_t = (recording.joint_stamp_ns - origin) * 1e-9
    q = recording.joint_positions
    if joint_t.size < 3:
        return []
    period = float(np.median(np.diff(joint_t)))
    m = max(1, int(round(0.5 * RATE_SPAN_S / max(period, 1e-6))))
    lo, hi = np.clip(np.arange(q.shape[0]) - m, 0, None), np.clip(
        np.arange(q.shape[0]) + m, None, q.shape[0] - 1)
    span = np.maximum(joint_t[hi] - joint_t[lo], 1e-9)
    still = np.all(np.abs(q[hi] - q[lo]) / span[:, None] < STILL_RATE, axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], still.astype(np.int8), [0]])))
    finite = np.all(np.isfinite(recording.gyro), axis=1) & np.all(
        np.isfinite(recording.accel), axis=1)
    holds = []
    for a, b in zip(edges[::2], edges[1::2]):
        start, end = joint_t[a], joint_t[b - 1]
        if end - start < MIN_HOLD_S:
            continue
        start, end = start + TRIM_S, end - TRIM_S
        rows = finite & (imu_t >= start) & (imu_t <= end)
        if rows.sum() < 20 or not _gyro_still(recording.gyro[rows], imu_t[rows]):
            continue
        holds.append(Hold(float(start), float(end), recording.accel[rows].mean(axis=0),
                          recording.gyro[rows].mean(axis=0), q[a:b].mean(axis=0),
                          int(rows.sum())))
    return holds


def _gyro_still(gyro: FloatArray, times: FloatArray) -> bool:
    """
    Whether the gyro's ``RATE_SPAN_S`` means all stay within ``GYRO_STILL`` of the mean.

    The samples left over after the last whole span join the span before them: a piece of a
    few samples would be held to the limit by its noise alone (a consumer gyro's one sample
    is 0.004 rad/s, 1-sigma).
    """
    pieces = np.floor((times - times[0]) / RATE_SPAN_S).astype(np.intp)
    counts = np.bincount(pieces)
    if counts.size > 1 and counts[-1] < 0.5 * np.max(counts):
        pieces = np.minimum(pieces, counts.size - 2)
        counts = np.bincount(pieces)
    sums = np.stack([np.bincount(pieces, weights=gyro[:, k]) for k in range(3)], axis=1)
    means = sums[counts > 0] / counts[counts > 0, None]
    return float(np.max(np.abs(means - gyro.mean(axis=0)))) < GYRO_STILL


def _orientation_groups(holds: list[Hold]) -> list[list[int]]:
    """Group the holds by gravity direction (within ``SAME_ORIENTATION_RAD``)."""
    groups: list[list[int]] = []
    centres: list[FloatArray] = []
    for k, hold in enumerate(holds):
        d = hold.accel / np.linalg.norm(hold.accel)
        for group, centre in zip(groups, centres):
            if float(d @ centre) > math.cos(SAME_ORIENTATION_RAD):
                group.append(k)
                break
        else:
            groups.append([k])
            centres.append(d)
    return groups


def _symmetric(e: FloatArray) -> FloatArray:
    return np.eye(3) + np.array([[e[0], e[3], e[4]], [e[3], e[1], e[5]], [e[4], e[5], e[2]]])


def _fit_accel(means: FloatArray, weights: FloatArray, g0: float):
    """Symmetric matrix and bias from the gravity magnitude; x, covariance, residual RMS."""
    from scipy.optimize import least_squares

    def residual(x: FloatArray) -> FloatArray:
        f = (means - x[6:9]) @ np.linalg.inv(_symmetric(x[:6])).T
        return weights * (np.linalg.norm(f, axis=1) - g0)

    x0 = np.zeros(9)
    x0[:3] = float(np.mean(np.linalg.norm(means, axis=1))) / g0 - 1.0
    fit = least_squares(residual, x0, method='lm', xtol=1e-14, ftol=1e-14)
    resid = fit.fun / weights
    dof = max(means.shape[0] - 9, 1)
    scale = float(np.sum(fit.fun ** 2)) / dof
    cov = np.linalg.pinv(fit.jac.T @ fit.jac) * scale
    return fit.x, cov, float(np.sqrt(np.mean(resid ** 2)))


@dataclass
class _Motion:
    """The gyro between two consecutive holds, in chunks, and what the encoders saw."""

    chunks: FloatArray        # (C, 3) sum of (gyro - bias) dt per chunk [rad]
    before: int               # hold indices
    after: int
    angle: float              # encoder angle of the single moved joint, NaN otherwise


def _motions(recording: Recording, holds: list[Hold], first: int, last: int) -> list[_Motion]:
    origin = int(recording.imu_stamp_ns[0])
    t = (recording.imu_stamp_ns - origin) * 1e-9
    gyro = recording.gyro
    finite = np.all(np.isfinite(gyro), axis=1)
    dt = np.diff(t, append=t[-1])
    motions = []
    for k in range(first, last):
        h0, h1 = holds[k], holds[k + 1]
        rows = np.flatnonzero(finite & (t >= h0.end_s) & (t < h1.start_s))
        if rows.size < CHUNK:
            continue
        fraction = (t[rows] - h0.end_s) / max(h1.start_s - h0.end_s, 1e-9)
        bias = h0.gyro + fraction[:, None] * (h1.gyro - h0.gyro)
        increments = (gyro[rows] - bias) * dt[rows, None]
        count = rows.size // CHUNK * CHUNK
        chunks = increments[:count].reshape(-1, CHUNK, 3).sum(axis=1)
        if count < rows.size:
            chunks = np.concatenate([chunks, increments[count:].sum(axis=0)[None]])
        moved = np.flatnonzero(np.abs(h1.positions - h0.positions) > MOVED_RAD)
        angle = float(abs(h1.positions[moved[0]] - h0.positions[moved[0]])) \
            if moved.size == 1 else math.nan
        # One axis fixed in the IMU: the pieces all point one way and add up to the encoder
        # angle (a joint missing from the recording would have moved too otherwise).
        total = float(np.linalg.norm(chunks.sum(axis=0)))
        if not (total > SINGLE_AXIS_RATIO * float(np.linalg.norm(chunks, axis=1).sum())
                and abs(total - angle) < SINGLE_AXIS_ANGLE_TOLERANCE * angle):
            angle = math.nan
        motions.append(_Motion(chunks, k, k + 1, angle))
    return motions


def _rotate_gravity(inverse: FloatArray, motion: _Motion, gravity: FloatArray) -> FloatArray:
    """Gravity direction after the motion, in the IMU frame (body-frame integration)."""
    omega = motion.chunks @ inverse.T
    angles = np.linalg.norm(omega, axis=1)
    axes = omega / np.maximum(angles, 1e-300)[:, None]
    c, s = np.cos(angles)[:, None, None], np.sin(angles)[:, None, None]
    skew = np.zeros((angles.size, 3, 3))
    skew[:, 0, 1], skew[:, 0, 2], skew[:, 1, 2] = -axes[:, 2], axes[:, 1], -axes[:, 0]
    skew -= np.transpose(skew, (0, 2, 1))
    steps = np.eye(3) + s * skew + (1.0 - c) * (skew @ skew)
    # g_after = R^T g with R = R_1 R_2 ... R_C: apply R_1^T first.
    vector = gravity
    for step in steps:
        vector = step.T @ vector
    return vector


def _fit_gyro(motions: list[_Motion], directions: FloatArray, sigma_direction: float,
              sigma_angle: float):
    """Inverse gyro matrix from the gravity directions and the encoder angles."""
    from scipy.optimize import least_squares

    def residual(x: FloatArray) -> FloatArray:
        inverse = np.eye(3) + x.reshape(3, 3)
        out = []
        for m in motions:
            predicted = _rotate_gravity(inverse, m, directions[m.before])
            out.append((predicted - directions[m.after]) / sigma_direction)
            if math.isfinite(m.angle):
                integral = inverse @ m.chunks.sum(axis=0)
                out.append([(float(np.linalg.norm(integral)) - m.angle) / sigma_angle])
        return np.concatenate(out)

    fit = least_squares(residual, np.zeros(9), method='lm', xtol=1e-14, ftol=1e-14)
    dof = max(fit.fun.size - 9, 1)
    scale = max(float(np.sum(fit.fun ** 2)) / dof, 1e-30)
    cov = np.linalg.pinv(fit.jac.T @ fit.jac) * scale
    return np.eye(3) + fit.x.reshape(3, 3), cov


@dataclass(frozen=True)
class PassSearch:
    """
    What the search for a pass found: a calibration, or why there is none.

    ``holds`` counts the still holds found, ``orientations`` the distinct gravity directions
    among them (0 where the search stopped before grouping them).
    """

    calibration: ImuCalibration | None
    reason: str
    holds: int
    orientations: int = 0


def calibrate_imu(recording: Recording,
                  gravity_magnitude: float = STANDARD_GRAVITY) -> PassSearch:
    """
    Find an IMU pass in the recording and calibrate the accelerometer and the gyro from it.

    Parameters
    ----------
    recording : Recording
        Any recording (the pass may be anywhere in it).
    gravity_magnitude : float
        Local gravity [m/s^2]: the accelerometer's scale reference.

    Returns
    -------
    PassSearch
        ``calibration`` None with ``reason`` when the recording has no usable pass.

    """
    holds = find_holds(recording)
    if len(holds) < MIN_ORIENTATIONS:
        return PassSearch(None, f'{len(holds)} still holds (a pass needs {MIN_ORIENTATIONS} in '
                          f'spread orientations)', len(holds))
    magnitudes = np.array([np.linalg.norm(h.accel) for h in holds])
    if float(np.median(magnitudes)) < MICROGRAVITY_MS2:
        return PassSearch(None, 'no gravity at the holds (microgravity): the pass needs '
                          'gravity as the accelerometer reference and its directions for the '
                          'gyro; identified without a pass', len(holds))
    groups = _orientation_groups(holds)
    means = np.array([np.average([holds[k].accel for k in g], axis=0,
                                 weights=[holds[k].samples for k in g]) for g in groups])
    spread = orientation_spread(means)
    if len(groups) < MIN_ORIENTATIONS or spread < MIN_SPREAD:
        return PassSearch(None, f'{len(groups)} distinct orientations with spread {spread:.3f} '
                          f'(a pass needs {MIN_ORIENTATIONS} with spread >= {MIN_SPREAD})',
                          len(holds), len(groups))
    # The pass: from the hold before the first to the hold after the last orientation away
    # from the most held one (the arcs' home).
    home_group = max(groups, key=lambda g: sum(holds[k].end_s - holds[k].start_s for k in g))
    home = means[groups.index(home_group)] / np.linalg.norm(means[groups.index(home_group)])
    away = [k for k, h in enumerate(holds)
            if float(h.accel @ home) / np.linalg.norm(h.accel) < math.cos(PASS_ORIENTATION_RAD)]
    # Holds away from home separated by more than MAX_PASS_GAP_S belong to other motions (the
    # verification holds after the arcs): the pass is the run with the most of them.
    runs = np.split(np.array(away), 1 + np.flatnonzero(
        np.array([holds[b].start_s - holds[a].end_s for a, b in zip(away, away[1:])])
        > MAX_PASS_GAP_S))
    run = max(runs, key=len)
    first, last = max(int(run[0]) - 1, 0), min(int(run[-1]) + 1, len(holds) - 1)
    counts = np.array([sum(holds[k].samples for k in g) for g in groups], dtype=float)
    accel_rate = _noise_per_sample(recording)
    weights = np.sqrt(counts) / max(accel_rate, 1e-9)
    x, cov, residual_rms = _fit_accel(means, weights, gravity_magnitude)
    accel_matrix, accel_bias = _symmetric(x[:6]), x[6:9]
    accel_std = np.sqrt(np.maximum(np.diag(cov), 0.0))
    corrected = np.array([(h.accel - accel_bias) @ np.linalg.inv(accel_matrix).T for h in holds])
    directions = corrected / np.linalg.norm(corrected, axis=1, keepdims=True)
    motions = _motions(recording, holds, first, last)
    gyro_samples = [h.samples for h in holds[first:last + 1]]
    sigma_direction = max(accel_rate / gravity_magnitude / math.sqrt(np.mean(gyro_samples)),
                          1e-6)
    sigma_angle = max(_gyro_noise(recording, holds) * math.sqrt(
        np.mean([m.chunks.shape[0] * CHUNK for m in motions] or [1]))
        * median_period_s(recording.imu_stamp_ns), 1e-7)
    inverse, gyro_cov = _fit_gyro(motions, directions, sigma_direction, sigma_angle)
    gyro_matrix = np.linalg.inv(inverse)
    # Entry std of M_g from that of M_g^-1: dM = -M dK M.
    jac = -np.einsum('ik,lj->ijkl', gyro_matrix, gyro_matrix).reshape(9, 9)
    gyro_std = np.sqrt(np.maximum(np.diag(jac @ gyro_cov @ jac.T), 0.0)).reshape(3, 3)
    gyro_biases = np.array([h.gyro for h in holds[first:last + 1]])
    stamp = int(recording.imu_stamp_ns[0])
    calibrated_at = datetime.datetime.fromtimestamp(
        stamp * 1e-9, tz=datetime.timezone.utc).isoformat(timespec='seconds')
    calibration = ImuCalibration(
        accel_matrix=accel_matrix, gyro_matrix=gyro_matrix, accel_bias=accel_bias,
        gyro_bias=gyro_biases.mean(axis=0),
        accel_matrix_std=np.abs(_symmetric(accel_std[:6]) - np.eye(3)),
        gyro_matrix_std=gyro_std, accel_bias_std=accel_std[6:9],
        gyro_bias_std=gyro_biases.std(axis=0), orientation_spread=spread,
        orientations=len(groups),
        pass_interval_s=(0.5 * (holds[first].start_s + holds[first].end_s),
                         0.5 * (holds[last].start_s + holds[last].end_s)),
        calibrated_at=calibrated_at, residual_rms=residual_rms)
    return PassSearch(calibration, '', len(holds), len(groups))


def _noise_per_sample(recording: Recording) -> float:
    """Per-sample accelerometer noise from the sample-to-sample differences [m/s^2]."""
    diff = np.diff(recording.accel, axis=0)
    diff = diff[np.all(np.isfinite(diff), axis=1)]
    return float(np.median(np.abs(diff)) / 0.6745 / math.sqrt(2.0))


def _gyro_noise(recording: Recording, holds: list[Hold]) -> float:
    """Per-sample gyro noise from the sample-to-sample differences [rad/s]."""
    diff = np.diff(recording.gyro, axis=0)
    diff = diff[np.all(np.isfinite(diff), axis=1)]
    return float(np.median(np.abs(diff)) / 0.6745 / math.sqrt(2.0))
