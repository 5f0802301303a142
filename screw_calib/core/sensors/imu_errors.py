"""
Datasheet error terms of a MEMS IMU, applied to ideal gyro and accelerometer signals.

Every term is a field of ``ImuErrorModel`` with an ideal default, grouped by ``IMU_TERMS`` so
that ``only`` / ``without`` switch terms on and off one at a time. Random draws of fixed
errors (scale, cross-axis, biases) are made once by whoever builds the model (seeded profiles
in ``core.simulation.profiles``); ``apply`` and ``stamps`` take a generator for the random
processes (noise, random walk, jitter, drops), so one seed gives one recording.

Signal order inside the sensor: axis errors (scale, cross-axis, gyro triad rotation), gyro
g-sensitivity, biases (constant, warm-up drift, random walk), white noise, the internal digital
low-pass filter, range saturation, output quantisation; then on the way to the host: IMU clock
rate error, receipt-time stamp jitter, dropped and NaN samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import (
    as_nonnegative, as_vector, FloatArray, matrix_from_rotation_vector)

#: Term name -> the ``ImuErrorModel`` fields it switches.
IMU_TERMS = {
    'scale': ('gyro_scale', 'accel_scale'),
    'cross_axis': ('gyro_cross_axis', 'accel_cross_axis'),
    'triad_rotation': ('gyro_triad_rotation_rad',),
    'g_sensitivity': ('gyro_g_sensitivity',),
    'bias': ('gyro_bias', 'accel_bias'),
    'bias_drift': ('gyro_warmup_drift', 'accel_warmup_drift'),
    'bias_random_walk': ('gyro_bias_random_walk', 'accel_bias_random_walk'),
    'noise': ('gyro_noise_density', 'accel_noise_density'),
    'lowpass': ('gyro_lowpass_hz', 'accel_lowpass_hz'),
    'saturation': ('gyro_range', 'accel_range'),
    'quantisation': ('gyro_resolution', 'accel_resolution'),
    'clock_rate': ('clock_rate_error_ppm',),
    'stamp_jitter': ('stamp_jitter_s',),
    'dropped': ('drop_fraction',),
    'nan': ('nan_fraction',),
}
_VECTORS = ('gyro_scale', 'accel_scale', 'gyro_triad_rotation_rad', 'gyro_bias', 'accel_bias',
            'gyro_warmup_drift', 'accel_warmup_drift')
_MATRICES = ('gyro_cross_axis', 'accel_cross_axis', 'gyro_g_sensitivity')


def _zeros3() -> FloatArray:
    return np.zeros(3)


def _zeros33() -> FloatArray:
    return np.zeros((3, 3))


class SwitchableTerms:
    """
    ``only`` / ``without`` / ``active_terms`` for a frozen dataclass of error terms.

    A subclass sets ``TERMS`` (term name -> its field names); its no-argument construction is
    the error-free model, and switching a term off resets its fields to that model's values.
    """

    TERMS: dict[str, tuple[str, ...]] = {}

    def only(self, *terms: str) -> Any:
        """Return a copy with only the named terms kept (every other term error-free)."""
        return self._switched(set(self.TERMS) - set(self._checked(terms)))

    def without(self, *terms: str) -> Any:
        """Return a copy with the named terms error-free."""
        return self._switched(set(self._checked(terms)))

    @property
    def active_terms(self) -> tuple[str, ...]:
        """Return the terms that differ from the error-free model, in ``TERMS`` order."""
        ideal = type(self)()
        return tuple(term for term, names in self.TERMS.items() if any(
            not np.array_equal(getattr(self, n), getattr(ideal, n)) for n in names))

    def _checked(self, terms: tuple[str, ...]) -> tuple[str, ...]:
        unknown = [t for t in terms if t not in self.TERMS]
        if unknown:
            raise ShapeError(f'terms: expected names from {sorted(self.TERMS)}, got {unknown}')
        return terms

    def _switched(self, off: set[str]) -> Any:
        ideal = type(self)()
        changes = {name: getattr(ideal, name) for term in off for name in self.TERMS[term]}
        kept = ', '.join(term for term in self.TERMS if term not in off)
        label = self.name if not off else f'{self.name} ({kept or "none"})'
        return replace(self, name=label, **changes)


@dataclass(frozen=True)
class ImuErrorModel(SwitchableTerms):
    """
    The error terms of one IMU (defaults: an ideal IMU).

    Attributes
    ----------
    gyro_scale, accel_scale : numpy.ndarray, shape (3,)
        Per-axis scale error (fraction: 0.01 reads 1 % high).
    gyro_cross_axis, accel_cross_axis : numpy.ndarray, shape (3, 3)
        Cross-axis sensitivity (fraction; off-diagonal entries used): axis i reads
        ``c_ij`` of the input along axis j (non-orthogonal sensing axes).
    gyro_triad_rotation_rad : numpy.ndarray, shape (3,)
        Rotation vector of the gyro triad against the accelerometer triad [rad]; the
        accelerometer triad is the IMU frame.
    gyro_g_sensitivity : numpy.ndarray, shape (3, 3)
        Gyro output per specific force [(rad/s) / (m/s^2)].
    gyro_bias, accel_bias : numpy.ndarray, shape (3,)
        Constant offsets [rad/s], [m/s^2].
    gyro_warmup_drift, accel_warmup_drift : numpy.ndarray, shape (3,)
        Bias change during warm-up, ``d (1 - exp(-t / warmup_time_constant_s))``.
    warmup_time_constant_s : float
        Warm-up time constant [s].
    gyro_bias_random_walk : float
        Rate random walk [rad/s^2/sqrt(Hz)] (Allan deviation slope +1/2).
    accel_bias_random_walk : float
        Acceleration random walk [m/s^3/sqrt(Hz)].
    gyro_noise_density, accel_noise_density : float
        White noise [rad/s/sqrt(Hz)], [m/s^2/sqrt(Hz)]; per-sample std ``density sqrt(rate)``
        (the convention of ``core.simulation``).
    gyro_lowpass_hz, accel_lowpass_hz : float
        Corner of the internal first-order digital low-pass (bilinear; 0 = none): it delays
        slow signals by ``1 / (2 pi fc)``.
    gyro_range, accel_range : float
        Full scale [rad/s], [m/s^2]: outputs clip to +-range (inf = none).
    gyro_resolution, accel_resolution : float
        Output LSB [rad/s], [m/s^2] (0 = none).
    clock_rate_error_ppm : float
        The IMU clock runs fast by this against the host: stamps stretch by ``1 + ppm 1e-6``.
    stamp_jitter_s : float
        Receipt-time stamps: each is late by ``|N(0, jitter)|`` [s], in arrival order.
    drop_fraction : float
        Fraction of samples never delivered.
    nan_fraction : float
        Fraction of samples delivered as NaN rows.
    name : str
        Label for reports.

    """

    gyro_scale: FloatArray = field(default_factory=_zeros3)
    accel_scale: FloatArray = field(default_factory=_zeros3)
    gyro_cross_axis: FloatArray = field(default_factory=_zeros33)
    accel_cross_axis: FloatArray = field(default_factory=_zeros33)
    gyro_triad_rotation_rad: FloatArray = field(default_factory=_zeros3)
    gyro_g_sensitivity: FloatArray = field(default_factory=_zeros33)
    gyro_bias: FloatArray = field(default_factory=_zeros3)
    accel_bias: FloatArray = field(default_factory=_zeros3)
    gyro_warmup_drift: FloatArray = field(default_factory=_zeros3)
    accel_warmup_drift: FloatArray = field(default_factory=_zeros3)
    warmup_time_constant_s: float = 60.0
    gyro_bias_random_walk: float = 0.0
    accel_bias_random_walk: float = 0.0
    gyro_noise_density: float = 0.0
    accel_noise_density: float = 0.0
    gyro_lowpass_hz: float = 0.0
    accel_lowpass_hz: float = 0.0
    gyro_range: float = math.inf
    accel_range: float = math.inf
    gyro_resolution: float = 0.0
    accel_resolution: float = 0.0
    clock_rate_error_ppm: float = 0.0
    stamp_jitter_s: float = 0.0
    drop_fraction: float = 0.0
    nan_fraction: float = 0.0
    name: str = 'ideal'
    TERMS = IMU_TERMS

    def __post_init__(self) -> None:
        """Validate shapes and ranges; freeze the arrays."""
        for label in _VECTORS:
            vector = as_vector(getattr(self, label), 3, f'ImuErrorModel.{label}')
            vector.setflags(write=False)
            object.__setattr__(self, label, vector)
        for label in _MATRICES:
            matrix = np.array(getattr(self, label), dtype=np.float64)
            if matrix.shape != (3, 3) or not np.isfinite(matrix).all():
                raise ShapeError(f'ImuErrorModel.{label}: expected a finite (3, 3) matrix, '
                                 f'got shape {matrix.shape}')
            matrix.setflags(write=False)
            object.__setattr__(self, label, matrix)
        for label in ('warmup_time_constant_s', 'gyro_range', 'accel_range'):
            value = float(getattr(self, label))
            if not value > 0.0:
                raise ShapeError(f'ImuErrorModel.{label}: expected a number > 0, got {value!r}')
            object.__setattr__(self, label, value)
        for label in ('gyro_bias_random_walk', 'accel_bias_random_walk', 'gyro_noise_density',
                      'accel_noise_density', 'gyro_lowpass_hz', 'accel_lowpass_hz',
                      'gyro_resolution', 'accel_resolution', 'stamp_jitter_s'):
            object.__setattr__(self, label, as_nonnegative(getattr(self, label),
                                                           f'ImuErrorModel.{label}'))
        for label in ('drop_fraction', 'nan_fraction'):
            value = float(getattr(self, label))
            if not 0.0 <= value < 0.5:
                raise ShapeError(f'ImuErrorModel.{label}: expected a fraction in [0, 0.5), '
                                 f'got {value!r}')
            object.__setattr__(self, label, value)
        ppm = float(self.clock_rate_error_ppm)
        if not (math.isfinite(ppm) and abs(ppm) < 1e5):
            raise ShapeError(f'ImuErrorModel.clock_rate_error_ppm: expected |ppm| < 1e5, '
                             f'got {ppm!r}')
        object.__setattr__(self, 'clock_rate_error_ppm', ppm)

    def gyro_matrix(self) -> FloatArray:
        """``(I + diag(scale) + cross) R_ga^T``: true rate in the accel frame -> gyro output."""
        rotation = matrix_from_rotation_vector(self.gyro_triad_rotation_rad)
        return _triad(self.gyro_scale, self.gyro_cross_axis) @ rotation.T

    def accel_matrix(self) -> FloatArray:
        """``I + diag(scale) + cross``: true specific force -> accelerometer output."""
        return _triad(self.accel_scale, self.accel_cross_axis)

    def sensing_frame_rotation(self) -> FloatArray:
        """
        Return the rotation from the case to the accelerometer's nearest orthonormal axes.

        The polar factor ``U V^T`` of ``accel_matrix() = U S V^T``: the frame an identification
        on this IMU's output works in; ``accel_matrix() @ R^T`` is symmetric. Shape (3, 3).
        """
        u, _, vt = np.linalg.svd(self.accel_matrix())
        return u @ vt

    def apply(self, gyro: ArrayLike, accel: ArrayLike, rate_hz: float,
              rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """
        Sensor outputs for ideal signals sampled uniformly at ``rate_hz`` (before the link).

        Parameters
        ----------
        gyro, accel : array_like, shape (N, 3)
            Ideal angular rate [rad/s] and specific force [m/s^2], accelerometer frame.
        rate_hz : float
            Sample rate [Hz] (noise, random walk, drift and filter use it).
        rng : numpy.random.Generator
            Source of the noise and random walks.

        Returns
        -------
        gyro, accel : numpy.ndarray, shape (N, 3)

        """
        return ImuErrorStream(self, rate_hz, rng).apply(gyro, accel)

    def deliver(self, times_s: ArrayLike, rng: np.random.Generator
                ) -> tuple[FloatArray, NDArray[np.bool_], NDArray[np.bool_]]:
        """
        Host stamps of samples taken at true times, and which arrive (and which as NaN).

        Parameters
        ----------
        times_s : array_like, shape (N,)
            True sample times [s], increasing.
        rng : numpy.random.Generator
            Source of the jitter and of the dropped / NaN choice.

        Returns
        -------
        stamps_s : numpy.ndarray, shape (N,)
            ``t (1 + ppm 1e-6)`` plus the receipt delay, strictly increasing (arrival order).
        delivered : numpy.ndarray of bool, shape (N,)
            False for dropped samples.
        nan : numpy.ndarray of bool, shape (N,)
            True for samples delivered as NaN rows.

        """
        return ImuErrorStream(self, 1.0, rng).deliver(times_s)


class ImuErrorStream:
    """
    ``ImuErrorModel`` applied chunk by chunk to one continuous stream (the mock arm's batches).

    Keeps what carries over between chunks: the sample count (warm-up drift), the random-walk
    biases, the low-pass filter states, and the last delivered stamp (arrival order).

    Parameters
    ----------
    model : ImuErrorModel
        The error terms.
    rate_hz : float
        Sample rate of the stream [Hz].
    rng : numpy.random.Generator
        Source of every random process of the stream.

    """

    def __init__(self, model: ImuErrorModel, rate_hz: float, rng: np.random.Generator) -> None:
        """Start a stream at sample 0 with the filters at rest on the first sample."""
        rate = float(rate_hz)
        if not (math.isfinite(rate) and rate > 0.0):
            raise ShapeError(f'rate_hz: expected a finite number > 0, got {rate_hz!r}')
        self.model = model
        self.rate_hz = rate
        self.rng = rng
        self._samples = 0
        self._walks = [np.zeros(3), np.zeros(3)]
        self._filters = [FirstOrderLowpass(model.gyro_lowpass_hz, rate),
                         FirstOrderLowpass(model.accel_lowpass_hz, rate)]
        self._last_stamp = -math.inf

    def apply(self, gyro: ArrayLike, accel: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Sensor outputs of the next chunk of ideal samples, shapes (N, 3) (see the model)."""
        model = self.model
        gyro = np.asarray(gyro, dtype=np.float64)
        accel = np.asarray(accel, dtype=np.float64)
        if gyro.ndim != 2 or gyro.shape[1] != 3 or accel.shape != gyro.shape:
            raise ShapeError(f'gyro, accel: expected two arrays of shape (N, 3), got '
                             f'{gyro.shape} and {accel.shape}')
        count = gyro.shape[0]
        times = (self._samples + np.arange(count)) / self.rate_hz
        self._samples += count
        out_gyro = gyro @ model.gyro_matrix().T + accel @ model.gyro_g_sensitivity.T
        out_accel = accel @ model.accel_matrix().T
        warmup = (1.0 - np.exp(-times / model.warmup_time_constant_s))[:, None]
        out_gyro += model.gyro_bias + warmup * model.gyro_warmup_drift
        out_accel += model.accel_bias + warmup * model.accel_warmup_drift
        root = math.sqrt(self.rate_hz)
        outputs = []
        for index, (out, walk, density, full_scale, lsb) in enumerate((
                (out_gyro, model.gyro_bias_random_walk, model.gyro_noise_density,
                 model.gyro_range, model.gyro_resolution),
                (out_accel, model.accel_bias_random_walk, model.accel_noise_density,
                 model.accel_range, model.accel_resolution))):
            if walk > 0.0 and count:
                steps = np.cumsum(self.rng.standard_normal((count, 3)) * walk / root, axis=0)
                out += self._walks[index] + steps
                self._walks[index] = self._walks[index] + steps[-1]
            if density > 0.0:
                out += self.rng.standard_normal((count, 3)) * density * root
            out = self._filters[index](out)
            np.clip(out, -full_scale, full_scale, out=out)
            if lsb > 0.0:
                np.round(out / lsb, out=out)
                out *= lsb
            outputs.append(out)
        return outputs[0], outputs[1]

    def deliver(self, times_s: ArrayLike) -> tuple[FloatArray, NDArray[np.bool_],
                                                   NDArray[np.bool_]]:
        """Host stamps, delivered and NaN masks of the next chunk (see ``ImuErrorModel``)."""
        model = self.model
        times = np.asarray(times_s, dtype=np.float64)
        count = times.size
        stamps = times * (1.0 + 1e-6 * model.clock_rate_error_ppm)
        if model.stamp_jitter_s > 0.0 and count:
            stamps = stamps + np.abs(self.rng.standard_normal(count)) * model.stamp_jitter_s
            # Arrival order: a packet never overtakes the one before it (1 ns apart at least).
            step = 1e-9 * np.arange(1, count + 1)
            stamps = np.maximum.accumulate(np.maximum(stamps - step, self._last_stamp)) + step
        delivered = np.ones(count, dtype=bool)
        nan = np.zeros(count, dtype=bool)
        if model.drop_fraction > 0.0:
            delivered &= self.rng.random(count) >= model.drop_fraction
        if model.nan_fraction > 0.0:
            nan = delivered & (self.rng.random(count) < model.nan_fraction)
        if count:
            self._last_stamp = float(stamps[-1])
        return stamps, delivered, nan


def _triad(scale: FloatArray, cross_axis: FloatArray) -> FloatArray:
    off_diagonal = cross_axis - np.diag(np.diag(cross_axis))
    return np.eye(3) + np.diag(scale) + off_diagonal


class FirstOrderLowpass:
    """
    First-order digital low-pass (bilinear transform of ``1 / (1 + s / (2 pi fc))``), stateful.

    Starts at rest on the first sample it sees. Slow signals are delayed by ``1 / (2 pi fc)``;
    the corner is pre-warped so the -3 dB point sits at ``fc`` (kept below 0.45 ``rate_hz``).
    A corner of 0 passes samples through unchanged.

    Parameters
    ----------
    corner_hz : float
        Corner frequency [Hz]; 0 = none.
    rate_hz : float
        Sample rate [Hz].

    """

    def __init__(self, corner_hz: float, rate_hz: float) -> None:
        """Compute the coefficients; the state is set by the first chunk."""
        self.enabled = corner_hz > 0.0
        corner = min(float(corner_hz), 0.45 * rate_hz)
        warped = math.tan(math.pi * corner / rate_hz)
        b0 = warped / (1.0 + warped)
        self._b = np.array([b0, b0])
        self._a = np.array([1.0, (warped - 1.0) / (1.0 + warped)])
        self._state: FloatArray | None = None

    def __call__(self, signal: ArrayLike) -> FloatArray:
        """Filter the next chunk, shape (N, ...) along axis 0 (a new array)."""
        from scipy.signal import lfilter, lfilter_zi

        values = np.array(signal, dtype=np.float64)
        if not self.enabled or values.shape[0] == 0:
            return values
        if self._state is None:
            self._state = lfilter_zi(self._b, self._a).reshape(
                (1,) + (1,) * (values.ndim - 1)) * values[:1]
        filtered, self._state = lfilter(self._b, self._a, values, axis=0, zi=self._state)
        return filtered


def first_order_lowpass(signal: ArrayLike, corner_hz: float, rate_hz: float) -> FloatArray:
    """
    Filter a whole signal with a fresh ``FirstOrderLowpass``, shape (N, ...) along axis 0.

    Parameters
    ----------
    signal : array_like, shape (N, ...)
        Samples along axis 0.
    corner_hz : float
        Corner frequency [Hz]; 0 returns a copy.
    rate_hz : float
        Sample rate [Hz].

    Returns
    -------
    numpy.ndarray, shape (N, ...)

    """
    return FirstOrderLowpass(corner_hz, rate_hz)(signal)
