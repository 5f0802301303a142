"""
The per-joint fit: axis and gyro bias, then point, accelerometer bias and gravity.

Both fits are linear least squares on modulating-function filtered signals (``h`` the kernel,
``h'``, ``h''`` its derivatives, ``*`` a convolution sampled every ``kernel.stride`` samples):
no measured signal is differentiated. Everything is in the IMU frame of the joint's windows;
``identify_recording`` moves the result to the reference frame.

Covariances are sandwich estimates ``B^-1 M B^-1`` with the kernel's known correlation between
filtered rows (``banded_gram``), for the accelerometer noise (through ``h``) and the gyro
noise (through ``h'``, in the tangential regressor) separately.

The point fit weighs its filtered rows (``row_weights.robust_row_weights``): a recording can
hold bursts the rigid-body model does not explain at the starts and stops of the arcs (a mount
that rings or slips, gear play, stamps compressed in time). It then solves once more under the
rows' correlation measured from the residuals (``prewhitening``): real accelerometer noise in
motion is coloured, and its covariance is that solve's.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Sequence

import numpy as np

from screw_calib.core.errors import ObservabilityError
from screw_calib.core.identification.angle_fusion import fused_angle, fusion_samples
from screw_calib.core.identification.angle_scale import gyro_angle_scale, joint_gyro_scale
from screw_calib.core.identification.prepare import encoder_at, PreparedRecording
from screw_calib.core.identification.prewhitening import (
    AUTOCOVARIANCE_SUPPORTS, residual_autocovariance, whitened_solve)
from screw_calib.core.identification.results import FitTrace
from screw_calib.core.identification.row_weights import ROBUST_ITERATIONS, robust_row_weights
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import median_period_s, Recording
from screw_calib.core.signals import banded_gram, filter_rows, Kernel, row_centers


@dataclass
class FilteredRange:
    """
    One IMU index range ``[start, end)`` of a joint, with its filtered gyro and encoder rate.

    Attributes
    ----------
    start, end : int
        IMU indices.
    positions : numpy.ndarray, shape (K,)
        Encoder position at the IMU times minus the lag [rad].
    gyro : numpy.ndarray, shape (R, 3)
        ``h * gyro`` [rad/s].
    rate : numpy.ndarray, shape (R,)
        ``-h' * q``: the filtered encoder rate [rad/s].

    """

    start: int
    end: int
    positions: FloatArray
    gyro: FloatArray
    rate: FloatArray


@dataclass
class AxisFit:
    """Result of ``fit_axis`` (IMU frame of the windows); rows (R, 3) of all ranges in order."""

    axis: FloatArray
    gyro_bias: FloatArray
    scale: float
    gyro_noise_variance: float
    axis_cov: FloatArray
    filtered_gyro: FloatArray
    modelled_gyro: FloatArray


@dataclass
class PointFit:
    """
    Result of ``fit_point`` (IMU frame of the windows).

    ``row_weights`` (R,) is each filtered row's weight in the solve (``robust_row_weights``);
    ``downweighted_rows`` counts those below 1; ``plain_point_shift_m`` is how far the point
    of one plain (unweighted) solve lies from this one [m].
    """

    point: FloatArray
    constant: FloatArray
    gravity_perp: FloatArray
    accel_noise_variance: float
    point_cov: FloatArray
    lever_arm_m: float
    filtered_accel: FloatArray
    modelled_accel: FloatArray
    row_weights: FloatArray
    downweighted_rows: int
    plain_point_shift_m: float = 0.0


@dataclass
class JointFit:
    """
    Body-frame fit of one joint (``fit_joint``); the orchestration moves it to the reference.

    ``scale`` is the gyro rate per encoder rate (``fit_axis``); ``gyro_scale`` the gyro's turn
    per encoder radian used in the lever-arm terms (``angle_scale.joint_gyro_scale``: 1 where
    the estimate is not significant); ``downweighted_rows`` of the point fit's
    ``filtered_rows`` have weights below 1, ``row_weights`` (R,) holds them, for a further fit
    on the same rows; ``plain_point_shift_m`` as in ``PointFit``.
    """

    axis: FloatArray
    point: FloatArray
    axis_cov: FloatArray
    point_cov: FloatArray
    gyro_bias: FloatArray
    constant: FloatArray
    gravity_perp: FloatArray
    scale: float
    residual_rms: float
    gyro_residual_rms: float
    samples: int
    offsets: FloatArray
    body_axis: FloatArray
    lever_arm_m: float
    gyro_scale: float = 1.0
    downweighted_rows: int = 0
    filtered_rows: int = 0
    row_weights: FloatArray | None = None
    plain_point_shift_m: float = 0.0
    trace: FitTrace | None = None
    pieces: list[FilteredRange] | None = None
    point_rows: tuple[list[FloatArray], list[FloatArray]] | None = None


def perpendicular_basis(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors with ``e1 x e2 = axis``."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    return e1, e2


def sandwich_covariance(normal: FloatArray, middle: FloatArray, variance: float) -> FloatArray:
    """``variance * B^-1 M B^-1`` (pseudo-inverse when singular)."""
    inv = np.linalg.pinv(normal)
    return variance * inv @ middle @ inv


def filter_ranges(prep: PreparedRecording, joint: int, ranges: Sequence[tuple[int, int]],
                  kernel: Kernel, lag_s: float) -> list[FilteredRange]:
    """Filter each IMU range: encoder ``q(t - lag_s)``, ``h * gyro`` and ``-h' * q``."""
    rec = prep.recording
    pieces = []
    for a, b in ranges:
        t = prep.imu_time[a:b]
        q = encoder_at(prep, joint, t - lag_s)
        pieces.append(FilteredRange(a, b, q, filter_rows(rec.gyro[a:b], kernel.weights,
                                                         kernel.stride),
                                    filter_rows(q, -kernel.first_derivative, kernel.stride)))
    return pieces


