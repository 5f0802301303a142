"""
The accelerometer and gyro 3x3 matrices, from a fit over all joints at once.

- **Accelerometer matrix** (``accel_raw = M_a f + b``, ``M_a`` symmetric: the orthonormal frame
  nearest the sensing axes is the reference) and **gyro matrix** (``gyro_raw = M_g omega + b_g``,
  scale, cross-axis and the triad rotation against the accelerometer). Per joint, one linear
  solve of the filtered accelerometer on the regressors of the rigid-body model with *free*
  3-vector coefficients (tangential ``M_a (a x r)``, centripetal ``M_a r``, bias, and the two
  gravity-rotation terms ``-M_a g_perp`` and ``M_a (a x g_perp)``) keeps its normal matrix;
  a Gauss-Newton fit over all joints then finds ``M_a``, gravity (magnitude
  ``gravity_magnitude``), each joint's axis in the accelerometer frame, lever arm and bias, and
  ``M_g = (I + S_g) Exp(theta)`` from the gyro regression vectors ``w_j = M_g a_j``.
- **Nested models.** Short arcs about one home leave the full set weakly observable, and a
  noisy estimate would cost more than the distortion it removes; its parts are not equally
  weak. The triad rotation ``theta`` needs only each joint's axis as both sensors see it (the
  accelerometer through its lever-arm and gravity-rotation terms, both perpendicular to the
  axis); the gyro scale and cross-axis (``S_g``) add the encoders' angles; the accelerometer
  matrix needs lengths (lever arms, gravity) that these arcs barely turn. The models identity,
  + rotation, + gyro scale, + gyro cross-axis, + accelerometer matrix are fitted in that order
  and each step is kept when its F test passes; the largest kept model is applied, and the
  terms left out go to ``unobservable`` with the motion that would fix them.
- **Holds away from home** (a verification motion's poses) add gravity's magnitude in other
  orientations (``hold_gravity``): the accelerometer step and the matrices' uncertainties are
  decided with them, the gyro steps without (the holds bear on the accelerometer alone). A
  joint giving under gravity turns the arcs' gravity as an accelerometer matrix would, but
  leaves the magnitude at a hold alone; so the holds' own rows, against their own noise,
  also apply the matrix when identity misses their magnitudes (``HOLD_MAGNITUDE_P``), and
  keep it out when the fitted matrix misses them too (the arcs pulled it elsewhere).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from screw_calib.core.identification.hold_gravity import HoldMagnitudes
from screw_calib.core.kinematics import cross, FloatArray, matrix_from_rotation_vector
from screw_calib.core.signals import chi_square_isf, filter_rows, Kernel

#: F statistic (variance explained per matrix parameter over the residual variance) above which
#: the estimated matrices are applied.
MATRIX_SIGNIFICANCE_F = 20.0
#: A matrix step is applied only when it moves an entry by more than this: no IMU is known to
#: 1e-5, and on noise-free data numerical residuals of 1e-8 pass any F test.
MIN_MATRIX_CHANGE = 1e-5
#: Gauss-Newton iterations of the all-joint fit.
ITERATIONS = 10
#: Weight of the gravity-magnitude constraint, as a relative standard deviation.
GRAVITY_MAGNITUDE_RELATIVE_STD = 1e-4
#: Chance that the holds' gravity magnitudes, normalised by their noise, exceed their
#: chi-square limit (K holds, K degrees of freedom) under a right model: above it, the identity
#: accelerometer matrix is rejected, or the fitted one is kept out as contradicting them.
HOLD_MAGNITUDE_P = 1e-3


#: Free-coefficient terms per joint (tangential, centripetal, bias, cos, sin); a bias-drift
#: column follows them in the solve.
MODEL_TERMS = 5


@dataclass
class _FreeJointStatistics:
    """Per-joint sufficient statistics of the free-coefficient accelerometer model."""

    gyro_vector: FloatArray          # w_j, (3,)
    gyro_vector_variance: float      # per component [(rad/s)^2]
    coefficients: FloatArray         # (5, 3): tangential, centripetal, bias, cos, sin
    information_root: FloatArray     # (5, 5): L with N / s2 = L L^T
    bias_time_s: float               # time the bias coefficient stands for (prep.imu_time)


def free_joint_statistics(prep, joint: int, ranges: Sequence[tuple[int, int]],
                          kernel: Kernel, encoder_at) -> _FreeJointStatistics | None:
    """
    One joint's gyro regression and free-coefficient accelerometer solve (lag already removed).

    The regressors (filtered tangential rate, squared rate, 1, cos and sin of the excursion)
    depend on encoders and gyro only, so the solve is exact for any accelerometer matrix and
    any axis; the coefficients carry the sensor terms the all-joint fit separates.

    Returns
    -------
    _FreeJointStatistics or None
        None when the windows are too short or the solve is singular.

    """
    rec = prep.recording
    h, h1, stride = kernel.weights, kernel.first_derivative, kernel.stride
    home = float(prep.segmentation.home[joint])
    rates, gyros, pieces = [], [], []
    for a, b in ranges:
        q = encoder_at(prep, joint, prep.imu_time[a:b])
        gyros.append(filter_rows(rec.gyro[a:b], h, stride))
        rates.append(filter_rows(q, -h1, stride))
        pieces.append((a, b, q))
    if not rates:
        return None
    rate = np.concatenate(rates)
    design = np.stack([rate, np.ones_like(rate)], axis=1)
    normal = design.T @ design
    if np.linalg.cond(normal) > 1e12:
        return None
    gyro_f = np.concatenate(gyros)
    solution = np.linalg.solve(normal, design.T @ gyro_f)
    w, bias = solution[0], solution[1]
    if float(w @ w) < 1e-12:
        return None
    gyro_resid = gyro_f - design @ solution
    variance_w = float(np.mean(gyro_resid ** 2)) * float(np.linalg.inv(normal)[0, 0])
    rows, targets = [], []
    middle = 0.5 * (prep.imu_time[ranges[0][0]] + prep.imu_time[ranges[-1][1] - 1])
    for a, b, q in pieces:
        qd = (rec.gyro[a:b] - bias) @ w / float(w @ w)
        dq = q - home
        rows.append(np.stack([filter_rows(qd, -h1, stride), -filter_rows(qd * qd, h, stride),
                              np.ones((b - a - h.size) // stride + 1),
                              filter_rows(np.cos(dq), h, stride),
                              filter_rows(np.sin(dq), h, stride),
                              filter_rows(prep.imu_time[a:b] - middle, h, stride)], axis=1))
        targets.append(filter_rows(rec.accel[a:b], h, stride))
    x = np.concatenate(rows)
    y = np.concatenate(targets)
    normal = x.T @ x
    if np.linalg.cond(normal) > 1e12:
        return None
    coefficients = np.linalg.solve(normal, x.T @ y)
    resid = y - x @ coefficients
    s2 = max(float(np.mean(resid ** 2)), 1e-30)
    # The bias drift over the joint's windows is a nuisance: its information is marginalised.
    kept = MODEL_TERMS
    reduced = normal[:kept, :kept] - normal[:kept, kept:] @ np.linalg.solve(
        normal[kept:, kept:], normal[kept:, :kept])
    root = np.linalg.cholesky(reduced / s2)
    return _FreeJointStatistics(w, max(variance_w, 1e-30), coefficients[:kept], root,
                                float(middle))


def _tangent_basis(axis: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Two unit vectors with ``e1 x e2 = axis``."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(axis, e1)


def _symmetric(e: FloatArray) -> FloatArray:
    return np.array([[e[0], e[3], e[4]], [e[3], e[1], e[5]], [e[4], e[5], e[2]]])


#: Parameters shared by all joints (accelerometer matrix 6, gravity 3, gyro matrix 9) and per
#: joint (axis 2, lever arm 2, accelerometer bias 3) of the all-joint fit.
GLOBAL_PARAMETERS = 18
JOINT_PARAMETERS = 7
#: Global parameter slices: the accelerometer's symmetric part, gravity, and the gyro matrix
#: ``(I + S_g) Exp(theta)``: the triad rotation ``theta``, then the diagonal (per-axis scale) and
#: off-diagonal entries of the symmetric ``S_g``.
ACCEL_SLICE, GRAVITY_SLICE = slice(0, 6), slice(6, 9)
GYRO_ROTATION_SLICE, GYRO_SCALE_SLICE, GYRO_CROSS_SLICE = slice(9, 12), slice(12, 15), \
    slice(15, 18)


#: Matrix terms of the nested models, each with its global parameters.
MATRIX_TERM_SLICES = {
    'gyro rotation': GYRO_ROTATION_SLICE,
    'gyro scale': GYRO_SCALE_SLICE,
    'gyro cross-axis': GYRO_CROSS_SLICE,
    'accelerometer matrix': ACCEL_SLICE,
}


@dataclass(frozen=True)
class MatrixModel:
    """
    One of the nested sensor-matrix models of the all-joint fit.

    Attributes
    ----------
    terms : tuple of str
        Free matrix terms (keys of ``MATRIX_TERM_SLICES``); every other part is identity.

    """

    terms: tuple[str, ...]

    @property
    def parameters(self) -> int:
        """Free matrix parameters."""
        return sum(MATRIX_TERM_SLICES[t].stop - MATRIX_TERM_SLICES[t].start for t in self.terms)

    def active(self) -> FloatArray:
        """Mask of the free global parameters (gravity always free)."""
        mask = np.zeros(GLOBAL_PARAMETERS, dtype=bool)
        mask[GRAVITY_SLICE] = True
        for term in self.terms:
            mask[MATRIX_TERM_SLICES[term]] = True
        return mask


#: The nested models, simplest first: each adds one term to the one before. The triad rotation
#: (3 parameters) needs only each joint's axis seen by both sensors; the gyro scale and
#: cross-axis need the encoders' angles too, the accelerometer matrix the lever arms' and
#: gravity's lengths over arcs that turn gravity little.
MATRIX_MODELS = tuple(MatrixModel(tuple(MATRIX_TERM_SLICES)[:k])
                      for k in range(len(MATRIX_TERM_SLICES) + 1))


def gyro_matrix_from(x: FloatArray) -> FloatArray:
    """Return the gyro matrix ``(I + S_g) Exp(theta)`` of the fit's global parameters."""
    return (np.eye(3) + _symmetric(x[GYRO_SCALE_SLICE.start:GYRO_CROSS_SLICE.stop])) \
        @ matrix_from_rotation_vector(x[GYRO_ROTATION_SLICE])


