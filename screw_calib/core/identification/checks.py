"""
Checks of a calibration ``Recording`` for faults the engine does not detect or misnames.

Each check is a pure function of the recording (numpy only) returning ``DataIssue`` objects; it
never modifies data. ``check_recording`` runs them all; ``raise_for_errors`` turns the
error-severity issues into one ``DataError``. ``identify_recording`` runs them
first (both methods) and appends the warnings to the result's warnings, so the offline
``identify`` command, ``calibrate`` and the live pipeline all get them.

Checks
------
- ``check_stream_alignment`` (error): the IMU and JointState stamps cover different times
  (different clocks), or one stream's stamps jump forward by seconds (a clock jump: every later
  sample would be paired with the wrong encoder reading). Without it the engine reports a
  misleading encoder-scale error.
- ``check_stream_gaps`` (warning): steps longer than ``GAP_PERIODS`` median sample periods on
  one stream (dropped messages, a stalled driver), one warning per stream with the count and the
  longest. The only gap check of the package: the identification leaves the IMU samples of
  such a gap out of the fit (``GAP_PERIODS`` is that limit too) without warning again; shorter
  steps (isolated dropped samples) are interpolated across. More than ``MAX_DROPPED_FRACTION``
  of the IMU samples missing is an error (``'dropped_samples'``).
- ``check_saturation`` (warning): a gyro or accelerometer axis held at its largest or its
  smallest value for runs of consecutive samples (clipping at an unknown full scale, each sign
  on its own). Clipped samples would bias the screws by millimetres to centimetres: the engine
  leaves them out of the fit (``clipped_samples``), and refuses a joint with too few samples
  left. A gyro clip that holds no exact value needs the encoder to be told from an honest
  flat top: the pipeline finds it per joint (``noisy_clipping``).
- ``check_plausible_values`` (error): finite but physically impossible samples (a gyro faster
  than any MEMS range, an accelerometer beyond 100 g, encoder positions beyond 10^4 rad).
  Corrupted payload bytes in a bag
  without checksums (sqlite3 storage) decode to such values; unchecked, they make the
  calibration wrong by metres.
- ``check_vibration`` (warning): a narrowband component well above the white-noise floor in the
  gyro or accelerometer above the arc band (an IMU that is not rigidly mounted, or a motor
  shaking it). The engine's kernel filters such content out, so the screws may still be right;
  the user is told to check the mount. It owns steady tones: the engine's per-joint
  motion-excited vibration warning (high-frequency content growing with a joint's speed, e.g.
  a motor whose vibration frequency follows its speed) stays quiet when this check fired.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.constants import S_PER_NS
from screw_calib.core.errors import DataError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import median_period_s, Recording

SEVERITIES = ('error', 'warning')

#: Shortest forward stamp step treated as a possible clock jump [s].
LONG_GAP_S = 1.0
#: A stamp step longer than this many median sample periods is a gap (reported by
#: ``check_stream_gaps``; the identification does not interpolate the IMU across it).
GAP_PERIODS = 5.0
#: Largest fraction of the IMU samples a stream at its median rate would hold that may be
#: missing (dropped messages); above it the recording is refused. Irregular host-stamped
#: streams (the real ABB recordings, 100-125 Hz) estimate -15 to +2 % from their median.
MAX_DROPPED_FRACTION = 0.25
#: A stream's start/end offset must match a jump to within this fraction of it (plus 0.1 s).
JUMP_MATCH_FRACTION = 0.2
#: Smallest overlap of the two streams' time spans, as a fraction of the shorter span.
MIN_OVERLAP_FRACTION = 0.8
#: Consecutive samples at a channel's extreme value that count as clipping.
SATURATION_MIN_RUN = 5
#: Samples in such runs, per channel, above which the channel is reported.
SATURATION_MIN_SAMPLES = 10
#: Fraction of consecutive sample pairs (outside the runs) that must differ: a noisy channel.
#: Quantised real gyros (the MPU files of the ABB recordings, deg/s LSBs) change on 62-76 % of
#: their pairs, a noise-free simulation on 23 % (it holds exact values at rest).
SATURATION_NOISY_FRACTION = 0.5
#: Largest plausible magnitudes: gyro [rad/s], accelerometer [m/s^2], encoder [rad or m].
MAX_GYRO_RAD_S = 100.0
MAX_ACCEL_M_S2 = 1000.0
MAX_JOINT_POSITION = 1e4
#: Vibration search band starts here [Hz] (arcs of 0.3 s or longer carry little above it).
VIBRATION_MIN_FREQUENCY_HZ = 4.0
#: Spectral peak over median noise floor above which a component is narrowband.
VIBRATION_PEAK_RATIO = 50.0
#: Narrowband RMS below which vibration is not reported: accelerometer [m/s^2], gyro [rad/s].
VIBRATION_ACCEL_FLOOR = 0.02
VIBRATION_GYRO_FLOOR = 0.005
#: A peak must exceed the power this many bins away on both sides by ``VIBRATION_PROMINENCE``.
VIBRATION_NEIGHBOUR_BINS = 6
VIBRATION_PROMINENCE = 10.0
#: Welch segment length [s], and most segments averaged (spread over the record).
VIBRATION_SEGMENT_S = 1.0
VIBRATION_MAX_SEGMENTS = 48
#: First word of an accelerometer vibration warning (``reports_accelerometer_tone`` reads it).
ACCEL_VIBRATION_LABEL = 'accelerometer'


@dataclass(frozen=True)
class DataIssue:
    """
    One problem found in a recording.

    Attributes
    ----------
    code : str
        Short machine-readable kind: ``'stream_overlap'``, ``'clock_jump'``, ``'stream_gap'``,
        ``'saturation'``, ``'implausible_values'`` or ``'vibration'``.
    severity : str
        ``'error'`` (do not calibrate from this recording) or ``'warning'`` (calibrate, but
        tell the user).
    message : str
        Human-readable text naming the stream, the channel and the figures.

    """

    code: str
    severity: str
    message: str

    def __post_init__(self) -> None:
        """Check the severity."""
        if self.severity not in SEVERITIES:
            raise ValueError(f'DataIssue.severity: expected one of {SEVERITIES}, '
                             f'got {self.severity!r}')


def check_stream_alignment(recording: Recording,
                           min_overlap_fraction: float = MIN_OVERLAP_FRACTION,
                           long_gap_s: float = LONG_GAP_S) -> list[DataIssue]:
    """
    Errors for IMU and JointState stamps on different clocks or with a forward clock jump.

    Parameters
    ----------
    recording : Recording
        Stamps strictly increasing per stream (``Recording.validate``).
    min_overlap_fraction : float
        Smallest overlap of the two time spans as a fraction of the shorter span.
    long_gap_s : float
        Shortest forward step examined as a possible clock jump [s].

    Returns
    -------
    list of DataIssue
        ``'stream_overlap'`` and ``'clock_jump'`` errors.

    """
    issues: list[DataIssue] = []
    imu = recording.imu_stamp_ns
    joint = recording.joint_stamp_ns
    if imu.size < 2 or joint.size < 2:
        return issues
    start_offset = float(imu[0] - joint[0]) * S_PER_NS
    end_offset = float(imu[-1] - joint[-1]) * S_PER_NS
    drift = end_offset - start_offset
    jumped = False
    for label, stamps, later_end in (('imu', imu, drift), ('joint_states', joint, -drift)):
        steps = np.diff(stamps) * S_PER_NS
        longest = int(np.argmax(steps))
        step = float(steps[longest])
        if step < max(long_gap_s, 50.0 * median_period_s(stamps)):
            continue
        # A jump shifts everything after it: this stream then ends `step` later than the other
        # (relative to how they started); a dropout leaves the ends aligned.
        if abs(later_end - step) <= JUMP_MATCH_FRACTION * step + 0.1:
            other = 'joint_states' if label == 'imu' else 'imu'
            issues.append(DataIssue('clock_jump', 'error', (
                f'{label}: header stamps jump forward by {step:.3f} s after sample {longest}, '
                f'and the {label} stream ends {later_end:.3f} s later relative to {other} than it '
                f'started: a clock jump, '
                f'so every later {label} sample would be paired with the wrong encoder reading; '
                'cut the recording at the jump or fix the clock')))
            jumped = True
    if jumped:
        return issues
    overlap = (min(imu[-1], joint[-1]) - max(imu[0], joint[0])) * S_PER_NS
    shorter = min(imu[-1] - imu[0], joint[-1] - joint[0]) * S_PER_NS
    if shorter > 0 and overlap < min_overlap_fraction * shorter:
        issues.append(DataIssue('stream_overlap', 'error', (
            f'imu and joint_states: stamps overlap for {max(overlap, 0.0):.3f} s of the '
            f"shorter stream's {shorter:.3f} s (expected at least "
            f'{100 * min_overlap_fraction:.0f}%): imu starts {start_offset:+.3f} s and ends '
            f'{end_offset:+.3f} s relative to joint_states; are the two streams stamped by '
            'different clocks (e.g. sim time vs wall time)?')))
    return issues


def check_stream_gaps(recording: Recording, gap_periods: float = GAP_PERIODS
                      ) -> list[DataIssue]:
    """
    Warnings for stamp steps longer than ``gap_periods`` median sample periods on one stream.

    Returns
    -------
    list of DataIssue
        ``'stream_gap'`` warnings, at most one per stream, with the count and the longest gap;
        a ``'dropped_samples'`` error when more than ``MAX_DROPPED_FRACTION`` of the IMU
        samples are missing.

    """
    issues: list[DataIssue] = []
    imu = recording.imu_stamp_ns
    period = median_period_s(imu)
    if period > 0.0:
        expected = int(round((imu[-1] - imu[0]) * S_PER_NS / period)) + 1
        missing = expected - imu.size
        if missing > MAX_DROPPED_FRACTION * expected:
            issues.append(DataIssue('dropped_samples', 'error', (
                f'imu: {missing} of the {expected} samples its median interval '
                f'{period * 1e3:.3g} ms gives over {(imu[-1] - imu[0]) * S_PER_NS:.3f} s are '
                f'missing, expected at most {100 * MAX_DROPPED_FRACTION:g}%: the driver or '
                'link drops messages (check the bandwidth and the queue sizes)')))
    for label, stamps, other_label, other, effect in (
            ('imu', recording.imu_stamp_ns, 'joint_states', recording.joint_stamp_ns,
             'the identification leaves the IMU samples missing there out of the fit'),
            ('joint_states', recording.joint_stamp_ns, 'imu', recording.imu_stamp_ns,
             'the identification interpolates the encoder positions across them')):
        if stamps.size < 2:
            continue
        steps = np.diff(stamps)
        period = median_period_s(stamps)
        gaps = np.flatnonzero(steps * S_PER_NS > gap_periods * period)
        if gaps.size == 0:
            continue
        k = int(gaps[np.argmax(steps[gaps])])
        inside = int(np.searchsorted(other, stamps[k + 1], side='left')
                     - np.searchsorted(other, stamps[k], side='right'))
        issues.append(DataIssue('stream_gap', 'warning', (
            f'{label}: {gaps.size} gap{"s" if gaps.size > 1 else ""} longer than '
            f'{gap_periods:g} sample periods '
            f'({gap_periods * period * 1e3:.3g} ms; longest {steps[k] * S_PER_NS:.3f} s after '
            f'sample {k}, while {other_label} has {inside} samples in it): dropped messages or '
            f'a stalled driver; {effect}')))
    return issues


def plateau_samples(values: FloatArray) -> list[tuple[float, NDArray[np.bool_], int]]:
    """
    Find the samples held at the channel's largest and at its smallest value, each sign alone.

    A level counts (an unknown full scale, e.g. +32767 and -32768 counts) when at least
    ``SATURATION_MIN_SAMPLES`` samples lie in runs of ``SATURATION_MIN_RUN`` or more
    consecutive samples exactly at it, and the channel is noisy elsewhere: at least
    ``SATURATION_NOISY_FRACTION`` of the other consecutive sample pairs differ. A noise-free
    signal holds exact values in rests, holds and cruise phases without being clipped; a noisy
    one never does.

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
        One axis of one sensor.

    Returns
    -------
    list of (level, mask, runs)
        Per clipped level: the value, the samples at it (shape (N,), every sample at the level,
        also outside the long runs) and the number of runs at it.

    """
    levels = [level for level in (float(values.max()), float(values.min()))
              if level != 0.0 and math.isfinite(level)]
    at_level = [values == level for level in levels]
    held = np.zeros(max(values.size - 1, 0), dtype=bool)
    for at in at_level:
        held |= at[1:] & at[:-1]
    # Noisy outside both plateaus (a clip at the other sign would hold its pairs too).
    if held.all() or float(np.mean(np.diff(values)[~held] != 0.0)) < SATURATION_NOISY_FRACTION:
        return []
    found = []
    for level, at in zip(levels, at_level):
        edges = np.diff(np.concatenate([[0], at.astype(np.int8), [0]]))
        lengths = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
        long_runs = lengths >= SATURATION_MIN_RUN
        if int(lengths[long_runs].sum()) >= SATURATION_MIN_SAMPLES:
            found.append((level, at, int(lengths.size)))
    return found


def clipped_samples(recording: Recording) -> NDArray[np.bool_]:
    """
    Mark the IMU samples where a gyro or accelerometer axis is clipped (``plateau_samples``).

    Returns
    -------
    numpy.ndarray of bool, shape (N,)
        True where a sample is left out of the fit.

    """
    clipped = np.zeros(recording.imu_stamp_ns.size, dtype=bool)
    for data in (recording.gyro, recording.accel):
        for axis in range(3):
            for _, at, _ in plateau_samples(data[:, axis]):
                clipped |= at
    return clipped


def check_saturation(recording: Recording) -> list[DataIssue]:
    """
    Warnings for gyro or accelerometer axes clipped at a full scale (``plateau_samples``).

    The clipped samples are left out of the fit (``clipped_samples``); the engine then says per
    joint how many of its samples that took, and refuses a joint with too few left.

    Returns
    -------
    list of DataIssue
        One ``'saturation'`` warning per clipped sensor, naming the axes, levels and counts.

    """
    issues: list[DataIssue] = []
    for label, data, unit, hint in (
            ('gyro', recording.gyro, 'rad/s', 'slower arcs or a larger gyro range'),
            ('accelerometer', recording.accel, 'm/s^2',
             'gentler arcs or a larger accelerometer range')):
        parts = []
        for axis in range(3):
            for level, at, runs in plateau_samples(data[:, axis]):
                parts.append(f'axis {"xyz"[axis]} at {level:+.4g} {unit} '
                             f'({int(at.sum())} samples in {runs} runs)')
        if parts:
            issues.append(DataIssue('saturation', 'warning', (
                f'{label} saturates: {"; ".join(parts)}; the clipped samples are left out of '
                f'the fit (record again with {hint} to keep them)')))
    return issues


def check_plausible_values(recording: Recording) -> list[DataIssue]:
    """
    Errors for finite samples beyond any sensor's range (corrupt payload bytes, driver bugs).

    Isolated spikes inside the ranges are not searched for: at a fast arc's turning point the
    accelerometer shows a one-sample cusp that no simple test tells from a glitch.

    Returns
    -------
    list of DataIssue
        One ``'implausible_values'`` error per stream, with the count and the first sample.

    """
    issues: list[DataIssue] = []
    streams = (('imu angular_velocity', recording.gyro, MAX_GYRO_RAD_S, 'rad/s'),
               ('imu linear_acceleration', recording.accel, MAX_ACCEL_M_S2, 'm/s^2'),
               ('joint_states positions', recording.joint_positions, MAX_JOINT_POSITION, 'rad'))
    for label, values, limit, unit in streams:
        if values.size == 0 or max(-float(values.min()), float(values.max())) <= limit:
            continue
        beyond = np.flatnonzero((np.abs(values) > limit).any(axis=1))
        if beyond.size:
            k = int(beyond[0])
            issues.append(DataIssue('implausible_values', 'error', (
                f'{label}: {beyond.size} samples beyond {limit:g} {unit} (first at sample {k}: '
                f'{np.array2string(values[k], precision=4)}); no sensor produces these: '
                'corrupt bag or driver bug')))
    return issues


def _welch_power(values: FloatArray, segment: int) -> FloatArray:
    """
    Hann-windowed Welch power ``2 |X_k|^2 / (L sum w^2)`` per axis, shape (3, segment//2 + 1).

    At most ``VIBRATION_MAX_SEGMENTS`` segments, spread evenly over the record, are averaged.

    Summing it over bins gives the mean square of the windowed frames (one-sided).

    """
    window = np.hanning(segment)
    count = min(values.shape[0] // segment, VIBRATION_MAX_SEGMENTS)
    starts = np.linspace(0, values.shape[0] - segment, count).astype(np.intp)
    frames = np.stack([values[a:a + segment].T for a in starts])      # (K, 3, segment)
    frames = frames - frames.mean(axis=2, keepdims=True)
    spectrum = np.fft.rfft(frames * window, axis=2)
    power = np.mean(np.abs(spectrum) ** 2, axis=0)
    return 2.0 * power / (segment * float(np.sum(window ** 2)))


def check_vibration(recording: Recording,
                    min_frequency_hz: float = VIBRATION_MIN_FREQUENCY_HZ,
                    peak_ratio: float = VIBRATION_PEAK_RATIO) -> list[DataIssue]:
    """
    Warnings for a narrowband vibration in the gyro or accelerometer (non-rigid IMU mount).

    Welch spectra (up to 48 Hann segments of 1 s) of each axis are searched above
    ``min_frequency_hz``; a bin more than ``peak_ratio`` times the band's median power,
    ``VIBRATION_PROMINENCE`` times the power ``VIBRATION_NEIGHBOUR_BINS`` bins away on both
    sides, and whose +-2-bin RMS exceeds the floor (``VIBRATION_ACCEL_FLOOR``,
    ``VIBRATION_GYRO_FLOOR``) is reported.

    Returns
    -------
    list of DataIssue
        At most one ``'vibration'`` warning per sensor (its strongest axis).

    """
    issues: list[DataIssue] = []
    period = median_period_s(recording.imu_stamp_ns)
    if period <= 0.0:
        return issues
    rate_hz = 1.0 / period
    segment = int(round(VIBRATION_SEGMENT_S * rate_hz))
    if segment < 16 or recording.imu_stamp_ns.size < 4 * segment:
        return issues
    frequencies = np.fft.rfftfreq(segment, d=period)
    band = np.flatnonzero(frequencies >= min_frequency_hz)[:-1]
    if band.size < 20:
        return issues
    for label, data, unit, floor in ((ACCEL_VIBRATION_LABEL, recording.accel, 'm/s^2',
                                      VIBRATION_ACCEL_FLOOR),
                                     ('gyro', recording.gyro, 'rad/s', VIBRATION_GYRO_FLOOR)):
        power = _welch_power(data, segment)
        best: tuple[float, int, float, float] | None = None
        for axis in range(3):
            in_band = power[axis, band]
            median = float(np.median(in_band))
            k = int(band[np.argmax(in_band)])
            # Motion content decays with frequency (its maximum sits at the band's lower edge);
            # a vibration is a narrow peak standing above its neighbours on both sides.
            below = power[axis, max(k - VIBRATION_NEIGHBOUR_BINS, int(band[0]))]
            above = power[axis, min(k + VIBRATION_NEIGHBOUR_BINS, int(band[-1]))]
            if k < band[0] + 3 or power[axis, k] < VIBRATION_PROMINENCE * max(below, above):
                continue
            near = power[axis, max(k - 2, 0):k + 3]
            rms = math.sqrt(max(float(near.sum()) - near.size * median, 0.0))
            ratio = float(power[axis, k]) / median if median > 0 else math.inf
            if ratio > peak_ratio and rms > floor and (best is None or rms > best[0]):
                best = (rms, axis, float(frequencies[k]), ratio)
        if best is not None:
            rms, axis, frequency, ratio = best
            ratio_text = 'far' if not math.isfinite(ratio) else f'{ratio:.0f}x'
            issues.append(DataIssue('vibration', 'warning', (
                f'{label} axis {"xyz"[axis]}: narrowband vibration at {frequency:.1f} Hz, '
                f'{rms:.3g} {unit} RMS ({ratio_text} above the noise floor): the IMU may not be '
                'rigidly mounted, a motor shakes it, or a position controller updating at that '
                'rate steps the arm; the identification filters it out, but check the mount '
                '(a loose mount also bends at low frequency) and the servo update rate (a '
                'stepped command also jolts the arcs the fit uses)')))
    return issues


def reports_accelerometer_tone(issues: list[DataIssue]) -> bool:
    """
    Tell whether ``check_vibration`` found a steady tone in the accelerometer among ``issues``.

    The engine's per-joint motion-excited vibration warning stays quiet then (one warning per
    cause: the tone is this module's).

    """
    return any(issue.code == 'vibration' and issue.message.startswith(ACCEL_VIBRATION_LABEL)
               for issue in issues)


def check_recording(recording: Recording) -> list[DataIssue]:
    """
    Run every check on a recording (call ``Recording.validate`` first).

    Parameters
    ----------
    recording : Recording
        The samples, stamps strictly increasing, finite values.

    Returns
    -------
    list of DataIssue
        Errors first, then warnings; empty when nothing was found.

    Raises
    ------
    DataError
        If ``recording`` is not a ``Recording`` or fails ``Recording.validate``.

    """
    if not isinstance(recording, Recording):
        raise DataError(f'recording: expected a Recording, got {type(recording).__name__}')
    recording.validate()
    implausible = check_plausible_values(recording)
    issues = (implausible + check_stream_alignment(recording) + check_stream_gaps(recording)
              + check_saturation(recording))
    if not implausible:  # spectra of 1e286-sized samples overflow and mean nothing
        issues += check_vibration(recording)
    return sorted(issues, key=lambda issue: SEVERITIES.index(issue.severity))


def raise_for_errors(issues: list[DataIssue]) -> list[str]:
    """
    Raise ``DataError`` listing every error-severity issue; return the warning messages.

    Parameters
    ----------
    issues : list of DataIssue
        From ``check_recording``.

    Returns
    -------
    list of str
        The warnings' messages, for the result's warnings.

    Raises
    ------
    DataError
        If any issue has severity ``'error'``; the message joins all error messages.

    """
    errors = [issue.message for issue in issues if issue.severity == 'error']
    if errors:
        raise DataError('; '.join(errors))
    return [issue.message for issue in issues if issue.severity == 'warning']
