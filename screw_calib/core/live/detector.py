"""
Live identification: bounded ring buffers and on-line recognition of single-joint arc groups.

Samples arrive one at a time, IMU and joint encoders on their own streams and in any interleaving
(as from two DDS topics). ``LiveArcDetector`` keeps the last ``buffer_s`` seconds of both in
fixed-size ring buffers and watches the joint stream for a *completed arc group*: starting from a
rest pose (every joint still), exactly one joint leaves it by more than ``motion_threshold_rad``,
moves (one or more arcs, any profile, any source: a commander or a person jogging the joint) and
comes back to the rest pose, where it stays for ``group_end_rest_s``. The group's window (the rest
before the first motion, the motion, the rest after it) is then cut out of the buffers as a
``Recording`` of that one joint, ready for the identification engine.

Decisions depend only on the header stamps and values of the samples, never on arrival times,
so feeding a recorded ``Recording`` through ``feed_recording`` gives exactly the windows that the
identifier node finds when the same bag is replayed to it over DDS without loss.

Screws are identified in the IMU frame at the rest pose; a group whose rest pose is not the home
pose (within ``home_tolerance_rad``) is skipped with a reason, since its screw would be written in
another frame.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.constants import NS_PER_S, S_PER_NS
from screw_calib.core.errors import DataError, ShapeError
from screw_calib.core.identification import excursions
from screw_calib.core.kinematics import FloatArray
from screw_calib.core.live.config import LiveConfig
from screw_calib.core.live.ring_buffer import RingBuffer
from screw_calib.core.recording import Recording

MAX_PENDING_GROUPS = 8
MAX_REPORTED_SKIPS = 32


@dataclass(frozen=True)
class ArcGroup:
    """
    A completed single-joint arc group, cut out of the buffers.

    Attributes
    ----------
    joint_name : str
        The joint that moved.
    joint_index : int
        Its column in ``LiveConfig.joint_names``.
    start_ns, end_ns : int
        Window bounds [ns] (rest before the motion to the end of the rest after it).
    arcs : int
        Excursions from the rest pose.
    sweep_rad : float
        Largest excursion from the rest pose [rad or m].
    rest_pose : numpy.ndarray, shape (n,)
        The rest pose the group started from and returned to.
    recording : Recording
        IMU samples and this joint's encoder samples inside the window.

    """

    joint_name: str
    joint_index: int
    start_ns: int
    end_ns: int
    arcs: int
    sweep_rad: float
    rest_pose: FloatArray
    recording: Recording


@dataclass(frozen=True)
class SkippedGroup:
    """A motion that did not make a usable group, and why."""

    joint_name: str
    start_ns: int
    end_ns: int
    reason: str


@dataclass
class _Motion:
    joint_index: int
    onset_ns: int
    window_start_ns: int
    sweep_rad: float = 0.0
    returned_since_ns: int | None = None
    arcs: int = 0


@dataclass
class LiveStatus:
    """Counters of the detector (what the node reports on its status topic)."""

    imu_samples: int = 0
    joint_samples: int = 0
    imu_out_of_order: int = 0
    joint_out_of_order: int = 0
    groups_completed: int = 0
    groups_skipped: int = 0
    state: str = 'settling'
    skipped: deque = field(default_factory=lambda: deque(maxlen=MAX_REPORTED_SKIPS))

    def as_dict(self) -> dict:
        """Plain mapping (for JSON)."""
        return {
            'imu_samples': self.imu_samples, 'joint_samples': self.joint_samples,
            'imu_out_of_order': self.imu_out_of_order,
            'joint_out_of_order': self.joint_out_of_order,
            'groups_completed': self.groups_completed, 'groups_skipped': self.groups_skipped,
            'state': self.state,
            'skipped': [{'joint': s.joint_name, 'start_ns': s.start_ns, 'end_ns': s.end_ns,
                         'reason': s.reason} for s in self.skipped],
        }


class LiveArcDetector:
    """
    Recognise completed single-joint arc groups in streams of IMU and joint samples.

    Memory is fixed at construction: two ring buffers of ``buffer_s`` seconds and at most
    ``MAX_PENDING_GROUPS`` groups waiting for their IMU samples.

    Parameters
    ----------
    config : LiveConfig
        Detection settings.

    """

    def __init__(self, config: LiveConfig) -> None:
        """Allocate the buffers."""
        self.config = config
        n = len(config.joint_names)
        self._imu = RingBuffer(int(math.ceil(config.buffer_s * config.imu_rate_max_hz)) + 2, 6)
        self._joints = RingBuffer(
            int(math.ceil(config.buffer_s * config.joint_rate_max_hz)) + 2, n)
        self._threshold = float(config.motion_threshold_rad)
        self._home = None if config.home is None else np.array(config.home)
        self._rest: FloatArray | None = None
        self._candidate: FloatArray | None = None
        self._candidate_since_ns = 0
        self._quiet_since_ns = 0
        self._motion: _Motion | None = None
        self._pending: deque[tuple[_Motion, int, FloatArray]] = deque()
        self._last_imu_ns: int | None = None
        self._last_joint_ns: int | None = None
        self.status = LiveStatus()

    @property
    def buffer_bytes(self) -> int:
        """Bytes held by the two ring buffers (fixed at construction)."""
        return self._imu.nbytes + self._joints.nbytes

    @property
    def home(self) -> FloatArray | None:
        """Home pose in use (given, or the first rest pose), shape (n,); None until known."""
        return None if self._home is None else self._home.copy()

    @property
    def rest_pose(self) -> FloatArray | None:
        """Return the current rest pose, shape (n,); None while settling."""
        return None if self._rest is None else self._rest.copy()

    # --- input ---------------------------------------------------------------------------------

    def add_imu(self, stamp_ns: int, gyro: ArrayLike, accel: ArrayLike) -> list[ArcGroup]:
        """
        Take one IMU sample; return the groups it completes (whose IMU data it covers).

        Parameters
        ----------
        stamp_ns : int
            Header stamp [ns]; a stamp not after the previous one is counted and dropped.
        gyro : array_like, shape (3,)
            Angular rate [rad/s].
        accel : array_like, shape (3,)
            Specific force [m/s^2].

        """
        stamp_ns = int(stamp_ns)
        if self._last_imu_ns is not None and stamp_ns <= self._last_imu_ns:
            self.status.imu_out_of_order += 1
            return []
        row = np.empty(6)
        row[:3] = gyro
        row[3:] = accel
        if not np.all(np.isfinite(row)):
            raise DataError(f'imu sample at {stamp_ns} ns: expected finite values, got {row}')
        self._last_imu_ns = stamp_ns
        self._imu.push(stamp_ns, row)
        self.status.imu_samples += 1
        return self._release()

    def add_imu_batch(self, stamp_ns: ArrayLike, gyro: ArrayLike,
                      accel: ArrayLike) -> list[ArcGroup]:
        """
        Take many IMU samples at once (same rules as ``add_imu``, vectorised).

        Parameters
        ----------
        stamp_ns : array_like of int64, shape (k,)
            Header stamps [ns] in arrival order; stamps not after every earlier one are
            counted and dropped.
        gyro, accel : array_like, shape (k, 3)
            Angular rate [rad/s] and specific force [m/s^2].

        """
        stamps = np.asarray(stamp_ns, dtype=np.int64).reshape(-1)
        rows = np.concatenate([np.asarray(gyro, dtype=np.float64).reshape(-1, 3),
                               np.asarray(accel, dtype=np.float64).reshape(-1, 3)], axis=1)
        if rows.shape[0] != stamps.size:
            raise ShapeError(f'gyro, accel: expected {stamps.size} rows, got {rows.shape[0]}')
        if stamps.size == 0:
            return []
        bad = ~np.isfinite(rows).all(axis=1)
        if bad.any():
            first = int(np.flatnonzero(bad)[0])
            raise DataError(f'imu sample at {stamps[first]} ns: expected finite values, '
                            f'got {rows[first]}')
        previous = np.maximum.accumulate(np.concatenate([
            [self._last_imu_ns if self._last_imu_ns is not None else np.iinfo(np.int64).min],
            stamps[:-1]]))
        fresh = stamps > previous
        self.status.imu_out_of_order += int(stamps.size - np.count_nonzero(fresh))
        stamps, rows = stamps[fresh], rows[fresh]
        if stamps.size == 0:
            return []
        self._imu.push_many(stamps, rows)
        self._last_imu_ns = int(stamps[-1])
        self.status.imu_samples += int(stamps.size)
        return self._release()

    def add_joint_state(self, stamp_ns: int, positions: ArrayLike) -> list[ArcGroup]:
        """
        Take one joint sample; return the groups now complete and covered by IMU data.

        Parameters
        ----------
        stamp_ns : int
            Header stamp [ns]; a stamp not after the previous one is counted and dropped.
        positions : array_like, shape (n,)
            Positions in ``joint_names`` order [rad or m].

        """
        stamp_ns = int(stamp_ns)
        q = np.asarray(positions, dtype=np.float64)
        if q.shape != (len(self.config.joint_names),):
            raise ShapeError(f'positions: expected shape ({len(self.config.joint_names)},), '
                             f'got {q.shape}')
        if not np.all(np.isfinite(q)):
            raise DataError(f'joint sample at {stamp_ns} ns: expected finite positions, got {q}')
        if self._last_joint_ns is not None and stamp_ns <= self._last_joint_ns:
            self.status.joint_out_of_order += 1
            return []
        self._last_joint_ns = stamp_ns
        self._joints.push(stamp_ns, q)
        self.status.joint_samples += 1
        self._step(stamp_ns, q)
        return self._release()

    def flush(self) -> list[ArcGroup]:
        """
        End of data: complete the group in progress if its joint is back at rest.

        A group whose joint has been back at the rest pose for at least ``min_end_rest_s``
        (but not yet ``group_end_rest_s``) when the data stop is completed with the data
        received; groups waiting for IMU samples are cut at the last IMU stamp.

        Returns
        -------
        list of ArcGroup
            Groups completed by the flush.

        """
        if self._last_joint_ns is None or self._last_imu_ns is None:
            return []
        end_ns = min(self._last_joint_ns, self._last_imu_ns)
        motion = self._motion
        if motion is not None:
            returned = motion.returned_since_ns
            if returned is not None and end_ns - returned >= self.config.min_end_rest_s * NS_PER_S:
                self._complete(motion, end_ns)
            else:
                self._skip(motion.joint_index, motion.window_start_ns, end_ns,
                           'data ended before the joint was back at rest')
                self._motion = None
        self._pending = deque((m, min(end, end_ns), rest) for m, end, rest in self._pending)
        return self._release()

    # --- state machine -------------------------------------------------------------------------

    def _settle(self, stamp_ns: int, q: FloatArray) -> None:
        """Look for a pose all joints hold for ``settle_s``; it becomes the rest pose."""
        if self._candidate is None or np.max(np.abs(q - self._candidate)) > self._threshold:
            self._candidate = q.copy()
            self._candidate_since_ns = stamp_ns
            return
        if stamp_ns - self._candidate_since_ns >= self.config.settle_s * NS_PER_S:
            self._rest = self._candidate
            self._candidate = None
            self._quiet_since_ns = self._candidate_since_ns
            if self._home is None:
                self._home = self._rest.copy()
            self.status.state = 'rest'

    def _skip(self, joint_index: int, start_ns: int, end_ns: int, reason: str) -> None:
        name = self.config.joint_names[joint_index] if joint_index >= 0 else ''
        self.status.skipped.append(SkippedGroup(name, start_ns, end_ns, reason))
        self.status.groups_skipped += 1

    def _unsettle(self) -> None:
        self._motion = None
        self._rest = None
        self._candidate = None
        self.status.state = 'settling'

    def _step(self, stamp_ns: int, q: FloatArray) -> None:
        if self._rest is None:
            self._settle(stamp_ns, q)
            return
        away = np.abs(q - self._rest) > self._threshold
        motion = self._motion
        if motion is not None:
            others = away.copy()
            others[motion.joint_index] = False
            returned = motion.returned_since_ns
            if others.any() and returned is not None and (
                    stamp_ns - returned >= self.config.min_end_rest_s * NS_PER_S):
                # The joint is back at rest and another one starts: its group is over. The
                # rest between them is split so that neither window sees the other's motion
                # (a joint starts moving before it crosses the threshold).
                split = stamp_ns - min((stamp_ns - returned) // 2, NS_PER_S // 2)
                self._complete(motion, split)
                self._quiet_since_ns = split
                motion = None
        if motion is None:
            moving = np.flatnonzero(away)
            if moving.size == 0:
                return
            if moving.size > 1:
                self._skip(-1, stamp_ns, stamp_ns,
                           'several joints started moving together: '
                           + ', '.join(self.config.joint_names[i] for i in moving))
                self._unsettle()
                return
            start = max(stamp_ns - int(self.config.pre_rest_s * NS_PER_S), self._quiet_since_ns)
            self._motion = _Motion(int(moving[0]), stamp_ns, start)
            self.status.state = f'moving {self.config.joint_names[int(moving[0])]}'
            return
        j = motion.joint_index
        others = away.copy()
        others[j] = False
        if others.any():
            self._skip(j, motion.window_start_ns, stamp_ns,
                       'another joint moved during the group: '
                       + ', '.join(self.config.joint_names[i] for i in np.flatnonzero(others)))
            self._unsettle()
            return
        motion.sweep_rad = max(motion.sweep_rad, float(abs(q[j] - self._rest[j])))
        if away[j]:
            motion.returned_since_ns = None
        elif motion.returned_since_ns is None:
            motion.returned_since_ns = stamp_ns
        elif stamp_ns - motion.returned_since_ns >= self.config.group_end_rest_s * NS_PER_S:
            self._complete(motion, stamp_ns)
        if motion is self._motion and stamp_ns - motion.window_start_ns > (
                self.config.buffer_s - self.config.imu_wait_s) * NS_PER_S:
            self._skip(j, motion.window_start_ns, stamp_ns,
                       f'group longer than the {self.config.buffer_s:g} s buffer')
            self._unsettle()

    def _complete(self, motion: _Motion, stamp_ns: int) -> None:
        self._motion = None
        self._quiet_since_ns = motion.returned_since_ns or stamp_ns
        self.status.state = 'rest'
        j = motion.joint_index
        if not self._joints.holds_since(motion.onset_ns):
            self._skip(j, motion.window_start_ns, stamp_ns,
                       'window no longer in the buffers (buffer_s too short)')
            return
        motion.arcs = self._count_arcs(motion, stamp_ns)
        if motion.arcs < self.config.min_arcs:
            self._skip(j, motion.window_start_ns, stamp_ns,
                       f'{motion.arcs} arc(s), expected at least {self.config.min_arcs}')
            return
        if motion.sweep_rad < self.config.min_sweep_rad:
            self._skip(j, motion.window_start_ns, stamp_ns,
                       f'sweep {math.degrees(motion.sweep_rad):.2f} deg, expected at least '
                       f'{math.degrees(self.config.min_sweep_rad):.2f} deg')
            return
        offset = np.abs(self._rest - self._home)
        if np.max(offset) > self.config.home_tolerance_rad:
            worst = int(np.argmax(offset))
            self._skip(j, motion.window_start_ns, stamp_ns,
                       f'rest pose is {offset[worst]:.4f} from home on joint '
                       f'{self.config.joint_names[worst]}, expected within '
                       f'{self.config.home_tolerance_rad:.4f}; arcs must start from home')
            return
        if len(self._pending) >= MAX_PENDING_GROUPS:
            self._skip(j, motion.window_start_ns, stamp_ns,
                       'too many groups waiting for IMU data')
            return
        self._pending.append((motion, stamp_ns, self._rest.copy()))

    def _count_arcs(self, motion: _Motion, end_ns: int) -> int:
        """Excursions of the moving joint from the rest pose, from its onset to ``end_ns``."""
        j = motion.joint_index
        stamps, q = self._joints.column_window(motion.onset_ns, end_ns, j)
        # Every return to the rest pose ends an arc, as the motion threshold judges it.
        return len(excursions((stamps - stamps[0]) * S_PER_NS, q, float(self._rest[j]),
                              self._threshold, min_home_rest_s=0.0))

    def _release(self) -> list[ArcGroup]:
        """Cut out every pending group whose IMU samples have all arrived."""
        done: list[ArcGroup] = []
        while self._pending:
            motion, end_ns, rest = self._pending[0]
            imu_newest = self._imu.newest_ns
            if imu_newest is None or imu_newest < end_ns:
                joint_newest = self._last_joint_ns or end_ns
                if joint_newest - end_ns > self.config.imu_wait_s * NS_PER_S:
                    self._pending.popleft()
                    self._skip(motion.joint_index, motion.window_start_ns, end_ns,
                               f'no IMU samples up to the group end within '
                               f'{self.config.imu_wait_s:g} s')
                    continue
                break
            self._pending.popleft()
            group = self._cut(motion, end_ns, rest)
            if group is not None:
                done.append(group)
        return done

    def _cut(self, motion: _Motion, end_ns: int, rest: FloatArray) -> ArcGroup | None:
        j = motion.joint_index
        start_ns = motion.window_start_ns
        # Only overwritten history is lost history: data that start late just start late.
        if any(ring.total > ring.size and (ring.oldest_ns or end_ns) > start_ns
               for ring in (self._imu, self._joints)):
            self._skip(j, start_ns, end_ns, 'window no longer in the buffers (buffer_s too short)')
            return None
        imu_stamps, imu_values = self._imu.window(start_ns, end_ns)
        joint_stamps, joint_values = self._joints.window(start_ns, end_ns)
        if imu_stamps.size < 2 or joint_stamps.size < 2:
            self._skip(j, start_ns, end_ns,
                       f'window holds {imu_stamps.size} IMU and {joint_stamps.size} joint '
                       f'samples, expected at least 2 of each')
            return None
        recording = Recording(imu_stamp_ns=imu_stamps, gyro=imu_values[:, :3],
                              accel=imu_values[:, 3:], joint_stamp_ns=joint_stamps,
                              joint_names=(self.config.joint_names[j],),
                              joint_positions=joint_values[:, j:j + 1])
        self.status.groups_completed += 1
        return ArcGroup(self.config.joint_names[j], j, start_ns, end_ns, motion.arcs,
                        motion.sweep_rad, rest, recording)


def merged_samples(recording: Recording) -> Iterator[tuple[str, int, int]]:
    """Yield ``('imu' | 'joint', stamp_ns, row)`` in stamp order; IMU first on equal stamps."""
    kinds = np.concatenate([np.zeros(recording.imu_stamp_ns.size, dtype=np.int8),
                            np.ones(recording.joint_stamp_ns.size, dtype=np.int8)])
    stamps = np.concatenate([recording.imu_stamp_ns, recording.joint_stamp_ns])
    rows = np.concatenate([np.arange(recording.imu_stamp_ns.size),
                           np.arange(recording.joint_stamp_ns.size)])
    order = np.lexsort((kinds, stamps))
    for index in order:
        yield ('imu' if kinds[index] == 0 else 'joint'), int(stamps[index]), int(rows[index])


def feed_recording(detector: LiveArcDetector, recording: Recording,
                   flush: bool = True) -> list[ArcGroup]:
    """
    Feed a whole recording sample by sample (as the node would receive it); return the groups.

    With ``flush`` the end of the recording ends the data (``LiveArcDetector.flush``).

    The recording's joint columns are reordered to ``detector.config.joint_names``.

    """
    names = recording.joint_names
    try:
        columns = [names.index(name) for name in detector.config.joint_names]
    except ValueError as err:
        raise DataError(f'recording joint_names: expected {detector.config.joint_names}, '
                        f'got {names}') from err
    positions = recording.joint_positions[:, columns]
    groups: list[ArcGroup] = []
    for kind, stamp_ns, row in merged_samples(recording):
        if kind == 'imu':
            groups += detector.add_imu(stamp_ns, recording.gyro[row], recording.accel[row])
        else:
            groups += detector.add_joint_state(stamp_ns, positions[row])
    if flush:
        groups += detector.flush()
    return groups
