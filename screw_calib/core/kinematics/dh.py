"""Modified Denavit-Hartenberg tables (Craig convention, thesis table 6.3) turned into screws."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.errors import ModelError, ShapeError
from screw_calib.core.kinematics.lie import adjoint, FloatArray, invert_transform
from screw_calib.core.kinematics.model import ArmModel, Joint


@dataclass(frozen=True)
class ModifiedDHRow:
    """
    One row of a modified-DH table: ``T = RotX(alpha) TransX(a) RotZ(theta) TransZ(d)``.

    Attributes
    ----------
    alpha : float
        Twist ``alpha_{i-1}`` about the previous x axis [rad].
    a : float
        Length ``a_{i-1}`` along the previous x axis [m].
    d : float
        Offset ``d_i`` along the new z axis [m] (the variable of a prismatic joint).
    theta : float
        Angle ``theta_i`` about the new z axis [rad] (the variable of a revolute joint) added
        to the joint position.
    type : str
        ``'revolute'``, ``'prismatic'`` or ``'fixed'`` (a tool row).

    """

    alpha: float
    a: float
    d: float
    theta: float = 0.0
    type: str = 'revolute'  # noqa: A003 (the joint type, named as in URDF and Joint)

    def transform(self, position: float = 0.0) -> FloatArray:
        """Return the link transform for a joint position [rad or m], shape (4, 4)."""
        theta = self.theta + (position if self.type == 'revolute' else 0.0)
        d = self.d + (position if self.type == 'prismatic' else 0.0)
        ca, sa = math.cos(self.alpha), math.sin(self.alpha)
        ct, st = math.cos(theta), math.sin(theta)
        return np.array([
            [ct, -st, 0.0, self.a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0.0, 0.0, 0.0, 1.0],
        ])


def dh_frames(rows: Sequence[ModifiedDHRow], positions: ArrayLike) -> FloatArray:
    """
    Frames of every row in the base frame for the given positions of the moving rows.

    Parameters
    ----------
    rows : sequence of ModifiedDHRow
        Table, base first; ``'fixed'`` rows take no position.
    positions : array_like, shape (n,)
        Positions of the non-fixed rows, in order.

    Returns
    -------
    numpy.ndarray, shape (len(rows), 4, 4)
        ``T_base_i`` for each row.

    """
    q = np.asarray(positions, dtype=np.float64).reshape(-1)
    moving = [r for r in rows if r.type != 'fixed']
    if q.size != len(moving):
        raise ShapeError(f'positions: expected {len(moving)} values, got {q.size}')
    frames = []
    current = np.eye(4)
    k = 0
    for row in rows:
        if row.type == 'fixed':
            current = current @ row.transform()
        else:
            current = current @ row.transform(q[k])
            k += 1
        frames.append(current)
    return np.stack(frames)


def arm_from_modified_dh(rows: Sequence[ModifiedDHRow], home: ArrayLike,
                         imu_mount: ArrayLike | None = None,
                         names: Sequence[str] | None = None,
                         reference_frame: str = 'imu_home',
                         imu_frame: str = 'imu_link') -> tuple[ArmModel, FloatArray]:
    """
    Convert a modified-DH table into screws in the IMU-at-home reference frame.

    Parameters
    ----------
    rows : sequence of ModifiedDHRow
        Table, base first; trailing ``'fixed'`` rows describe the tool frame.
    home : array_like, shape (n,)
        Joint positions of the home pose [rad or m].
    imu_mount : array_like, shape (4, 4), optional
        IMU pose in the last row's frame (default identity).
    names : sequence of str, optional
        Joint names (default ``joint_1 ... joint_n``).
    reference_frame, imu_frame : str
        Frame names stored in the model.

    Returns
    -------
    model : ArmModel
        Screws in the reference frame, ``T(home) = I``.
    base_to_reference : numpy.ndarray, shape (4, 4)
        Pose of the reference frame (IMU at home) in the DH base frame.

    """
    home_q = np.asarray(home, dtype=np.float64).reshape(-1)
    moving = [i for i, r in enumerate(rows) if r.type != 'fixed']
    if names is None:
        names = [f'joint_{k + 1}' for k in range(len(moving))]
    if len(names) != len(moving):
        raise ModelError(f'names: expected {len(moving)} names, got {len(names)}')
    mount = np.eye(4) if imu_mount is None else np.asarray(imu_mount, dtype=np.float64)
    if mount.shape != (4, 4):
        raise ShapeError(f'imu_mount: expected shape (4, 4), got {mount.shape}')
    frames = dh_frames(rows, home_q)
    base_to_reference = frames[-1] @ mount
    to_reference = adjoint(invert_transform(base_to_reference))
    joints = []
    for k, index in enumerate(moving):
        frame = frames[index]
        z_axis, origin = frame[:3, 2], frame[:3, 3]
        if rows[index].type == 'revolute':
            screw_base = np.concatenate([z_axis, np.cross(origin, z_axis)])
        else:
            screw_base = np.concatenate([np.zeros(3), z_axis])
        screw = to_reference @ screw_base
        axis = screw[:3] if rows[index].type == 'revolute' else screw[3:]
        point = np.cross(axis, screw[3:]) if rows[index].type == 'revolute' else np.zeros(3)
        joints.append(Joint(name=names[k], type=rows[index].type, axis=axis, point=point,
                            home=float(home_q[k])))
    model = ArmModel(tuple(joints), reference_frame=reference_frame, imu_frame=imu_frame)
    return model, base_to_reference
