"""
A joint position servo model: each joint follows its command as a damped second-order system.

Per joint, with natural frequency ``w = 2 pi f`` and damping ratio ``z``::

    qdd = w^2 (q_c - q) + 2 z w (k_v qd_c - qd) + k_a qdd_c

``k_v`` / ``k_a`` are the velocity / acceleration feed-forward gains (defaults 1 and 0). With
velocity feed-forward the joint follows a moving command with a small following error
(about ``qdd_c / w^2``, a few milliradians for calibration arcs at 8 Hz) instead of the pure
low-pass lag ``2 z / w``; it is smooth because the command enters through a second-order filter.
Without commanded velocities (``None``) the joint is a pure second-order low-pass of the
commanded position (lag ``2 z / w``, 40 ms at 8 Hz, z = 1).

Integration is exact for commands that vary linearly within each step (first-order hold between
the previous and the current command): the state transition over ``dt`` is the matrix
exponential of the augmented linear system, cached per step length. A zero-order hold is used on
the first step after construction or ``reset``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike
from scipy.linalg import expm
from scipy.signal import lfilter, lfiltic

from screw_calib.core.errors import ShapeError
from screw_calib.core.kinematics import FloatArray


def _per_joint(value: ArrayLike, n: int, name: str, minimum: float,
               allow_equal: bool) -> FloatArray:
    """Broadcast a scalar or (n,) parameter and check it is finite and above ``minimum``."""
    try:
        array = np.broadcast_to(np.asarray(value, dtype=np.float64), (n,)).copy()
    except (TypeError, ValueError) as err:
        raise ShapeError(f'{name}: expected a number or shape ({n},), got {value!r}') from err
    ok = np.isfinite(array) & ((array >= minimum) if allow_equal else (array > minimum))
    if not ok.all():
        relation = '>=' if allow_equal else '>'
        raise ShapeError(f'{name}: expected finite values {relation} {minimum}, '
                         f'got {array.tolist()}')
    return array


class SecondOrderJointTracker:
    """
    Vectorised damped second-order joint response to position commands (with feed-forward).

    Parameters
    ----------
    n : int
        Number of joints.
    natural_frequency_hz : float or array_like, shape (n,)
        Natural frequency ``f`` [Hz] (default 8).
    damping : float or array_like, shape (n,)
        Damping ratio ``z`` (default 1: critically damped).
    initial_positions : array_like, shape (n,), optional
        Starting positions [rad] (default zeros); the joints start at rest.
    velocity_feedforward : float
        Gain ``k_v`` on the commanded velocity (default 1).
    acceleration_feedforward : float
        Gain ``k_a`` on the commanded acceleration (default 0).

    """

    def __init__(self, n: int, natural_frequency_hz: ArrayLike = 8.0,
                 damping: ArrayLike = 1.0, initial_positions: ArrayLike | None = None,
                 velocity_feedforward: float = 1.0,
                 acceleration_feedforward: float = 0.0) -> None:
        """Set up the joints at rest at ``initial_positions``."""
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ShapeError(f'n: expected an integer >= 1, got {n!r}')
        self.n = int(n)
        self.natural_frequency_hz = _per_joint(natural_frequency_hz, self.n,
                                               'natural_frequency_hz', 0.0, False)
        self.damping = _per_joint(damping, self.n, 'damping', 0.0, False)
        self.velocity_feedforward = float(velocity_feedforward)
        self.acceleration_feedforward = float(acceleration_feedforward)
        for label in ('velocity_feedforward', 'acceleration_feedforward'):
            if not math.isfinite(getattr(self, label)):
                raise ShapeError(f'{label}: expected a finite number, got {getattr(self, label)}')
        self._omega = 2.0 * math.pi * self.natural_frequency_hz
        self._cache: dict[float, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self.reset(np.zeros(self.n) if initial_positions is None else initial_positions)

    def reset(self, positions: ArrayLike, velocities: ArrayLike | None = None) -> None:
        """Put the joints at ``positions`` [rad] with ``velocities`` [rad/s] (default at rest)."""
        self._q = self._vector(positions, 'positions')
        if velocities is None:
            self._qd = np.zeros(self.n)
        else:
            self._qd = self._vector(velocities, 'velocities')
        self._qdd = np.zeros(self.n)
        self._last_input: FloatArray | None = None

    @property
    def positions(self) -> FloatArray:
        """Return the current joint positions [rad], shape (n,)."""
        return self._q.copy()

    @property
    def velocities(self) -> FloatArray:
        """Return the current joint velocities [rad/s], shape (n,)."""
        return self._qd.copy()

    @property
    def accelerations(self) -> FloatArray:
        """Return the current joint accelerations [rad/s^2], shape (n,)."""
        return self._qdd.copy()

    def _vector(self, value: ArrayLike, name: str) -> FloatArray:
        """Validate a per-joint vector, shape (n,)."""
        array = np.asarray(value, dtype=np.float64)
        if array.shape != (self.n,):
            raise ShapeError(f'{name}: expected shape ({self.n},), got {array.shape}')
        if not np.isfinite(array).all():
            raise ShapeError(f'{name}: expected finite values, got {array.tolist()}')
        return array.copy() if array is value else array

    def _input(self, positions: FloatArray, velocities: FloatArray | None,
               accelerations: FloatArray | None) -> FloatArray:
        """Effective input ``u = w^2 q_c + 2 z w k_v qd_c + k_a qdd_c`` (any leading shape)."""
        w = self._omega
        u = w * w * positions
        if velocities is not None:
            u = u + 2.0 * self.damping * w * self.velocity_feedforward * velocities
        if accelerations is not None:
            u = u + self.acceleration_feedforward * accelerations
        return u

    def _transition(self, dt: float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """
        Exact first-order-hold discretisation over ``dt``.

        Returns
        -------
        phi : numpy.ndarray, shape (n, 2, 2)
            State transition of ``[q, qd]``.
        gamma0, gamma1 : numpy.ndarray, shape (n, 2)
            Weights of the input at the start and at the end of the step.

        """
        cached = self._cache.get(dt)
        if cached is not None:
            return cached
        w = self._omega
        # States [q, qd, u, du/dt] per joint; u ramps linearly over the step.
        system = np.zeros((self.n, 4, 4))
        system[:, 0, 1] = 1.0
        system[:, 1, 0] = -w * w
        system[:, 1, 1] = -2.0 * self.damping * w
        system[:, 1, 2] = 1.0
        system[:, 2, 3] = 1.0
        step = expm(system * dt)                              # batched, (n, 4, 4)
        phi = step[:, :2, :2].copy()
        gamma1 = step[:, :2, 3] / dt                          # response to u = (u1 - u0) t / dt
        gamma0 = step[:, :2, 2] - gamma1
        if len(self._cache) > 64:
            self._cache.clear()
        self._cache[dt] = (phi, gamma0, gamma1)
        return phi, gamma0, gamma1

    def _acceleration(self, q: FloatArray, qd: FloatArray, u: FloatArray) -> FloatArray:
        """``qdd = u - w^2 q - 2 z w qd`` (any leading shape)."""
        w = self._omega
        return u - w * w * q - 2.0 * self.damping * w * qd

    def step(self, dt: float, commanded_positions: ArrayLike,
             commanded_velocities: ArrayLike | None = None,
             commanded_accelerations: ArrayLike | None = None) -> tuple[FloatArray, FloatArray,
                                                                        FloatArray]:
        """
        Advance by ``dt`` towards the command given for the end of the step.

        Parameters
        ----------
        dt : float
            Step length [s], > 0.
        commanded_positions : array_like, shape (n,)
            Commanded positions [rad] at the end of the step.
        commanded_velocities, commanded_accelerations : array_like, shape (n,), optional
            Feed-forward velocity [rad/s] and acceleration [rad/s^2]; ``None`` = no feed-forward.

        Returns
        -------
        q, qd, qdd : numpy.ndarray, shape (n,)
            Joint positions [rad], velocities [rad/s] and accelerations [rad/s^2] at the end
            of the step.

        """
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) \
                or dt <= 0.0:
            raise ShapeError(f'dt: expected a finite number > 0, got {dt!r}')
        qc = self._vector(commanded_positions, 'commanded_positions')
        qdc = None if commanded_velocities is None else self._vector(
            commanded_velocities, 'commanded_velocities')
        qddc = None if commanded_accelerations is None else self._vector(
            commanded_accelerations, 'commanded_accelerations')
        u1 = self._input(qc, qdc, qddc)
        u0 = u1 if self._last_input is None else self._last_input
        phi, gamma0, gamma1 = self._transition(float(dt))
        q, qd = self._q, self._qd
        self._q = (phi[:, 0, 0] * q + phi[:, 0, 1] * qd + gamma0[:, 0] * u0
                   + gamma1[:, 0] * u1)
        self._qd = (phi[:, 1, 0] * q + phi[:, 1, 1] * qd + gamma0[:, 1] * u0
                    + gamma1[:, 1] * u1)
        self._qdd = self._acceleration(self._q, self._qd, u1)
        self._last_input = u1
        return self.positions, self.velocities, self.accelerations

    def track(self, dt: float, commanded_positions: ArrayLike,
              commanded_velocities: ArrayLike | None = None,
              commanded_accelerations: ArrayLike | None = None) -> tuple[FloatArray, FloatArray,
                                                                         FloatArray]:
        """
        Run ``step`` over a uniformly sampled command sequence, vectorised.

        Equivalent to calling ``step(dt, ...)`` once per row (to rounding), but runs as a
        linear recursive filter. The tracker's state afterwards is that after the last row.

        Parameters
        ----------
        dt : float
            Sample spacing [s], > 0.
        commanded_positions : array_like, shape (N, n)
            Command for the end of each step [rad].
        commanded_velocities, commanded_accelerations : array_like, shape (N, n), optional
            Feed-forward terms.

        Returns
        -------
        q, qd, qdd : numpy.ndarray, shape (N, n)
            Joint state at the end of each step.

        """
        if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not math.isfinite(dt) \
                or dt <= 0.0:
            raise ShapeError(f'dt: expected a finite number > 0, got {dt!r}')
        arrays = []
        for label, value in (('commanded_positions', commanded_positions),
                             ('commanded_velocities', commanded_velocities),
                             ('commanded_accelerations', commanded_accelerations)):
            if value is None:
                arrays.append(None)
                continue
            array = np.asarray(value, dtype=np.float64)
            if array.ndim != 2 or array.shape[1] != self.n:
                raise ShapeError(f'{label}: expected shape (N, {self.n}), got {array.shape}')
            if arrays and array.shape != arrays[0].shape:
                raise ShapeError(f'{label}: expected shape {arrays[0].shape}, '
                                 f'got {array.shape}')
            if not np.all(np.isfinite(array)):
                raise ShapeError(f'{label}: expected finite values')
            arrays.append(array)
        u = self._input(*arrays)                                   # (N, n)
        count = u.shape[0]
        if count == 0:
            empty = np.zeros((0, self.n))
            return empty, empty.copy(), empty.copy()
        u_prev = np.vstack([(u[:1] if self._last_input is None else self._last_input[None]),
                            u[:-1]])
        phi, gamma0, gamma1 = self._transition(float(dt))
        # Forcing per step k (state after step k = phi x_{k-1} + c_k), shape (N, n, 2).
        forcing = gamma0[None] * u_prev[..., None] + gamma1[None] * u[..., None]
        q = np.empty((count, self.n))
        qd = np.empty((count, self.n))
        for j in range(self.n):
            q[:, j], qd[:, j] = self._filter(phi[j], forcing[:, j, :],
                                             np.array([self._q[j], self._qd[j]]))
        qdd = self._acceleration(q, qd, u)
        self._q = q[-1].copy()
        self._qd = qd[-1].copy()
        self._qdd = qdd[-1].copy()
        self._last_input = u[-1].copy()
        return q, qd, qdd

    @staticmethod
    def _filter(phi: FloatArray, forcing: FloatArray,
                state0: FloatArray) -> tuple[FloatArray, FloatArray]:
        """
        Solve ``x_k = phi x_{k-1} + c_k`` (k = 1..N) for a 2-state system with ``lfilter``.

        By Cayley-Hamilton ``x_k - tr x_{k-1} + det x_{k-2} = c_k + (phi - tr I) c_{k-1}``, a
        scalar second-order recursion per state component.

        Parameters
        ----------
        phi : numpy.ndarray, shape (2, 2)
            State transition matrix.
        forcing : numpy.ndarray, shape (N, 2)
            ``c_1 .. c_N``.
        state0 : numpy.ndarray, shape (2,)
            ``x_0``.

        Returns
        -------
        numpy.ndarray, numpy.ndarray, shape (N,)
            The two state components ``x_1 .. x_N``.

        """
        count = forcing.shape[0]
        trace = float(np.trace(phi))
        det = float(np.linalg.det(phi))
        x1 = phi @ state0 + forcing[0]
        if count == 1:
            return np.array([x1[0]]), np.array([x1[1]])
        shifted = (phi - trace * np.eye(2)) @ forcing[:-1].T      # (2, N-1)
        drive = forcing[1:].T + shifted                            # (2, N-1): k = 2..N
        denominator = np.array([1.0, -trace, det])
        result = []
        for i in range(2):
            zi = lfiltic([1.0], denominator, y=[x1[i], state0[i]])
            tail, _ = lfilter([1.0], denominator, drive[i], zi=zi)
            result.append(np.concatenate([[x1[i]], tail]))
        return result[0], result[1]
