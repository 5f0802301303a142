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
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from screw_calib.core.constants import NS_PER_S
from screw_calib.core.errors import DataError, ModelError, ShapeError
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.kinematics import ArmModel, FloatArray, Joint
from screw_calib.core.recording import Recording

MAX_PENDING_GROUPS = 8
MAX_REPORTED_SKIPS = 32


@dataclass(frozen=True)
class LiveConfig:
    """
    Settings of live arc-group detection.

    Attributes
    ----------
    joint_names : tuple of str
        Joints watched, in chain order; the columns of the positions passed to
        ``add_joint_state``.
    buffer_s : float
        History kept in the ring buffers [s]; a group longer than this is skipped. Range (1, 3600].
    imu_rate_max_hz : float
        Highest IMU rate to size the IMU ring for [Hz]. Range (0, 20000].
    joint_rate_max_hz : float
        Highest JointState rate to size the joint ring for [Hz]. Range (0, 20000].
    motion_threshold_rad : float
        A joint farther than this from the rest pose is moving [rad or m]. Range (0, 0.5].
    settle_s : float
        All joints within the threshold of a candidate pose this long makes it the rest pose [s].
    group_end_rest_s : float
        The moving joint back at the rest pose this long completes its group [s]; choose it
        longer than the rests between the arcs of one group.
    pre_rest_s : float
        Rest kept in the window before the first motion [s].
    min_end_rest_s : float
        Least rest after the motion that still completes a group when another joint starts
        moving (or the data end) before ``group_end_rest_s`` has passed [s].
    min_arcs : int
        Fewest excursions from the rest pose a group needs. Range [1, 1000].
    min_sweep_rad : float
        Smallest largest-excursion a group needs [rad or m].
    home : tuple of float or None
        Known home pose, chain order; ``None``: the first rest pose seen becomes home.
    home_tolerance_rad : float
        A rest pose farther than this from home (any joint) is not home [rad or m].
    imu_wait_s : float
        How far joint stamps may run past a completed group's end while waiting for the IMU
        samples that cover it, before it is skipped [s].

    """

    joint_names: tuple[str, ...]
    buffer_s: float = 120.0
    imu_rate_max_hz: float = 2500.0
    joint_rate_max_hz: float = 1200.0
    motion_threshold_rad: float = math.radians(0.5)
    settle_s: float = 0.5
    group_end_rest_s: float = 1.5
    pre_rest_s: float = 1.0
    min_end_rest_s: float = 0.3
    min_arcs: int = 2
    min_sweep_rad: float = math.radians(5.0)
    home: tuple[float, ...] | None = None
    home_tolerance_rad: float = math.radians(0.5)
    imu_wait_s: float = 30.0

    def __post_init__(self) -> None:
        """Validate ranges; errors name the field, the range and the value."""
        names = tuple(str(name) for name in self.joint_names)
        if not names or len(set(names)) != len(names) or not all(names):
            raise ModelError(f'joint_names: expected unique non-empty names, got {names}')
        object.__setattr__(self, 'joint_names', names)
        ranges = {
            'buffer_s': (1.0, 3600.0), 'imu_rate_max_hz': (1e-3, 20000.0),
            'joint_rate_max_hz': (1e-3, 20000.0), 'motion_threshold_rad': (1e-6, 0.5),
            'settle_s': (0.0, 60.0), 'group_end_rest_s': (0.01, 60.0), 'pre_rest_s': (0.0, 60.0),
            'min_end_rest_s': (0.0, 60.0),
            'min_sweep_rad': (0.0, 10.0), 'home_tolerance_rad': (1e-6, 1.0),
            'imu_wait_s': (0.0, 60.0),
        }
        for label, (low, high) in ranges.items():
            value = getattr(self, label)
            if not isinstance(value, (int, float)) or not low <= value <= high:
                raise ValueError(f'{label}: expected a number in [{low}, {high}], got {value!r}')
        if not isinstance(self.min_arcs, int) or not 1 <= self.min_arcs <= 1000:
            raise ValueError(f'min_arcs: expected an integer in [1, 1000], got {self.min_arcs!r}')
        if self.home is not None:
            home = tuple(float(value) for value in self.home)
            if len(home) != len(names) or not all(math.isfinite(v) for v in home):
                raise ShapeError(f'home: expected {len(names)} finite numbers, got {self.home}')
            object.__setattr__(self, 'home', home)


