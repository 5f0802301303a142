"""
Numpy-only replacements for the four scipy routines the identification uses.

Importing ``scipy.interpolate``, ``scipy.signal`` and ``scipy.integrate`` pulls in
``scipy.stats``, ``scipy.special`` and more, which would add several times the import time of
everything else ``identify`` imports (``benchmarks/bench_signal_tools.py`` measures them); this
module imports numpy only.

- ``CubicSpline``: interpolating cubic spline with scipy's default not-a-knot end conditions
  (``scipy.interpolate.CubicSpline(x, y)``, axis 0), including scipy's special cases for two
  points (a straight line) and three points (a single parabola). The tridiagonal system for the
  knot slopes is solved by cyclic reduction: ``log2(N)`` vectorised numpy passes, no Python loop
  over the knots.
- ``oaconvolve_valid``: ``np.convolve(a, v, 'valid')`` (what ``scipy.signal.oaconvolve(a, v,
  'valid')`` returns for 1-D input), by overlap-save with ``numpy.fft`` for long kernels and by
  ``np.convolve`` for short ones.
- ``savgol_coeffs``: ``scipy.signal.savgol_coeffs(window_length, polyorder, deriv, delta)`` for
  ``use='conv'`` and the default centred position.
- ``cumulative_trapezoid``: ``scipy.integrate.cumulative_trapezoid(y, x, dx, axis=0,
  initial=0)``, the running trapezoid integral starting at 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import DataError, ShapeError

FloatArray = np.ndarray

#: Kernels shorter than this are convolved directly (``np.convolve``); longer ones by FFT.
#: Measured on this (shared) machine, 10^5 samples (benchmarks/bench_signal_tools.py):
#: direct and FFT both ~2 ms at 16-32 taps; at 64 taps FFT 1.5 ms vs direct 4.9 ms; at 201
#: taps FFT 2.5 ms vs direct 14 ms (scipy.signal.oaconvolve 4.7 ms).
DIRECT_CONVOLVE_MAX_TAPS = 40


# --------------------------------------------------------------------------------------------
# Cubic spline
# --------------------------------------------------------------------------------------------

def solve_tridiagonal(lower: FloatArray, diagonal: FloatArray, upper: FloatArray,
                      rhs: FloatArray) -> FloatArray:
    """
    Solve a tridiagonal system by cyclic reduction (vectorised, ``2 log2(m)`` numpy passes).

    Row ``i`` reads ``lower[i] x[i-1] + diagonal[i] x[i] + upper[i] x[i+1] = rhs[i]``;
    ``lower[0]`` and ``upper[-1]`` are ignored. Cyclic reduction without pivoting is stable for
    diagonally dominant matrices, which is what the spline caller passes.

    Parameters
    ----------
    lower, diagonal, upper : (m,) float arrays
        Sub-, main and super-diagonal.
    rhs : (m,) or (m, k) float array
        Right-hand side(s).

    Returns
    -------
    (m,) or (m, k) float array
        The solution ``x``, shaped like ``rhs``.

    """
    if rhs.ndim == 2 and rhs.shape[1] == 1:
        # One right-hand side: 1-D arrays avoid broadcasting overhead in every pass.
        return solve_tridiagonal(lower, diagonal, upper, rhs[:, 0])[:, None]
    m = diagonal.shape[0]
    trailing = rhs.shape[1:]
    # Pad with decoupled identity rows to 2^levels - 1 rows so that every level keeps the odd
    # rows of the previous one and each kept row has both neighbours.
    size = (1 << max(1, math.ceil(math.log2(m + 1)))) - 1
    a = np.zeros(size)
    b = np.ones(size)
    c = np.zeros(size)
    d = np.zeros((size,) + trailing)
    a[1:m] = lower[1:m]
    b[:m] = diagonal
    c[:m - 1] = upper[:m - 1]
    d[:m] = rhs
    expand = (slice(None),) + (None,) * len(trailing)

    levels = []
    while a.shape[0] > 1:
        levels.append((a, b, c, d))
        alpha = -a[1::2] / b[0:-1:2]
        gamma = -c[1::2] / b[2::2]
        a_next = alpha * a[0:-1:2]
        c_next = gamma * c[2::2]
        b_next = b[1::2] + alpha * c[0:-1:2] + gamma * a[2::2]
        d_next = d[1::2] + alpha[expand] * d[0:-1:2] + gamma[expand] * d[2::2]
        a, b, c, d = a_next, b_next, c_next, d_next
    x = d / b[expand]
    for a, b, c, d in reversed(levels):
        n = b.shape[0]
        full = np.empty((n,) + trailing)
        full[1::2] = x
        even = d[0::2].copy()
        even[1:] -= a[2::2][expand] * x
        even[:-1] -= c[0:-1:2][expand] * x
        full[0::2] = even / b[0::2][expand]
        x = full
    return x[:m]


def not_a_knot_slopes(x: FloatArray, y: FloatArray) -> FloatArray:
    """
    Knot slopes ``dy/dx`` of scipy's not-a-knot cubic spline through ``(x, y)``.

    Parameters
    ----------
    x : (n,) float array
        Strictly increasing knots, ``n >= 2``.
    y : (n, k) float array
        Values at the knots.

    Returns
    -------
    (n, k) float array
        Slope at every knot.

    """
    n = x.shape[0]
    dx = np.diff(x)[:, None]
    slope = np.diff(y, axis=0) / dx
    if n == 2:
        return np.repeat(slope, 2, axis=0)
    if n == 3:
        # Both not-a-knot conditions coincide: scipy fits the single parabola through the points.
        h0, h1 = dx[0], dx[1]
        matrix = np.array([[1.0, 1.0, 0.0],
                           [h1[0], 2.0 * (h0[0] + h1[0]), h0[0]],
                           [0.0, 1.0, 1.0]])
        rhs = np.stack([2.0 * slope[0], 3.0 * (h0 * slope[1] + h1 * slope[0]),
                        2.0 * slope[1]])
        return np.linalg.solve(matrix, rhs)
    h = dx[:, 0]
    # Interior rows i = 1..n-2 (scipy's banded system):
    #   h[i] s[i-1] + 2 (h[i-1] + h[i]) s[i] + h[i-1] s[i+1] = 3 (h[i] m[i-1] + h[i-1] m[i]).
    lower = h[1:].copy()
    diagonal = 2.0 * (h[:-1] + h[1:])
    upper = h[:-1].copy()
    rhs = 3.0 * (dx[1:] * slope[:-1] + dx[:-1] * slope[1:])
    # Not-a-knot rows: h[1] s[0] + (h[0] + h[1]) s[1] = r0 and the mirror image at the end.
    span0 = x[2] - x[0]
    r0 = ((h[0] + 2.0 * span0) * h[1] * slope[0] + h[0] ** 2 * slope[1]) / span0
    span1 = x[-1] - x[-3]
    r1 = (h[-1] ** 2 * slope[-2] + (2.0 * span1 + h[-1]) * h[-2] * slope[-1]) / span1
    # Subtract them from the first/last interior rows: the reduced system in s[1..n-2] is
    # strictly diagonally dominant (safe without pivoting); s[0] and s[-1] follow.
    diagonal[0] -= span0
    rhs[0] -= r0
    diagonal[-1] -= span1
    rhs[-1] -= r1
    lower[0] = 0.0
    upper[-1] = 0.0
    inner = solve_tridiagonal(lower, diagonal, upper, rhs)
    slopes = np.empty_like(y)
    slopes[1:-1] = inner
    slopes[0] = (r0 - span0 * inner[0]) / h[1]
    slopes[-1] = (r1 - span1 * inner[-1]) / h[-2]
    return slopes


class CubicSpline:
    """
    Cubic spline with not-a-knot ends: a numpy-only ``scipy.interpolate.CubicSpline(x, y)``.

    Same coefficients as scipy (``c`` of shape ``(4, n-1, ...)``, highest power first, local in
    ``x - x[i]``), same special cases (two points: a line; three points: one parabola) and the
    same evaluation rule: interval ``i`` holds ``x[i] <= xp < x[i+1]``, the last one is closed,
    points outside ``[x[0], x[-1]]`` are extrapolated from the end pieces.

    Parameters
    ----------
    x : (n,) array_like
        Strictly increasing, finite knots (e.g. stamps [s]); need not be evenly spaced.
    y : (n,) or (n, ...) array_like
        Finite values at the knots (interpolated along axis 0).

    Raises
    ------
    ShapeError
        ``x`` not 1-D, fewer than two knots, or ``y`` not of length ``n`` along axis 0.
    DataError
        ``x`` not strictly increasing, or ``x``/``y`` not finite.

    """

    def __init__(self, x: ArrayLike, y: ArrayLike) -> None:
        """Check the knots and values, solve for the knot slopes, build the piece coefficients."""
        knots = np.asarray(x)
        values = np.asarray(y)
        if np.iscomplexobj(knots) or np.iscomplexobj(values):
            raise ShapeError(f'CubicSpline: x and y must be real, got dtypes {knots.dtype} and '
                             f'{values.dtype}')
        knots = knots.astype(float)
        values = values.astype(float)
        if knots.ndim != 1:
            raise ShapeError(f'CubicSpline: x must be 1-D, got shape {knots.shape}')
        if knots.shape[0] < 2:
            raise ShapeError(f'CubicSpline: x needs at least 2 knots, got {knots.shape[0]}')
        if values.ndim == 0 or values.shape[0] != knots.shape[0]:
            raise ShapeError(f'CubicSpline: y must have length {knots.shape[0]} along axis 0 '
                             f'(like x), got shape {values.shape}')
        if not np.all(np.isfinite(knots)):
            bad = int(np.flatnonzero(~np.isfinite(knots))[0])
            raise DataError(f'CubicSpline: x must be finite, got {knots[bad]} at index {bad}')
        if not np.all(np.isfinite(values)):
            bad = int(np.flatnonzero(~np.isfinite(values.reshape(values.shape[0], -1)))[0])
            raise DataError(f'CubicSpline: y must be finite, got a non-finite value at index '
                            f'{bad}')
        steps = np.diff(knots)
        if np.any(steps <= 0.0):
            bad = int(np.flatnonzero(steps <= 0.0)[0])
            raise DataError(f'CubicSpline: x must be strictly increasing, got x[{bad}] = '
                            f'{float(knots[bad])!r} followed by x[{bad + 1}] = '
                            f'{float(knots[bad + 1])!r}')
        n = knots.shape[0]
        flat = values.reshape(n, -1)
        slopes = not_a_knot_slopes(knots, flat)
        dx = steps[:, None]
        secant = np.diff(flat, axis=0) / dx
        t = (slopes[:-1] + slopes[1:] - 2.0 * secant) / dx
        coefficients = np.empty((4, n - 1, flat.shape[1]))
        coefficients[0] = t / dx
        coefficients[1] = (secant - slopes[:-1]) / dx - t
        coefficients[2] = slopes[:-1]
        coefficients[3] = flat[:-1]
        self.x: FloatArray = knots
        self.c: FloatArray = coefficients.reshape((4, n - 1) + values.shape[1:])
        # Piece-major copy: one contiguous gather of the 4 k coefficients per evaluation point.
        self._pieces = np.ascontiguousarray(coefficients.transpose(1, 0, 2))
        if flat.shape[1] == 1:
            self._pieces = self._pieces[:, :, 0]
        self._trailing = values.shape[1:]

    def __call__(self, xp: ArrayLike, nu: int = 0) -> FloatArray:
        """
        Evaluate the spline (or its ``nu``-th derivative) at ``xp``.

        Parameters
        ----------
        xp : array_like, any shape S
            Evaluation points (same unit as ``x``).
        nu : int
            Derivative order, 0 to 3.

        Returns
        -------
        float array of shape S + y.shape[1:]
            Spline values (or derivatives, per unit of ``x`` to the power ``nu``).

        """
        if nu not in (0, 1, 2, 3):
            raise ShapeError(f'CubicSpline: derivative order nu must be 0..3, got {nu!r}')
        points = np.asarray(xp, dtype=float)
        flat_points = points.ravel()
        index = np.searchsorted(self.x, flat_points, side='right') - 1
        np.clip(index, 0, self.x.shape[0] - 2, out=index)
        local = flat_points - np.take(self.x, index)
        pieces = np.take(self._pieces, index, axis=0)
        if pieces.ndim == 3:
            local = local[:, None]
        c = [pieces[:, power] for power in range(4)]
        if nu == 0:
            result = ((c[0] * local + c[1]) * local + c[2]) * local + c[3]
        elif nu == 1:
            result = (3.0 * c[0] * local + 2.0 * c[1]) * local + c[2]
        elif nu == 2:
            result = 6.0 * c[0] * local + 2.0 * c[1]
        else:
            result = 6.0 * c[0] + 0.0 * local
        return result.reshape(points.shape + self._trailing)


# --------------------------------------------------------------------------------------------
# Convolution
# --------------------------------------------------------------------------------------------

def fft_block_size(taps: int, outputs: int) -> int:
    """
    Power-of-two FFT length minimising the overlap-save cost for ``outputs`` valid samples.

    Parameters
    ----------
    taps : int
        Kernel length ``K`` (>= 1).
    outputs : int
        Number of valid output samples ``N - K + 1`` (>= 1).

    Returns
    -------
    int
        FFT length ``nfft`` (each block yields ``nfft - K + 1`` outputs).

    """
    best_size, best_cost = 0, math.inf
    size = 1 << max(1, math.ceil(math.log2(2 * taps)))
    largest = 1 << max(1, math.ceil(math.log2(outputs + taps - 1)))
    while True:
        hop = size - taps + 1
        cost = math.ceil(outputs / hop) * size * math.log2(size)
        if cost < best_cost:
            best_size, best_cost = size, cost
        if size >= largest:
            return best_size
        size *= 2


def oaconvolve_valid(a: ArrayLike, v: ArrayLike) -> FloatArray:
    """
    Return the valid part of the convolution of two 1-D arrays: ``np.convolve(a, v, 'valid')``.

    Same result as ``scipy.signal.oaconvolve(a, v, 'valid')`` for 1-D input: the arguments may
    come in either order, the output has ``max(N, K) - min(N, K) + 1`` samples. Long kernels go
    through an overlap-save ``numpy.fft`` (rounding of order ``eps * max|a| * sum|v|``, like
    scipy's), short ones through ``np.convolve``.

    Parameters
    ----------
    a : (N,) array_like
        Signal.
    v : (K,) array_like
        Kernel (not reversed: this is a convolution, not a correlation).

    Returns
    -------
    (max(N, K) - min(N, K) + 1,) float array
        ``out[j] = sum_k v[k] a[j + K - 1 - k]`` (with the longer argument as ``a``).

    Raises
    ------
    ShapeError
        An argument is not 1-D, is empty, or is complex.

    """
    signal = np.asarray(a)
    kernel = np.asarray(v)
    for name, array in (('a', signal), ('v', kernel)):
        if array.ndim != 1 or array.shape[0] == 0:
            raise ShapeError(f'oaconvolve_valid: {name} must be a non-empty 1-D array, got '
                             f'shape {array.shape}')
        if np.iscomplexobj(array):
            raise ShapeError(f'oaconvolve_valid: {name} must be real, got dtype {array.dtype}')
    signal = signal.astype(float)
    kernel = kernel.astype(float)
    if kernel.shape[0] > signal.shape[0]:
        signal, kernel = kernel, signal
    n, taps = signal.shape[0], kernel.shape[0]
    outputs = n - taps + 1
    if taps < DIRECT_CONVOLVE_MAX_TAPS or outputs < taps:
        return np.convolve(signal, kernel, 'valid')
    size = fft_block_size(taps, outputs)
    hop = size - taps + 1
    blocks = math.ceil(outputs / hop)
    padded = np.zeros(blocks * hop + taps - 1)
    padded[:n] = signal
    segments = np.lib.stride_tricks.sliding_window_view(padded, size)[::hop]
    spectrum = np.fft.rfft(segments, size, axis=1) * np.fft.rfft(kernel, size)
    circular = np.fft.irfft(spectrum, size, axis=1)
    return circular[:, taps - 1:].reshape(-1)[:outputs]


# --------------------------------------------------------------------------------------------
# Savitzky-Golay
# --------------------------------------------------------------------------------------------

def savgol_coeffs(window_length: int, polyorder: int, deriv: int = 0,
                  delta: float = 1.0) -> FloatArray:
    """
    Savitzky-Golay FIR coefficients, like ``scipy.signal.savgol_coeffs`` with ``use='conv'``.

    Least-squares fit of a degree-``polyorder`` polynomial over the window centred at
    ``(window_length - 1) / 2``, returned reversed for use in a convolution.

    Parameters
    ----------
    window_length : int
        Number of taps (>= 1; even lengths are centred between two samples, as in scipy).
    polyorder : int
        Polynomial degree, ``0 <= polyorder < window_length``.
    deriv : int
        Derivative order (0 = smoothing).
    delta : float
        Sample spacing, used for ``deriv > 0`` [unit of x].

    Returns
    -------
    (window_length,) float array
        Filter coefficients.

    Raises
    ------
    ShapeError
        Non-integer or out-of-range ``window_length``, ``polyorder`` or ``deriv``.

    """
    for name, value in (('window_length', window_length), ('polyorder', polyorder),
                        ('deriv', deriv)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ShapeError(f'savgol_coeffs: {name} must be an int, got {value!r}')
    if window_length < 1:
        raise ShapeError(f'savgol_coeffs: window_length must be >= 1, got {window_length}')
    if not 0 <= polyorder < window_length:
        raise ShapeError(f'savgol_coeffs: polyorder must be in [0, window_length) = '
                         f'[0, {window_length}), got {polyorder}')
    if deriv < 0:
        raise ShapeError(f'savgol_coeffs: deriv must be >= 0, got {deriv}')
    if deriv > polyorder:
        return np.zeros(window_length)
    half, remainder = divmod(window_length, 2)
    position = half - 0.5 if remainder == 0 else float(half)
    x = np.arange(-position, window_length - position, dtype=float)[::-1]
    design = x ** np.arange(polyorder + 1, dtype=float).reshape(-1, 1)
    target = np.zeros(polyorder + 1)
    target[deriv] = math.factorial(deriv) / delta ** deriv
    coefficients, _, _, _ = np.linalg.lstsq(design, target, rcond=None)
    return coefficients


# --------------------------------------------------------------------------------------------
# Running integral
# --------------------------------------------------------------------------------------------

def cumulative_trapezoid(values: ArrayLike, times: ArrayLike | None = None,
                         dx: float = 1.0) -> FloatArray:
    """
    Return the running trapezoid integral along axis 0, starting at 0.

    Parameters
    ----------
    values : array_like, shape (N, ...)
        Samples of the integrand.
    times : array_like, shape (N,), optional
        Sample times (increasing); without them the samples are ``dx`` apart.
    dx : float
        Sample spacing when ``times`` is not given.

    Returns
    -------
    numpy.ndarray, shape (N, ...)
        ``out[0] = 0``, ``out[k] = sum_{i < k} (values[i] + values[i + 1]) / 2 * step_i``.

    Raises
    ------
    ShapeError
        If ``times`` does not have one entry per sample.

    """
    y = np.asarray(values, dtype=np.float64)
    if times is None:
        steps = np.full(max(y.shape[0] - 1, 0), float(dx))
    else:
        t = np.asarray(times, dtype=np.float64)
        if t.shape != (y.shape[0],):
            raise ShapeError(f'times: expected shape ({y.shape[0]},), got {t.shape}')
        steps = np.diff(t)
    steps = steps.reshape((-1,) + (1,) * (y.ndim - 1))
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * steps, axis=0)
    return out
