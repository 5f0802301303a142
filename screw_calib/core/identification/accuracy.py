"""
An estimate of the identified model's tip accuracy that needs no ground truth.

``estimate_accuracy`` gives ``tip_rms_mm``: the RMS position error of ``T(q)`` expected over
poses drawn uniformly within ``home +- spread_rad`` for every joint (the sample of the
project's accuracy metric, ``tip_rms_error_mm``). It starts from the propagated covariance of
the joints' axes and points (``core.kinematics.joint_tip_covariances``), which already scales
with the fit residuals, and grows it with the misfit the data reveal:

- IMU matrices the sensor-term fit found significant but left unapplied (``imu`` section):
  ``MATRIX_MISFIT_SHARE`` of their estimated size turns the axes and scales the lever arms;
- with the sensor terms off (``IdentificationConfig.estimate_sensor_terms``), the matrices
  the all-joint fit of ``estimate_sensor_terms`` finds significant in the recording as
  identified: ``MATRIX_MISFIT_SHARE`` of their squared deviation from identity does the same
  (the fit absorbs a distorted sensor into the screws, and a scaled lever arm fits as well as
  the true one, so the residuals barely show it), and a warning says so;
- IMU matrices applied to the recording, estimated from the arcs or taken from an
  ``imu.calibration`` (the IMU pass): their own standard deviations do the same (the
  corrected recording fits well, so the residuals cannot show the correction's error);
- the verification motion, when the recording holds one with at least two holds away from
  home under gravity (``verify_model``): the orientation error at the holds against the
  orientation 1-sigma the axis covariances and the accelerometer noise predict there. A ratio
  beyond ``VERIFICATION_NOISE_RATIO`` inflates every joint's axis share (orientations see the
  axes, not the points); which joints' axes explain the misfit comes from the
  covariance-weighted least-squares update of the axes on the hold errors (parallel axes
  named together). An accelerometer matrix left in the recording (unapplied or not
  estimated) turns the gravity the holds measure as well: its element variance joins the
  hold noise. A sensor model wrong enough to bend the fit otherwise shows at the holds, so
  with holds the fit residuals count once, through the covariance;
- without such holds, the fit residuals: each joint's accelerometer residual (white-noise
  equivalent per sample) against the rest noise in the same band (the rest phases through
  the fit's own modulating kernel, ``band_noise``). Residual above the noise is model misfit.
  Unlike noise it does not average out over the samples: it repeats with every arc of the
  same motion, so its variance counts ``ACCEL_MISFIT_CORRELATION`` times on the joint's
  point share. Not so when the IMU matrices come from an ``imu.calibration`` (the intrinsics
  pass or a loaded file) rather than from the arcs: the matrices that bend the fit are then
  known. Gyro residuals do not count beyond
  the covariance: gyro scale and misalignment leave large rate residuals but barely turn the
  fitted axes (an axis is a ratio of the rates).

The two empirical constants (``ACCEL_MISFIT_CORRELATION`` and ``MATRIX_MISFIT_SHARE`` of
``imu_misfit``, which owns the IMU-matrix variances) and the cases in which the residuals count
once were set on seeds 0-1 of the simulated recordings with known truth in
``benchmarks/bench_accuracy.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np

from screw_calib.core.errors import DataError
from screw_calib.core.identification.arm_checks import sag_tip_displacements
from screw_calib.core.identification.config import IdentificationConfig
from screw_calib.core.identification.hold_misfit import hold_misfit
from screw_calib.core.identification.imu_misfit import (
    APPLIED_MATRIX_SHARE, applied_matrix_variance, matrices_estimated, MATRIX_MISFIT_F,
    MATRIX_MISFIT_SHARE, unapplied_matrix_variance, uncorrected_matrix_variances)
from screw_calib.core.identification.noise_floor import rest_spans
from screw_calib.core.identification.prepare import prepare, PreparedRecording
from screw_calib.core.identification.results import IdentificationResult
from screw_calib.core.identification.screening import screen_recording
from screw_calib.core.identification.verification import VerificationResult, verify_model
from screw_calib.core.kinematics import FloatArray, joint_tip_covariances, workspace_poses
from screw_calib.core.recording import Recording
from screw_calib.core.signals import filter_rows, make_kernel

#: Weight of an accelerometer residual variance above the band noise, relative to noise, on
#: recordings without verification holds (see module text).
ACCEL_MISFIT_CORRELATION = 4.0
#: Residual-to-noise variance ratio read as noise: the scatter of both estimates.
NOISE_RATIO_TOLERANCE = 0.1
#: Verification ratio above which the verification fails (misfit far above the prediction).
VERIFICATION_FAIL_RATIO = 3.0
#: Verification ratio up to which the hold misfit counts as scatter (2 (K - 1) squared normal
#: errors over K = 4 holds exceed 1.5^2 times their mean about 5 % of the time).
VERIFICATION_NOISE_RATIO = 1.5


@dataclass(frozen=True)
class AccuracyEstimate:
    """
    What ``estimate_accuracy`` returns (``to_dict`` is the calibration file's section).

    Attributes
    ----------
    tip_rms_mm : float
        Estimated RMS tip position error over the workspace sample [mm].
    tip_sigma_rms_mm, tip_sigma_p95_mm : float
        Tip 1-sigma of the propagated covariance over the sample: RMS and 95th percentile
        [mm].
    per_joint_mm : dict of str to float
        Each joint's share of ``tip_rms_mm`` (their root sum square is ``tip_rms_mm``) [mm].
    residual_inflation : float
        ``tip_rms_mm`` from the covariance and the residuals, over ``tip_sigma_rms_mm``.
    verification_ratio : float or None
        RMS hold orientation error over its predicted 1-sigma (None without holds).
    misfit_joints : tuple of str
        Joints whose axes explain most of the hold misfit (when it exceeds the prediction).
    basis : tuple of str
        How the estimate was formed, one line per ingredient.
    poses : int
        Size of the workspace sample.
    spread_rad : float
        Half-width of the sample about home [rad].
    warnings : tuple of str
        A failed verification, with the joints the misfit points at; IMU matrices the arcs
        show but the identification did not estimate (sensor terms off).
    axis_covariances, point_covariances : numpy.ndarray, shape (n, 3, 3)
        The joints' axis [rad^2] and point [m^2] covariances ``tip_rms_mm`` stands for: the
        propagated ones grown by the misfit (without the link sag, a displacement no draw
        gives); their tip covariance's trace, averaged over the sample, is
        ``tip_rms_mm^2`` less the sag's share.

    """

    tip_rms_mm: float
    tip_sigma_rms_mm: float
    tip_sigma_p95_mm: float
    per_joint_mm: dict
    residual_inflation: float
    verification_ratio: float | None
    misfit_joints: tuple[str, ...]
    basis: tuple[str, ...]
    poses: int
    spread_rad: float
    warnings: tuple[str, ...] = ()
    axis_covariances: FloatArray | None = field(default=None, compare=False, repr=False)
    point_covariances: FloatArray | None = field(default=None, compare=False, repr=False)

    @property
    def verification_failed(self) -> bool:
        """Return True when the hold misfit is far above what the covariance predicts."""
        return self.verification_ratio is not None \
            and self.verification_ratio > VERIFICATION_FAIL_RATIO

    def to_dict(self) -> dict:
        """Plain-type ``accuracy`` section of the calibration file."""
        return {
            'tip_rms_mm': round(self.tip_rms_mm, 4),
            'basis': list(self.basis),
            'tip_sigma_rms_mm': round(self.tip_sigma_rms_mm, 4),
            'tip_sigma_p95_mm': round(self.tip_sigma_p95_mm, 4),
            'per_joint_mm': {name: round(mm, 4) for name, mm in self.per_joint_mm.items()},
            'poses': int(self.poses),
            'spread_rad': float(self.spread_rad),
            'residual_inflation': round(self.residual_inflation, 3),
            'verification_ratio': None if self.verification_ratio is None
            else round(self.verification_ratio, 3),
            'misfit_joints': list(self.misfit_joints),
        }


def band_noise(recording: Recording, config: IdentificationConfig = IdentificationConfig()
               ) -> tuple[float, float]:
    """
    Gyro and accelerometer white-noise level at rest, in the band of the fit's kernel.

    Every rest phase long enough is filtered with the modulating kernel, each phase's mean
    (bias and gravity) removed; the variance, over what white noise of unit variance gives
    after the same filter and mean removal, is the white-noise equivalent per sample. Unlike a
    sample-to-sample difference, this sees the noise a low-pass filtered IMU leaves in the
    band the fit uses.

    Returns
    -------
    gyro_noise : float
        [rad/s] per sample, NaN without rest phases of a kernel length.
    accel_noise : float
        [m/s^2] per sample, NaN likewise.

    """
    return _band_noise_of(_prepared(recording, config), config)


def _prepared(recording: Recording, config: IdentificationConfig) -> PreparedRecording:
    """Prepare the raw recording as the identification does (bad rows left out first)."""
    return prepare(screen_recording(recording)[0], config)


def _band_noise_of(prep: PreparedRecording, config: IdentificationConfig
                   ) -> tuple[float, float]:
    """``band_noise`` of a prepared recording."""
    kernel = make_kernel(config.kernel_width_s, prep.dt_s)
    auto = np.asarray(kernel.autocorrelation, dtype=np.float64)
    spans = rest_spans(prep, kernel.length + 2 * kernel.stride)
    levels = []
    for data in (prep.recording.gyro, prep.recording.accel):
        squares, expected = 0.0, 0.0
        for a, b in spans:
            rows = filter_rows(data[a:b], kernel.weights, kernel.stride)
            count = rows.shape[0]
            squares += float(np.sum((rows - rows.mean(axis=0)) ** 2))
            lag = np.abs(np.arange(count)[:, None] - np.arange(count)[None, :])
            correlation = np.where(lag < auto.size, auto[np.minimum(lag, auto.size - 1)], 0.0)
            expected += data.shape[1] * (count * auto[0] - correlation.sum() / count)
        levels.append(math.sqrt(squares / expected) if expected > 0.0 else math.nan)
    return levels[0], levels[1]


def _misfit_factor(residual: float, noise: float, correlation: float) -> float:
    """
    Variance factor of one residual on its covariance (which already scales with it).

    With the residual variance ``r^2 = s^2 + e^2`` (noise ``s^2``, misfit ``e^2``), counting the
    misfit ``correlation`` times gives ``1 + (correlation - 1) e^2 / r^2``.

    """
    if not (math.isfinite(residual) and math.isfinite(noise)) or noise <= 0.0 \
            or residual <= 0.0:
        return 1.0
    misfit_share = 1.0 - (1.0 + NOISE_RATIO_TOLERANCE) * (noise / residual) ** 2
    return 1.0 + (correlation - 1.0) * max(misfit_share, 0.0)


def estimate_accuracy(result: IdentificationResult, recording: Recording | None = None,
                      verification: VerificationResult | None = None, *,
                      config: IdentificationConfig = IdentificationConfig(),
                      n_poses: int = 200, spread_rad: float = 0.5,
                      seed: int = 0) -> AccuracyEstimate:
    """
    Estimate the RMS tip error of an identified model over the workspace sample.

    Parameters
    ----------
    result : IdentificationResult
        The identification.
    recording : Recording, optional
        The recording it came from: its rest phases give the noise the residuals are judged
        against. Without it (or without rests) the residuals count as noise.
    verification : VerificationResult, optional
        ``verify_model`` of the result on the same recording; without holds it adds nothing.
    config : IdentificationConfig
        The identification's settings (kernel width, gravity mode, whether it estimated the
        sensor terms: without them the matrices the recording shows are fitted here).
    n_poses, spread_rad, seed
        The workspace sample (as ``tip_rms_error_mm``).

    Returns
    -------
    AccuracyEstimate

    """
    model = result.model
    names = model.names
    axis_cov = np.nan_to_num(np.stack([j.axis_covariance for j in result.joints]))
    point_cov = np.nan_to_num(np.stack([j.point_covariance for j in result.joints]))
    q = workspace_poses(model, n_poses, spread_rad, seed)
    terms = joint_tip_covariances(model, q, axis_cov, point_cov)
    sigma_mm = 1e3 * np.sqrt(np.maximum(np.trace(terms.sum(axis=(0, 1)), axis1=1, axis2=2),
                                        0.0))
    sigma_rms = float(np.sqrt(np.mean(sigma_mm ** 2)))
    basis = [f'propagated axis and point covariance: tip 1-sigma RMS {sigma_rms:.3f} mm over '
             f'{int(n_poses)} poses within home +-{spread_rad:g} rad']
    imu = (model.metadata or {}).get('imu')
    accel_misfit = unapplied_matrix_variance(imu, 'accel_matrix_std')
    gyro_misfit = unapplied_matrix_variance(imu, 'gyro_matrix_std')
    unapplied = accel_misfit > 0.0 or gyro_misfit > 0.0
    accel_applied = applied_matrix_variance(imu, 'accel_matrix_std')
    gyro_applied = applied_matrix_variance(imu, 'gyro_matrix_std')
    accel_misfit += accel_applied
    gyro_misfit += gyro_applied
    prep = None if recording is None or result.method != 'screw' \
        else _prepared(recording, config)
    left_in: tuple[str, ...] = ()
    warnings: list[str] = []
    if prep is not None and prep.gravity_on and not config.estimate_sensor_terms \
            and not matrices_estimated(imu):
        # Sensor terms off: the matrices the data show are measured here, not corrected.
        accel_left, gyro_left, left_in = uncorrected_matrix_variances(prep, config)
        accel_misfit += accel_left
        gyro_misfit += gyro_left
    if accel_misfit > 0.0 or gyro_misfit > 0.0:
        # A matrix error dM turns an axis by (I - a a^T) dM_g a and scales a lever arm r by
        # dM r: with i.i.d. elements, covariances s_g^2 (I - a a^T) and s^2 |r|^2 (I - a a^T).
        for i, joint in enumerate(model.joints):
            across = np.eye(3) - np.outer(joint.axis, joint.axis)
            axis_cov[i] = axis_cov[i] + gyro_misfit * across
            point_cov[i] = point_cov[i] + accel_misfit * float(joint.point @ joint.point) * across
        terms = joint_tip_covariances(model, q, axis_cov, point_cov)
    if accel_applied > 0.0 or gyro_applied > 0.0:
        source = 'the imu.calibration' if imu.get('calibration') else 'the arcs'
        basis.append(f'IMU matrices estimated from {source} and applied: '
                     f'{APPLIED_MATRIX_SHARE:g} times their element variances added to the '
                     f'axis and point covariances')
    if left_in:
        warnings.append(f'the IMU matrices were not estimated (sensor terms off), but the arcs '
                        f'show terms of them significant ({", ".join(left_in)}): tip_rms_mm '
                        f'counts the distortion left in; estimate the sensor terms to correct '
                        f'an IMU distortion (a joint that gives under load shows the same way)')
        basis.append(f'IMU matrices not estimated by the identification (sensor terms off) '
                     f'but significant in the arcs ({", ".join(left_in)}): '
                     f'{MATRIX_MISFIT_SHARE:g} times their squared deviation from identity '
                     f'added to the axis and point covariances')
    if unapplied:
        significance = float(imu['significance_f'])
        basis.append(f'IMU matrices left unapplied although significant (F = '
                     f'{significance:.1f} > {MATRIX_MISFIT_F:g}): {MATRIX_MISFIT_SHARE:g} (F - 1) '
                     f'times their element variances added to the axis and point covariances')
    # Mean over the poses of each joint's axis and point share of trace(C_tip) [m^2].
    shares = np.trace(terms, axis1=3, axis2=4).mean(axis=2)
    factors = np.ones((model.dof, 2))
    holds = [] if verification is None else [
        h for h in verification.holds if math.isfinite(h.orientation_error_deg)]
    use_holds = len(holds) >= 2 and np.linalg.norm(result.gravity_reference) > 0.0
    accel_noise = math.nan if prep is None else _band_noise_of(prep, config)[1]

    def point_misfit_factors() -> FloatArray:
        # The point comes from the accelerometer (the axis from the gyro): (n,) factors.
        return np.array([_misfit_factor(joint.residual_rms, accel_noise,
                                        ACCEL_MISFIT_CORRELATION) for joint in result.joints])

    if use_holds:
        basis.append('fit residuals counted once (through the covariance): the verification '
                     'holds judge the misfit')
    elif imu and imu.get('calibration'):
        basis.append('fit residuals counted once (through the covariance): the IMU matrices '
                     'come from the imu.calibration, not from the arcs')
    elif math.isfinite(accel_noise):
        factors[:, 1] = point_misfit_factors()
        basis.append(f'fit residuals over the rest noise in the fit band (accel '
                     f'{accel_noise:.2e} m/s^2 per sample): misfit variance counted '
                     f'x{ACCEL_MISFIT_CORRELATION:g}, shares x'
                     f'{math.sqrt(float(factors.max())):.2f} at most')
    else:
        basis.append('fit residuals taken as noise (no rest phases to judge them against)')
    residual_mm = 1e3 * math.sqrt(float(np.sum(factors * shares)))
    inflation = residual_mm / sigma_rms if sigma_rms > 0.0 else 1.0
    ratio, misfit = None, ()
    if use_holds:
        hold_noise = accel_noise if math.isfinite(accel_noise) \
            else float(result.metadata.get('accel_noise_rest', math.nan))
        # A distortion left in the recording also turns the gravity the holds measure.
        ratio, misfit = hold_misfit(result, holds, axis_cov, hold_noise,
                                    accel_misfit - accel_applied)
        basis.append(f'verification: {len(holds)} holds, orientation error RMS '
                     f'{verification.orientation_error_deg_rms:.3f} deg = {ratio:.2f} x the '
                     f'predicted 1-sigma' + (f', axis shares x{ratio:.2f}'
                                             if ratio > VERIFICATION_NOISE_RATIO else ''))
        if ratio > VERIFICATION_NOISE_RATIO:
            # Hold orientations see the axes only: their shares grow, the points' do not.
            factors[:, 0] *= ratio ** 2
        if ratio > VERIFICATION_FAIL_RATIO and math.isfinite(accel_noise) \
                and not (imu and imu.get('calibration')):
            # A failed verification shows the model wrong: the points' residual misfit, which
            # the holds cannot see, counts as without holds.
            factors[:, 1] = point_misfit_factors()
            basis.append(f'verification failed: point shares grown by the fit residuals over '
                         f'the rest noise as without holds (x'
                         f'{math.sqrt(float(factors[:, 1].max())):.2f} at most)')
        if ratio > VERIFICATION_FAIL_RATIO:
            warnings.append(
                f'verification failed: the orientation error at the holds (RMS '
                f'{verification.orientation_error_deg_rms:.3f} deg) is {ratio:.1f} x what the '
                f'covariance predicts (limit {VERIFICATION_FAIL_RATIO:g} x); the misfit points '
                f'at the axes of {", ".join(misfit) or "no single joint"} (parallel axes '
                f'together): the model or the sensor model is wrong there, tip_rms_mm is '
                f'inflated to match')
    elif verification is not None:
        basis.append('fewer than 2 verification holds away from home with gravity: '
                     'verification not used')
    else:
        basis.append('no verification motion: residuals and covariance only')
    per_joint = {name: 1e3 * math.sqrt(float(factors[i] @ shares[i]))
                 for i, name in enumerate(names)}
    kappa = np.array([j.sag_kappa for j in result.joints])
    if np.any(kappa != 0.0):
        # Significant sag under gravity (``arm_checks``): a tip motion no rigid model follows.
        moved = sag_tip_displacements(model, result.gravity_reference, kappa, q)
        sag_mm = 1e3 * np.sqrt(np.mean(np.sum(moved ** 2, axis=1), axis=0))
        per_joint = {name: math.hypot(per_joint[name], float(sag_mm[i]))
                     for i, name in enumerate(names)}
        together = 1e3 * math.sqrt(float(np.mean(np.sum(moved.sum(axis=2) ** 2, axis=1))))
        sagging = ', '.join(name for name, k in zip(names, kappa) if k)
        basis.append(f'link sag under gravity ({sagging}): the tip displacement away from '
                     f'home, {together:.3f} mm RMS, added to their shares')
    tip_rms = math.sqrt(sum(mm ** 2 for mm in per_joint.values()))
    return AccuracyEstimate(
        tip_rms_mm=tip_rms, tip_sigma_rms_mm=sigma_rms,
        tip_sigma_p95_mm=float(np.percentile(sigma_mm, 95.0)), per_joint_mm=per_joint,
        residual_inflation=inflation, verification_ratio=ratio, misfit_joints=misfit,
        basis=tuple(basis), poses=int(n_poses), spread_rad=float(spread_rad),
        warnings=tuple(warnings), axis_covariances=factors[:, 0, None, None] * axis_cov,
        point_covariances=factors[:, 1, None, None] * point_cov)


def assess_accuracy(result: IdentificationResult, recording: Recording,
                    config: IdentificationConfig = IdentificationConfig()
                    ) -> tuple[VerificationResult | None, AccuracyEstimate]:
    """
    Return the result's verification (``identify_recording`` runs it) and accuracy estimate.

    A result without one (built elsewhere) is verified here with its gravity, lag and mean
    IMU biases; ``estimate_accuracy`` then uses the residuals, the rest noise of
    ``recording`` and the verification.

    Returns
    -------
    verification : VerificationResult or None
        None when ``verify_model`` refused the recording (the basis says why).
    accuracy : AccuracyEstimate

    """
    verification = result.verification
    if verification is None:
        metadata = result.metadata or {}
        try:
            verification = verify_model(
                recording, result.model, gravity_reference=result.gravity_reference,
                gyro_bias=metadata.get('gyro_bias'), accel_bias=metadata.get('accel_bias'),
                lag_s=result.lag_s, motion_threshold_rad_s=config.motion_threshold_rad_s,
                margin_s=config.margin_s, keep_trace=False)
        except DataError as err:
            # The identification used this recording: what verification refuses it leaves out.
            estimate = estimate_accuracy(result, recording, None, config=config)
            return None, replace(estimate, basis=estimate.basis + (
                f'verification not possible: {err}',))
    return verification, estimate_accuracy(result, recording, verification, config=config)
