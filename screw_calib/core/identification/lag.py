"""
Clock alignment: the constant lag of the IMU stamps behind the encoder stamps.

Sign: ``lag_s > 0`` means the IMU stamps are late: the IMU sample stamped ``t`` was taken at
encoder time ``t - lag_s`` (``SimulationConfig.imu_lag_s``).
"""

from __future__ import annotations

import numpy as np

from screw_calib.core.identification.prepare import (
    encoder_at, PreparedRecording, window_index_ranges)
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.signals import filter_rows, Kernel, oaconvolve_valid


def estimate_lag(prep: PreparedRecording, kernel: Kernel, max_lag_s: float,
                 gyro_bias: FloatArray) -> float:
    """
    Constant IMU-vs-encoder lag: match ``|h * (gyro - b)|`` with ``|-h' * q(t - lag)|``.

    Uses the single-joint windows only (there ``|omega| = |qdot|`` exactly). The filtered
    encoder rate is computed once on the IMU grid and interpolated at shifted times; a coarse
    grid search at 1 ms (with a parabolic step) is refined by Gauss-Newton with the filtered
    encoder acceleration.

    Returns
    -------
    float
        Lag [s] (IMU stamps late by this much); 0 when there is too little motion.

    """
    rec = prep.recording
    gyro_mag, centers, fine_t, fine_rate, fine_acc = [], [], [], [], []
    for window in prep.segmentation.windows:
        for a, b in window_index_ranges(prep, window, 0.0, kernel.length + 1):
            t = prep.imu_time[a:b]
            # Only the window's joint moves: the other joints' rates are zero there.
            q = encoder_at(prep, window.joint, t)
            rate = oaconvolve_valid(q, -kernel.first_derivative[::-1])
            acc = oaconvolve_valid(q, kernel.second_derivative[::-1])
            t_fine = t[0] + (np.arange(rate.shape[0]) + kernel.center_offset) * prep.dt_s
            g = filter_rows(rec.gyro[a:b] - gyro_bias, kernel.weights, kernel.stride)
            c = t[0] + (np.arange(g.shape[0]) * kernel.stride + kernel.center_offset) * prep.dt_s
            keep = (c - max_lag_s >= t_fine[0]) & (c + max_lag_s <= t_fine[-1])
            if keep.sum() < 4:
                continue
            segment = len(fine_t)
            fine_t.append(t_fine)
            fine_rate.append(rate)
            fine_acc.append(acc)
            gyro_mag.append(np.linalg.norm(g[keep], axis=1))
            centers.append((segment, c[keep]))
    if not gyro_mag:
        return 0.0
    observed = np.concatenate(gyro_mag)
    if float(np.max(observed)) < 1e-3:
        return 0.0

    def encoder(lag: float, derivative: bool) -> tuple[FloatArray, FloatArray | None]:
        rate = np.empty(observed.size)
        acc = np.empty(observed.size) if derivative else None
        row = 0
        for segment, c in centers:
            shifted = c - lag
            rate[row:row + c.size] = np.interp(shifted, fine_t[segment], fine_rate[segment])
            if derivative:
                acc[row:row + c.size] = np.interp(shifted, fine_t[segment], fine_acc[segment])
            row += c.size
        return rate, acc

    def cost(lag: float) -> float:
        rate, _ = encoder(lag, False)
        return float(np.sum((observed - np.abs(rate)) ** 2))

    # Coarse search every 1 ms (the cost varies on the scale of the arcs, tens of ms),
    # parabola through the best three, then Gauss-Newton on all rows.
    grid = np.arange(-max_lag_s, max_lag_s + 1e-12, 1e-3)
    costs = np.array([cost(lag) for lag in grid])
    best = int(np.argmin(costs))
    lag = float(grid[best])
    if 0 < best < grid.size - 1:
        c0, c1, c2 = costs[best - 1:best + 2]
        curvature = c0 - 2.0 * c1 + c2
        if curvature > 0:
            lag += 0.5e-3 * (c0 - c2) / curvature
    for _ in range(8):
        rate, acc = encoder(lag, True)
        mag = np.abs(rate)
        ok = mag > 1e-3
        if ok.sum() < 10:
            break
        # d|rate(t - lag)|/dlag = -sign(rate) acc
        slope = -np.sign(rate[ok]) * acc[ok]
        resid = observed[ok] - mag[ok]
        denom = float(slope @ slope)
        if denom <= 0:
            break
        step = float(np.clip(float(slope @ resid) / denom, -1e-3, 1e-3))
        lag = float(np.clip(lag + step, -max_lag_s, max_lag_s))
        if abs(step) < 1e-8:
            break
    return lag
