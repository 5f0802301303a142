"""
Samples left out before identification: NaN/Inf rows and stray stamps, each with a warning.

Real drivers and links deliver the odd sample with NaN values, or with a stamp far out of the
stream's order (a zero, a garbage value) while the samples around it are in order. Such
samples carry nothing usable, and the rest of the stream is fine: they are left out and the
warning says how many, of which stream and where. A stream where more than
``MAX_LEFT_OUT_FRACTION`` of the samples are bad is refused (``DataError``): the sensor or
link is broken, not glitching.

``leave_out_bad_rows`` serves one stream (the bag reader calls it per topic before sorting);
``screen_recording`` applies it to both streams of a ``Recording``, sorts stamps that are
out of order by less than ``MAX_BACKWARD_STEP_NS`` and averages JointState samples stamped
nearly together (``merge_close_samples``). A sustained backward step (every later
stamp lower) is a clock jump, not a stray stamp, and stays an error (``Recording.validate``).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.constants import S_PER_NS
from screw_calib.core.errors import DataError
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.recording import median_step_ns, Recording

#: Largest fraction of a stream's samples that may be left out (NaN/Inf rows and stray stamps
#: together); above it the recording is refused.
MAX_LEFT_OUT_FRACTION = 0.01
#: A stamp behind the previous one by more than this is no reordering: a stray stamp when the
#: stream resumes its order after it, a clock jump otherwise [ns].
MAX_BACKWARD_STEP_NS = 100_000_000
#: JointState samples stamped closer than this fraction of the median period to the previous
#: one are averaged with it: receipt-time stamps of a jittered driver can fall nanoseconds
#: apart, and a cubic spline through two such knots rings by orders of magnitude.
MIN_JOINT_STEP_PERIODS = 0.05


def stray_stamps(stamp_ns: NDArray[np.int64]) -> NDArray[np.bool_]:
    """
    Mark single stamps far out of order while their neighbours are in order.

    A stamp ``k`` is stray when it lies more than ``MAX_BACKWARD_STEP_NS`` before its
    predecessor or after its successor, and the predecessor comes before the successor (the
    stream resumes where it was). A clock jump (every later stamp lower) marks nothing.

    Parameters
    ----------
    stamp_ns : numpy.ndarray of int64, shape (N,)
        Stamps in arrival order.

    Returns
    -------
    numpy.ndarray of bool, shape (N,)

    """
    stamps = np.asarray(stamp_ns, dtype=np.int64)
    stray = np.zeros(stamps.size, dtype=bool)
    if stamps.size < 3:
        return stray
    before, here, after = stamps[:-2], stamps[1:-1], stamps[2:]
    out = (here < before - MAX_BACKWARD_STEP_NS) | (here > after + MAX_BACKWARD_STEP_NS)
    stray[1:-1] = out & (before < after)
    # The ends have one neighbour: compared with the next (last) pair's order.
    stray[0] = stamps[0] > stamps[1] + MAX_BACKWARD_STEP_NS and stamps[1] < stamps[2]
    stray[-1] = stamps[-1] < stamps[-2] - MAX_BACKWARD_STEP_NS and stamps[-3] < stamps[-2]
    return stray


def leave_out_bad_rows(label: str, stamp_ns: NDArray[np.int64], values: FloatArray,
                       what: str = 'values') -> tuple[NDArray[np.bool_], list[str]]:
    """
    Return the rows of one stream to keep: no NaN/Inf values, no stray stamps.

    Parameters
    ----------
    label : str
        Stream name for the messages (a topic, ``'imu'``).
    stamp_ns : numpy.ndarray of int64, shape (N,)
        Stamps in arrival order.
    values : numpy.ndarray, shape (N, K)
        The samples' values.
    what : str
        What ``values`` holds, for the messages (``'angular_velocity/linear_acceleration'``).

    Returns
    -------
    keep : numpy.ndarray of bool, shape (N,)
    warnings : list of str
        One per kind of row left out, with the count and the first row.

    Raises
    ------
    DataError
        If more than ``MAX_LEFT_OUT_FRACTION`` of the rows would be left out.

    """
    values = np.asarray(values, dtype=np.float64)
    count = values.shape[0]
    non_finite = ~np.isfinite(values).reshape(count, -1).all(axis=1)
    stray = stray_stamps(stamp_ns) & ~non_finite
    left_out = int(non_finite.sum() + stray.sum())
    notes = []
    if non_finite.any():
        rows = np.flatnonzero(non_finite)
        notes.append(f'{label}: {rows.size} of {count} messages have NaN/Inf {what} (first at '
                     f'message {int(rows[0])})')
    if stray.any():
        rows = np.flatnonzero(stray)
        k = int(rows[0])
        neighbour = int(stamp_ns[k - 1] if k > 0 else stamp_ns[k + 1])
        notes.append(f'{label}: {rows.size} of {count} messages have a stamp far out of order '
                     f'(first at message {k}: {(int(stamp_ns[k]) - neighbour) * S_PER_NS:+.3f} '
                     's off its neighbour, which are in order)')
    if left_out > MAX_LEFT_OUT_FRACTION * count:
        raise DataError(f'{"; ".join(notes)}: {left_out} bad samples, expected at most '
                        f'{100 * MAX_LEFT_OUT_FRACTION:g}% of {count} '
                        f'({int(MAX_LEFT_OUT_FRACTION * count)}); a broken sensor or link')
    return ~(non_finite | stray), [f'{note}: left out' for note in notes]


def _sorted_stream(label: str, stamp_ns: NDArray[np.int64],
                   notes: list[str]) -> NDArray[np.intp] | None:
    """Order sorting small backward steps (noted), or None when already strictly increasing."""
    steps = np.diff(stamp_ns)
    if (steps > 0).all():
        return None
    worst = int(-steps.min())
    if worst > MAX_BACKWARD_STEP_NS or (steps == 0).any():
        return None           # a clock jump or a repeated stamp: Recording.validate names it
    notes.append(f'{label}: {int((steps < 0).sum())} samples out of stamp order (by up to '
                 f'{worst * 1e-6:.3f} ms); sorted by stamp')
    return np.argsort(stamp_ns, kind='stable')


def merge_close_samples(stamp_ns: NDArray[np.int64], values: FloatArray,
                        min_step_periods: float = MIN_JOINT_STEP_PERIODS
                        ) -> tuple[NDArray[np.int64], FloatArray, int]:
    """
    Average each run of samples stamped closer than ``min_step_periods`` median periods.

    Parameters
    ----------
    stamp_ns : numpy.ndarray of int64, shape (M,)
        Stamps, increasing [ns].
    values : numpy.ndarray, shape (M, n)
        The samples.
    min_step_periods : float
        Shortest kept stamp step, as a fraction of the median step.

    Returns
    -------
    stamp_ns : numpy.ndarray of int64, shape (K,)
        The mean stamp of each run [ns].
    values : numpy.ndarray, shape (K, n)
        The mean sample of each run.
    merged : int
        Samples averaged into their predecessor (``M - K``).

    """
    if stamp_ns.size < 3:
        return stamp_ns, values, 0
    steps = np.diff(stamp_ns)
    close = steps < min_step_periods * median_step_ns(stamp_ns)
    if not close.any():
        return stamp_ns, values, 0
    run = np.concatenate([[0], np.cumsum(~close)])
    counts = np.bincount(run).astype(float)
    # Mean stamp as an offset from the run's first stamp (int64 ns do not fit a float sum).
    first = stamp_ns[np.concatenate([[0], np.flatnonzero(~close) + 1])]
    offsets = np.bincount(run, weights=(stamp_ns - first[run]).astype(float)) / counts
    merged_values = np.stack([np.bincount(run, weights=values[:, k]) / counts
                              for k in range(values.shape[1])], axis=1)
    return first + np.round(offsets).astype(np.int64), merged_values, int(close.sum())


def screen_recording(recording: Recording) -> tuple[Recording, list[str]]:
    """
    Leave out NaN/Inf rows and stray stamps of both streams; sort slightly reordered stamps.

    JointState samples stamped nearly together are then averaged (``merge_close_samples``).

    Parameters
    ----------
    recording : Recording
        As recorded (may fail ``Recording.validate`` on exactly these faults).

    Returns
    -------
    recording : Recording
        The input when nothing was wrong, else a repaired copy.
    warnings : list of str
        What was left out, sorted or averaged, per stream.

    Raises
    ------
    DataError
        A stream with more than ``MAX_LEFT_OUT_FRACTION`` bad samples.

    """
    if not isinstance(recording, Recording):
        raise DataError(f'recording: expected a Recording, got {type(recording).__name__}')
    notes: list[str] = []
    imu_keep, imu_notes = leave_out_bad_rows(
        'imu', recording.imu_stamp_ns, np.hstack([recording.gyro, recording.accel]),
        'gyro/accel')
    joint_keep, joint_notes = leave_out_bad_rows(
        'joint_states', recording.joint_stamp_ns, recording.joint_positions, 'positions')
    notes += imu_notes + joint_notes
    changes: dict = {}
    if not imu_keep.all():
        changes.update(imu_stamp_ns=recording.imu_stamp_ns[imu_keep],
                       gyro=recording.gyro[imu_keep], accel=recording.accel[imu_keep])
    if not joint_keep.all():
        changes.update(joint_stamp_ns=recording.joint_stamp_ns[joint_keep],
                       joint_positions=recording.joint_positions[joint_keep])
    screened = replace(recording, **changes) if changes else recording
    imu_order = _sorted_stream('imu', screened.imu_stamp_ns, notes)
    if imu_order is not None:
        screened = replace(screened, imu_stamp_ns=screened.imu_stamp_ns[imu_order],
                           gyro=screened.gyro[imu_order], accel=screened.accel[imu_order])
    joint_order = _sorted_stream('joint_states', screened.joint_stamp_ns, notes)
    if joint_order is not None:
        screened = replace(screened, joint_stamp_ns=screened.joint_stamp_ns[joint_order],
                           joint_positions=screened.joint_positions[joint_order])
    if (np.diff(screened.joint_stamp_ns) > 0).all():
        stamps, positions, merged = merge_close_samples(screened.joint_stamp_ns,
                                                        screened.joint_positions)
        if merged:
            notes.append(f'joint_states: {merged} of {screened.joint_stamp_ns.size} samples '
                         f'stamped within {MIN_JOINT_STEP_PERIODS:g} of a sample period of the '
                         f'previous one were averaged with it (receipt-time stamp jitter)')
            screened = replace(screened, joint_stamp_ns=stamps, joint_positions=positions)
    return screened, notes
