"""
The arm model: joints as screws in the reference frame, in chain order.

An ``ArmModel`` is what the identifier produces, what the calibration file stores, and what
forward kinematics, Jacobians and the URDF export consume.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ModelError, ShapeError
from screw_calib.core.kinematics.lie import as_vector, cross, FloatArray

JOINT_TYPES = ('revolute', 'prismatic')
UNIT_TOLERANCE = 1e-6
#: Below these, an axis counts as already unit and a point as already the perpendicular foot.
CANONICAL_UNIT_TOLERANCE = 8.0 * np.finfo(np.float64).eps
CANONICAL_POINT_TOLERANCE_M = 1e-12


@dataclass(frozen=True)
class JointQuality:
    """
    Optional quality figures the identifier attaches to a joint.

    Attributes
    ----------
    axis_std_deg : float
        One-sigma uncertainty of the axis direction [deg].
    point_std_mm : float
        One-sigma uncertainty of the point on the axis, perpendicular to it [mm].
    residual_rms : float
        RMS of the accelerometer fit residual [m/s^2].
    arcs : int
        Number of arcs used.
    samples : int
        Number of IMU samples used.
    warnings : tuple of str
        Human-readable warnings about observability or data quality.
    gyro_scale : float
        Gyro radian per encoder radian the lever-arm terms were fitted with (1 where the
        gyro's own scale was not significant; NaN: not estimated).
    downweighted_rows : int
        Filtered accelerometer rows the point fit down-weighted (bursts it set aside).

    """

    axis_std_deg: float = math.nan
    point_std_mm: float = math.nan
    residual_rms: float = math.nan
    arcs: int = 0
    samples: int = 0
    warnings: tuple[str, ...] = ()
    gyro_scale: float = math.nan
    downweighted_rows: int = 0


@dataclass(frozen=True)
class Joint:
    """
    One joint of a serial chain, written in the reference frame.

    Attributes
    ----------
    name : str
        Joint name as in ``sensor_msgs/JointState``.
    type : str
        ``'revolute'`` or ``'prismatic'``.
    axis : numpy.ndarray, shape (3,)
        Unit direction; positive joint motion is right-handed about (or along) it.
    point : numpy.ndarray, shape (3,)
        Foot of the perpendicular from the reference origin to the axis [m]. Zero for prismatic.
    home : float
        Joint position at the home pose [rad or m].
    lower, upper : float
        Position limits [rad or m]; ``-inf``/``inf`` when unknown.
    quality : JointQuality or None
        Identification quality, if the joint was identified.

    """

    name: str
    type: str  # noqa: A003 (a calibration-file key; the name is part of the schema)
    axis: FloatArray
    point: FloatArray
    home: float = 0.0
    lower: float = -math.inf
    upper: float = math.inf
    quality: JointQuality | None = None

    def __post_init__(self) -> None:
        """Validate and normalise the fields."""
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f'joint name: expected a non-empty string, got {self.name!r}')
        if self.type not in JOINT_TYPES:
            raise ModelError(
                f'joint {self.name!r} field type: expected one of {JOINT_TYPES}, '
                f'got {self.type!r}')
        try:
            axis = as_vector(self.axis, 3, f'joint {self.name!r} field axis')
            point = as_vector(self.point, 3, f'joint {self.name!r} field point')
        except ShapeError as err:
            raise ModelError(str(err)) from err
        norm = float(np.linalg.norm(axis))
        if abs(norm - 1.0) > UNIT_TOLERANCE:
            raise ModelError(
                f'joint {self.name!r} field axis: expected a unit vector, got norm {norm:.6g}')
        # Canonicalise only when needed, so that canonical values pass through unchanged and
        # a model written to a file and read back is bit-for-bit the same.
        if abs(norm - 1.0) > CANONICAL_UNIT_TOLERANCE:
            axis = axis / norm
        if self.type == 'revolute':
            # Store the canonical point: the foot of the perpendicular from the origin.
            along = float(axis @ point)
            if abs(along) > CANONICAL_POINT_TOLERANCE_M * max(1.0, float(np.abs(point).max())):
                point = point - axis * along
        else:
            point = np.zeros(3)
        for label in ('home', 'lower', 'upper'):
            value = getattr(self, label)
            if not isinstance(value, (int, float)) or math.isnan(value):
                raise ModelError(
                    f'joint {self.name!r} field {label}: expected a number, got {value!r}')
        if not math.isfinite(self.home):
            raise ModelError(f'joint {self.name!r} field home: expected finite, got {self.home}')
        if self.lower > self.upper:
            raise ModelError(
                f'joint {self.name!r} limits: expected lower <= upper, '
                f'got {self.lower} > {self.upper}')
        axis.setflags(write=False)
        point.setflags(write=False)
        object.__setattr__(self, 'axis', axis)
        object.__setattr__(self, 'point', point)
        object.__setattr__(self, 'home', float(self.home))
        object.__setattr__(self, 'lower', float(self.lower))
        object.__setattr__(self, 'upper', float(self.upper))

    @property
    def screw(self) -> FloatArray:
        """
        Return the unit screw ``[w; v]`` of the joint, shape (6,).

        ``v = point x axis = -axis x point`` for revolute joints; ``[0; axis]`` for prismatic.

        """
        if self.type == 'prismatic':
            return np.concatenate([np.zeros(3), self.axis])
        return np.concatenate([self.axis, cross(self.point, self.axis)])


@dataclass(frozen=True)
class ArmModel:
    """
    A serial chain identified (or given) in the reference frame.

    Attributes
    ----------
    joints : tuple of Joint
        Chain order, base joint first.
    reference_frame : str
        Frame the screws are written in: the IMU frame at home.
    imu_frame : str
        The IMU (tip) frame.

    """

    joints: tuple[Joint, ...]
    reference_frame: str = 'imu_home'
    imu_frame: str = 'imu_link'
    metadata: dict = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        """Validate the chain."""
        joints = tuple(self.joints)
        if not joints:
            raise ModelError('joints: expected at least one joint, got none')
        for joint in joints:
            if not isinstance(joint, Joint):
                raise ModelError(f'joints: expected Joint items, got {type(joint).__name__}')
        names = [j.name for j in joints]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ModelError(f'joints: expected unique names, got duplicates {duplicates}')
        for label in ('reference_frame', 'imu_frame'):
            value = getattr(self, label)
            if not isinstance(value, str) or not value:
                raise ModelError(f'{label}: expected a non-empty frame name, got {value!r}')
        if self.reference_frame == self.imu_frame:
            raise ModelError(
                f'imu_frame: expected a name different from reference_frame, '
                f'got both {self.imu_frame!r}')
        object.__setattr__(self, 'joints', joints)

    @property
    def dof(self) -> int:
        """Return the number of joints."""
        return len(self.joints)

    @property
    def names(self) -> tuple[str, ...]:
        """Joint names in chain order."""
        return tuple(j.name for j in self.joints)

    @property
    def screws(self) -> FloatArray:
        """Return the unit screws of all joints, shape (n, 6), chain order."""
        return np.stack([j.screw for j in self.joints])

    @property
    def home(self) -> FloatArray:
        """Home positions, shape (n,)."""
        return np.array([j.home for j in self.joints])

    @property
    def lower(self) -> FloatArray:
        """Lower position limits, shape (n,)."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> FloatArray:
        """Upper position limits, shape (n,)."""
        return np.array([j.upper for j in self.joints])

    def joint(self, name: str) -> Joint:
        """
        Return the joint called ``name``.

        Raises
        ------
        ModelError
            If there is no such joint.

        """
        for j in self.joints:
            if j.name == name:
                return j
        raise ModelError(f'joint name: expected one of {list(self.names)}, got {name!r}')

    def positions_vector(self, positions: ArrayLike, name: str = 'positions') -> FloatArray:
        """
        Validate joint positions for this model.

        Parameters
        ----------
        positions : array_like, shape (n,) or (N, n)
            Joint positions [rad or m], chain order.
        name : str
            Argument name used in errors.

        Returns
        -------
        numpy.ndarray, shape (n,) or (N, n)
            Float64 positions.

        """
        q = np.asarray(positions, dtype=np.float64)
        if q.ndim not in (1, 2) or q.shape[-1] != self.dof:
            raise ShapeError(f'{name}: expected shape ({self.dof},) or (N, {self.dof}), '
                             f'got {q.shape}')
        return q

    def positions_rows(self, positions: ArrayLike, name: str = 'positions') -> FloatArray:
        """
        Validate a sequence of joint positions for this model, one row per sample.

        Parameters
        ----------
        positions : array_like, shape (N, n)
            Joint positions [rad or m], chain order.
        name : str
            Argument name used in errors.

        Returns
        -------
        numpy.ndarray, shape (N, n)
            Float64 positions.

        Raises
        ------
        ShapeError
            If ``positions`` is not two-dimensional with one column per joint.

        """
        q = np.asarray(positions, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != self.dof:
            raise ShapeError(f'{name}: expected shape (N, {self.dof}), got {q.shape}')
        return q


def revolute(name: str, axis: Sequence[float], point: Sequence[float],
             home: float = 0.0, **kwargs: float) -> Joint:
    """Build a revolute joint (convenience for tests and configs)."""
    return Joint(name=name, type='revolute', axis=np.asarray(axis, dtype=float),
                 point=np.asarray(point, dtype=float), home=home, **kwargs)
