"""
The IMU's white-noise level at rest, measured just above the fit's band.

The fit residuals (``JointFit.residual_rms``, ``gyro_residual_rms``) are white-noise
equivalents per sample of what passes the modulating kernel (below about ``3 / width``, 15 Hz
for the default 0.2 s). A sample-to-sample difference at rest (``prepare.rest_statistics``)
measures the noise near the Nyquist frequency instead, where an IMU's internal digital
low-pass has taken most of it away: behind the consumer profile's 50 Hz accelerometer and
100 Hz gyro filters at 1 kHz, a clean recording's residuals read 7-8 and 4-5 times that
noise. The noise the kernel passes at rest (``accuracy.band_noise``) has no such bias, but a
steady vibration in the kernel's band (a 5 Hz wobble) counts there as noise too.

``rest_noise_floor`` measures the noise next to the fit's band instead: Welch spectra of the
rest phases in segments one kernel width long (Blackman-Harris window, mean and slope
removed), averaged over the segments and the three axes, and the median over the bins from
``FLOOR_FIRST_BIN`` to ``FLOOR_LAST_BIN`` (15-45 Hz for the default kernel). The median
ignores a narrow tone, the band lies below the corner of common IMU filters, and white noise
of variance ``s^2`` per sample reads ``s`` at every rate.

The spectrum is ``scipy.signal.welch``'s (to 1e-9, ``test_noise_floor.py``), written with numpy:
``identify`` imports no scipy module, and ``scipy.signal`` alone would add its import time to
every start (``benchmarks/bench_signal_tools.py`` measures it).
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.identification.prepare import PreparedRecording
from screw_calib.core.signals import Kernel

#: First and last spectral bin (in ``1 / kernel width``) of the noise floor: the kernel's
#: response has its first zero at bin 3.
FLOOR_FIRST_BIN = 3
FLOOR_LAST_BIN = 9
#: Fewest rest segments of a kernel width for a noise floor (NaN below).
MIN_FLOOR_SEGMENTS = 4
#: 4-term Blackman-Harris window: sidelobes 92 dB down, so a strong tone below the band
#: leaks only into the 4 bins beside it.
BLACKMAN_HARRIS = (0.35875, 0.48829, 0.14128, 0.01168)
#: A floor below this share of the largest reading at rest is round-off: reported as 0 (a
#: noise-free simulation, whose sample-to-sample difference at rest is 0 as well).
ROUNDOFF_SHARE = 1e-12


def rest_spans(prep: PreparedRecording, min_length: int) -> list[tuple[int, int]]:
    """IMU index ranges ``[a, b)`` of the valid rest samples at least ``min_length`` long."""
    rest = prep.imu_rest & prep.valid
    change = np.diff(rest.astype(np.int8), prepend=0, append=0)
    return [(int(a), int(b)) for a, b in zip(np.flatnonzero(change == 1),
                                             np.flatnonzero(change == -1))
            if b - a >= min_length]


def blackman_harris(length: int) -> np.ndarray:
    """Return the periodic 4-term Blackman-Harris window of ``length`` samples."""
    phase = 2.0 * math.pi * np.arange(length) / length
    return sum(((-1) ** k) * c * np.cos(k * phase) for k, c in enumerate(BLACKMAN_HARRIS))


def rest_noise_floor(prep: PreparedRecording, kernel: Kernel) -> tuple[float, float]:
    """
    Return the gyro and accelerometer white-noise levels per sample at rest, from the spectrum.

    Parameters
    ----------
    prep : PreparedRecording
        The recording as the fit sees it (after any sensor-term correction).
    kernel : Kernel
        The fit's modulating kernel (its length sets the segments and the band).

    Returns
    -------
    gyro_noise : float
        [rad/s] per sample; 0 below round-off (``ROUNDOFF_SHARE``), NaN with fewer than
        ``MIN_FLOOR_SEGMENTS`` rest segments.
    accel_noise : float
        [m/s^2] per sample; NaN likewise.

    """
    length = int(kernel.length)
    window = blackman_harris(length)
    ramp = np.arange(length) - 0.5 * (length - 1)
    starts = [s for a, b in rest_spans(prep, length)
              for s in range(a, b - length + 1, max(1, length // 2))]
    last = min(FLOOR_LAST_BIN, length // 2 - 1)
    if len(starts) < MIN_FLOOR_SEGMENTS or last < FLOOR_FIRST_BIN:
        return math.nan, math.nan
    levels = []
    for data in (prep.recording.gyro, prep.recording.accel):
        power = np.zeros(length // 2 + 1)
        for start in starts:
            x = data[start:start + length]
            x = x - x.mean(axis=0) - np.outer(ramp, ramp @ x) / float(ramp @ ramp)
            power += np.sum(np.abs(np.fft.rfft(x * window[:, None], axis=0)) ** 2, axis=1)
        # White noise of unit variance gives sum(window^2) in every bin away from 0.
        power /= 3.0 * len(starts) * float(window @ window)
        level = math.sqrt(float(np.median(power[FLOOR_FIRST_BIN:last + 1])))
        largest = max(float(np.max(np.abs(data[start:start + length]))) for start in starts)
        levels.append(level if level > ROUNDOFF_SHARE * largest else 0.0)
    return levels[0], levels[1]