def with_fused_angle(prep: PreparedRecording, pieces: Sequence[FilteredRange], axis: FloatArray,
                     gyro_bias: FloatArray, gyro_scale: float) -> list[FilteredRange]:
    """
    Return the ranges with the angle the point fit's gravity terms read (``angle_fusion``).

    The encoder angle, with the gyro's detail between slow encoder reports; the rate is the
    gyro along ``axis`` less ``gyro_bias`` [rad/s], over ``gyro_scale``.
    """
    samples = fusion_samples(median_period_s(prep.recording.joint_stamp_ns), prep.dt_s)
    return [replace(p, positions=fused_angle(
        (prep.recording.gyro[p.start:p.end] - gyro_bias) @ axis / gyro_scale,
        prep.imu_time[p.start:p.end], p.positions, samples)) for p in pieces]


def fit_axis(pieces: Sequence[FilteredRange], kernel: Kernel, joint_name: str) -> AxisFit:
    """
    Axis and gyro bias from ``h * gyro = w_raw (-h' * q) + b_g``; ``axis = w_raw / |w_raw|``.

    The sign comes from the encoder; ``scale = |w_raw|`` is the gyro rate per encoder rate
    (1 for encoders in radians). The gyro white-noise variance per sample is
    ``mean(resid^2) / rho_0`` (``rho_0`` the kernel autocorrelation at lag 0), and the axis
    covariance ``(I - a a^T) var(w_raw) / scale^2``.

    Raises
    ------
    ObservabilityError
        If the gyro does not follow the encoder (``|w_raw|`` below 1e-9).

    """
    rho0 = float(kernel.autocorrelation[0])
    rate = np.concatenate([p.rate for p in pieces])
    gyro_f = np.concatenate([p.gyro for p in pieces])
    design = np.stack([rate, np.ones_like(rate)], axis=1)
    normal = design.T @ design
    solution = np.linalg.solve(normal, design.T @ gyro_f)
    w_raw, gyro_bias = solution[0], solution[1]
    modelled = design @ solution
    gyro_resid = gyro_f - modelled
    scale = float(np.linalg.norm(w_raw))
    if scale < 1e-9:
        raise ObservabilityError(f'joint {joint_name!r}: the gyro does not follow the '
                                 f'encoder (regression vector {w_raw.tolist()})')
    axis = w_raw / scale
    sigma_g2 = float(np.mean(gyro_resid ** 2)) / rho0
    middle = sum(banded_gram(np.stack([p.rate, np.ones_like(p.rate)], axis=1)[:, None, :],
                             kernel) for p in pieces)
    var_w = sandwich_covariance(normal, middle, sigma_g2)[0, 0]
    perp = np.eye(3) - np.outer(axis, axis)
    return AxisFit(axis=axis, gyro_bias=gyro_bias, scale=scale, gyro_noise_variance=sigma_g2,
                   axis_cov=perp * var_w / scale ** 2, filtered_gyro=gyro_f,
                   modelled_gyro=modelled)


