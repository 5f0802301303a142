"""
Gyro clipping that holds no exact value, found per joint against its encoder.

A real sensor's clip is not always one repeated value (``checks.plateau_samples``): filtering
inside the chip after the converter, resampling, or a scale applied after the clip make the
samples wobble just below the full scale. A flat top near a channel's largest value is no
evidence on its own: a robot cruising at its speed limit draws the same shape (the fast z
half-turns of the real ABB recordings, whose gyro turns as far per robot radian as at a
fifth of the speed). What an honest peak cannot do is fall short of the motion.

``find_noisy_clipping`` runs after a joint's first fit. Per gyro channel and sign, the runs of
``MIN_RUN`` or more samples within ``NEAR_LEVEL_*`` of the channel's extreme (inside the
joint's ranges) are compared, on the fit's filtered rows, with the channel's gain and offset
on the encoder rate fitted on its rows at speed away from the runs: a mean shortfall over
``SHORTFALL_FRACTION`` of the level and ``SHORTFALL_SPREADS`` robust spreads of those rows is
a clip. Without ``MIN_REFERENCE_ROWS`` such rows nothing is decided there; a joint that then
fails the encoder-scale check is tried without its runs (``clipped_by_scale``), and if that
fails too the error names the runs (``suspected_clipping``). The engine leaves the clipped
samples out of this and every later fit and fits the joint again.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import NamedTuple, Sequence

import numpy as np
from numpy.typing import NDArray

from screw_calib.core.identification.checks import SATURATION_MIN_RUN
from screw_calib.core.identification.fit import filter_ranges, fit_joint
from screw_calib.core.identification.prepare import PreparedRecording, window_index_ranges
from screw_calib.core.identification.quality import SCALE_ERROR
from screw_calib.core.identification.segmentation import JointWindow
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.signals import Kernel, row_centers

#: Samples within this fraction of a channel's extreme (or ``NEAR_LEVEL_NOISE`` rest noise
#: sigmas, the larger) are candidates: the real LSM9DS0 and MPU flat tops wobble by 0.15-0.27 %
#: (standard deviation over the top).
NEAR_LEVEL_FRACTION = 0.02
NEAR_LEVEL_NOISE = 6.0
#: Consecutive candidate samples that make a run (as for exact plateaus).
MIN_RUN = SATURATION_MIN_RUN
#: Smallest mean shortfall of the gyro under its model over the runs, as a fraction of the
#: level: honest peaks of the seeded 3-joint simulations (noisy, ideal, trapezoid cruises)
#: fall short by at most 0.5 %, a clip 6 % below the peaks by 4-6 %.
SHORTFALL_FRACTION = 0.02
#: ... and in robust spreads (1.4826 median absolute deviations) of the reference rows'
#: residual: where the encoder explains the gyro poorly (slow, jittered encoders) the model's
#: own error must not pass for a clip.
SHORTFALL_SPREADS = 5.0
MAD_TO_SIGMA = 1.4826
#: The reference rows: half a kernel or farther from the candidate's runs, the channel at this
#: fraction of the level or more on the same side; fewest of them for a decision.
FAST_FRACTION = 0.1
MIN_REFERENCE_ROWS = 10
#: A joint's encoder scale this low (but failing the check) may come from a clip, which only
#: lowers the gyro against the encoder; degrees (0.0175) or a gear ratio do not look like one.
MIN_CLIPPED_SCALE = 0.3


@dataclass(frozen=True)
class NoisyClip:
    """
    One gyro channel clipped at one sign within a joint's ranges.

    Attributes
    ----------
    axis : int
        Gyro channel (0, 1, 2 for x, y, z).
    level : float
        The channel's extreme at that sign [rad/s], signed.
    samples : int
        IMU grid samples left out.
    runs : int
        Runs they form.
    evidence : str
        Why the runs are clipped, in words with the figures.
    intervals_s : tuple of (float, float)
        First and last sample of each run [s] (grid time, since the first IMU stamp).

    """

    axis: int
    level: float
    samples: int
    runs: int
    evidence: str
    intervals_s: tuple[tuple[float, float], ...]

    def describe(self) -> str:
        """Return the channel, level and evidence as one clause."""
        return (f'gyro axis {"xyz"[self.axis]} clipped near {self.level:+.4g} rad/s without '
                f'holding one value ({self.samples} samples in {self.runs} runs): '
                f'{self.evidence}')


def mask_runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Index ranges ``[a, b)`` of the True runs of a mask."""
    change = np.diff(mask.astype(np.int8), prepend=0, append=0)
    return list(zip(np.flatnonzero(change == 1).tolist(),
                    np.flatnonzero(change == -1).tolist()))