class _AllJointModel:
    """Parameters and residuals of the all-joint fit (internal)."""

    def __init__(self, stats: Sequence[_FreeJointStatistics], gravity_magnitude: float,
                 matrices: MatrixModel, gravity_prior: bool = True,
                 holds: HoldMagnitudes | None = None) -> None:
        self.stats = stats
        self.holds = holds
        self.gravity_prior = gravity_prior
        self.g0 = gravity_magnitude
        self.matrices = matrices
        # The joints' statistics stacked, so that the residuals are a few array operations
        # (the Gauss-Newton fit evaluates them ~70 times per model).
        self.roots = np.stack([s.information_root for s in stats])
        self.coefficients = np.stack([s.coefficients for s in stats])
        self.gyro_vectors = np.stack([s.gyro_vector for s in stats])
        self.gyro_weights = 1.0 / np.sqrt([s.gyro_vector_variance for s in stats])
        # Each joint's axis is parametrised about its gyro direction, in a tangent frame: (J, 3).
        self.base_array = np.stack([g / np.linalg.norm(g) for g in self.gyro_vectors])
        frames = [_tangent_basis(base) for base in self.base_array]
        self.e1 = np.stack([e1 for e1, _ in frames])
        self.e2 = np.stack([e2 for _, e2 in frames])

    def joint_arrays(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Axes, lever arms and accelerometer biases of every joint, each ``(J, 3)``."""
        own = x[GLOBAL_PARAMETERS:].reshape(len(self.stats), JOINT_PARAMETERS)
        axes = self.base_array + own[:, 0:1] * self.e1 + own[:, 1:2] * self.e2
        axes = axes / np.sqrt(np.sum(axes * axes, axis=1, keepdims=True))
        levers = own[:, 2:3] * self.e1 + own[:, 3:4] * self.e2
        levers = levers - axes * np.sum(axes * levers, axis=1, keepdims=True)
        return axes, levers, own[:, 4:7]

    def unpack(self, x: FloatArray):
        accel = np.eye(3) + _symmetric(x[ACCEL_SLICE])
        axes, levers, biases = self.joint_arrays(x)
        return accel, x[GRAVITY_SLICE], gyro_matrix_from(x), list(axes), list(levers), \
            list(biases)

    def residuals(self, x: FloatArray) -> FloatArray:
        accel = np.eye(3) + _symmetric(x[ACCEL_SLICE])
        gravity = x[GRAVITY_SLICE]
        axes, levers, biases = self.joint_arrays(x)
        g_par = (axes @ gravity)[:, None] * axes
        g_perp = gravity - g_par
        # Per joint, the free coefficients' model: M_a (a x r), M_a r, b - M_a g_par,
        # -M_a g_perp, M_a (a x g_perp).
        predicted = np.stack([cross(axes, levers), levers, g_par, -g_perp,
                              cross(axes, g_perp)], axis=1) @ accel.T
        predicted[:, 2] = biases - predicted[:, 2]
        accel_rows = np.einsum('jkm,jkn->jmn', self.roots, self.coefficients - predicted)
        gyro_rows = (self.gyro_vectors - axes @ gyro_matrix_from(x).T) \
            * self.gyro_weights[:, None]
        # Without this constraint the gravity magnitude measures the accelerometer scale
        # against ``gravity_magnitude``; with it, the magnitude fixes the matrices' scale.
        weight = 1.0 if self.gravity_prior else 0.0
        prior = weight * (math.sqrt(float(gravity @ gravity)) - self.g0) \
            / (GRAVITY_MAGNITUDE_RELATIVE_STD * self.g0)
        joint_rows = np.concatenate([accel_rows.reshape(len(self.stats), -1), gyro_rows],
                                    axis=1).ravel()
        if self.holds is None:
            return np.concatenate([joint_rows, [prior]])
        # Each hold away from home: the corrected specific force has gravity's magnitude.
        force = np.einsum('ij,kj->ki', np.linalg.inv(accel),
                          self.holds.accel - biases[self.holds.joint])
        hold_rows = (np.sqrt(np.sum(force * force, axis=1)) - self.g0) / self.holds.sigma
        return np.concatenate([joint_rows, hold_rows, [prior]])

    @property
    def joint_rows(self) -> int:
        """Residual rows per joint (the hold rows and the prior follow them all)."""
        return self.roots.shape[1] * 3 + 3

    def initial(self, gravity_guess: FloatArray) -> FloatArray:
        x = [np.zeros(6), np.asarray(gravity_guess, dtype=float), np.zeros(9)]
        for s, a, e1, e2 in zip(self.stats, self.base_array, self.e1, self.e2):
            lever = s.coefficients[1]
            g_par = float(a @ gravity_guess) * a
            x.append(np.concatenate([[0.0, 0.0, lever @ e1, lever @ e2],
                                     s.coefficients[2] + g_par]))
        return np.concatenate(x)


def _gauss_newton(model: _AllJointModel,
                  x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Minimise the model's residuals from ``x``; return x, residuals and Jacobian."""
    active = np.ones(x.size, dtype=bool)
    active[:GLOBAL_PARAMETERS] = model.matrices.active()
    jac = np.zeros((0, x.size))
    resid = model.residuals(x)
    joints = len(model.stats)
    rows = model.joint_rows
    hold_start = joints * rows
    damping = 1e-6
    for _ in range(ITERATIONS):
        jac = np.zeros((resid.size, x.size))
        for i in np.flatnonzero(active[:GLOBAL_PARAMETERS]):
            step = 1e-7 * max(1.0, abs(x[i]))
            probe = x.copy()
            probe[i] += step
            jac[:, i] = (model.residuals(probe) - resid) / step
        # A joint's own parameters reach only its own rows: probe every joint at once.
        for k in range(JOINT_PARAMETERS):
            columns = GLOBAL_PARAMETERS + JOINT_PARAMETERS * np.arange(joints) + k
            steps = 1e-7 * np.maximum(1.0, np.abs(x[columns]))
            probe = x.copy()
            probe[columns] += steps
            change = model.residuals(probe) - resid
            for j, column in enumerate(columns):
                jac[j * rows:(j + 1) * rows, column] = change[j * rows:(j + 1) * rows] / steps[j]
            if model.holds is not None:
                # A hold's row moves with the bias of the joint it is tied to.
                held = hold_start + np.arange(model.holds.joint.size)
                jac[held, columns[model.holds.joint]] = change[held] \
                    / steps[model.holds.joint]
        # Levenberg-Marquardt: shrink the step until the cost drops.
        sub = jac[:, active]
        normal = sub.T @ sub
        gradient = sub.T @ resid
        cost = float(resid @ resid)
        improved = False
        for _ in range(8):
            damped = normal + damping * np.diag(np.diag(normal) + 1e-12)
            delta = -np.linalg.solve(damped, gradient)
            candidate = x.copy()
            candidate[active] += delta
            new_resid = model.residuals(candidate)
            if float(new_resid @ new_resid) < cost:
                x, resid, improved = candidate, new_resid, True
                damping = max(damping / 10.0, 1e-9)
                break
            damping *= 10.0
        if not improved or float(np.max(np.abs(delta))) < 1e-10:
            break
    return x, resid, jac[:, active]


def fit_sensor_matrices(stats: Sequence[_FreeJointStatistics], gravity_guess: FloatArray,
                        gravity_magnitude: float,
                        holds: HoldMagnitudes | None = None) -> dict | None:
    """
    All-joint fit of the nested sensor-matrix models; the simplest one the data support.

    Every model of ``MATRIX_MODELS`` is fitted; each one's F statistic (the variance it
    explains per added parameter over the previous accepted model, over the residual variance of
    the largest model) decides whether it is accepted. Holds away from home (``holds``) bear on
    the accelerometer matrix alone: the gyro steps are decided without them, the accelerometer
    step and the matrices' uncertainties with them. With holds the accelerometer step is also
    taken when the holds' rows reject the identity matrix, and never when they reject the
    fitted one (chi-square limit at ``HOLD_MAGNITUDE_P``).

    Parameters
    ----------
    stats : sequence of _FreeJointStatistics
        One per joint whose windows stand at home (>= 3, axes not coplanar).
    gravity_guess : numpy.ndarray, shape (3,)
        Starting gravity in the IMU-at-home frame [m/s^2].
    gravity_magnitude : float
        Local gravity [m/s^2]: the accelerometer's scale reference.
    holds : HoldMagnitudes, optional
        Gravity's magnitude at holds in other orientations (``hold_magnitudes``).

    Returns
    -------
    dict or None
        ``accel_matrix``, ``gyro_matrix``, their standard deviations, ``model`` (the selected
        one), ``unapplied`` (the terms it leaves out) and ``significance_f`` (their F statistic
        together, against the largest model; NaN when none is left out), ``hold_misfit``
        (sum of the squared hold rows of the largest model) and ``hold_limit`` (their
        chi-square limit; both NaN without holds); None when the axes are coplanar or the fit
        fails.

    """
    axes = np.stack([s.gyro_vector / np.linalg.norm(s.gyro_vector) for s in stats])
    singular = np.linalg.svd(axes, compute_uv=False)
    if len(stats) < 3 or singular[-1] < 0.2:
        return None
    fits = []
    x = None
    for matrices in MATRIX_MODELS:
        model = _AllJointModel(stats, gravity_magnitude, matrices)
        x, resid, jac = _gauss_newton(model, model.initial(gravity_guess) if x is None else x)
        fits.append((matrices, model, x, float(resid @ resid), jac))
    # Gravity's magnitude with the accelerometer matrix identity: the accelerometer's scale.
    gyro_only = len(MATRIX_MODELS) - 2
    scale_only = _AllJointModel(stats, gravity_magnitude, MATRIX_MODELS[gyro_only],
                                gravity_prior=False)
    gravity_free = scale_only.unpack(_gauss_newton(scale_only, fits[gyro_only][2])[0])[1]
    variance = _residual_variance(fits[-1])
    if not math.isfinite(variance):
        return None
    chosen = 0
    for k in range(1, len(fits) - 1):
        if _step_f(fits[chosen], fits[k], variance) > MATRIX_SIGNIFICANCE_F \
                and _matrix_change(fits[chosen], fits[k]) > MIN_MATRIX_CHANGE:
            chosen = k
    # The accelerometer step: the chosen gyro model against the largest, holds included (the
    # gyro model itself is applied as fitted without them).
    base, largest = fits[chosen], fits[-1]
    if holds is not None:
        base, largest = (_with_holds(fit, stats, gravity_magnitude, holds)
                         for fit in (base, largest))
        variance = _residual_variance(largest)
        if not math.isfinite(variance):
            return None
    applied = _step_f(base, largest, variance) > MATRIX_SIGNIFICANCE_F
    hold_misfit, limit = math.nan, math.nan
    if holds is not None:
        # The holds' rows alone, in their own noise: sag-immune evidence for the matrix.
        limit = chi_square_isf(HOLD_MAGNITUDE_P, holds.sigma.size)
        hold_misfit = _hold_chi2(largest)
        applied = (applied or _hold_chi2(base) > limit) and not hold_misfit > limit
    applied = applied and _matrix_change(base, largest) > MIN_MATRIX_CHANGE
    selected = largest if applied else fits[chosen]
    matrices, model, x = selected[:3]
    accel, _, gyro, *_ = model.unpack(x)
    # Each matrix's uncertainty from the selected model where it is applied, else from the
    # largest model (how far from identity the data could place it).
    accel_std, _ = _matrix_std(largest, variance)
    _, gyro_std = _matrix_std(base if matrices.terms and not applied else largest, variance)
    # Terms whose estimate stays within MIN_MATRIX_CHANGE of the applied matrices are not
    # left out: there is nothing to correct.
    material = not applied and _matrix_change(base, largest) > MIN_MATRIX_CHANGE
    return {'accel_matrix': accel, 'gyro_matrix': gyro, 'model': matrices,
            'accel_scale': float(np.linalg.norm(gravity_free)) / gravity_magnitude,
            'accel_matrix_std': accel_std, 'gyro_matrix_std': gyro_std,
            'significance_f': _left_out_f(base, largest, variance) if material
            else math.nan,
            'hold_misfit': hold_misfit, 'hold_limit': limit,
            'unapplied': tuple(t for t in MATRIX_MODELS[-1].terms
                               if material and t not in matrices.terms)}


def _residual_variance(fit: tuple) -> float:
    """Residual variance per degree of freedom of one fit (NaN when there is none)."""
    chi, jac = fit[3], fit[4]
    dof = jac.shape[0] - jac.shape[1]
    return chi / dof if math.isfinite(chi) and dof > 0 and chi > 0 else math.nan


def _step_f(before: tuple, after: tuple, variance: float) -> float:
    """Residual drop from one nested model to a larger one, per added parameter."""
    extra = after[0].parameters - before[0].parameters
    return (before[3] - after[3]) / extra / variance


def _with_holds(fit: tuple, stats: Sequence[_FreeJointStatistics], gravity_magnitude: float,
                holds: HoldMagnitudes) -> tuple:
    """Refit the same nested model with the holds' rows, from the fit's solution."""
    model = _AllJointModel(stats, gravity_magnitude, fit[0], holds=holds)
    x, resid, jac = _gauss_newton(model, fit[2])
    return fit[0], model, x, float(resid @ resid), jac


def _hold_chi2(fit: tuple) -> float:
    """Sum of the squared hold rows of a fit with holds (each in its own noise)."""
    model = fit[1]
    start = len(model.stats) * model.joint_rows
    rows = model.residuals(fit[2])[start:start + model.holds.sigma.size]
    return float(rows @ rows)


def _matrix_change(before: tuple, after: tuple) -> float:
    """Largest change of a matrix entry from one model's fit to another's."""
    old, new = before[1].unpack(before[2]), after[1].unpack(after[2])
    return max(float(np.max(np.abs(new[0] - old[0]))), float(np.max(np.abs(new[2] - old[2]))))


def _left_out_f(chosen: tuple, largest: tuple, variance: float) -> float:
    """F statistic of every matrix term the chosen model leaves out, together (NaN: none)."""
    extra = largest[0].parameters - chosen[0].parameters
    return (chosen[3] - largest[3]) / extra / variance if extra else math.nan


def _matrix_std(fit: tuple, variance: float) -> tuple[FloatArray, FloatArray]:
    """Return the accelerometer and gyro matrix entries' standard deviations of one fit."""
    matrices, model, x, _, jac = fit
    cov = np.zeros((x.size, x.size))
    active = np.ones(x.size, dtype=bool)
    active[:GLOBAL_PARAMETERS] = matrices.active()
    cov[np.ix_(active, active)] = np.linalg.pinv(jac.T @ jac) * variance
    accel_std = np.abs(_symmetric(np.sqrt(np.maximum(np.diag(cov)[ACCEL_SLICE], 0.0))))
    # The gyro matrix is a function of (theta, S_g): its entries' covariance through the
    # derivative of that function at the estimate.
    part = slice(GYRO_ROTATION_SLICE.start, GYRO_CROSS_SLICE.stop)
    base = gyro_matrix_from(x).ravel()
    derivative = np.zeros((9, 9))
    for i in range(9):
        probe = x.copy()
        probe[part.start + i] += 1e-7
        derivative[:, i] = (gyro_matrix_from(probe).ravel() - base) / 1e-7
    gyro_cov = derivative @ cov[part, part] @ derivative.T
    gyro_std = np.sqrt(np.maximum(np.diag(gyro_cov), 0.0)).reshape(3, 3)
    return accel_std, gyro_std
