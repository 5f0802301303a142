"""
The point fit's generalised least squares: its rows solved under their measured correlation.

The filtered accelerometer rows of ``fit.fit_point`` are correlated: the kernel correlates
neighbouring rows, and real accelerometer noise in motion is coloured (vibration, a mount that
rings, slow misfit), so the rows' correlation is not the kernel's alone. A plain solve over
them is then not the minimum-variance estimate. ``residual_autocovariance`` measures
the rows' correlation over lags from the residuals of the row-weighted solve, and
``whitened_solve`` solves again with that covariance (each row's variance divided by its
robust weight): the estimate of least variance under the measured noise, with its information
matrix for the covariance.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from screw_calib.core.kinematics import FloatArray

#: Lags of the measured autocovariance, in kernel supports (``Kernel.autocorrelation``'s
#: lags, the rows one kernel overlaps). On the real ABB recordings the median worst line is
#: 5.40 mm at 1 and at 3 supports (6.11 with the weighted solve); at 3 the whitened points
#: follow the window's rest margins further: a live window moves them by up to 0.09 of their
#: 1-sigma from the offline fit's (``test_live`` holds 0.05), at 1 by up to 0.04.
AUTOCOVARIANCE_SUPPORTS = 1
#: Added to the covariance's diagonal, relative to the lag-0 variance: keeps the Cholesky
#: factor of a measured (positive semi-definite) covariance well defined.
DIAGONAL_LOADING = 1e-9
#: Longest run of rows whitened as one block [rows]: a longer range is whitened in blocks of
#: this many, independent of each other (the real recordings' joints hold at most 744 rows;
#: the correlation spans one kernel support, about 10 rows).
WHITENED_BLOCK_ROWS = 1000


def residual_autocovariance(residuals: Sequence[FloatArray], weights: Sequence[FloatArray],
                            max_lag: int) -> FloatArray:
    """
    Return the filtered rows' noise autocovariance over row lags, pooled over ranges and axes.

    The biased estimate (sums over each range divided by the total row count) tapered by a
    Bartlett window: a positive semi-definite sequence, so the covariance built from it is one.

    Parameters
    ----------
    residuals : sequence of numpy.ndarray, shape (K, 3)
        Per range, the residual of each filtered row [m/s^2].
    weights : sequence of numpy.ndarray, shape (K,)
        Per range, each row's robust weight (0: left out); a row's residual counts times the
        square root of its weight, the noise of a row of unit weight.
    max_lag : int
        Largest lag [rows].

    Returns
    -------
    numpy.ndarray, shape (max_lag + 1,)
        Autocovariance of one axis of a row at lags ``0..max_lag`` [m^2/s^4].

    """
    scaled = [r * np.sqrt(np.clip(w, 0.0, None))[:, None] for r, w in zip(residuals, weights)]
    rows = sum(int(np.count_nonzero(np.asarray(w) > 0.0)) for w in weights)
    sums = np.zeros(max_lag + 1)
    for part in scaled:
        for lag in range(min(max_lag + 1, part.shape[0])):
            sums[lag] += float(np.sum(part[:part.shape[0] - lag] * part[lag:]))
    taper = 1.0 - np.arange(max_lag + 1) / (max_lag + 1.0)
    return taper * sums / (3.0 * max(rows, 1))


def row_covariance(autocovariance: FloatArray, kept: FloatArray,
                   weights: FloatArray) -> FloatArray:
    """
    Return the covariance of one axis of a range's kept rows.

    Parameters
    ----------
    autocovariance : numpy.ndarray, shape (M + 1,)
        From ``residual_autocovariance``.
    kept : numpy.ndarray, shape (n,)
        Row indices (increasing) of the range's rows with a weight.
    weights : numpy.ndarray, shape (n,)
        Their weights: row ``i``'s noise is ``1 / sqrt(w_i)`` times that of a unit-weight row.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        ``C[i, j] = a[|k_i - k_j|] / sqrt(w_i w_j)`` (0 beyond lag ``M``), the diagonal
        loaded by ``DIAGONAL_LOADING`` of its own value.

    """
    gap = np.abs(kept[:, None] - kept[None, :])
    last = autocovariance.size - 1
    values = np.where(gap <= last, autocovariance[np.minimum(gap, last)], 0.0)
    scale = 1.0 / np.sqrt(weights)
    covariance = values * scale[:, None] * scale[None, :]
    covariance[np.diag_indices(kept.size)] *= 1.0 + DIAGONAL_LOADING
    return covariance


def whitened_solve(block_list: Sequence[FloatArray], targets: Sequence[FloatArray],
                   weights: FloatArray,
                   autocovariance: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """
    Solve the rows under their measured covariance (generalised least squares).

    Ranges are independent of each other; within a range, each axis of the rows has the
    covariance ``row_covariance``. Rows of weight 0 are left out. The covariance of the
    solution is the sandwich ``I^-1 M I^-1`` (``I = X^T C^-1 X``) with ``M`` the Bartlett-
    tapered autocovariance of the whitened rows' scores (``x_k e_k`` of the rows and residuals
    whitened by ``C``) over as many lags as ``autocovariance`` has: ``I^-1`` where the
    measured covariance describes the noise, and still the solution's where the noise is not
    stationary (vibration that grows with the motion) or correlated further.

    Parameters
    ----------
    block_list : sequence of numpy.ndarray, shape (K, 3, p)
        Per range, the filtered rows (``fit.point_design``).
    targets : sequence of numpy.ndarray, shape (K, 3)
        Per range, the filtered accelerometer rows [m/s^2].
    weights : numpy.ndarray, shape (R,)
        Every row's robust weight, all ranges in order.
    autocovariance : numpy.ndarray, shape (M + 1,)
        From ``residual_autocovariance``.

    Returns
    -------
    tuple of numpy.ndarray, or None
        The solution (p,) and its covariance (p, p); None where the measured covariance or
        the information is singular (no noise measured, too few rows).

    """
    if not float(autocovariance[0]) > 0.0:
        return None
    bounds = np.cumsum([blocks.shape[0] for blocks in block_list])[:-1]
    p = block_list[0].shape[2]
    information = np.zeros((p, p))
    projected = np.zeros(p)
    whitened = []
    for blocks, target, w in zip(block_list, targets, np.split(weights, bounds)):
        kept_all = np.flatnonzero(w > 0.0)
        for start in range(0, kept_all.size, WHITENED_BLOCK_ROWS):
            kept = kept_all[start:start + WHITENED_BLOCK_ROWS]
            try:
                factor = np.linalg.cholesky(row_covariance(autocovariance, kept, w[kept]))
            except np.linalg.LinAlgError:
                return None
            # L^-1 [X y] per axis with C = L L^T: the rows whitened, all axes in one solve.
            stacked = np.concatenate([blocks[kept], target[kept, :, None]], axis=2)
            white = np.linalg.solve(factor, stacked.transpose(0, 2, 1).reshape(kept.size, -1))
            white = white.reshape(kept.size, p + 1, 3)
            for axis in range(3):
                part = white[:, :, axis]
                information += part[:, :p].T @ part[:, :p]
                projected += part[:, :p].T @ part[:, p]
                whitened.append(part)
    try:
        solution = np.linalg.solve(information, projected)
        inverse = np.linalg.inv(information)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(solution)):
        return None
    max_lag = autocovariance.size - 1
    middle = np.zeros((p, p))
    for white in whitened:
        scores = white[:, :p] * (white[:, p] - white[:, :p] @ solution)[:, None]
        middle += scores.T @ scores
        for lag in range(1, min(max_lag + 1, scores.shape[0])):
            cross = scores[:-lag].T @ scores[lag:]
            middle += (1.0 - lag / (max_lag + 1.0)) * (cross + cross.T)
    return solution, inverse @ middle @ inverse
