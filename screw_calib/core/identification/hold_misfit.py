"""
The verification holds' orientation misfit against what the axis covariances predict there.

``hold_misfit`` is the ratio the accuracy estimate (``accuracy.estimate_accuracy``) reports as
``verification_ratio`` and the joints whose axes explain the misfit (``misfit_joints``).
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.identification.results import IdentificationResult
from screw_calib.core.identification.verification import VerificationHold
from screw_calib.core.kinematics import (
    axis_orientation_jacobians, FloatArray, skew, tip_pose_from_joints)

#: Axes closer than 5 deg to parallel (or antiparallel) count as parallel for the attribution.
PARALLEL_COSINE = math.cos(math.radians(5.0))
#: Share of the explained hold misfit that names a joint in ``misfit_joints``.
MISFIT_JOINT_SHARE = 0.25


def hold_misfit(result: IdentificationResult, holds: list[VerificationHold], axis_cov: FloatArray,
                accel_noise: float, accel_matrix_variance: float = 0.0
                ) -> tuple[float, tuple[str, ...]]:
    """
    Hold orientation misfit over its prediction, and the joints whose axes explain it.

    At a hold at ``q`` the specific force points along ``-R(q)^T g``; a left rotation error
    ``d`` of ``R`` (reference frame) moves its direction, seen in the reference frame, by
    ``d x g_hat``. With ``H_k = -[g_hat]x J_k`` (``J_k`` the axis-to-orientation Jacobians at
    the hold) the predicted error covariance is ``H_k C H_k^T`` plus the accelerometer noise
    averaged over the hold, plus ``accel_matrix_variance`` (the element variance of an
    accelerometer matrix left in the recording) across gravity. The axes' least-squares
    update ``C H^T (H C H^T + N)^-1 e`` on the measured errors ``e`` splits the misfit among
    the joints. The error of the identified gravity direction is one vector at every hold
    (reference frame): the mean over the holds is taken off first.

    Parameters
    ----------
    result : IdentificationResult
        The identification (model, gravity reference, the joints' windows for the rate).
    holds : list of VerificationHold
        At least two holds with gravity, each with its measured and predicted direction.
    axis_cov : numpy.ndarray, shape (n, 3, 3)
        The joints' axis covariances the prediction stands on [rad^2].
    accel_noise : float
        Accelerometer white-noise level per sample [m/s^2] (NaN: none counted).
    accel_matrix_variance : float
        Element variance of an accelerometer matrix left in the recording [1].

    Returns
    -------
    ratio : float
        RMS of the centred hold direction errors over their predicted RMS [1].
    joints : tuple of str
        The joints whose axes explain at least ``MISFIT_JOINT_SHARE`` of the misfit, with
        their parallel ones; empty when the ratio is 1 or less.

    """
    model = result.model
    g_hat = result.gravity_reference / np.linalg.norm(result.gravity_reference)
    q = np.stack([h.positions for h in holds])
    jacobians = axis_orientation_jacobians(model, q)                # (n, K, 3, 3)
    rotations = tip_pose_from_joints(model, q)[:, :3, :3]
    projector = -skew(g_hat)
    rate_hz = sum(j.samples for j in result.joints) / max(sum(
        end - start for j in result.joints for start, end in j.windows), 1e-9)
    level = accel_noise if math.isfinite(accel_noise) else 0.0
    gravity = float(np.linalg.norm(result.gravity_reference))
    errors, rows, noise = [], [], []
    for k, hold in enumerate(holds):
        # Measured minus predicted direction, in the reference frame.
        errors.append(rotations[k] @ (hold.measured_direction - hold.predicted_direction))
        rows.append(np.concatenate([projector @ jacobians[i, k] for i in range(model.dof)],
                                   axis=1))                          # (3, 3n)
        samples = max((hold.end_s - hold.start_s) * rate_hz, 1.0)
        noise.append((level / gravity) ** 2 / samples + accel_matrix_variance)
    # The identified gravity direction has its own error, the same vector at every hold in
    # the reference frame: the misfit is judged on the errors less their mean over the holds.
    count = len(holds)
    centre = np.kron(np.eye(count) - np.full((count, count), 1.0 / count), np.eye(3))
    e = centre @ np.concatenate(errors)
    h = centre @ np.concatenate(rows)                               # (3K, 3n)
    prior = np.zeros((3 * model.dof, 3 * model.dof))
    for i in range(model.dof):
        prior[3 * i:3 * i + 3, 3 * i:3 * i + 3] = axis_cov[i]
    # The direction error has no component along gravity: noise only across it.
    across = np.eye(3) - np.outer(g_hat, g_hat)
    noise_cov = centre @ np.kron(np.diag(noise), across) @ centre.T
    predicted = h @ prior @ h.T + noise_cov
    ratio = math.sqrt(float(e @ e) / max(float(np.trace(predicted)), 1e-30))
    if ratio <= 1.0:
        return ratio, ()
    update = prior @ h.T @ np.linalg.pinv(predicted, rcond=1e-12) @ e
    explained = np.array([float(np.sum((h[:, 3 * i:3 * i + 3] @ update[3 * i:3 * i + 3]) ** 2))
                          for i in range(model.dof)])
    share = explained / explained.sum() if explained.sum() > 0.0 else explained
    order = [int(i) for i in np.argsort(share)[::-1] if share[i] >= MISFIT_JOINT_SHARE]
    # Orientations cannot tell parallel axes apart: a named joint brings its parallel ones.
    axes = np.stack([j.axis for j in model.joints])
    named: list[int] = []
    for i in order:
        for k in [i] + [k for k in range(model.dof)
                        if abs(float(axes[i] @ axes[k])) > PARALLEL_COSINE]:
            if k not in named:
                named.append(k)
    return ratio, tuple(model.names[i] for i in named)
