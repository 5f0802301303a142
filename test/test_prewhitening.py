"""The point fit's generalised least squares under the rows' measured correlation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from screw_calib.core.identification import fit as fit_module
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.identification.prewhitening import (
    residual_autocovariance, row_covariance, whitened_solve)
from screw_calib.core.kinematics import gravity_in_reference, point_errors_mm, ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

SHORT = ArcProtocol(repeats=2, periods_s=(1.0, 2.0), settle_s=0.5, rest_s=0.3)
#: Without the IMU matrices (white and coloured noise only: no sensor terms to estimate).
PLAIN = IdentificationConfig(estimate_sensor_terms=False)


def ar1_rows(rng: np.random.Generator, count: int, phi: float) -> np.ndarray:
    """Rows (count, 3) of unit-variance first-order autoregressive noise."""
    white = rng.normal(size=(count, 3)) * np.sqrt(1.0 - phi ** 2)
    rows = np.zeros((count, 3))
    rows[0] = rng.normal(size=3)
    for k in range(1, count):
        rows[k] = phi * rows[k - 1] + white[k]
    return rows


def dense_covariance(autocovariance: np.ndarray, kept: np.ndarray,
                     weights: np.ndarray) -> np.ndarray:
    """Return the covariance of the kept rows written out entry by entry."""
    out = np.zeros((kept.size, kept.size))
    for i, a in enumerate(kept):
        for j, b in enumerate(kept):
            lag = abs(int(a) - int(b))
            if lag < autocovariance.size:
                out[i, j] = autocovariance[lag] / np.sqrt(weights[i] * weights[j])
    return out


def test_white_rows_read_their_variance_and_no_correlation() -> None:
    """Unit white noise reads lag 0 near 1, the other lags within 4 standard errors of 0."""
    rng = np.random.default_rng(0)
    rows = rng.normal(size=(3000, 3))
    acov = residual_autocovariance([rows[:1000], rows[1000:]], [np.ones(1000), np.ones(2000)],
                                   10)
    assert acov[0] == pytest.approx(1.0, abs=0.05)
    assert np.all(np.abs(acov[1:]) < 4.0 / np.sqrt(9000)), acov


def test_coloured_rows_read_their_correlation_and_give_a_valid_covariance() -> None:
    """AR(1) rows at 0.9: lag 1 near 0.9 (tapered); the Toeplitz matrix has no negative part."""
    rng = np.random.default_rng(1)
    rows = ar1_rows(rng, 4000, 0.9)
    acov = residual_autocovariance([rows], [np.ones(4000)], 20)
    assert acov[1] / acov[0] == pytest.approx(0.9 * 20 / 21, abs=0.03)
    toeplitz = dense_covariance(acov, np.arange(60), np.ones(60))
    assert np.linalg.eigvalsh(toeplitz).min() > -1e-12 * acov[0]


def test_a_row_without_weight_adds_nothing_and_a_weighted_one_counts_scaled() -> None:
    """A huge residual of weight 0 changes nothing; weight w scales a row's residual by sqrt(w)."""
    rng = np.random.default_rng(2)
    rows = rng.normal(size=(200, 3))
    weights = np.ones(200)
    base = residual_autocovariance([rows], [weights], 5)
    rows_out = rows.copy()
    rows_out[50] = 1e6
    weights_out = weights.copy()
    weights_out[50] = 0.0
    rows_zero = rows.copy()
    rows_zero[50] = 0.0
    zeroed = residual_autocovariance([rows_zero], [weights], 5) * 200 / 199
    assert np.allclose(residual_autocovariance([rows_out], [weights_out], 5), zeroed)
    rows_half = rows.copy()
    rows_half[7] *= 2.0
    weights_half = weights.copy()
    weights_half[7] = 0.25
    assert np.allclose(residual_autocovariance([rows_half], [weights_half], 5), base)


def test_the_row_covariance_is_that_of_the_kept_rows() -> None:
    """With gaps (left-out rows) and weights, each entry is the written-out covariance's."""
    acov = np.array([2.0, 1.2, 0.5, 0.1])
    kept = np.array([0, 1, 2, 4, 5, 9, 10, 11])
    weights = np.array([1.0, 0.5, 1.0, 1.0, 0.2, 1.0, 1.0, 0.8])
    expected = dense_covariance(acov, kept, weights)
    expected[np.diag_indices(kept.size)] *= 1.0 + 1e-9  # the diagonal loading
    assert np.allclose(row_covariance(acov, kept, weights), expected, rtol=1e-12, atol=0.0)


def test_whitened_solve_is_the_generalised_least_squares_of_the_written_out_covariance() -> None:
    """Two ranges, a left-out row: the solution of a dense GLS, to 1e-8."""
    rng = np.random.default_rng(3)
    blocks = [rng.normal(size=(40, 3, 4)), rng.normal(size=(25, 3, 4))]
    targets = [rng.normal(size=(40, 3)), rng.normal(size=(25, 3))]
    weights = np.concatenate([np.ones(40), np.ones(25)])
    weights[[3, 50]] = [0.0, 0.4]
    acov = np.array([1.0, 0.7, 0.3, 0.05])
    solution, _ = whitened_solve(blocks, targets, weights, acov)
    info = np.zeros((4, 4))
    projected = np.zeros(4)
    for block, target, w in zip(blocks, targets, np.split(weights, [40])):
        kept = np.flatnonzero(w > 0)
        covariance = dense_covariance(acov, kept, w[kept])
        covariance[np.diag_indices(kept.size)] *= 1.0 + 1e-9
        inverse = np.linalg.inv(covariance)
        for axis in range(3):
            x = block[kept, axis, :]
            info += x.T @ inverse @ x
            projected += x.T @ inverse @ target[kept, axis]
    assert np.allclose(solution, np.linalg.solve(info, projected), rtol=1e-8)