def near_level_runs(values: FloatArray, usable: NDArray[np.bool_], noise: float,
                    sign: int) -> tuple[float, list[tuple[int, int]]]:
    """
    Return a channel's extreme at ``sign`` and the runs of samples near it.

    Parameters
    ----------
    values : numpy.ndarray, shape (N,)
        One gyro channel [rad/s].
    usable : numpy.ndarray of bool, shape (N,)
        Samples that may be candidates (valid, not yet left out).
    noise : float
        Per-sample rest noise [rad/s] (NaN when unknown: the fraction alone).
    sign : int
        +1 or -1.

    Returns
    -------
    level : float
        Signed extreme (0 when no sample lies on that side).
    runs : list of (int, int)
        Runs ``[a, b)`` of at least ``MIN_RUN`` samples within the band below the level.

    """
    signed = sign * values
    if not usable.any() or float(signed[usable].max()) <= 0.0:
        return 0.0, []
    top = float(signed[usable].max())
    band = max(NEAR_LEVEL_FRACTION * top, NEAR_LEVEL_NOISE * noise if math.isfinite(noise)
               else 0.0)
    near = usable & (signed >= top - band)
    return sign * top, [(a, b) for a, b in mask_runs(near) if b - a >= MIN_RUN]


class Candidate(NamedTuple):
    """Runs of one gyro channel near its extreme at one sign, inside a joint's ranges."""

    axis: int
    sign: int
    level: float
    runs: list[tuple[int, int]]

    def clip(self, imu_time: FloatArray, evidence: str) -> NoisyClip:
        """Turn the candidate into a found clip; ``imu_time`` holds the grid times [s]."""
        return NoisyClip(axis=self.axis, level=self.level,
                         samples=int(sum(b - a for a, b in self.runs)), runs=len(self.runs),
                         evidence=evidence,
                         intervals_s=tuple((float(imu_time[a]), float(imu_time[b - 1]))
                                           for a, b in self.runs))


def runs_mask(size: int, runs: Sequence[tuple[int, int]]) -> NDArray[np.bool_]:
    """Boolean mask of shape (size,), True inside the runs ``[a, b)``."""
    mask = np.zeros(size, dtype=bool)
    for a, b in runs:
        mask[a:b] = True
    return mask


def near_level_candidates(prep: PreparedRecording, ranges: Sequence[tuple[int, int]],
                          noise: float) -> list[Candidate]:
    """
    Per gyro channel and sign, the runs near its extreme (``near_level_runs``) in ``ranges``.

    The extreme is the channel's over the whole recording (a full scale belongs to the
    channel), among the samples not yet left out; only runs wholly inside a range count.
    """
    gyro = prep.recording.gyro
    inside = runs_mask(gyro.shape[0], ranges)
    usable = prep.valid & ~prep.left_out
    candidates = []
    for axis in range(3):
        for sign in (1, -1):
            level, runs = near_level_runs(gyro[:, axis], usable, noise, sign)
            runs = [(a, b) for a, b in runs if inside[a:b].all()]
            if runs:
                candidates.append(Candidate(axis, sign, level, runs))
    return candidates


def with_left_out(prep: PreparedRecording, samples: NDArray[np.bool_]) -> PreparedRecording:
    """Return ``prep`` with ``samples`` (grid, shape (N,)) left out of every later fit."""
    return replace(prep, valid=prep.valid & ~samples, left_out=prep.left_out | samples)


def find_noisy_clipping(prep: PreparedRecording, joint: int,
                        ranges: Sequence[tuple[int, int]], kernel: Kernel, lag_s: float,
                        noise: float
                        ) -> tuple[NDArray[np.bool_], list[NoisyClip]]:
    """
    Find the gyro samples of a joint's ranges clipped without holding one value.

    Parameters
    ----------
    prep : PreparedRecording
        The prepared recording (uniform grid); ``valid`` and ``left_out`` as fitted.
    joint : int
        Chain index of the joint.
    ranges : sequence of (int, int)
        IMU index ranges its fit used.
    kernel : Kernel
        The fit's kernel.
    lag_s : float
        IMU lag [s].
    noise : float
        Per-sample gyro rest noise [rad/s] (NaN when unknown).

    Returns
    -------
    mask : numpy.ndarray of bool, shape (N,)
        Grid samples found clipped.
    clips : list of NoisyClip
        One per clipped channel and sign.

    """
    gyro = prep.recording.gyro
    size = gyro.shape[0]
    mask = np.zeros(size, dtype=bool)
    candidates = near_level_candidates(prep, ranges, noise)
    if not candidates:
        return mask, []
    pieces = filter_ranges(prep, joint, ranges, kernel, lag_s)
    centres = np.concatenate([p.start + row_centers(p.rate.size, kernel) for p in pieces])
    measured = np.concatenate([p.gyro for p in pieces])
    design = np.stack([np.concatenate([p.rate for p in pieces]), np.ones(centres.size)], axis=1)
    reach = 0.5 * kernel.length
    rate = design[:, 0]
    clips = []
    for candidate in candidates:
        axis, sign, level, runs = candidate
        on_run = np.zeros(centres.size, dtype=bool)
        near_run = np.zeros(centres.size, dtype=bool)
        for a, b in runs:
            hit = (centres >= a) & (centres < b)
            if not hit.any():
                distance = np.abs(centres - 0.5 * (a + b))
                hit = distance == distance.min()
            on_run |= hit
            near_run |= (centres >= a - reach) & (centres < b + reach)
        # The channel against the encoder rate on its rows at speed that no run of its own
        # touches: a gain and an offset fitted there (a clip would bias a fit of all rows).
        reference = ~near_run & (sign * measured[:, axis] >= FAST_FRACTION * abs(level))
        if reference.sum() < MIN_REFERENCE_ROWS:
            continue
        gain, offset = np.linalg.lstsq(design[reference], measured[reference, axis],
                                       rcond=None)[0]
        residual = measured[:, axis] - (gain * rate + offset)
        shortfall = float(np.mean(-sign * residual[on_run]))
        spread = MAD_TO_SIGMA * float(np.median(np.abs(residual[reference]
                                                       - np.median(residual[reference]))))
        if shortfall <= max(SHORTFALL_FRACTION * abs(level), SHORTFALL_SPREADS * spread):
            continue
        found = runs_mask(size, runs)
        mask |= found
        clips.append(candidate.clip(prep.imu_time, (
            f'there it falls {shortfall:.3g} rad/s short of the encoder rate times the gain of '
            f'the gyro at speed, against a {spread:.3g} rad/s spread elsewhere')))
    return mask, clips


