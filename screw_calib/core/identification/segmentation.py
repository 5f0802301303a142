"""
Split encoder data into single-joint windows and arcs, whoever commanded the motion.

Nothing here assumes a particular protocol: a joint is "moving" where its smoothed encoder rate
exceeds a threshold (with a margin either side); home is, per joint, the position the joint
holds for the longest time; a window is a maximal interval in which exactly one joint moves and
every other joint stands still; an arc is an out-and-back excursion of that joint from home
inside its window (leaving home, back at rest at home; ``core.planning.trajectory.Arc``). Time
intervals in which several joints move at once are returned as skipped, with the joints named.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.kinematics import FloatArray

#: Half-span of the central difference used for the encoder rate [s].
RATE_HALF_SPAN_S = 0.02
#: Shortest stay at home (still, within the home tolerance) that ends an arc [s]: shorter
#: dips (a servo settling past home and back) belong to the arc.
MIN_HOME_REST_S = 0.1


@dataclass(frozen=True)
class ArcInterval:
    """
    One out-and-back excursion of a joint from home inside its window.

    It starts when the joint leaves home and ends when it is back at rest at home (for at
    least ``MIN_HOME_REST_S``), like ``core.planning.trajectory.Arc``: a hold at the extreme or a
    servo settling past home does not split it.

    Attributes
    ----------
    start_s, end_s : float
        Interval [s] on the segmentation time base.
    sweep_rad : float
        ``max(q) - min(q)`` over the arc [rad].
    peak_rate_rad_s : float
        Largest smoothed encoder rate magnitude [rad/s].

    """

    start_s: float
    end_s: float
    sweep_rad: float
    peak_rate_rad_s: float


@dataclass(frozen=True)
class JointWindow:
    """
    A maximal interval in which only ``joint`` moves and every other joint is still.

    Attributes
    ----------
    joint : int
        Index of the moving joint (column of the positions).
    start_s, end_s : float
        Interval [s], rests at both ends included.
    arcs : tuple of ArcInterval
        Excursions of the joint inside the window.
    others : numpy.ndarray, shape (n,)
        Mean position of every joint during the window (the moving one included) [rad].
    drift_rad : float
        Largest position range of any other joint in the window [rad].

    """

    joint: int
    start_s: float
    end_s: float
    arcs: tuple[ArcInterval, ...]
    others: FloatArray
    drift_rad: float


@dataclass(frozen=True)
class SkippedInterval:
    """
    A time interval not used, and why.

    Attributes
    ----------
    start_s, end_s : float
        Interval [s].
    joints : tuple of str
        Joints involved.
    reason : str
        Human-readable reason.

    """

    start_s: float
    end_s: float
    joints: tuple[str, ...]
    reason: str


@dataclass(frozen=True)
class Segmentation:
    """
    Result of ``segment_motion``.

    Attributes
    ----------
    joint_names : tuple of str
        Column names, in the order of ``home``.
    home : numpy.ndarray, shape (n,)
        Home position of each joint: where it rests longest [rad].
    windows : tuple of JointWindow
        Single-joint windows in time order.
    skipped : tuple of SkippedInterval
        Intervals with several joints moving at once, or drifting joints.
    moving : numpy.ndarray of bool, shape (M, n)
        Per encoder sample and joint: moving (with margin).
    rest : numpy.ndarray of bool, shape (M,)
        Per encoder sample: no joint moving (with margin).

    """

    joint_names: tuple[str, ...]
    home: FloatArray
    windows: tuple[JointWindow, ...]
    skipped: tuple[SkippedInterval, ...]
    moving: np.ndarray
    rest: np.ndarray

    def windows_of(self, joint: int) -> tuple[JointWindow, ...]:
        """Return the windows in which joint ``joint`` moves, in time order."""
        return tuple(w for w in self.windows if w.joint == joint)


def encoder_rate(time_s: FloatArray, positions: FloatArray,
                 half_span_s: float = RATE_HALF_SPAN_S) -> FloatArray:
    """
    Smoothed encoder rate by a central difference over about ``2 * half_span_s``.

    Parameters
    ----------
    time_s : numpy.ndarray, shape (M,)
        Increasing times [s].
    positions : numpy.ndarray, shape (M, n)
        Positions [rad].
    half_span_s : float
        Half the difference span [s].

    Returns
    -------
    numpy.ndarray, shape (M, n)
        Rates [rad/s].

    """
    count = time_s.size
    idx = np.arange(count)
    lo = np.searchsorted(time_s, time_s - half_span_s, side='left')
    hi = np.searchsorted(time_s, time_s + half_span_s, side='right') - 1
    lo = np.minimum(lo, idx)
    hi = np.maximum(hi, idx)
    same = hi == lo
    hi = np.where(same, np.minimum(idx + 1, count - 1), hi)
    lo = np.where(same & (hi == idx), np.maximum(idx - 1, 0), lo)
    span = time_s[hi] - time_s[lo]
    span = np.where(span > 0, span, np.inf)
    return (positions[hi] - positions[lo]) / span[:, None]


def _dilate(mask: np.ndarray, time_s: FloatArray, margin_s: float) -> np.ndarray:
    """Grow the True runs of a per-sample mask by ``margin_s`` on both sides."""
    if not mask.any() or margin_s <= 0:
        return mask.copy()
    change = np.diff(mask.astype(np.int8), prepend=0, append=0)
    starts = np.flatnonzero(change == 1)
    ends = np.flatnonzero(change == -1) - 1
    lo = np.searchsorted(time_s, time_s[starts] - margin_s, side='left')
    hi = np.searchsorted(time_s, time_s[ends] + margin_s, side='right')
    delta = np.zeros(mask.size + 1, dtype=np.int64)
    np.add.at(delta, lo, 1)
    np.add.at(delta, hi, -1)
    return np.cumsum(delta[:-1]) > 0


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive-exclusive index ranges of the True runs of a mask."""
    change = np.diff(mask.astype(np.int8), prepend=0, append=0)
    return list(zip(np.flatnonzero(change == 1).tolist(),
                    np.flatnonzero(change == -1).tolist()))


