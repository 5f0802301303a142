"""
Stage 1 of the chain order search: every order, or a local search beyond seven joints.

A joint's screw is fitted in the IMU frame of its windows; where the other joints stood away
from home there, the screw in the reference frame depends on the order of the joints distal to
it (``chain_screws``). ``RotationScorer`` scores orders on the gyro and the gravity direction
at rest (rotations only) with those axes:

- ``run_exhaustive``: every permutation, depth-first from the tip, sharing the rotation
  products of common suffixes (``n!`` leaves; used up to ``MAX_EXHAUSTIVE_DOF`` joints);
- ``run_local_search``: hill climbs over the moves of one joint to another place in the chain
  (``n (n - 1)`` neighbours), from the JointState order and ``SEARCH_STARTS`` seeded random
  orders, then the neighbours of every order near the best are scored too (the orders that
  parallel axes leave alike in rotation); every order visited is kept.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Callable, Sequence

import numpy as np

from screw_calib.core.kinematics import (
    adjoint, ArmModel, exp_twist, FloatArray, invert_transform, rotation_about_axis, skew)

#: Longest chain whose order is searched exhaustively (7! = 5040 leaves).
MAX_EXHAUSTIVE_DOF = 7
#: Seeded random starts of the local search (besides the JointState order).
SEARCH_STARTS = 12
#: Seed of the local search's random starts (the search is deterministic).
SEARCH_SEED = 12


def window_screws(model: ArmModel, offsets: FloatArray) -> FloatArray:
    """
    Undo the move to the reference frame: each joint's screw in the IMU frame of its windows.

    Parameters
    ----------
    model : ArmModel
        Screws in the reference frame, moved there along the model's order.
    offsets : numpy.ndarray, shape (n, n)
        Row ``j``: where every joint stood during joint ``j``'s windows, relative to home
        [rad] (model order; the diagonal is ignored).

    Returns
    -------
    numpy.ndarray, shape (n, 6)
        Screws ``Ad(prod_{k > j} exp([S_k] o_jk))^-1 S_j``.

    """
    screws = model.screws
    out = screws.copy()
    for j in range(model.dof):
        suffix = np.eye(4)
        for k in range(j + 1, model.dof):
            if offsets[j, k] != 0.0:
                suffix = suffix @ exp_twist(screws[k], offsets[j, k])
        out[j] = adjoint(invert_transform(suffix)) @ screws[j]
    return out


def chain_screws(window: FloatArray, offsets: FloatArray, order: Sequence[int]) -> FloatArray:
    """
    Screws in the reference frame for a chain order, from the window-frame screws.

    Parameters
    ----------
    window : numpy.ndarray, shape (n, 6)
        ``window_screws``.
    offsets : numpy.ndarray, shape (n, n)
        As for ``window_screws`` (rows and columns in the same joint indexing).
    order : sequence of int
        Joint indices, base first.

    Returns
    -------
    numpy.ndarray, shape (n, 6)
        Screws in ``order``, distal joints placed first:
        ``S_j = Ad(prod_{k after j} exp([S_k] o_jk)) W_j``.

    """
    order = list(order)
    out = np.zeros((len(order), 6))
    for m in reversed(range(len(order))):
        j = order[m]
        suffix = np.eye(4)
        for mk in range(m + 1, len(order)):
            k = order[mk]
            if offsets[j, k] != 0.0:
                suffix = suffix @ exp_twist(out[mk], offsets[j, k])
        out[m] = adjoint(suffix) @ window[j]
    return out


def model_in_order(model: ArmModel, window: FloatArray, offsets: FloatArray,
                   order: Sequence[str]) -> ArmModel:
    """Return the model with its joints in ``order``, screws moved along that order."""
    names = model.names
    indices = [names.index(name) for name in order]
    screws = chain_screws(window, offsets, indices)
    joints = []
    for screw, k in zip(screws, indices):
        axis = screw[:3]
        point = np.cross(axis, screw[3:])
        joints.append(replace(model.joints[k], axis=axis, point=point))
    return ArmModel(tuple(joints), reference_frame=model.reference_frame,
                    imu_frame=model.imu_frame, metadata=dict(model.metadata))


class RotationScorer:
    """
    Gyro and gravity direction at rest for many orders, rotations only.

    A suffix rotation ``S`` (the product of the placed joints' rotations) is kept for all
    samples at once as a ``(3, 3 M)`` array (row ``i``, column ``j M + m``), so placing joint
    ``k`` before it, ``R_k S = S + sin(dq_k) K S + (1 - cos(dq_k)) K^2 S`` with ``K = [w_k]``,
    is two plain 3x3 products. Joint ``k``'s axis is its window-frame axis turned by the
    placed joints it stood displaced against (``offsets``).

    Parameters
    ----------
    axes : numpy.ndarray, shape (n, 3)
        Window-frame axes.
    offsets : numpy.ndarray, shape (n, n)
        As for ``window_screws`` (zeros: every joint's windows at home).
    angles, rates : numpy.ndarray, shape (M, n)
        Positions from home [rad] and rates [rad/s] of the scored samples.
    gyro, accel : numpy.ndarray, shape (M, 3)
        Bias-corrected IMU samples.
    static : numpy.ndarray of bool, shape (M,)
        Samples at rest.
    down : numpy.ndarray, shape (3,) or None
        Specific force at rest in the reference frame (``-gravity``); None: no gravity term.
    fit_down : bool
        Fit ``down`` per order from the rests (the screws, so the gravity found with them,
        depend on the order) instead of using the one given.
    objective : callable
        ``objective(gyro_rss, accel_rss)``: log-likelihood the local search maximises.

    """

    def __init__(self, axes: FloatArray, offsets: FloatArray, angles: FloatArray,
                 rates: FloatArray, gyro: FloatArray, static: np.ndarray,
                 down: FloatArray | None, accel: FloatArray, fit_down: bool,
                 objective: Callable[[float, float], float]) -> None:
        self.n = axes.shape[0]
        self.count = gyro.shape[0]
        self.window_axes = axes
        self.offsets = offsets.copy()
        np.fill_diagonal(self.offsets, 0.0)
        self.posed = bool(np.any(self.offsets != 0.0))
        self.axes = axes.copy()
        self.rates = rates.T.copy()
        self.gyro = gyro.T.copy()
        self.angles = angles
        self.skews = [skew(w) for w in axes]
        self.skews2 = [k @ k for k in self.skews]
        self.sines = [np.tile(np.sin(angles[:, j]), 3) for j in range(self.n)]
        self.versines = [np.tile(1.0 - np.cos(angles[:, j]), 3) for j in range(self.n)]
        self.static = static
        self.down = down
        self.fit_down = fit_down and down is not None
        self.accel_static = accel[static].T.copy() if down is not None else None
        self.objective = objective
        self.leaves: dict[tuple[int, ...], tuple[float, float]] = {}

    def run_exhaustive(self) -> None:
        """Score every permutation."""
        identity = np.repeat(np.eye(3), self.count, axis=1)
        self._place((), identity, np.zeros((3, self.count)))

    def run_local_search(self, start: Sequence[int], margin: float, most: int) -> None:
        """
        Hill-climb from ``start`` and ``SEARCH_STARTS`` seeded random orders, then widen.

        Orders that score alike (parallel axes commute in rotation) form plateaus a climb
        stops on; every order within ``margin`` of the best has its neighbours scored, until
        no new one joins or ``most`` orders are within the margin.
        """
        rng = np.random.default_rng(SEARCH_SEED)
        starts = [tuple(start)] + [tuple(int(k) for k in rng.permutation(self.n))
                                   for _ in range(SEARCH_STARTS)]
        for order in starts:
            current = order
            score = self.score(current)
            while True:
                best, best_score = current, score
                for candidate in self.neighbours(current):
                    value = self.score(candidate)
                    if value > best_score:
                        best, best_score = candidate, value
                if best == current:
                    break
                current, score = best, best_score
        widened: set[tuple[int, ...]] = set()
        while True:
            scores = {order: self.objective(*rss) for order, rss in self.leaves.items()}
            top = max(scores.values())
            near = [order for order, value in scores.items() if value >= top - margin]
            todo = [order for order in near if order not in widened]
            if not todo or len(near) >= most:
                return
            for order in todo:
                widened.add(order)
                for candidate in self.neighbours(order):
                    self.score(candidate)

    def neighbours(self, order: tuple[int, ...]) -> list[tuple[int, ...]]:
        """Orders with one joint moved to another place, ``n (n - 1)`` (some alike)."""
        out = []
        for i in range(self.n):
            rest = order[:i] + order[i + 1:]
            out.extend(rest[:j] + (order[i],) + rest[j:] for j in range(self.n) if j != i)
        return out

    def score(self, order: tuple[int, ...]) -> float:
        """Log-likelihood of one order (``objective`` of its residuals; larger is better)."""
        if order not in self.leaves:
            identity = np.repeat(np.eye(3), self.count, axis=1)
            rotation, predicted = identity, np.zeros((3, self.count))
            for depth in range(self.n - 1, -1, -1):
                suffix = order[depth + 1:]
                rotation, predicted = self._step(order[depth], suffix, rotation, predicted)
            self._leaf(order, rotation, predicted)
        return self.objective(*self.leaves[order])

    def _axis(self, k: int, suffix: tuple[int, ...]) -> None:
        """Set joint ``k``'s reference-frame axis for the placed ``suffix``."""
        turn = np.eye(3)
        for i in suffix:
            if self.offsets[k, i] != 0.0:
                turn = turn @ rotation_about_axis(self.axes[i], self.offsets[k, i])
        self.axes[k] = turn @ self.window_axes[k]
        self.skews[k] = skew(self.axes[k])
        self.skews2[k] = self.skews[k] @ self.skews[k]

    def _step(self, k: int, suffix: tuple[int, ...], rotation: FloatArray,
              predicted: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self.posed:
            self._axis(k, suffix)
        column = (self.axes[k] @ rotation).reshape(3, self.count)
        turned = rotation + self.sines[k] * (self.skews[k] @ rotation) \
            + self.versines[k] * (self.skews2[k] @ rotation)
        return turned, predicted + column * self.rates[k]

    def _leaf(self, order: tuple[int, ...], rotation: FloatArray, predicted: FloatArray
              ) -> None:
        gyro_rss = float(np.sum((self.gyro - predicted) ** 2))
        accel_rss = 0.0
        if self.down is not None and self.static.any():
            if self.fit_down:
                # Least squares over the rests: a_m = R_m^T d  =>  d = mean(R_m a_m).
                rotations = rotation.reshape(3, 3, self.count)[:, :, self.static]
                down = np.einsum('ijm,jm->i', rotations, self.accel_static) \
                    / self.accel_static.shape[1]
                expected = np.einsum('i,ijm->jm', down, rotations)
            else:
                expected = (self.down @ rotation).reshape(3, self.count)[:, self.static]
            accel_rss = float(np.sum((self.accel_static - expected) ** 2))
        self.leaves[order] = (gyro_rss, accel_rss)

    def _place(self, suffix: tuple[int, ...], rotation: FloatArray, predicted: FloatArray
               ) -> None:
        if len(suffix) == self.n:
            self._leaf(suffix, rotation, predicted)
            return
        for k in range(self.n):
            if k in suffix:
                continue
            self._place((k,) + suffix, *self._step(k, suffix, rotation, predicted))