def clipped_by_scale(prep: PreparedRecording, joint: int, ranges: Sequence[tuple[int, int]],
                     scale: float, kernel: Kernel, lag_s: float, noise: float,
                     min_length: int, windows: Sequence[JointWindow]
                     ) -> tuple[NDArray[np.bool_], list[NoisyClip]]:
    """
    Return the near-level gyro runs of a joint whose fit fails the encoder-scale check.

    Nothing when the joint's ``scale`` passes it (``quality.SCALE_ERROR``).

    Where a clip leaves no unclipped rows at speed to compare with (``find_noisy_clipping``
    needs them: a fast arc of a few samples' ramps, 13 Hz encoders), the failed scale is the
    evidence: the runs near each channel's extreme (``near_level_candidates``) are clipped when
    the joint fitted without them passes the check. Otherwise nothing is found and the joint
    fails as before.

    Returns
    -------
    mask : numpy.ndarray of bool, shape (N,)
        Grid samples found clipped.
    clips : list of NoisyClip
        One per channel and sign.

    """
    none: tuple[NDArray[np.bool_], list[NoisyClip]] = (
        np.zeros(prep.imu_time.size, dtype=bool), [])
    if abs(scale - 1.0) <= SCALE_ERROR:
        return none
    candidates = near_level_candidates(prep, ranges, noise)
    if not candidates:
        return none
    held = runs_mask(prep.imu_time.size, [r for c in candidates for r in c.runs])
    trial = with_left_out(prep, held)
    trial_ranges = [r for w in windows
                    for r in window_index_ranges(trial, w, lag_s, min_length)]
    if not trial_ranges:
        return none
    trial_scale = fit_joint(trial, joint, trial_ranges, kernel, lag_s,
                            trial.gravity_on).scale
    if abs(trial_scale - 1.0) > SCALE_ERROR:
        return none
    evidence = (f'with them the gyro turns {scale:.4g} rad per encoder unit, without them '
                f'{trial_scale:.4g} (expected 1)')
    return held, [c.clip(prep.imu_time, evidence) for c in candidates]


def suspected_clipping(prep: PreparedRecording, ranges: Sequence[tuple[int, int]],
                       scale: float, noise: float) -> str | None:
    """
    Return what to add to a failed encoder-scale check when a clip could explain it.

    Only for a ``scale`` in [``MIN_CLIPPED_SCALE``, 1 - ``SCALE_ERROR``) with runs near a gyro
    channel's extreme in the joint's ranges (``near_level_candidates``) that neither search
    could decide on; else None.
    """
    if not MIN_CLIPPED_SCALE <= scale < 1.0 - SCALE_ERROR:
        return None
    candidates = near_level_candidates(prep, ranges, noise)
    if not candidates:
        return None
    parts = []
    for c in candidates:
        count = sum(b - a for a, b in c.runs)
        parts.append(f'axis {"xyz"[c.axis]} near {c.level:+.4g} rad/s for {count} samples '
                     f'in {len(c.runs)} run{"s" if len(c.runs) > 1 else ""}')
    return (f'or the gyro clipped: {"; ".join(parts)}, with too little unclipped motion at '
            'speed beside them to tell a clip from a cruise (slower arcs or a larger gyro '
            'range would)')
