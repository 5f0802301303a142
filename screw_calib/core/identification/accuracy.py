"""
An estimate of the identified model's tip accuracy that needs no ground truth.

``estimate_accuracy`` gives ``tip_rms_mm``: the RMS position error of ``T(q)`` expected over
poses drawn uniformly within ``home +- spread_rad`` for every joint (the sample of the
project's accuracy metric, ``tip_rms_error_mm``). It starts from the propagated covariance of
the joints' axes and points (``core.kinematics.joint_tip_covariances``), which already scales
with the fit residuals, and grows it with the misfit the data reveal:

- IMU matrices the sensor-term fit found significant but left unapplied (``imu`` section):
  ``MATRIX_MISFIT_SHARE`` of their estimated size turns the axes and scales the lever arms;
- IMU matrices applied to the recording, estimated from the arcs or taken from an
  ``imu.calibration`` (the IMU pass): their own standard deviations do the same (the
  corrected recording fits well, so the residuals cannot show the correction's error);
- the verification motion, when the recording holds one with at least two holds away from
  home under gravity (``verify_model``): the orientation error at the holds against the
  orientation 1-sigma the axis covariances and the accelerometer noise predict there. A ratio
  beyond ``VERIFICATION_NOISE_RATIO`` inflates every joint's axis share (orientations see the
  axes, not the points); which joints' axes explain the misfit comes from the
  covariance-weighted least-squares update of the axes on the hold errors (parallel axes
  named together). A sensor model wrong enough to bend the fit shows at the holds (a 2 %
  accelerometer cross-axis coupling gives 60 times the predicted error), so with holds the
  fit residuals count once, through the covariance;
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

The two empirical constants (``ACCEL_MISFIT_CORRELATION``, ``MATRIX_MISFIT_SHARE``) and the
cases in which the residuals count once were set on seeds 0-1 of the simulated recordings
with known truth in ``benchmarks/bench_accuracy.py``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math

import numpy as np

from screw_calib.core.errors import DataError
from screw_calib.core.identification.arm_checks import sag_tip_displacements
from screw_calib.core.identification.config import IdentificationConfig
from screw_calib.core.identification.noise_floor import rest_spans
from screw_calib.core.identification.prepare import prepare
from screw_calib.core.identification.results import IdentificationResult
from screw_calib.core.identification.screening import screen_recording
from screw_calib.core.identification.verification import (
    VerificationHold, VerificationResult, verify_model)
from screw_calib.core.kinematics import (
    axis_orientation_jacobians, FloatArray, joint_tip_covariances, skew, tip_pose_from_joints,
    workspace_poses)
from screw_calib.core.recording import Recording
from screw_calib.core.signals import filter_rows, make_kernel

#: Weight of an accelerometer residual variance above the band noise, relative to noise, on
#: recordings without verification holds (see module text).
ACCEL_MISFIT_CORRELATION = 4.0
#: Residual-to-noise variance ratio read as noise: the scatter of both estimates.
NOISE_RATIO_TOLERANCE = 0.1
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
#: Verification ratio above which the verification fails (misfit far above the prediction).
VERIFICATION_FAIL_RATIO = 3.0
#: Verification ratio up to which the hold misfit counts as scatter (2 (K - 1) squared normal
#: errors over K = 4 holds exceed 1.5^2 times their mean about 5 % of the time).
VERIFICATION_NOISE_RATIO = 1.5
#: Axes closer than 5 deg to parallel (or antiparallel) count as parallel for the attribution.
PARALLEL_COSINE = math.cos(math.radians(5.0))
#: Share of the explained hold misfit that names a joint in ``misfit_joints``.
MISFIT_JOINT_SHARE = 0.25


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
        A failed verification, with the joints the misfit points at.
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
    # As the identification does: NaN/Inf rows and stray stamps left out first.
    prep = prepare(screen_recording(recording)[0], config)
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


def _matrix_applied(imu: dict, key: str, *, in_full: bool) -> bool:
    """
    Whether the engine applied the IMU matrix of std ``key``: in full, or any part of it.

    An ``imu`` section without ``matrix_terms`` says only ``matrices_applied`` (all matrices or
    none).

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


def _matrix_misfit_variance(imu: dict | None, key: str) -> float:
    """
    Per-element variance of an IMU matrix the data show but the engine left unapplied.

    ``significance_f`` is the residual drop the unapplied matrix terms would bring per
    parameter, in noise variances: above ``MATRIX_MISFIT_F`` an unapplied matrix is taken to
    differ from its estimate by ``MATRIX_MISFIT_SHARE (F - 1)`` times its element variance.
    Zero when the matrix is applied in full (its residual error is in the fit residuals) or
    not estimated.

    """
    if not imu or imu.get('significance_f') is None \
            or _matrix_applied(imu, key, in_full=True):
        return 0.0
    significance = float(imu['significance_f'])
    if significance <= MATRIX_MISFIT_F:
        return 0.0
    return MATRIX_MISFIT_SHARE * (significance - 1.0) * _matrix_element_variance(imu, key)


