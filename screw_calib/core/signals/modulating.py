"""
Modulating-function filters: one smooth compact kernel applied to both sides of a model.

The identification never differentiates a measured signal. Each model equation
``y(t) = X(t) theta`` is integrated against a kernel ``h`` that vanishes, with its first three
derivatives, at both ends of its support; a time derivative inside ``X`` is moved onto the
kernel by integration by parts::

    integral h(s) xdot(t + s) ds = - integral h'(s) x(t + s) ds

Filtered rows are kept on a decimated grid (the filtered signals are smooth), and the noise
correlation the kernel introduces between neighbouring rows is known exactly, which gives the
covariance of the least-squares estimate (``banded_gram``).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from screw_calib.core.errors import DataError
from screw_calib.core.kinematics import FloatArray


@dataclass(frozen=True)
class Kernel:
    """
    A sampled ``cos^4`` kernel and its first two derivatives, normalised to unit DC gain.

    Attributes
    ----------
    weights : numpy.ndarray, shape (L,)
        ``h(s_j) dt`` with ``sum(weights) == 1``.
    first_derivative : numpy.ndarray, shape (L,)
        ``h'(s_j) dt`` with the same normalisation [1/s].
    second_derivative : numpy.ndarray, shape (L,)
        ``h''(s_j) dt`` [1/s^2].
    dt_s : float
        Sample interval [s].
    stride : int
        Decimation of the filtered rows [samples].
    autocorrelation : numpy.ndarray, shape (M + 1,)
        ``sum_j w_j w_{j + m stride}`` for lags m = 0..M (M = the last lag with overlap).
    derivative_autocorrelation : numpy.ndarray, shape (M + 1,)
        The same for ``first_derivative`` [1/s^2].

    """

    weights: FloatArray
    first_derivative: FloatArray
    second_derivative: FloatArray
    dt_s: float
    stride: int
    autocorrelation: FloatArray
    derivative_autocorrelation: FloatArray

    @property
    def length(self) -> int:
        """Kernel support in samples."""
        return int(self.weights.size)

    @property
    def center_offset(self) -> float:
        """Offset of the kernel centre from its first sample [samples]."""
        return 0.5 * (self.weights.size - 1)


def make_kernel(width_s: float, dt_s: float, rows_per_width: int = 8) -> Kernel:
    """
    Build the ``cos^4(pi s / width)`` kernel on ``[-width/2, width/2]`` sampled every ``dt_s``.

    Parameters
    ----------
    width_s : float
        Support of the kernel [s].
    dt_s : float
        Sample interval of the signals it filters [s].
    rows_per_width : int
        Filtered rows kept per kernel width (decimation ``stride = L // rows_per_width``).

    Returns
    -------
    Kernel

    """
    length = int(round(width_s / dt_s)) | 1
    if length < 9:
        raise DataError(f'kernel_width_s: expected at least 9 samples at dt {dt_s:.3g} s, '
                        f'got {length} (width {width_s} s)')
    half = 0.5 * (length - 1) * dt_s
    width = 2.0 * half + dt_s        # the kernel and its derivatives vanish at +-width/2
    s = np.linspace(-half, half, length)
    phase = math.pi * s / width
    c = np.cos(phase)
    sn = np.sin(phase)
    k = math.pi / width
    h = c ** 4
    h1 = -4.0 * k * c ** 3 * sn
    h2 = k * k * (12.0 * c ** 2 * sn ** 2 - 4.0 * c ** 4)
    norm = float(h.sum())
    weights = h / norm
    stride = max(1, length // rows_per_width)
    lags = np.arange(0, length, stride)
    auto = np.array([float(weights[:length - m] @ weights[m:]) for m in lags])
    d1 = h1 / norm
    auto_d1 = np.array([float(d1[:length - m] @ d1[m:]) for m in lags])
    return Kernel(weights=weights, first_derivative=d1, second_derivative=h2 / norm,
                  dt_s=dt_s, stride=stride, autocorrelation=auto,
                  derivative_autocorrelation=auto_d1)


def filter_rows(signal: FloatArray, taps: FloatArray, stride: int) -> FloatArray:
    """
    Correlate a signal with ``taps`` and keep every ``stride``-th full-overlap output.

    Parameters
    ----------
    signal : numpy.ndarray, shape (N,) or (N, c)
        Uniformly sampled signal.
    taps : numpy.ndarray, shape (L,)
        Kernel weights (``Kernel.weights`` or a derivative).
    stride : int
        Decimation.

    Returns
    -------
    numpy.ndarray, shape (K,) or (K, c)
        ``out[k] = sum_j taps[j] signal[k * stride + j]``; K = ``(N - L) // stride + 1``.

    """
    x = np.asarray(signal, dtype=np.float64)
    length = taps.size
    if x.shape[0] < length:
        shape = (0,) + x.shape[1:]
        return np.zeros(shape)
    view = sliding_window_view(x, length, axis=0)[::stride]
    return view @ taps


def row_centers(count: int, kernel: Kernel) -> FloatArray:
    """Sample index (fractional) of the centre of each filtered row, shape (count,)."""
    return np.arange(count) * kernel.stride + kernel.center_offset


def banded_gram(blocks: FloatArray, kernel: Kernel,
                autocorrelation: FloatArray | None = None) -> FloatArray:
    """
    ``sum_{k,l} X_k^T rho(k - l) X_l`` for rows whose noise correlation is the kernel's.

    Parameters
    ----------
    blocks : numpy.ndarray, shape (K, m, p)
        Regressor blocks, one per filtered row (m equations, p unknowns).
    kernel : Kernel
        Provides the normalised autocorrelation at multiples of the stride.
    autocorrelation : numpy.ndarray, optional
        Use this correlation instead (e.g. ``kernel.derivative_autocorrelation`` for white
        noise filtered by the kernel's derivative).

    Returns
    -------
    numpy.ndarray, shape (p, p)
        The middle matrix of the sandwich covariance, per unit white-noise variance.

    """
    count = blocks.shape[0]
    p = blocks.shape[2]
    flat = blocks.reshape(count * blocks.shape[1], p) if count else np.zeros((0, p))
    rho = kernel.autocorrelation if autocorrelation is None else autocorrelation
    gram = rho[0] * (flat.T @ flat)
    for m in range(1, rho.size):
        if m >= count:
            break
        a = blocks[:-m].reshape(-1, p)
        b = blocks[m:].reshape(-1, p)
        cross = a.T @ b
        gram += rho[m] * (cross + cross.T)
    return gram
