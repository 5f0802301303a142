"""
Clock alignment: the constant lag of the IMU stamps behind the encoder stamps.

Sign: ``lag_s > 0`` means the IMU stamps are late: the IMU sample stamped ``t`` was taken at
encoder time ``t - lag_s`` (``SimulationConfig.imu_lag_s``).
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.identification.prepare import (
    encoder_at, PreparedRecording, window_index_ranges)
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.signals import filter_rows, Kernel, oaconvolve_valid

#: Step of the coarse lag search as a fraction of the kernel width: the cost changes on the
#: scale of the filtered rates (a 0.2 s kernel: 5 ms steps).
COARSE_STEP_KERNELS = 0.025
#: Step of the fine search around the coarse minimum [s].
FINE_STEP_S = 1e-3
#: Encoder rates interpolated at once in the lag search (lags x rows; bounds its memory).
LAG_BLOCK_VALUES = 1 << 18


def estimate_lag(prep: PreparedRecording, kernel: Kernel, max_lag_s: float,
                 gyro_bias: FloatArray) -> float:
    """
    Constant IMU-vs-encoder lag: match ``|h * (gyro - b)|`` with ``|-h' * q(t - lag)|``.

    Uses the single-joint windows only (there ``|omega| = |qdot|`` exactly). The filtered
    encoder rate is computed once per window on the IMU grid, reaching ``max_lag_s`` beyond
    the window on both sides (so every gyro row of the window takes part at every lag), and
    interpolated at shifted times. A coarse search (``COARSE_STEP_KERNELS`` of the kernel
    width) over ``[-max_lag_s, max_lag_s]``, a 1 ms search around its minimum with a
    parabolic step, then Gauss-Newton with the filtered encoder acceleration.

    Returns
    -------
    float
        Lag [s] (IMU stamps late by this much); 0 when there is too little motion.

    """
    rec = prep.recording
    dt = prep.dt_s
    pad = int(math.ceil(max_lag_s / dt)) + 1
    gyro_mag, centers, fine_t, fine_rate, fine_acc = [], [], [], [], []
    for window in prep.segmentation.windows:
        for a, b in window_index_ranges(prep, window, 0.0, kernel.length + 1):
            t0 = prep.imu_time[a] - pad * dt
            # Only the window's joint moves there: the other joints' rates are zero.
            q = encoder_at(prep, window.joint, t0 + np.arange(b - a + 2 * pad) * dt)
            rate = oaconvolve_valid(q, -kernel.first_derivative[::-1])
            acc = oaconvolve_valid(q, kernel.second_derivative[::-1])
            g = filter_rows(rec.gyro[a:b] - gyro_bias, kernel.weights, kernel.stride)
            if g.shape[0] < 4:
                continue
            segment = len(fine_t)
            fine_t.append(t0 + (np.arange(rate.shape[0]) + kernel.center_offset) * dt)
            fine_rate.append(rate)
            fine_acc.append(acc)
            gyro_mag.append(np.linalg.norm(g, axis=1))
            centers.append((segment, prep.imu_time[a] + (
                np.arange(g.shape[0]) * kernel.stride + kernel.center_offset) * dt))
    if not gyro_mag:
        return 0.0
    observed = np.concatenate(gyro_mag)
    if float(np.max(observed)) < 1e-3:
        return 0.0

    def interpolated(tables: list[FloatArray], lags: FloatArray) -> FloatArray:
        # Row k: every segment's table at its row centres shifted by lags[k], concatenated.
        out = np.empty((lags.size, observed.size))
        row = 0
        for segment, c in centers:
            out[:, row:row + c.size] = np.interp(c - lags[:, None], fine_t[segment],
                                                 tables[segment])
            row += c.size
        return out

    def encoder(lag: float, derivative: bool) -> tuple[FloatArray, FloatArray | None]:
        lags = np.array([lag])
        acc = interpolated(fine_acc, lags)[0] if derivative else None
        return interpolated(fine_rate, lags)[0], acc

    def costs_of(grid: FloatArray) -> FloatArray:
        # All lags of a block at once: the same interpolations and row sums as one lag at a
        # time, without ~20 us of calls per lag; the block bounds the memory.
        costs = np.empty(grid.size)
        block = max(1, LAG_BLOCK_VALUES // max(observed.size, 1))
        for first in range(0, grid.size, block):
            rate = interpolated(fine_rate, grid[first:first + block])
            costs[first:first + rate.shape[0]] = np.sum((observed - np.abs(rate)) ** 2, axis=1)
        return costs

    def best_of(grid: FloatArray) -> tuple[float, int, FloatArray]:
        costs = costs_of(grid)
        best = int(np.argmin(costs))
        return float(grid[best]), best, costs

    coarse_step = max(COARSE_STEP_KERNELS * kernel.length * dt, FINE_STEP_S)
    coarse = np.linspace(-max_lag_s, max_lag_s,
                         2 * int(math.ceil(max_lag_s / coarse_step)) + 1)
    lag, _, _ = best_of(coarse)
    fine = np.arange(max(lag - coarse_step, -max_lag_s),
                     min(lag + coarse_step, max_lag_s) + 1e-12, FINE_STEP_S)
    lag, best, costs = best_of(fine)
    if 0 < best < fine.size - 1:
        c0, c1, c2 = costs[best - 1:best + 2]
        curvature = c0 - 2.0 * c1 + c2
        if curvature > 0:
            lag += 0.5 * FINE_STEP_S * (c0 - c2) / curvature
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
        step = float(np.clip(float(slope @ resid) / denom, -FINE_STEP_S, FINE_STEP_S))
        lag = float(np.clip(lag + step, -max_lag_s, max_lag_s))
        if abs(step) < 1e-8:
            break
    return lag