def test_the_covariance_holds_the_spread_of_noise_that_grows_with_the_signal() -> None:
    """
    Coloured noise whose level follows a regressor: the sandwich holds the solutions' spread.

    200 draws of 400 rows, AR(1) noise at 0.8 scaled by ``1 + 3 |sin|`` of the first
    regressor, the autocovariance measured from each draw's plain residuals as the point fit
    does: the predicted variance of each unknown lies within 25 % of the draws' variance (the
    information alone, a stationary model's, gives 0.63 of it for the first; the sandwich
    0.94 / 0.81 / 0.89).
    """
    rows, p, draws = 400, 3, 200
    t = np.arange(rows)
    blocks = np.zeros((rows, 3, p))
    blocks[:, :, 0] = np.sin(t / 9.0)[:, None] * [1.0, 0.6, 0.0]
    blocks[:, :, 1] = np.cos(t / 23.0)[:, None] * [0.0, 1.0, 0.4]
    blocks[:, 0, 2] = 1.0
    level = 1.0 + 3.0 * np.abs(np.sin(t / 9.0))
    solutions, predicted = [], []
    for seed in range(draws):
        noise = ar1_rows(np.random.default_rng(seed), rows, 0.8) * level[:, None]
        targets = noise                                   # true unknowns 0
        flat = blocks.reshape(-1, p)
        plain = np.linalg.lstsq(flat, targets.reshape(-1), rcond=None)[0]
        acov = residual_autocovariance([targets - blocks @ plain], [np.ones(rows)], 24)
        solution, covariance = whitened_solve([blocks], [targets], np.ones(rows), acov)
        solutions.append(solution)
        predicted.append(np.diag(covariance))
    ratio = np.mean(predicted, axis=0) / np.var(solutions, axis=0)
    assert np.all(np.abs(ratio - 1.0) < 0.25), ratio


def test_no_measured_noise_leaves_the_weighted_solve() -> None:
    """A zero autocovariance (a noise-free fit) gives no whitened solve."""
    blocks = [np.ones((5, 3, 2))]
    assert whitened_solve(blocks, [np.zeros((5, 3))], np.ones(5), np.zeros(3)) is None


#: Coloured accelerometer noise planted on a simulated recording: first-order autoregressive,
#: time constant 0.5 s, 0.03 m/s^2 RMS per axis (beside the BMI088's white noise). Point
#: errors [mm, mean over the 6 joints], seeds 0-3: 1.55 / 1.00 / 1.40 / 2.03 whitened,
#: 1.97 / 1.20 / 1.61 / 3.01 with the weighted solve alone (RMS 1.74 against 2.27).
COLOURED_TAU_S = 0.5
COLOURED_RMS_M_S2 = 0.03
WHITENED_GAIN = 0.85


def with_coloured_accelerometer(recording, seed: int):
    """Return the recording with slow autoregressive noise added to the accelerometer."""
    t = recording.imu_stamp_ns * 1e-9
    phi = float(np.exp(-float(np.median(np.diff(t))) / COLOURED_TAU_S))
    rng = np.random.default_rng(100 + seed)
    drive = rng.normal(size=(t.size, 3)) * COLOURED_RMS_M_S2 * np.sqrt(1.0 - phi ** 2)
    noise = np.zeros_like(drive)
    for k in range(1, t.size):
        noise[k] = phi * noise[k - 1] + drive[k]
    return dataclasses.replace(recording, accel=recording.accel + noise)


def test_coloured_accelerometer_noise_moves_the_points_less_whitened(monkeypatch) -> None:
    """
    Under slow coloured noise the whitened solve's points beat the weighted solve's, seed by seed.

    Seeds 0-1: the whitened point errors' RMS is under 0.85 of the weighted solve's (0.80
    measured), each seed's mean error lower, and the whitened covariance holds the errors
    (RMS of error over 1-sigma within 0.5-2).
    """
    model, base_to_reference = ranger_mark1()
    plan = plan_calibration(model.home, SHORT)
    whitened, weighted, normalised = [], [], []
    for seed in (0, 1):
        recording = with_coloured_accelerometer(simulate_recording(
            model, gravity_in_reference(base_to_reference), plan, ImuNoiseProfile.bmi088(seed),
            SimulationConfig(seed=seed)), seed)
        result = identify_recording(recording, PLAIN)
        errors = point_errors_mm(result.model, model)
        std_mm = np.array([1e3 * np.sqrt(np.trace(d.point_covariance)) for d in result.joints])
        whitened.append(errors)
        normalised.append(errors / std_mm)
        with monkeypatch.context() as patch:
            patch.setattr(fit_module, 'whitened_solve', lambda *args: None)
            weighted.append(point_errors_mm(identify_recording(recording, PLAIN).model, model))
    whitened, weighted = np.array(whitened), np.array(weighted)
    assert np.all(whitened.mean(axis=1) < weighted.mean(axis=1)), (whitened, weighted)
    ratio = np.sqrt(np.mean(whitened ** 2) / np.mean(weighted ** 2))
    assert ratio < WHITENED_GAIN, ratio
    assert 0.5 < float(np.sqrt(np.mean(np.square(normalised)))) < 2.0, normalised
