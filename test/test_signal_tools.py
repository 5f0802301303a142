"""Numpy-only spline, convolution, Savitzky-Golay, integral and chi-square helpers vs scipy."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid as scipy_cumulative_trapezoid
from scipy.interpolate import CubicSpline as ScipyCubicSpline
from scipy.signal import oaconvolve, savgol_coeffs as scipy_savgol_coeffs
from scipy.stats import chi2

from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.signals import (
    chi_square_isf, chi_square_sf,
    CubicSpline, cumulative_trapezoid, DIRECT_CONVOLVE_MAX_TAPS, fft_block_size, oaconvolve_valid,
    savgol_coeffs, solve_tridiagonal)


def jittered_knots(rng: np.random.Generator, count: int, gaps: bool) -> np.ndarray:
    """Return strictly increasing, unevenly spaced knots [s] (jitter, optional big gaps)."""
    steps = 0.01 * rng.uniform(0.3, 1.7, count - 1)
    if gaps and count > 4:
        where = rng.choice(count - 1, size=max(1, count // 50), replace=False)
        steps[where] *= rng.uniform(20.0, 500.0, where.shape[0])
    return 3.0 + np.concatenate([[0.0], np.cumsum(steps)])


def relative_error(ours: np.ndarray, reference: np.ndarray) -> float:
    """Return the largest absolute difference over the largest reference magnitude."""
    return float(np.max(np.abs(ours - reference)) / max(np.max(np.abs(reference)), 1e-300))


# --------------------------------------------------------------------------------------------
# CubicSpline
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('count', [2, 3, 4, 5, 6, 7, 8, 9, 16, 17, 33, 1000, 20001])
@pytest.mark.parametrize('gaps', [False, True])
def test_spline_matches_scipy_on_uneven_knots(count, gaps):
    rng = np.random.default_rng(1000 * count + gaps)
    x = jittered_knots(rng, count, gaps)
    y = np.cumsum(rng.normal(size=count)) + 5.0
    ours = CubicSpline(x, y)
    reference = ScipyCubicSpline(x, y)
    inside = np.concatenate([x, rng.uniform(x[0], x[-1], 3000)])
    for nu in range(4):
        assert relative_error(ours(inside, nu), reference(inside, nu)) < 1e-12, nu
    np.testing.assert_allclose(ours.c, reference.c, rtol=0,
                               atol=1e-12 * np.max(np.abs(reference.c)))
    # Extrapolation uses the end pieces, as scipy does.
    outside = np.array([x[0] - 0.01, x[-1] + 0.01])
    assert relative_error(ours(outside), reference(outside)) < 1e-12


def test_spline_interpolates_knots_and_reproduces_cubics():
    rng = np.random.default_rng(7)
    x = jittered_knots(rng, 200, gaps=True)
    y = rng.normal(size=200)
    np.testing.assert_allclose(CubicSpline(x, y)(x), y, rtol=0, atol=1e-12)
    # Not-a-knot reproduces any cubic exactly (independent of scipy).
    u = x - x.mean()
    cubic = 0.3 * u ** 3 - 2.0 * u ** 2 + u - 4.0
    points = rng.uniform(x[0], x[-1], 500)
    v = points - x.mean()
    np.testing.assert_allclose(CubicSpline(x, cubic)(points),
                               0.3 * v ** 3 - 2.0 * v ** 2 + v - 4.0, rtol=1e-10, atol=1e-10)


def test_spline_small_cases_are_line_and_parabola():
    line = CubicSpline([1.0, 3.0], [2.0, 6.0])
    np.testing.assert_allclose(line([0.0, 2.0, 4.0]), [0.0, 4.0, 8.0], atol=1e-15)
    assert np.all(line.c[:2] == 0.0)
    x = np.array([0.0, 1.0, 3.0])
    parabola = CubicSpline(x, 2.0 * x ** 2 - x + 1.0)
    points = np.linspace(-1.0, 4.0, 11)
    np.testing.assert_allclose(parabola(points), 2.0 * points ** 2 - points + 1.0, atol=1e-12)
    np.testing.assert_allclose(parabola.c[0], 0.0, atol=1e-12)


@pytest.mark.parametrize('count', [2, 3, 4, 50])
def test_spline_vector_values_and_point_shapes(count):
    rng = np.random.default_rng(count)
    x = jittered_knots(rng, count, gaps=True)
    y = rng.normal(size=(count, 3))
    points = rng.uniform(x[0], x[-1], (4, 5))
    ours = CubicSpline(x, y)(points)
    assert ours.shape == (4, 5, 3)
    assert relative_error(ours, ScipyCubicSpline(x, y)(points)) < 1e-12
    # Each column equals the spline of that column alone.
    np.testing.assert_allclose(ours[..., 1], CubicSpline(x, y[:, 1])(points), rtol=1e-14,
                               atol=1e-14)
    assert CubicSpline(x, y[:, 0])(2.5).shape == ()


def test_tridiagonal_solver_matches_dense_solve():
    rng = np.random.default_rng(3)
    for size in (1, 2, 3, 4, 7, 8, 9, 100, 257):
        lower = rng.uniform(0.1, 1.0, size)
        upper = rng.uniform(0.1, 1.0, size)
        diagonal = 2.0 * (lower + upper) + rng.uniform(0.0, 1.0, size)
        rhs = rng.normal(size=(size, 2))
        dense = np.diag(diagonal) + np.diag(lower[1:], -1) + np.diag(upper[:-1], 1)
        np.testing.assert_allclose(solve_tridiagonal(lower, diagonal, upper, rhs),
                                   np.linalg.solve(dense, rhs), rtol=1e-12, atol=1e-12)


def test_spline_rejects_bad_input():
    with pytest.raises(DataError, match='strictly increasing.*x\\[2\\] = 2.0.*x\\[3\\] = 2.0'):
        CubicSpline([0.0, 1.0, 2.0, 2.0, 3.0], np.zeros(5))
    with pytest.raises(DataError, match='strictly increasing'):
        CubicSpline([0.0, 2.0, 1.0], np.zeros(3))
    with pytest.raises(ShapeError, match='y must have length 4 along axis 0.*\\(3,\\)'):
        CubicSpline([0.0, 1.0, 2.0, 3.0], np.zeros(3))
    with pytest.raises(ShapeError, match='at least 2 knots, got 1'):
        CubicSpline([0.0], [1.0])
    with pytest.raises(ShapeError, match='x must be 1-D'):
        CubicSpline(np.zeros((3, 2)), np.zeros(3))
    with pytest.raises(DataError, match='x must be finite'):
        CubicSpline([0.0, np.nan, 2.0], np.zeros(3))
    with pytest.raises(DataError, match='y must be finite.*index 1'):
        CubicSpline([0.0, 1.0, 2.0], [0.0, np.inf, 1.0])
    with pytest.raises(ShapeError, match='nu must be 0..3'):
        CubicSpline([0.0, 1.0], [0.0, 1.0])(0.5, nu=4)


# --------------------------------------------------------------------------------------------
# Convolution
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('length, taps', [
    (1, 1), (5, 1), (5, 5), (100, 3), (1000, DIRECT_CONVOLVE_MAX_TAPS - 1),
    (1000, DIRECT_CONVOLVE_MAX_TAPS), (1000, 999), (4096, 257), (100_000, 201), (30_000, 640)])
def test_convolution_matches_numpy_and_scipy(length, taps):
    rng = np.random.default_rng(length + taps)
    signal = np.cumsum(rng.normal(size=length)) + 3.0
    kernel = rng.normal(size=taps)
    reference = np.convolve(signal, kernel, 'valid')
    # FFT rounding scales with max|a| * sum|v| (scipy's oaconvolve has the same bound).
    tolerance = 1e-12 * np.max(np.abs(signal)) * np.sum(np.abs(kernel))
    ours = oaconvolve_valid(signal, kernel)
    assert ours.shape == reference.shape == (length - taps + 1,)
    np.testing.assert_allclose(ours, reference, rtol=0, atol=tolerance)
    np.testing.assert_allclose(ours, oaconvolve(signal, kernel, 'valid'), rtol=0, atol=tolerance)
    # Arguments in either order, like np.convolve and scipy.
    np.testing.assert_allclose(oaconvolve_valid(kernel, signal), reference, rtol=0,
                               atol=tolerance)


def test_convolution_is_a_convolution_not_a_correlation():
    kernel = np.zeros(300)
    kernel[0] = 1.0
    kernel[1] = -1.0
    signal = np.arange(1000.0) ** 2
    # out[j] = a[j + K - 1] - a[j + K - 2]
    expected = signal[299:] - signal[298:-1]
    np.testing.assert_allclose(oaconvolve_valid(signal, kernel), expected, atol=1e-8)


def test_fft_block_size_covers_kernel():
    for taps, outputs in ((40, 1), (200, 100_000), (201, 5), (1000, 10 ** 6)):
        size = fft_block_size(taps, outputs)
        assert size & (size - 1) == 0 and size >= 2 * taps


def test_convolution_rejects_bad_input():
    with pytest.raises(ShapeError, match='a must be a non-empty 1-D array, got shape \\(0,\\)'):
        oaconvolve_valid(np.zeros(0), np.ones(3))
    with pytest.raises(ShapeError, match='v must be a non-empty 1-D array, got shape \\(2, 2\\)'):
        oaconvolve_valid(np.zeros(10), np.ones((2, 2)))
    with pytest.raises(ShapeError, match='v must be real'):
        oaconvolve_valid(np.zeros(10), np.ones(3) * 1j)


# --------------------------------------------------------------------------------------------
# Savitzky-Golay
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('window_length', [4, 5, 6, 7, 8, 11, 31, 64, 101, 301])
@pytest.mark.parametrize('polyorder', [0, 2, 3])
def test_savgol_matches_scipy(window_length, polyorder):
    for deriv, delta in ((0, 1.0), (1, 0.01), (2, 0.5)):
        np.testing.assert_allclose(
            savgol_coeffs(window_length, polyorder, deriv, delta),
            scipy_savgol_coeffs(window_length, polyorder, deriv, delta), rtol=1e-12,
            atol=1e-12 * np.max(np.abs(scipy_savgol_coeffs(window_length, polyorder, deriv,
                                                           delta))))


def test_savgol_smooths_cubics_exactly():
    coefficients = savgol_coeffs(21, 3)
    assert np.isclose(coefficients.sum(), 1.0)
    t = np.arange(200.0) * 0.1
    cubic = t ** 3 - 4 * t ** 2 + t
    np.testing.assert_allclose(np.convolve(cubic, coefficients, 'valid'), cubic[10:-10],
                               rtol=1e-9, atol=1e-9)


def test_savgol_rejects_bad_input():
    with pytest.raises(ShapeError, match='polyorder must be in \\[0, window_length\\)'):
        savgol_coeffs(3, 3)
    with pytest.raises(ShapeError, match='window_length must be an int'):
        savgol_coeffs(5.0, 2)
    with pytest.raises(ShapeError, match='window_length must be >= 1'):
        savgol_coeffs(0, 0)


# --------------------------------------------------------------------------------------------
# cumulative_trapezoid
# --------------------------------------------------------------------------------------------

@pytest.mark.parametrize('count', [1, 2, 3, 1000])
def test_cumulative_trapezoid_matches_scipy_on_uneven_stamps(count):
    rng = np.random.default_rng(count)
    t = jittered_knots(rng, max(count, 2), gaps=True)[:count]
    y = rng.normal(size=(count, 3))
    np.testing.assert_allclose(cumulative_trapezoid(y, t),
                               scipy_cumulative_trapezoid(y, t, axis=0, initial=0.0),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(cumulative_trapezoid(y[:, 0], dx=0.004),
                               scipy_cumulative_trapezoid(y[:, 0], dx=0.004, initial=0.0),
                               rtol=1e-12, atol=1e-12)


def test_cumulative_trapezoid_integrates_a_line_exactly():
    t = np.array([0.0, 0.5, 0.6, 2.0])
    # The integral of 2 t + 1 is t^2 + t, which the trapezoid rule gives exactly.
    np.testing.assert_allclose(cumulative_trapezoid(2.0 * t + 1.0, t), t ** 2 + t, rtol=1e-15)


def test_cumulative_trapezoid_rejects_mismatched_times():
    with pytest.raises(ShapeError, match=r'times: expected shape \(3,\), got \(2,\)'):
        cumulative_trapezoid(np.ones(3), np.array([0.0, 1.0]))


@pytest.mark.parametrize('module', ['screw_calib.core.signals.primitives',
                                    'screw_calib.core.identification',
                                    'screw_calib.commands.identify_run'])
def test_module_does_not_import_scipy(module):
    # scipy.interpolate, .signal and .integrate each add 0.5-1.2 s to identify's start-up.
    code = (f'import sys, {module}; '
            'print(sorted(m for m in sys.modules if m.split(".")[0] == "scipy"))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == '[]'


@pytest.mark.parametrize('dof', [1, 2, 3, 6, 13, 40])
def test_chi_square_quantile_and_tail_match_scipy(dof):
    for probability in (1e-9, 1e-3, 0.05, 0.5, 0.999):
        quantile = chi_square_isf(probability, dof)
        assert quantile == pytest.approx(chi2.isf(probability, dof), rel=1e-12)
        assert chi_square_sf(quantile, dof) == pytest.approx(probability, rel=1e-12)
    for x in (0.0, 0.3, 4.0, 35.0):
        assert chi_square_sf(x, dof) == pytest.approx(chi2.sf(x, dof), rel=1e-12)


def test_chi_square_quantile_rejects_bad_arguments():
    with pytest.raises(ShapeError, match=r'probability: expected a value in \(0, 1\), got 1.0'):
        chi_square_isf(1.0, 3)
    with pytest.raises(ShapeError, match='dof: expected a positive integer, got 2.5'):
        chi_square_isf(0.5, 2.5)