def point_design(recording: Recording, pieces: Sequence[FilteredRange], axis: FloatArray,
                 gyro_bias: FloatArray, kernel: Kernel, home: float, gravity_on: bool,
                 gyro_scale: float = 1.0) -> tuple[list[FloatArray], list[FloatArray]]:
    """
    Return the filtered rows of ``fit_point``'s model, per range.

    ``gyro_scale`` (gyro radian per encoder radian, ``angle_scale.gyro_angle_scale``) divides
    the gyro rate of the lever-arm terms: taken as it is, a gyro reading ``s`` times the joint
    rate lengthens the fitted lever arm by about ``1 / s`` (the tangential term, linear in the
    rate, outweighs the centripetal one).

    Returns
    -------
    blocks : list of numpy.ndarray, shape (K, 3, p)
        Per range, the ``p`` columns (point in ``e1, e2``, constant, gravity in ``e1, e2``)
        of each filtered row.
    targets : list of numpy.ndarray, shape (3 K,)
        Per range, ``h * f`` flattened.

    """
    h, h1, stride = kernel.weights, kernel.first_derivative, kernel.stride
    e1, e2 = perpendicular_basis(axis)
    eye = np.eye(3)
    block_list, y_all = [], []
    for piece in pieces:
        a, b, q = piece.start, piece.end, piece.positions
        qd = (recording.gyro[a:b] - gyro_bias) @ axis / gyro_scale
        tang = filter_rows(qd, -h1, stride)
        cent = filter_rows(qd * qd, h, stride)
        cols = [tang[:, None] * e2 - cent[:, None] * e1,
                -tang[:, None] * e1 - cent[:, None] * e2]
        cols += [np.broadcast_to(eye[c], (tang.size, 3)) for c in range(3)]
        if gravity_on:
            dq = q - home
            cos_f = filter_rows(np.cos(dq), h, stride)
            sin_f = filter_rows(np.sin(dq), h, stride)
            cols += [-cos_f[:, None] * e1 + sin_f[:, None] * e2,
                     -cos_f[:, None] * e2 - sin_f[:, None] * e1]
        block_list.append(np.stack(cols, axis=2))             # (K, 3, p)
        y_all.append(filter_rows(recording.accel[a:b], h, stride).reshape(-1))
    return block_list, y_all


def weighted_pieces(block_list: Sequence[FloatArray], weights: FloatArray) -> list[FloatArray]:
    """
    Return each range's rows times their weights, for the kernel's gram of each range.

    Parameters
    ----------
    block_list : sequence of numpy.ndarray, shape (K, 3, p)
        Per range, the filtered rows (``point_design``, with any further columns).
    weights : numpy.ndarray, shape (R,)
        The weight of every row of all ranges in order (``R`` the sum of the ``K``).

    """
    bounds = np.cumsum([blocks.shape[0] for blocks in block_list])[:-1]
    return [blocks * w[:, None, None]
            for blocks, w in zip(block_list, np.split(weights, bounds))]


def weighted_system(blocks: FloatArray, targets: FloatArray,
                    weights: FloatArray) -> tuple[FloatArray, FloatArray]:
    """
    Return the design and target of a row-weighted least-squares solve.

    Parameters
    ----------
    blocks : numpy.ndarray, shape (R, 3, p)
        The filtered rows of all ranges (``point_design``, with any further columns).
    targets : numpy.ndarray, shape (R, 3)
        The filtered accelerometer rows.
    weights : numpy.ndarray, shape (R,)
        Each row's weight.

    Returns
    -------
    design : numpy.ndarray, shape (3R, p)
        ``sqrt(w)`` times the rows: ``design^T design = B^T W B``.
    target : numpy.ndarray, shape (3R,)
        ``sqrt(w)`` times the targets.

    """
    root = np.sqrt(weights)
    return ((blocks * root[:, None, None]).reshape(-1, blocks.shape[2]),
            (targets * root[:, None]).reshape(-1))