def _applied_matrix_variance(imu: dict | None, key: str) -> float:
    """
    Per-element variance of an IMU matrix applied to the recording: from the arcs or a pass.

    The correction is itself an estimate: its error turns the axes and scales the lever arms
    of the corrected recording, which then fits well (the residuals do not show it). An
    ``imu.calibration`` (the IMU pass or a loaded file) gives its own element stds; a matrix
    estimated from the arcs counts where the engine applied it. Zero otherwise.

    """
    if not imu:
        return 0.0
    if imu.get('calibration'):
        return APPLIED_MATRIX_SHARE * _matrix_element_variance(imu['calibration'], key)
    if not _matrix_applied(imu, key, in_full=False):
        return 0.0
    return APPLIED_MATRIX_SHARE * _matrix_element_variance(imu, key)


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
        The identification's settings (kernel width, gravity mode).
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
    accel_misfit = _matrix_misfit_variance(imu, 'accel_matrix_std')
    gyro_misfit = _matrix_misfit_variance(imu, 'gyro_matrix_std')
    unapplied = accel_misfit > 0.0 or gyro_misfit > 0.0
    accel_applied = _applied_matrix_variance(imu, 'accel_matrix_std')
    gyro_applied = _applied_matrix_variance(imu, 'gyro_matrix_std')
    accel_misfit += accel_applied
    gyro_misfit += gyro_applied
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
    accel_noise = math.nan
    if recording is not None and result.method == 'screw':
        accel_noise = band_noise(recording, config)[1]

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
    ratio, misfit, warnings = None, (), []
    if use_holds:
        hold_noise = accel_noise if math.isfinite(accel_noise) \
            else float(result.metadata.get('accel_noise_rest', math.nan))
        ratio, misfit = _hold_misfit(result, holds, axis_cov, hold_noise)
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


def _hold_misfit(result: IdentificationResult, holds: list[VerificationHold], axis_cov: FloatArray,
                 accel_noise: float) -> tuple[float, tuple[str, ...]]:
    """
    Hold orientation misfit over its prediction, and the joints whose axes explain it.

    At a hold at ``q`` the specific force points along ``-R(q)^T g``; a left rotation error
    ``d`` of ``R`` (reference frame) moves its direction, seen in the reference frame, by
    ``d x g_hat``. With ``H_k = -[g_hat]x J_k`` (``J_k`` the axis-to-orientation Jacobians at
    the hold) the predicted error covariance is ``H_k C H_k^T`` plus the accelerometer noise
    averaged over the hold. The axes' least-squares update ``C H^T (H C H^T + N)^-1 e`` on the
    measured errors ``e`` splits the misfit among the joints. The error of the identified
    gravity direction is one vector at every hold (reference frame): the mean over the holds
    is taken off first.

    """
    model = result.model
    g_hat = result.gravity_reference / np.linalg.norm(result.gravity_reference)
    q = np.stack([h.positions for h in holds])
    jacobians = axis_orientation_jacobians(model, q)                # (n, K, 3, 3)
    rotations = tip_pose_from_joints(model, q)[:, :3, :3]
    projector = -skew(g_hat)
    rate_hz = sum(j.samples for j in result.joints) / max(sum(
        end - start for j in result.joints for start, end in j.windows), 1e-9)
    level = accel_noise if math.isfinite(accel_noise) else 0.0
    gravity = float(np.linalg.norm(result.gravity_reference))
    errors, rows, noise = [], [], []
    for k, hold in enumerate(holds):
        # Measured minus predicted direction, in the reference frame.
        errors.append(rotations[k] @ (hold.measured_direction - hold.predicted_direction))
        rows.append(np.concatenate([projector @ jacobians[i, k] for i in range(model.dof)],
                                   axis=1))                          # (3, 3n)
        samples = max((hold.end_s - hold.start_s) * rate_hz, 1.0)
        noise.append((level / gravity) ** 2 / samples)
    # The identified gravity direction has its own error, the same vector at every hold in
    # the reference frame: the misfit is judged on the errors less their mean over the holds.
    count = len(holds)
    centre = np.kron(np.eye(count) - np.full((count, count), 1.0 / count), np.eye(3))
    e = centre @ np.concatenate(errors)
    h = centre @ np.concatenate(rows)                               # (3K, 3n)
    prior = np.zeros((3 * model.dof, 3 * model.dof))
    for i in range(model.dof):
        prior[3 * i:3 * i + 3, 3 * i:3 * i + 3] = axis_cov[i]
    # The direction error has no component along gravity: noise only across it.
    across = np.eye(3) - np.outer(g_hat, g_hat)
    noise_cov = centre @ np.kron(np.diag(noise), across) @ centre.T
    predicted = h @ prior @ h.T + noise_cov
    ratio = math.sqrt(float(e @ e) / max(float(np.trace(predicted)), 1e-30))
    if ratio <= 1.0:
        return ratio, ()
    update = prior @ h.T @ np.linalg.pinv(predicted, rcond=1e-12) @ e
    explained = np.array([float(np.sum((h[:, 3 * i:3 * i + 3] @ update[3 * i:3 * i + 3]) ** 2))
                          for i in range(model.dof)])
    share = explained / explained.sum() if explained.sum() > 0.0 else explained
    order = [int(i) for i in np.argsort(share)[::-1] if share[i] >= MISFIT_JOINT_SHARE]
    # Orientations cannot tell parallel axes apart: a named joint brings its parallel ones.
    axes = np.stack([j.axis for j in model.joints])
    named: list[int] = []
    for i in order:
        for k in [i] + [k for k in range(model.dof)
                        if abs(float(axes[i] @ axes[k])) > PARALLEL_COSINE]:
            if k not in named:
                named.append(k)
    return ratio, tuple(model.names[i] for i in named)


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
