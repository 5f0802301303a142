"""
Arm effects the rigid screw model leaves out, found in the single-joint arcs: link compliance.

A joint that gives under its gravity load reads, on its motor-side encoder, the link angle plus
a deflection ``kappa * tau(q)``: ``tau`` the moment about the joint's axis of the weight of
1 kg at the IMU (``core.kinematics.gravity_torques``), ``kappa`` the compliance times the
load [rad/(N m) kg]. The accelerometer sees gravity turn with the link, the fit
(``fit.fit_point``) turns it with the encoder: the difference ``-kappa tau(dq) dG/ddq`` (``G``
the fit's gravity term) is a second harmonic of the arc angle that no point, constant or
gravity of the rigid model explains. ``joint_compliance`` adds that one column to the
joint's point fit and solves again: ``kappa`` with its sandwich standard error.

The deflection at home is in every encoder reading the arcs are fitted on, so the rigid model
is right at home; away from it the tip moves by ``sum_j J_j kappa_j (tau_j(q) - tau_j(home))``
(``sag_tip_displacements``), which no rigid model follows. A ``kappa`` more than
``COMPLIANCE_SIGNIFICANCE`` standard errors from zero whose displacement over the workspace
sample exceeds ``COMPLIANCE_TIP_MM`` gives a warning naming the joint
(``compliance_warning``); ``estimate_accuracy`` adds the displacement of those joints
(``JointDiagnostics.sag_kappa``) to ``tip_rms_mm``.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from screw_calib.core.identification.fit import (
    filter_ranges, JointFit, point_design, weighted_pieces, weighted_system, with_fused_angle)
from screw_calib.core.identification.prepare import PreparedRecording
from screw_calib.core.kinematics import (
    ArmModel, FloatArray, gravity_torques, space_jacobian, tip_pose_from_joints, workspace_poses)
from screw_calib.core.signals import banded_gram, filter_rows, Kernel

#: Standard errors |kappa| must exceed to count as compliance (a 1e-4 rad/(N m) joint under
#: 1 kg gives 10-40 on the Ranger's default arcs, the ideal arm below 3).
COMPLIANCE_SIGNIFICANCE = 5.0
#: Largest gravity torque of 1 kg at the IMU below which a joint has no load to sag under
#: [N m/kg] (an axis along gravity, or the IMU on the axis).
MIN_TORQUE_NM_PER_KG = 0.05
#: Tip displacement RMS over the workspace sample below which compliance is not reported [mm].
COMPLIANCE_TIP_MM = 0.1


@dataclass(frozen=True)
class JointCompliance:
    """
    The compliance fit of one joint.

    Attributes
    ----------
    name : str
        Joint name.
    kappa : float
        Encoder lead over the link per N m of a 1 kg IMU load's gravity torque
        [rad/(N m) kg] (either sign; NaN without gravity).
    kappa_std : float
        Its standard error.
    tip_mm : float
        RMS over the workspace sample of the tip displacement its deflection causes away from
        home [mm] (``sag_tip_mm``; 0 until set).

    """

    name: str
    kappa: float
    kappa_std: float
    tip_mm: float = 0.0

    @property
    def significant(self) -> bool:
        """Return True when the sag is both significant and moves the tip measurably."""
        return (math.isfinite(self.kappa_std) and self.kappa_std > 0.0
                and abs(self.kappa) > COMPLIANCE_SIGNIFICANCE * self.kappa_std
                and self.tip_mm > COMPLIANCE_TIP_MM)

    def to_dict(self) -> dict:
        """Plain-type figures for the result's metadata."""
        return {'kappa_rad_per_nm_kg': float(f'{self.kappa:.3e}'),
                'kappa_std': float(f'{self.kappa_std:.2e}'),
                'tip_mm': round(self.tip_mm, 4), 'significant': bool(self.significant)}


def sag_tip_displacements(model: ArmModel, gravity_reference: FloatArray, kappa: FloatArray,
                          positions: FloatArray) -> FloatArray:
    """
    Return the tip displacement of each joint's deflection away from home, (P, 3, n) [m].

    Joint ``j`` turns by ``kappa_j (tau_j(q) - tau_j(home))`` (1 kg at the tip); the tip point
    moves by that times ``v_j + w_j x p_tip`` (its space-Jacobian column at ``q``).

    Parameters
    ----------
    model : ArmModel
        The identified chain.
    gravity_reference : numpy.ndarray, shape (3,)
        Gravity in its reference frame [m/s^2].
    kappa : numpy.ndarray, shape (n,)
        Per joint [rad/(N m) kg] (0 for none).
    positions : numpy.ndarray, shape (P, n)
        Poses [rad].

    """
    q = np.asarray(positions, dtype=np.float64)
    torque = gravity_torques(model, q, gravity_reference, 1.0)
    torque -= gravity_torques(model, model.home[None, :], gravity_reference, 1.0)
    jacobian = space_jacobian(model, q)                              # (P, 6, n)
    tip = tip_pose_from_joints(model, q)[:, :3, 3]
    linear = jacobian[:, 3:, :] + np.cross(jacobian[:, :3, :], tip[:, :, None], axis=1)
    return linear * (np.asarray(kappa, dtype=np.float64)[None, :] * torque)[:, None, :]


