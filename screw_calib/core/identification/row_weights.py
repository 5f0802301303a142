"""
Weights of the point fit's filtered rows: Huber, with far outliers rejected.

Real recordings hold bursts the rigid-body model does not explain, at the starts and stops of
the arcs (a mount that rings or slips, gear play, an encoder that lags the motion): a few
filtered rows large enough to move a lever arm by centimetres. ``fit.fit_point`` reweighs its
rows with ``robust_row_weights``; white noise never reaches the limit.
"""

from __future__ import annotations

import numpy as np

from screw_calib.core.kinematics import FloatArray

#: A filtered accelerometer row (3 values) whose residual norm exceeds this many median row
#: norms is down-weighted (Huber), and beyond ``ROBUST_REJECT`` times as many it gets no
#: weight. White noise never gets there (9 medians are 14 sigma of a Gaussian row); the
#: bursts of the real ABB recordings on their stamps as received (a queue flushing compresses
#: the first arcs, ``receipt_stamps``) at the starts and stops of the arcs do: their median worst
#: line is 16.6 mm unweighted, 10.7 with the Huber weights at 9 medians, 7.1 with the rows
#: beyond 18 rejected (8.3 beyond 27). Systematic misfit grows with the motion, and a lower
#: limit sets aside the fast rows that carry the lever arm: a simulated gyro clipped behind a
#: 15 Hz low-pass (``test_noisy_clipping``, seeds 0-4) loses 0.01-0.1 mm of tip accuracy at 9
#: medians (as much with the rejection), 0.3-0.5 at 6, 0.7-1.1 at 3.
ROBUST_ROW_LIMIT = 9.0
#: Reweighting iterations of the point fit (the real recordings' lever arms on their stamps as
#: received settle within 4).
ROBUST_ITERATIONS = 6
#: Rows beyond this many limits get no weight: a burst's pull, bounded by the Huber weight,
#: left the 150 mm/s MPU6050's lines 33 mm off (7.5 mm rejected).
ROBUST_REJECT = 2.0
#: Rows whose residual norm is below this keep their weight [m/s^2]: a noise-free simulation's
#: approximation residuals (up to 1e-4 m/s^2, heavy-tailed) hold nothing to set aside; the
#: simulated BMI088's filtered rows have a median residual of 7e-3-1.3e-2 m/s^2.
ROBUST_FLOOR_M_S2 = 1e-3


def robust_row_weights(residual: FloatArray, floor: float = ROBUST_FLOOR_M_S2) -> FloatArray:
    """
    Return the weights of filtered rows from their residuals: Huber, with far outliers rejected.

    Parameters
    ----------
    residual : numpy.ndarray, shape (R, 3)
        Residual of each filtered row.
    floor : float
        Residual norm below which a row keeps its weight [m/s^2].

    Returns
    -------
    numpy.ndarray, shape (R,)
        ``min(1, L / |r|)`` with ``L = max(ROBUST_ROW_LIMIT m, floor)``, ``m`` the median row
        norm, and 0 beyond ``ROBUST_REJECT L`` and for rows that are not finite: the weight of
        a row's squared residual (its rows enter the solve times the square root). Empty in,
        empty out.

    """
    norms = np.linalg.norm(residual, axis=1)
    finite = np.isfinite(norms)
    if not finite.any():
        return finite.astype(np.float64)
    limit = max(ROBUST_ROW_LIMIT * float(np.median(norms[finite])), floor)
    if limit <= 0.0:
        return finite.astype(np.float64)
    weights = np.minimum(1.0, limit / np.maximum(np.where(finite, norms, np.inf), 1e-300))
    weights[norms > ROBUST_REJECT * limit] = 0.0
    return weights
