"""
The published recipe (thesis chapter 4, section 6.1 and appendix E), kept for comparison.

Per joint, on the arcs of its single-joint windows:

1. smooth gyro and accelerometer with a centred moving average (appendix E: 8 points at the
   simulation's 100 Hz, i.e. ``IdentificationConfig.thesis_smoothing_s`` = 0.08 s by default;
   the hardware used tuned low-pass filters; 0 turns it off, as for the noise-free table 5.2);
2. screw axis = dominant right singular vector of the stacked gyro samples of the fast arcs
   (eq. 4.16); its sign, arbitrary in an SVD, is taken from the encoder rate (the only
   addition: without it the model's sign convention would be undefined);
3. project the angular rate on the axis (eq. 4.17) and differentiate it numerically for the
   angular acceleration (``numpy.gradient``);
4. with gravity, a slower pass over the same angles (the joint's slowest arcs, if at least
   ``SLOW_PASS_RATIO`` slower than the fast ones) measures the accelerometer as a function of
   the joint angle; it is subtracted sample by sample from the fast arcs (section 4.2,
   section 6.1). Without a slow pass nothing is subtracted (a warning says so). In
   microgravity nothing is subtracted, so the accelerometer bias stays in;
5. every sample's ``A r = a`` with ``A = [alpha]x + [omega]x^2`` is solved by a truncated SVD
   (rank 2, the minimum-norm solution, eq. 4.14), and the solutions are averaged with the
   largest singular value of each sample's ``A`` as weight.

The thesis writes the solution as ``r = s0``; with the accelerometer model
``f = alpha x r + omega x (omega x r)``, ``r`` points from the axis to the IMU, so the point on
the axis seen from the IMU at home is ``-r``. No lag estimate, no bias model,
no chain correction: other joints are assumed at home during each window.
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.errors import ObservabilityError
from screw_calib.core.identification.config import (
    IdentificationConfig, ProgressCallback, report_progress)
from screw_calib.core.identification.prepare import (
    encoder_at, prepare, PreparedRecording, rest_statistics)
from screw_calib.core.identification.quality import arc_sweep, check_observable
from screw_calib.core.identification.results import (
    IdentificationResult, JointDiagnostics, labelled_intervals)
from screw_calib.core.identification.segmentation import ArcInterval
from screw_calib.core.kinematics import ArmModel, FloatArray, Joint, JointQuality, skew
from screw_calib.core.recording import Recording

#: Arcs at least this much longer than the fastest ones form the slow (gravity) pass.
SLOW_PASS_RATIO = 1.5
#: Angle bin of the slow-pass accelerometer table [rad].
SLOW_PASS_BIN_RAD = math.radians(0.1)


def moving_average(signal: FloatArray, width: int) -> FloatArray:
    """
    Centred moving average over ``width`` samples (edges use the available samples).

    Parameters
    ----------
    signal : numpy.ndarray, shape (N, c)
        Signal.
    width : int
        Window length [samples], >= 1.

    Returns
    -------
    numpy.ndarray, shape (N, c)

    """
    if width <= 1:
        return signal.copy()
    kernel = np.ones(width)
    ones = np.convolve(np.ones(signal.shape[0]), kernel, mode='same')
    out = np.empty_like(signal)
    for c in range(signal.shape[1]):
        out[:, c] = np.convolve(signal[:, c], kernel, mode='same') / ones
    return out


def truncated_svd_solve(matrices: FloatArray, rhs: FloatArray,
                        rank: int = 2) -> tuple[FloatArray, FloatArray]:
    """
    Minimum-norm solutions of ``A_k r_k = a_k`` keeping the ``rank`` largest singular values.

    Parameters
    ----------
    matrices : numpy.ndarray, shape (N, 3, 3)
        The ``A_k``.
    rhs : numpy.ndarray, shape (N, 3)
        The ``a_k``.
    rank : int
        Singular values kept (eq. 4.14 truncated to p < n).

    Returns
    -------
    solutions : numpy.ndarray, shape (N, 3)
        ``sum_{i < rank} (u_i . a / sigma_i) v_i``.
    largest : numpy.ndarray, shape (N,)
        Largest singular value of each ``A_k``.

    """
    u, sigma, vt = np.linalg.svd(matrices)
    coeff = np.einsum('nij,ni->nj', u[:, :, :rank], rhs) / np.where(
        sigma[:, :rank] > 0, sigma[:, :rank], np.inf)
    solutions = np.einsum('nj,nji->ni', coeff, vt[:, :rank, :])
    return solutions, sigma[:, 0]


def _slow_pass_table(angles: FloatArray, accel: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean accelerometer per angle bin of the slow pass: (bin centres, means (B, 3))."""
    bins = np.round(angles / SLOW_PASS_BIN_RAD).astype(np.int64)
    unique, inverse = np.unique(bins, return_inverse=True)
    sums = np.zeros((unique.size, 3))
    np.add.at(sums, inverse, accel)
    counts = np.bincount(inverse, minlength=unique.size)
    return unique * SLOW_PASS_BIN_RAD, sums / counts[:, None]


