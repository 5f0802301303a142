"""
How far the IMU matrices left in or applied to a recording may turn the axes and scale the arms.

The accuracy estimate (``accuracy.estimate_accuracy``) grows the propagated axis and point
covariances by a per-element variance of the accelerometer and gyro matrices: an error ``dM``
turns an axis by ``(I - a a^T) dM_g a`` and scales a lever arm ``r`` by ``dM r``. The
variances come from the ``imu`` section of the calibration the identification wrote:

- significant matrices it left unapplied: ``MATRIX_MISFIT_SHARE (F - 1)`` element variances;
- matrices it applied (from the arcs or an ``imu.calibration``): their own element variances;
- with the sensor terms off, the matrices the all-joint fit finds in the recording as
  identified (``uncorrected_matrix_variances``).
"""

from __future__ import annotations

import numpy as np

from screw_calib.core.identification.config import IdentificationConfig
from screw_calib.core.identification.prepare import PreparedRecording, rest_statistics
from screw_calib.core.identification.sensor_terms import estimate_sensor_terms
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.signals import make_kernel

#: Significance F of IMU matrices left unapplied above which they count as a misfit (ideal-IMU
#: recordings gave up to 2.3 in bench_accuracy, industrial ones 3.0 and 7.2).
MATRIX_MISFIT_F = 2.5
#: The sensor-term (``imu.matrix_terms``) that completes each matrix, by its std key.
FULLY_APPLIED_TERM = {'accel_matrix_std': 'accelerometer matrix',
                      'gyro_matrix_std': 'gyro cross-axis'}
#: How the names of the sensor-terms that apply part of each matrix begin, by its std key.
PART_TERM_PREFIX = {'accel_matrix_std': 'accelerometer', 'gyro_matrix_std': 'gyro'}
#: Share of the ``(F - 1)`` element variances of unapplied significant IMU matrices counted.
MATRIX_MISFIT_SHARE = 0.5
#: Weight of an applied IMU matrix's element variance (its estimation error).
APPLIED_MATRIX_SHARE = 1.0


def matrix_applied(imu: dict, key: str, *, in_full: bool) -> bool:
    """
    Whether the engine applied the IMU matrix of std ``key``: in full, or any part of it.

    An ``imu`` section without ``matrix_terms`` says only ``matrices_applied`` (all matrices or
    none).

    Parameters
    ----------
    imu : dict
        The calibration's ``imu`` section (``SensorTerms.to_dict`` form).
    key : str
        ``'accel_matrix_std'`` or ``'gyro_matrix_std'``: which matrix.
    in_full : bool
        True: the term that completes the matrix is applied; False: any of its terms is.

    Returns
    -------
    bool

    """
    terms = imu.get('matrix_terms')
    if terms is None:
        return bool(imu.get('matrices_applied'))
    if in_full:
        return FULLY_APPLIED_TERM[key] in terms
    return any(term.startswith(PART_TERM_PREFIX[key]) for term in terms)


def _matrix_element_variance(imu: dict, key: str) -> float:
    """Mean of the finite element variances of the IMU matrix std ``key``; 0 without any."""
    std = np.array(imu.get(key) or [], dtype=np.float64)
    if std.size == 0 or not np.any(np.isfinite(std)):
        return 0.0
    return float(np.nanmean(std ** 2))


def unapplied_matrix_variance(imu: dict | None, key: str) -> float:
    """
    Per-element variance of an IMU matrix the data show but the engine left unapplied.

    ``significance_f`` is the residual drop the unapplied matrix terms would bring per
    parameter, in noise variances: above ``MATRIX_MISFIT_F`` an unapplied matrix is taken to
    differ from its estimate by ``MATRIX_MISFIT_SHARE (F - 1)`` times its element variance.

    Parameters
    ----------
    imu : dict or None
        The calibration's ``imu`` section.
    key : str
        ``'accel_matrix_std'`` or ``'gyro_matrix_std'``.

    Returns
    -------
    float
        Per-element variance [1]; zero when the matrix is applied in full (its residual
        error is in the fit residuals), not significant or not estimated.

    """
    if not imu or imu.get('significance_f') is None \
            or matrix_applied(imu, key, in_full=True):
        return 0.0
    significance = float(imu['significance_f'])
    if not significance > MATRIX_MISFIT_F:
        return 0.0
    return MATRIX_MISFIT_SHARE * (significance - 1.0) * _matrix_element_variance(imu, key)