def sag_tip_mm(model: ArmModel, gravity_reference: FloatArray,
               compliance: list[JointCompliance], n_poses: int = 200, spread_rad: float = 0.5,
               seed: int = 0) -> list[JointCompliance]:
    """Return ``compliance`` with each joint's ``tip_mm`` over the workspace sample."""
    kappa = np.array([c.kappa if math.isfinite(c.kappa) else 0.0 for c in compliance])
    q = workspace_poses(model, n_poses, spread_rad, seed)
    moved = sag_tip_displacements(model, gravity_reference, kappa, q)
    share = 1e3 * np.sqrt(np.mean(np.sum(moved ** 2, axis=1), axis=0))
    return [JointCompliance(c.name, c.kappa, c.kappa_std, float(mm))
            for c, mm in zip(compliance, share)]


def sag_harmonics(axis: FloatArray, point: FloatArray,
                  gravity_perp: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Return the specific-force change per unit ``kappa`` of a link sagging under 1 kg at the IMU.

    With the torque ``tau(dq) = A cos dq + B sin dq`` and the fit's gravity slope
    ``dG/ddq = sin dq g + cos dq (a x g)``, ``-tau dG/ddq`` is a constant plus a second
    harmonic: ``constant + cos2 cos(2 dq) + sin2 sin(2 dq)`` [m/s^2 per rad/(N m) kg].

    Parameters
    ----------
    axis, point, gravity_perp : numpy.ndarray, shape (3,)
        The rigid fit's axis, point and gravity across the axis, IMU frame at home.

    Returns
    -------
    constant, cos2, sin2 : numpy.ndarray, shape (3,)

    """
    lever = -point - (axis @ -point) * axis                      # axis to the IMU, across
    across = np.cross(axis, gravity_perp)
    cos_torque = float(np.cross(lever, gravity_perp) @ axis)
    sin_torque = float(np.cross(np.cross(axis, lever), gravity_perp) @ axis)
    constant = -0.5 * (cos_torque * across + sin_torque * gravity_perp)
    cos2 = -0.5 * (cos_torque * across - sin_torque * gravity_perp)
    sin2 = -0.5 * (cos_torque * gravity_perp + sin_torque * across)
    return constant, cos2, sin2


def joint_compliance(prep: PreparedRecording, joint: int, ranges: list[tuple[int, int]],
                     kernel: Kernel, lag_s: float, fit: JointFit) -> JointCompliance:
    """
    Fit one joint's compliance: its rigid point fit with the sag column added.

    Parameters
    ----------
    prep, joint, ranges, kernel, lag_s
        As ``fit.fit_joint`` was called.
    fit : JointFit
        Its result, still in the IMU frame of the windows (with ``keep_rows``, its rows are
        reused).

    Returns
    -------
    JointCompliance
        NaN ``kappa`` without gravity or gravity load (an axis along gravity, an IMU on the
        axis); ``tip_mm`` 0 (``sag_tip_mm`` sets it).

    """
    name = prep.names[joint]
    lever = -fit.point - (fit.axis @ -fit.point) * fit.axis
    if not prep.gravity_on or float(np.linalg.norm(lever) * np.linalg.norm(fit.gravity_perp)) \
            < MIN_TORQUE_NM_PER_KG:
        return JointCompliance(name, math.nan, math.nan)
    home = float(prep.segmentation.home[joint])
    pieces = fit.pieces if fit.pieces is not None else with_fused_angle(
        prep, filter_ranges(prep, joint, ranges, kernel, lag_s), fit.axis, fit.gyro_bias,
        fit.gyro_scale)
    blocks, targets = fit.point_rows if fit.point_rows is not None else point_design(
        prep.recording, pieces, fit.axis, fit.gyro_bias, kernel, home, True, fit.gyro_scale)
    # The constant part lies in the fit's constant columns: the harmonics alone suffice.
    _, cos2, sin2 = sag_harmonics(fit.axis, fit.point, fit.gravity_perp)
    extended = []
    for piece, block in zip(pieces, blocks):
        double = 2.0 * (piece.positions - home)
        column = (filter_rows(np.cos(double), kernel.weights, kernel.stride)[:, None] * cos2
                  + filter_rows(np.sin(double), kernel.weights, kernel.stride)[:, None] * sin2)
        extended.append(np.concatenate([block, column[:, :, None]], axis=2))
    # The rigid fit's row weights: a burst it set aside must not pose as sag either.
    stacked = np.concatenate(extended)                           # (R, 3, p + 1)
    weights = fit.row_weights if fit.row_weights is not None \
        and fit.row_weights.size == stacked.shape[0] else np.ones(stacked.shape[0])
    big, target = weighted_system(stacked, np.concatenate(targets).reshape(-1, 3), weights)
    normal = big.T @ big
    try:
        theta = np.linalg.solve(normal, big.T @ target)
    except np.linalg.LinAlgError:
        return JointCompliance(name, math.nan, math.nan)
    middle = fit.residual_rms ** 2 * sum(
        banded_gram(weighted, kernel) for weighted in weighted_pieces(extended, weights))
    inverse = np.linalg.pinv(normal)
    kappa_std = math.sqrt(max(float((inverse @ middle @ inverse)[-1, -1]), 0.0))
    return JointCompliance(name, float(theta[-1]), kappa_std)


def compliance_warning(joint: JointCompliance) -> str:
    """Return the warning of a joint with significant compliance."""
    return (f'link sag under gravity (compliance): the accelerometer sees gravity turn away '
            f'from what the encoder reads by {joint.kappa:.2e} +- {joint.kappa_std:.1e} rad per '
            f'N m of the torque of a 1 kg load ({abs(joint.kappa / joint.kappa_std):.0f} sigma); '
            f'with this load the tip moves {joint.tip_mm:.2f} mm RMS over the workspace (home '
            f'+-0.5 rad) where a rigid model does not follow it (tip_rms_mm includes it): '
            f'stiffen or unload the joint, and use the model with the payload it was '
            f'calibrated with')
