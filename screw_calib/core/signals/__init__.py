"""
Signal primitives of the engine.

Numpy-only spline, convolution, Savitzky-Golay coefficients and running integral, the
chi-square upper quantile, and the modulating-function kernels that replace numerical
differentiation.
"""

from screw_calib.core.signals.chi_square import chi_square_isf, chi_square_sf

from screw_calib.core.signals.modulating import (
    banded_gram, filter_rows, Kernel, make_kernel, row_centers)
from screw_calib.core.signals.primitives import (
    CubicSpline, cumulative_trapezoid, DIRECT_CONVOLVE_MAX_TAPS, fft_block_size, oaconvolve_valid,
    savgol_coeffs, solve_tridiagonal)

__all__ = [
    'banded_gram',
    'chi_square_isf',
    'chi_square_sf',
    'CubicSpline',
    'cumulative_trapezoid',
    'DIRECT_CONVOLVE_MAX_TAPS',
    'fft_block_size',
    'filter_rows',
    'Kernel',
    'make_kernel',
    'oaconvolve_valid',
    'row_centers',
    'savgol_coeffs',
    'solve_tridiagonal',
]