def identify_thesis(recording: Recording, config: IdentificationConfig = IdentificationConfig(),
                    progress: ProgressCallback = None,
                    left_out: np.ndarray | None = None) -> IdentificationResult:
    """
    Identify the chain with the thesis recipe; same inputs and result type as the engine.

    ``config.gravity`` decides whether the slow-pass subtraction runs and
    ``config.thesis_smoothing_s`` sets the moving average; ``kernel_width_s`` and
    ``estimate_lag`` are not used by this method (``lag_s`` is reported as 0). ``left_out``
    IMU samples (clipped) are not used, as in ``prepare``.

    """
    prep = prepare(recording, config, left_out)
    check_observable(prep, config)
    report_progress(progress, 0.1)
    # The prepared recording: the IMU on the uniform grid that imu_time, imu_rest and valid
    # index (the input itself when its stamps are regular).
    rec = prep.recording
    warnings = list(prep.warnings)   # saturation: a check_recording warning, samples left out
    dt = prep.dt_s
    width = max(1, int(round(config.thesis_smoothing_s / dt)))
    gyro_all = moving_average(rec.gyro, width)
    accel_all = moving_average(rec.accel, width)
    gyro_rest, _, _ = rest_statistics(prep)
    n = prep.columns.size
    joints, diagnostics = [], []
    for j in range(n):
        windows = prep.segmentation.windows_of(j)
        arcs, sweep = arc_sweep(windows)
        durations = np.array([a.end_s - a.start_s for a in arcs])
        fastest = float(durations.min())
        fast = [a for a, d in zip(arcs, durations) if d <= 1.25 * fastest]
        slow = [a for a, d in zip(arcs, durations) if d >= SLOW_PASS_RATIO * fastest]
        joint_warnings: list[str] = []
        fast_idx = _arc_indices(prep, fast)
        slow_idx = _arc_indices(prep, slow)
        if fast_idx.size < 10:
            raise ObservabilityError(f'joint {prep.names[j]!r}: too few samples in its arcs')
        omega = gyro_all[fast_idx]
        # Axis: dominant right singular vector of the stacked angular rates (eq. 4.16).
        _, _, vt = np.linalg.svd(omega, full_matrices=False)
        axis = vt[0]
        q_fast = encoder_at(prep, j, prep.imu_time[fast_idx])
        encoder_rate = np.gradient(q_fast, prep.imu_time[fast_idx])
        if float((omega @ axis) @ encoder_rate) < 0:
            axis = -axis
        # Projected rate (eq. 4.17), differentiated along each contiguous run of samples.
        omega_axis = omega @ axis
        alpha_axis = _gradient_runs(omega_axis, fast_idx, dt)
        a = accel_all[fast_idx].copy()
        if prep.gravity_on:
            if slow_idx.size >= 10:
                q_slow = encoder_at(prep, j, prep.imu_time[slow_idx])
                centres, table = _slow_pass_table(q_slow, accel_all[slow_idx])
                for c in range(3):
                    a[:, c] -= np.interp(q_fast, centres, table[:, c])
            else:
                joint_warnings.append('gravity present but no slow pass (arcs at least '
                                      f'{SLOW_PASS_RATIO:g} x slower): gravity not removed')
        w_vec = omega_axis[:, None] * axis
        al_vec = alpha_axis[:, None] * axis
        k_w = skew(w_vec)
        matrices = skew(al_vec) + k_w @ k_w
        solutions, largest = truncated_svd_solve(matrices, a)
        use = largest > 1e-3 * float(largest.max())
        weights = largest[use]
        r = (weights[:, None] * solutions[use]).sum(axis=0) / weights.sum()
        point = -r
        residual = np.einsum('nij,j->ni', matrices[use], r) - a[use]
        residual_rms = float(np.sqrt(np.mean(residual ** 2)))
        spread = solutions[use] - r
        n_eff = weights.sum() ** 2 / float((weights ** 2).sum())
        point_cov = (weights[:, None, None] * np.einsum('ni,nj->nij', spread, spread)).sum(
            axis=0) / weights.sum() / n_eff
        perp = omega - np.outer(omega_axis, axis)
        axis_var = float(np.mean(np.sum(perp ** 2, axis=1))) / float(
            np.mean(omega_axis ** 2)) / omega_axis.size
        axis_cov = (np.eye(3) - np.outer(axis, axis)) * axis_var / 2.0
        if sweep < config.min_sweep_rad:
            joint_warnings.append(f'largest arc sweeps {math.degrees(sweep):.2f} deg, below '
                                  f'{math.degrees(config.min_sweep_rad):.1f} deg')
        quality = JointQuality(
            axis_std_deg=math.degrees(math.sqrt(max(float(np.trace(axis_cov)), 0.0))),
            point_std_mm=1e3 * math.sqrt(max(float(np.trace(point_cov)), 0.0)),
            residual_rms=residual_rms, arcs=len(fast), samples=int(fast_idx.size),
            warnings=tuple(joint_warnings))
        joints.append(Joint(name=prep.names[j], type='revolute', axis=axis, point=point,
                            home=float(prep.segmentation.home[j]), quality=quality))
        diagnostics.append(JointDiagnostics(
            name=prep.names[j], sweep_rad=sweep, arcs=tuple(fast),
            windows=tuple((w.start_s, w.end_s) for w in windows), samples=int(fast_idx.size),
            gyro_bias=np.zeros(3), accel_bias=None, gravity_perp=np.zeros(3),
            encoder_scale=float(np.dot(omega_axis, encoder_rate) / np.dot(encoder_rate,
                                                                          encoder_rate)),
            lever_arm_m=float(np.linalg.norm(r)), residual_rms=residual_rms,
            gyro_residual_rms=math.nan, point_covariance=point_cov, axis_covariance=axis_cov,
            warnings=tuple(joint_warnings)))
        warnings.extend(f'{prep.names[j]}: {text}' for text in joint_warnings)
        report_progress(progress, 0.1 + 0.9 * (j + 1) / n)
    rest_accel = np.median(rec.accel[prep.imu_rest], axis=0) if prep.imu_rest.sum() else \
        np.zeros(3)
    gravity_ref = -rest_accel if prep.gravity_on else np.zeros(3)
    imu_frame = config.imu_frame or rec.imu_frame or 'imu_link'
    model = ArmModel(tuple(joints), reference_frame=config.reference_frame, imu_frame=imu_frame,
                     metadata={'lag_s': 0.0, 'method': 'thesis'})
    return IdentificationResult(
        model=model, lag_s=0.0, gravity_detected=prep.gravity_on,
        gravity_magnitude=float(np.linalg.norm(gravity_ref)), gravity_reference=gravity_ref,
        home=prep.segmentation.home.copy(), skipped_intervals=prep.segmentation.skipped,
        warnings=tuple(warnings), joints=tuple(diagnostics), method='thesis',
        start_stamp_ns=int(rec.imu_stamp_ns[0]),
        metadata={'moving_average_s': width * dt, 'gyro_rest': gyro_rest,
                  'rest_accel_magnitude': prep.rest_accel_magnitude},
        intervals=labelled_intervals(diagnostics, prep.segmentation.skipped))


def _arc_indices(prep: PreparedRecording, arcs: list[ArcInterval]) -> np.ndarray:
    """
    IMU sample indices inside the given arcs (encoder time base, no lag), sorted.

    Grid samples inside a stream gap or left out (``PreparedRecording.valid`` false) are not
    used.

    """
    t = prep.imu_time
    parts = []
    for arc in arcs:
        a = int(np.searchsorted(t, arc.start_s, side='left'))
        b = int(np.searchsorted(t, arc.end_s, side='right'))
        if b > a:
            index = np.arange(a, b)
            parts.append(index[prep.valid[a:b]])
    return np.concatenate(parts) if parts else np.zeros(0, dtype=np.intp)


def _gradient_runs(values: FloatArray, index: np.ndarray, dt: float) -> FloatArray:
    """``numpy.gradient`` of ``values`` within each run of consecutive sample indices."""
    out = np.zeros_like(values)
    breaks = np.flatnonzero(np.diff(index) != 1) + 1
    for lo, hi in zip(np.r_[0, breaks], np.r_[breaks, index.size]):
        if hi - lo >= 2:
            out[lo:hi] = np.gradient(values[lo:hi], dt)
    return out


__all__ = ['identify_thesis', 'moving_average', 'truncated_svd_solve']