def fit_point(recording: Recording, pieces: Sequence[FilteredRange], axis_fit: AxisFit,
              kernel: Kernel, home: float, gravity_on: bool,
              rows: tuple[list[FloatArray], list[FloatArray]] | None = None,
              gyro_scale: float = 1.0) -> PointFit:
    """
    Point, accelerometer constant and gravity from a reweighted linear solve of the model.

    ``h * f = (-h' * qdot) axis x r - (h * qdot^2) r + c - (h * cos dq) g_perp
    + (h * sin dq) axis x g_perp``, with ``qdot = axis . (gyro - b_g) / gyro_scale``,
    ``dq = q - home``, ``r = -point`` (perpendicular to the axis: two unknowns in the basis
    ``e1, e2``), ``c = b_a - (axis . g) axis`` and ``g_perp`` the gravity perpendicular to the
    axis (two unknowns, only with ``gravity_on``).

    Each filtered row (3 values) has a weight ``w`` (``robust_row_weights``, refreshed from the
    plain solve until the weights settle, at most ``ROBUST_ITERATIONS`` times): the
    solve is ``(B^T W B) theta = B^T W y``. Its residuals give the rows' autocovariance over
    ``AUTOCOVARIANCE_SUPPORTS`` kernel supports (``prewhitening``), and the final solve is the
    generalised least squares under it, each row's variance divided by its weight
    (``whitened_solve``), whose sandwich over the whitened rows is the covariance. The
    accelerometer white-noise variance per sample is the weighted mean residual power
    (``sum w |r|^2 / (3 sum w)``: the noise of the rows the solve rests on, not of the bursts
    it set aside), minus the gyro noise share ``sigma_g^2 |axis x r|^2 rho'_0 / 3``, divided by
    ``rho_0``. Where the whitened solve is singular (no residual noise), the weighted solve
    stands, with the sandwich covariance ``(B^T W B)^-1 M (B^T W B)^-1`` of both noises,
    ``M`` on the weighted rows ``W B`` with the kernel's correlation between rows.

    Parameters
    ----------
    recording : Recording
        The prepared (uniform) recording.
    pieces : sequence of FilteredRange
        From ``filter_ranges``.
    axis_fit : AxisFit
        From ``fit_axis``.
    kernel : Kernel
        Modulating kernel.
    home : float
        Home position of the joint [rad].
    gravity_on : bool
        Model gravity.
    rows : tuple, optional
        ``point_design`` of the same arguments, when the caller has it already.
    gyro_scale : float
        Gyro radian per encoder radian (``point_design``).

    """
    rho0 = float(kernel.autocorrelation[0])
    axis, sigma_g2 = axis_fit.axis, axis_fit.gyro_noise_variance
    e1, e2 = perpendicular_basis(axis)
    block_list, y_all = rows if rows is not None else point_design(
        recording, pieces, axis, axis_fit.gyro_bias, kernel, home, gravity_on, gyro_scale)
    blocks_3 = np.concatenate(block_list)                     # (R, 3, p)
    targets = np.concatenate(y_all).reshape(-1, 3)            # (R, 3)
    weights = np.ones(targets.shape[0])
    for iteration in range(ROBUST_ITERATIONS + 1):
        big, target = weighted_system(blocks_3, targets, weights)
        normal = big.T @ big
        try:
            theta = np.linalg.solve(normal, big.T @ target)
        except np.linalg.LinAlgError:
            theta = np.linalg.lstsq(big, target, rcond=None)[0]
        modelled = blocks_3 @ theta                           # (R, 3)
        if iteration == 0:
            plain_theta = theta.copy()
        if iteration == ROBUST_ITERATIONS:
            break
        refreshed = robust_row_weights(targets - modelled)
        if np.array_equal(refreshed, weights):
            break                             # settled: a further solve would repeat this one
        weights = refreshed
    # The rows' noise is correlated beyond the kernel (coloured vibration, slow misfit): solve
    # again under the correlation the residuals show, with the robust weights kept.
    sizes = np.cumsum([blocks.shape[0] for blocks in block_list])[:-1]
    autocovariance = residual_autocovariance(
        np.split(targets - modelled, sizes), np.split(weights, sizes),
        AUTOCOVARIANCE_SUPPORTS * int(kernel.autocorrelation.size))
    whitened = whitened_solve(block_list, np.split(targets, sizes), weights, autocovariance)
    if whitened is not None:
        theta, whitened_cov = whitened
        modelled = blocks_3 @ theta
    resid = targets - modelled
    basis = np.stack([e1, e2], axis=1)                        # (3, 2)
    r = basis @ theta[:2]
    # Two white noises reach the filtered rows: the accelerometer's through h, and the gyro's
    # through the tangential regressor, -h' * n_g times (axis x r). Their shares of the
    # residual and their different correlations both enter the covariance.
    tangential = np.cross(axis, r)
    gyro_share = sigma_g2 * float(tangential @ tangential) * float(
        kernel.derivative_autocorrelation[0]) / 3.0
    # The noise of the rows the solve rests on: a burst set aside is no noise of the point.
    resid_power = float(weights @ np.sum(resid ** 2, axis=1)) / (3.0 * float(np.sum(weights)))
    sigma_a2 = max(resid_power - gyro_share, 0.1 * resid_power) / rho0
    if whitened is not None:
        cov = whitened_cov
    else:
        middle = np.zeros_like(normal)
        for weighted in weighted_pieces(block_list, weights):
            middle += sigma_a2 * banded_gram(weighted, kernel)
            middle += sigma_g2 * banded_gram(
                (weighted.transpose(0, 2, 1) @ tangential)[:, None, :], kernel,
                kernel.derivative_autocorrelation)
        cov = sandwich_covariance(normal, middle, 1.0)
    return PointFit(point=-r, constant=theta[2:5],
                    gravity_perp=basis @ theta[5:7] if gravity_on else np.zeros(3),
                    accel_noise_variance=sigma_a2, point_cov=basis @ cov[:2, :2] @ basis.T,
                    lever_arm_m=float(np.linalg.norm(r)), filtered_accel=targets,
                    modelled_accel=modelled, row_weights=weights,
                    downweighted_rows=int(np.count_nonzero(weights < 1.0)),
                    plain_point_shift_m=float(np.linalg.norm(
                        basis @ (theta[:2] - plain_theta[:2]))))