class RingBuffer:
    """
    Fixed-capacity history of stamped rows; the oldest rows are overwritten.

    Parameters
    ----------
    capacity : int
        Rows kept.
    width : int
        Values per row.

    """

    def __init__(self, capacity: int, width: int) -> None:
        """
        Preallocate the storage: memory is fixed from here on.

        The arrays are written once here, so their pages are resident from the start: the
        process's memory does not creep up while the ring fills (np.zeros alone maps pages
        lazily, which looked like a leak in a soak test).

        """
        if capacity < 2:
            raise ValueError(f'capacity: expected at least 2 rows, got {capacity}')
        self.capacity = int(capacity)
        self.width = int(width)
        self._stamps = np.empty(self.capacity, dtype=np.int64)
        self._stamps.fill(0)
        self._values = np.empty((self.capacity, self.width))
        self._values.fill(0.0)
        self._next = 0
        self.size = 0
        self.total = 0

    def push(self, stamp_ns: int, values: ArrayLike) -> None:
        """Append one row (the caller guarantees increasing stamps)."""
        self._stamps[self._next] = stamp_ns
        self._values[self._next] = values
        self._next = (self._next + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.total += 1

    def push_many(self, stamps_ns: NDArray[np.int64], values: FloatArray) -> None:
        """Append rows in order (only the last ``capacity`` of a long batch are kept)."""
        count = int(stamps_ns.shape[0])
        if count == 0:
            return
        keep = min(count, self.capacity)
        index = (self._next + np.arange(count - keep, count)) % self.capacity
        self._stamps[index] = stamps_ns[count - keep:]
        self._values[index] = values[count - keep:]
        self._next = (self._next + count) % self.capacity
        self.size = min(self.size + count, self.capacity)
        self.total += count

    @property
    def oldest_ns(self) -> int | None:
        """Stamp of the oldest row kept, or None when empty."""
        if self.size == 0:
            return None
        return int(self._stamps[(self._next - self.size) % self.capacity])

    @property
    def newest_ns(self) -> int | None:
        """Stamp of the newest row, or None when empty."""
        if self.size == 0:
            return None
        return int(self._stamps[(self._next - 1) % self.capacity])

    @property
    def nbytes(self) -> int:
        """Bytes of storage held (fixed at construction)."""
        return int(self._stamps.nbytes + self._values.nbytes)

    def _segments(self) -> list[tuple[int, int]]:
        """Index ranges of the kept rows in the storage, oldest first (one, or two if wrapped)."""
        start = (self._next - self.size) % self.capacity
        if start + self.size <= self.capacity:
            return [(start, start + self.size)]
        return [(start, self.capacity), (0, self._next)]

    def window(self, start_ns: int, end_ns: int) -> tuple[NDArray[np.int64], FloatArray]:
        """
        Copy of the rows with ``start_ns <= stamp <= end_ns``, oldest first.

        Only the window is copied (the ring is searched in place).

        Returns
        -------
        stamps : numpy.ndarray of int64, shape (k,)
        values : numpy.ndarray, shape (k, width)

        """
        stamps, values = [], []
        for first, last in self._segments():
            segment = self._stamps[first:last]
            a = first + int(np.searchsorted(segment, start_ns, side='left'))
            b = first + int(np.searchsorted(segment, end_ns, side='right'))
            stamps.append(self._stamps[a:b])
            values.append(self._values[a:b])
        return np.concatenate(stamps), np.concatenate(values)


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
    arcs: int = 1
    sweep_rad: float = 0.0
    returned_since_ns: int | None = None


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
            if motion.returned_since_ns is not None:
                motion.arcs += 1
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


#: Identifies one joint from a single-joint window: ``engine(recording, joint_name) -> Joint``.
WindowEngine = Callable[[Recording, str], Joint]


def engine_from_identify(config_factory: Callable[[str], object] | None = None,
                         gravity: str = 'auto') -> WindowEngine:
    """
    Window engine built on ``screw_calib.core.identification.identify_recording``.

    Parameters
    ----------
    config_factory : callable, optional
        ``config_factory(joint_name) -> IdentificationConfig`` for one window; by default
        ``IdentificationConfig(joint_order=(joint_name,), gravity=gravity)``.
    gravity : str
        Gravity model of the default configuration: ``'auto'``, ``'on'`` or ``'off'``.

    """
    def factory(name: str) -> object:
        return IdentificationConfig(joint_order=(name,), gravity=gravity)

    make_config = config_factory or factory

    def engine(recording: Recording, joint_name: str) -> Joint:
        result = identify_recording(recording, make_config(joint_name))
        return result.model.joint(joint_name)

    return engine


def merge_joint(model: ArmModel | None, joint: Joint, chain: tuple[str, ...],
                known: dict[str, Joint], reference_frame: str = 'imu_home',
                imu_frame: str = 'imu_link') -> ArmModel | None:
    """
    Replace (or add) one joint; return the full model once every joint of ``chain`` is known.

    Parameters
    ----------
    model : ArmModel or None
        Current model (its joints seed ``known``); None when live identification starts empty.
    joint : Joint
        Newly identified joint.
    chain : tuple of str
        Chain order, base first.
    known : dict of str to Joint
        Joints identified so far (updated in place).
    reference_frame, imu_frame : str
        Frames for a model built from scratch (a given model keeps its own).

    Returns
    -------
    ArmModel or None
        The updated model, or None while some joint of the chain is still unknown.

    """
    if model is not None:
        for existing in model.joints:
            known.setdefault(existing.name, existing)
        reference_frame, imu_frame = model.reference_frame, model.imu_frame
    previous = known.get(joint.name)
    if previous is not None:
        # The recording knows nothing of limits: keep the ones the model had.
        joint = replace(joint, lower=previous.lower, upper=previous.upper)
    known[joint.name] = joint
    if not all(name in known for name in chain):
        return None
    return ArmModel(joints=tuple(known[name] for name in chain), reference_frame=reference_frame,
                    imu_frame=imu_frame,
                    metadata=dict(model.metadata) if model is not None else {})