def dominant_position(values: FloatArray, tolerance: float) -> float:
    """
    Return the value a joint holds longest: the centre of the densest ``+-tolerance`` cluster.

    Parameters
    ----------
    values : numpy.ndarray, shape (K,)
        Positions sampled at (roughly) uniform times [rad].
    tolerance : float
        Cluster half-width [rad].

    Returns
    -------
    float
        Median of the samples in the densest cluster.

    """
    if values.size == 0:
        return math.nan
    ordered = np.sort(values)
    step = max(1, ordered.size // 4000)
    candidates = ordered[::step]
    lo = np.searchsorted(ordered, candidates - tolerance, side='left')
    hi = np.searchsorted(ordered, candidates + tolerance, side='right')
    best = int(np.argmax(hi - lo))
    cluster = ordered[lo[best]:hi[best]]
    return float(np.median(cluster))


def segment_motion(time_s: FloatArray, positions: FloatArray, joint_names: Sequence[str],
                   motion_threshold_rad_s: float = 0.01, margin_s: float = 0.1,
                   still_tolerance_rad: float = 2e-3,
                   home_tolerance_rad: float = 2e-3) -> Segmentation:
    """
    Find home, single-joint windows with their arcs, and the intervals to skip.

    Parameters
    ----------
    time_s : numpy.ndarray, shape (M,)
        Encoder sample times [s], strictly increasing.
    positions : numpy.ndarray, shape (M, n)
        Encoder positions [rad], columns in ``joint_names`` order.
    joint_names : sequence of str
        Names of the columns.
    motion_threshold_rad_s : float
        A joint whose smoothed rate exceeds this is moving [rad/s].
    margin_s : float
        Motion masks are grown by this on both sides [s], so windows never start mid-motion.
    still_tolerance_rad : float
        Largest position range a non-moving joint may show inside a window [rad].
    home_tolerance_rad : float
        Half-width of the cluster that defines home, and of "at home" for arc detection [rad].

    Returns
    -------
    Segmentation

    Raises
    ------
    ShapeError
        If shapes disagree.
    DataError
        If fewer than 3 samples are given.

    """
    t = np.asarray(time_s, dtype=np.float64)
    q = np.asarray(positions, dtype=np.float64)
    names = tuple(joint_names)
    if q.ndim != 2 or q.shape != (t.size, len(names)):
        raise ShapeError(f'positions: expected shape ({t.size}, {len(names)}), got {q.shape}')
    if t.size < 3:
        raise DataError(f'joint_states: expected at least 3 samples, got {t.size}')
    n = len(names)
    rate = encoder_rate(t, q)
    raw_moving = np.abs(rate) > motion_threshold_rad_s
    moving = np.stack([_dilate(raw_moving[:, j], t, margin_s) for j in range(n)], axis=1)
    count = moving.sum(axis=1)
    rest = count == 0
    # Home: the position each joint holds longest (judged on the samples where it is still).
    home = np.empty(n)
    for j in range(n):
        still = ~moving[:, j]
        values = q[still, j] if still.any() else q[:, j]
        home[j] = dominant_position(values, home_tolerance_rad)

    # Several joints at once; short gaps between such intervals (e.g. both joints pausing
    # at once) are part of them.
    multi = count >= 2
    runs = _runs(multi)
    for (_, end), (start, _) in zip(runs[:-1], runs[1:]):
        if t[start] - t[end - 1] < margin_s:
            multi[end:start] = True
    skipped: list[SkippedInterval] = []
    for lo, hi in _runs(multi):
        involved = np.flatnonzero(moving[lo:hi].any(axis=0))
        skipped.append(SkippedInterval(
            float(t[lo]), float(t[hi - 1]), tuple(names[j] for j in involved),
            'several joints move at once'))

    # Each run with at most one joint moving is cut between consecutive motions of different
    # joints (in the middle of the rest between them); each piece belongs to one joint.
    windows: list[JointWindow] = []
    label = np.where(count == 1, np.argmax(moving, axis=1), -1)
    label[multi] = -1
    for lo, hi in _runs(~multi):
        sub = label[lo:hi]
        motion_runs = [(a + lo, b + lo) for a, b in _runs(sub >= 0)]
        # Merge consecutive motion runs of the same joint.
        groups: list[list[int]] = []
        for a, b in motion_runs:
            j = int(label[a])
            if groups and groups[-1][0] == j:
                groups[-1][2] = b
            else:
                groups.append([j, a, b])
        for k, (j, a, b) in enumerate(groups):
            start = lo if k == 0 else (groups[k - 1][2] + a) // 2
            end = hi if k == len(groups) - 1 else (b + groups[k + 1][1]) // 2
            windows_or_skip = _make_window(t, q, raw_moving, names, j, start, end,
                                           still_tolerance_rad, home[j], home_tolerance_rad)
            if isinstance(windows_or_skip, SkippedInterval):
                skipped.append(windows_or_skip)
            else:
                windows.append(windows_or_skip)
    skipped.sort(key=lambda s: s.start_s)
    return Segmentation(joint_names=names, home=home, windows=tuple(windows),
                        skipped=tuple(skipped), moving=moving, rest=rest)


def excursions(t: FloatArray, q: FloatArray, home: float, home_tolerance: float,
               raw_moving: np.ndarray | None = None,
               min_home_rest_s: float = MIN_HOME_REST_S) -> list[tuple[int, int]]:
    """
    Index ranges ``[a, b)`` of the out-and-back excursions of one joint from home.

    The arc detector of both the offline segmentation and the live detector. An excursion
    leaves home (beyond ``home_tolerance``) and ends when the joint is back at home and still
    for at least ``min_home_rest_s``; a hold at the extreme, a pause on the way or a servo
    settling past home and back stays inside it. Motion that never leaves the home band
    (settling, encoder noise) is not an excursion of its own.

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Increasing sample times [s].
    q : numpy.ndarray, shape (K,)
        The joint's positions [rad].
    home, home_tolerance : float
        Home position and the half-width of "at home" [rad].
    raw_moving : numpy.ndarray of bool, shape (K,), optional
        Smoothed encoder rate above the motion threshold (no margin): a moving joint is not
        yet back at home. None: position only.
    min_home_rest_s : float
        Shortest stay at home that ends an excursion [s]; 0: every return ends one.

    """
    off_home = np.abs(q - home) > home_tolerance
    runs = _runs(off_home if raw_moving is None else raw_moving | off_home)
    merged: list[list[int]] = []
    for a, b in runs:
        if merged and t[a] - t[merged[-1][1] - 1] < min_home_rest_s:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return [(a, b) for a, b in merged if off_home[a:b].any()]


def _make_window(t: FloatArray, q: FloatArray, raw_moving: np.ndarray, names: tuple[str, ...],
                 joint: int, start: int, end: int, still_tolerance: float, home: float,
                 home_tolerance: float) -> JointWindow | SkippedInterval:
    """Build one window (index range ``[start, end)``), or a skip record if others drift."""
    block = q[start:end]
    spans = block.max(axis=0) - block.min(axis=0)
    others = np.delete(np.arange(q.shape[1]), joint)
    drift = float(spans[others].max()) if others.size else 0.0
    if drift > still_tolerance:
        worst = int(others[np.argmax(spans[others])])
        return SkippedInterval(
            float(t[start]), float(t[end - 1]), (names[joint], names[worst]),
            f'joint {names[worst]!r} drifts by {math.degrees(drift):.3f} deg while '
            f'{names[joint]!r} moves (still tolerance {math.degrees(still_tolerance):.3f} deg)')
    arcs = []
    rate = encoder_rate(t[start:end], block[:, joint:joint + 1])[:, 0]
    for a, b in excursions(t[start:end], block[:, joint], home, home_tolerance,
                           raw_moving[start:end, joint]):
        values = block[a:b, joint]
        sweep = float(max(values.max(), home) - min(values.min(), home))
        arcs.append(ArcInterval(float(t[start + a]), float(t[start + b - 1]), sweep,
                                float(np.abs(rate[a:b]).max())))
    return JointWindow(joint=joint, start_s=float(t[start]), end_s=float(t[end - 1]),
                       arcs=tuple(arcs), others=block.mean(axis=0), drift_rad=drift)