def applied_matrix_variance(imu: dict | None, key: str) -> float:
    """
    Per-element variance of an IMU matrix applied to the recording: from the arcs or a pass.

    The correction is itself an estimate: its error turns the axes and scales the lever arms
    of the corrected recording, which then fits well (the residuals do not show it). An
    ``imu.calibration`` (the IMU pass or a loaded file) gives its own element stds; a matrix
    estimated from the arcs counts where the engine applied it.

    Parameters
    ----------
    imu : dict or None
        The calibration's ``imu`` section.
    key : str
        ``'accel_matrix_std'`` or ``'gyro_matrix_std'``.

    Returns
    -------
    float
        ``APPLIED_MATRIX_SHARE`` times the mean element variance [1]; zero for a matrix not
        applied.

    """
    if not imu:
        return 0.0
    if imu.get('calibration'):
        return APPLIED_MATRIX_SHARE * _matrix_element_variance(imu['calibration'], key)
    if not matrix_applied(imu, key, in_full=False):
        return 0.0
    return APPLIED_MATRIX_SHARE * _matrix_element_variance(imu, key)


def matrices_estimated(imu: dict | None) -> bool:
    """
    Whether the identification estimated the IMU matrices (from the arcs or a pass).

    Parameters
    ----------
    imu : dict or None
        The calibration's ``imu`` section.

    Returns
    -------
    bool
        True with an ``imu.calibration`` or any finite matrix element std.

    """
    if not imu:
        return False
    if imu.get('calibration'):
        return True
    stds = [imu.get(key) for key in FULLY_APPLIED_TERM]
    return any(np.any(np.isfinite(np.array(std, dtype=np.float64)))
               for std in stds if std is not None)


def uncorrected_matrix_variances(prep: PreparedRecording, config: IdentificationConfig
                                 ) -> tuple[float, float, tuple[str, ...]]:
    """
    Per-element variances of the IMU matrices an identification without sensor terms left in.

    The all-joint matrix fit of ``estimate_sensor_terms`` runs on the recording as identified
    (for the estimate only: nothing is corrected). Of each matrix whose terms it selects, the
    mean squared element deviation from identity less its own element variance is the size
    of the distortion left in, and ``MATRIX_MISFIT_SHARE`` of it counts (the share that
    ``unapplied_matrix_variance`` gives matrices the engine left unapplied). Terms significant
    but too weakly observable to select do not count here: on the arcs alone, where the
    residuals above the noise count as well, they took the industrial honesty row of seed 1
    to 2.3 times the truth (``bench_accuracy.py --honesty-only --no-verification``).

    Parameters
    ----------
    prep : PreparedRecording
        The recording as the identification prepared it (no sensor terms applied).
    config : IdentificationConfig
        The identification's settings (kernel width, lag range, gravity magnitude).

    Returns
    -------
    accel_variance, gyro_variance : float
        Per-element variances [1]; 0 for a matrix the data do not show.
    terms : tuple of str
        The matrix terms the fit selects.

    """
    kernel = make_kernel(config.kernel_width_s, prep.dt_s)
    terms = estimate_sensor_terms(prep, kernel, config.max_lag_s, config.still_tolerance_rad,
                                  config.gravity_magnitude, rest_statistics(prep)[0])
    section = terms.to_dict()

    def left_in(key: str, matrix: FloatArray) -> float:
        if not matrix_applied(section, key, in_full=False):
            return 0.0
        excess = float(np.mean((matrix - np.eye(3)) ** 2)) \
            - _matrix_element_variance(section, key)
        return MATRIX_MISFIT_SHARE * max(excess, 0.0)

    return (left_in('accel_matrix_std', terms.accel_matrix),
            left_in('gyro_matrix_std', terms.gyro_matrix), terms.matrix_terms)
