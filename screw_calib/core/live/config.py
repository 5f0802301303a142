"""Settings of live arc-group detection, validated on construction."""

from __future__ import annotations

from dataclasses import dataclass
import math

from screw_calib.core.errors import ModelError, ShapeError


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
