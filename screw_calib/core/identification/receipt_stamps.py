"""
Receipt-time IMU stamps of a queued stream: back onto the sensor's sample clock.

A host that stamps each IMU message when it arrives (a wireless link, a USB driver that
buffers) stamps a sample ``t_i = tau_i + L_i``: its sample time ``tau_i`` plus a delay
``L_i >= L_min``. A sensor samples at its own fixed period ``T``, so no sample was taken later
than one period before the next, whenever that arrived: ``tau_i <= t_j - (j - i) T`` for every
later ``j`` (dropped samples only widen the true spacing, so the bound holds with them). The
smallest of these bounds, the stream's lower envelope ``min_j (t_j - (j - i) T)``, is the
sample time up to the constant ``L_min`` (which the engine's lag takes up).

When a queue flushes, hundreds of samples taken over seconds arrive within a fraction of that
time: their stamps compress the motion (a joint's start read several times faster than it
was). The flush is a burst, ``BURST_STEPS`` or more consecutive steps under half the median
step, and leaves samples many periods above the envelope; then every stamp is moved onto it.
Other streams keep their stamps: receipt jitter of a few periods (short steps come one or two
at a time), and samples taken at irregular times and stamped where they were taken, whose
steps wander about their mean and can stray far from any envelope of a fixed period.

The period is the median over the stream of the mean step across ``PERIOD_STEPS`` samples
(``stream_period``; on the real recordings within 0.5 % of the cycle time the sensors
report). Dropped samples do not break the bound (they only widen
the true spacing); an error of the period moves a queued sample by that error times the
samples until the queue has caught up.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from screw_calib.core.constants import NS_PER_S
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import Recording

#: A sample more than this many periods above the lower envelope was queued: the stream's
#: stamps are receipt times and are moved onto the envelope.
BACKLOG_PERIODS = 5.0
#: Steps per window of the period estimate.
PERIOD_STEPS = 50
#: Consecutive steps under half the median step that make a burst: a queue flushing (the real
#: recordings' first seconds hold 78-278; jittered and irregular streams 2-4).
BURST_STEPS = 20
#: Fewest stamps for a period estimate.
MIN_STAMPS = 8


@dataclass(frozen=True)
class ReceiptCorrection:
    """
    What ``correct_receipt_stamps`` did to a stream's stamps.

    Attributes
    ----------
    times_s : numpy.ndarray, shape (N,)
        Corrected sample times [s], on the time base of the input (the first can be negative:
        the first sample was taken before it arrived).
    period_s : float
        Estimated sample period of the sensor [s] (``stream_period``).
    burst : int
        Longest run of steps under half the median step (``BURST_STEPS`` or more).
    queued : int
        Samples stamped more than ``BACKLOG_PERIODS`` periods after the envelope.
    largest_delay_s : float
        Largest stamp change [s].

    """

    times_s: FloatArray
    period_s: float
    burst: int
    queued: int
    largest_delay_s: float

    def describe(self) -> str:
        """One warning line: how many samples, by how much, at what period."""
        return (f'IMU stamps read as receipt times: a queue flushed ({self.burst} samples in a '
                f'burst), {self.queued} samples arrived more than {BACKLOG_PERIODS:g} sample '
                f'periods ({self.period_s * 1e3:.3f} ms) after they were taken, up to '
                f"{self.largest_delay_s:.3f} s; every stamp moved onto the stream's lower "
                'envelope')


def stream_period(times_s: FloatArray) -> float:
    """
    Sample period of a stream from its stamps [s]: the median mean step over windows.

    Windows of ``PERIOD_STEPS`` steps (fewer on a short stream); their median is set by the
    stream's steady part: a burst's windows are too few to move it far (a 3 s queue in 23 s
    of 86.6 Hz samples, 0.1 % down) and so are those with a dropped sample (1 % dropped,
    0.1 % up).

    Parameters
    ----------
    times_s : numpy.ndarray, shape (N,)
        Increasing stamps [s], N >= 2.

    """
    t = np.asarray(times_s, dtype=np.float64)
    steps = min(PERIOD_STEPS, max(1, (t.size - 1) // 4))
    return float(np.median((t[steps:] - t[:-steps]) / steps))


def lower_envelope(times_s: FloatArray, period_s: float) -> FloatArray:
    """
    Return ``min_{j >= i} (t_j - (j - i) period)`` for every sample ``i``, shape (N,) [s].

    The latest time each sample can have been taken at, given that the next ones were taken
    ``period_s`` apart at least and none before it arrived.
    """
    t = np.asarray(times_s, dtype=np.float64)
    steps = np.arange(t.size) * period_s
    return steps + np.minimum.accumulate((t - steps)[::-1])[::-1]


def longest_run(mask: np.ndarray) -> int:
    """Length of the longest run of True in a boolean array."""
    padded = np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])
    edges = np.flatnonzero(np.diff(padded))
    return int(np.max(edges[1::2] - edges[::2])) if edges.size else 0


def correct_receipt_stamps(times_s: FloatArray) -> ReceiptCorrection | None:
    """
    Move the stamps of a queued stream onto its sample clock, or None when none was queued.

    Parameters
    ----------
    times_s : numpy.ndarray, shape (N,)
        Increasing IMU stamps [s] (any origin).

    Returns
    -------
    ReceiptCorrection or None
        The corrected times, when the stream holds a burst and some sample lies more than
        ``BACKLOG_PERIODS`` periods above the lower envelope; None otherwise (the stamps stay
        as they are).

    """
    t = np.asarray(times_s, dtype=np.float64)
    if t.size < MIN_STAMPS:
        return None
    steps = np.diff(t)
    median_step = float(np.median(steps))
    if not median_step > 0.0:
        return None
    burst = longest_run(steps < 0.5 * median_step)
    if burst < BURST_STEPS:
        return None
    period = stream_period(t)
    if not period > 0.0:
        return None
    envelope = lower_envelope(t, period)
    delay = t - envelope
    queued = int(np.count_nonzero(delay > BACKLOG_PERIODS * period))
    if queued == 0:
        return None
    return ReceiptCorrection(times_s=envelope, period_s=period, burst=burst, queued=queued,
                             largest_delay_s=float(delay.max()))


def on_sample_clock(recording: Recording) -> tuple[Recording, ReceiptCorrection | None]:
    """
    Return the recording with its IMU stamps on the sensor's sample clock, and the correction.

    Every later step (the IMU pass, the grid, the fits, the verification) then reads one time
    base. The first stamp can move back: the first sample was taken before it arrived.

    Parameters
    ----------
    recording : Recording
        As screened (increasing IMU stamps).

    Returns
    -------
    recording : Recording
        The input when ``correct_receipt_stamps`` finds no queue, else a copy with the
        corrected stamps [ns] (samples and encoder data untouched).
    correction : ReceiptCorrection or None
        What was done (``describe`` gives the warning), or None.

    """
    correction = correct_receipt_stamps(recording.imu_time)
    if correction is None:
        return recording, None
    stamps = int(recording.imu_stamp_ns[0]) \
        + np.round(correction.times_s * NS_PER_S).astype(np.int64)
    return replace(recording, imu_stamp_ns=stamps), correction