def fit_joint(prep: PreparedRecording, joint: int, ranges: Sequence[tuple[int, int]],
              kernel: Kernel, lag_s: float, gravity_on: bool,
              keep_trace: bool = False, keep_rows: bool = False) -> JointFit:
    """
    Axis, gyro bias, point, accelerometer bias and gravity of one joint over its IMU ranges.

    ``fit_axis`` then ``fit_point`` on the same filtered ranges.

    Parameters
    ----------
    prep : PreparedRecording
        The prepared recording.
    joint : int
        Chain index of the joint.
    ranges : sequence of (int, int)
        IMU index ranges ``[a, b)`` in which only this joint moves.
    kernel : Kernel
        Modulating kernel.
    lag_s : float
        IMU lag [s] (encoders are read at ``t - lag_s``).
    gravity_on : bool
        Model gravity.
    keep_trace : bool
        Also keep the filtered rows, measured and modelled (``JointFit.trace``).
    keep_rows : bool
        Also keep the filtered ranges and the point fit's rows (``JointFit.pieces``,
        ``point_rows``) for a further fit on the same rows.

    Returns
    -------
    JointFit
        Everything in the IMU frame of the joint's windows.

    """
    pieces = filter_ranges(prep, joint, ranges, kernel, lag_s)
    axis_fit = fit_axis(pieces, kernel, prep.names[joint])
    home = float(prep.segmentation.home[joint])
    angle_scale = gyro_angle_scale(prep.recording, [(p.start, p.end) for p in pieces],
                                   [p.positions for p in pieces], axis_fit.axis,
                                   axis_fit.gyro_bias, axis_fit.gyro_noise_variance)
    scale = joint_gyro_scale(angle_scale)
    pieces = with_fused_angle(prep, pieces, axis_fit.axis, axis_fit.gyro_bias, scale)
    rows = point_design(prep.recording, pieces, axis_fit.axis, axis_fit.gyro_bias, kernel, home,
                        gravity_on, scale)
    point_fit = fit_point(prep.recording, pieces, axis_fit, kernel, home, gravity_on, rows,
                          scale)
    axis = axis_fit.axis
    trace = None
    if keep_trace:
        centres = np.concatenate([p.start + row_centers(p.rate.size, kernel) for p in pieces])
        trace = FitTrace(time_s=np.interp(centres, np.arange(prep.imu_time.size), prep.imu_time),
                         gyro=axis_fit.filtered_gyro, gyro_model=axis_fit.modelled_gyro,
                         accel=point_fit.filtered_accel, accel_model=point_fit.modelled_accel,
                         body_axis=axis.copy())
    return JointFit(axis=axis, point=point_fit.point, axis_cov=axis_fit.axis_cov,
                    point_cov=point_fit.point_cov, gyro_bias=axis_fit.gyro_bias,
                    constant=point_fit.constant, gravity_perp=point_fit.gravity_perp,
                    scale=axis_fit.scale,
                    residual_rms=math.sqrt(point_fit.accel_noise_variance),
                    gyro_residual_rms=math.sqrt(axis_fit.gyro_noise_variance),
                    samples=int(sum(b - a for a, b in ranges)), offsets=np.zeros(0),
                    body_axis=axis.copy(), lever_arm_m=point_fit.lever_arm_m, gyro_scale=scale,
                    downweighted_rows=point_fit.downweighted_rows,
                    filtered_rows=int(point_fit.row_weights.size),
                    row_weights=point_fit.row_weights,
                    plain_point_shift_m=point_fit.plain_point_shift_m, trace=trace,
                    pieces=pieces if keep_rows else None, point_rows=rows if keep_rows else None)
