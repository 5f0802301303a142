"""
Chain order from the data: which ordering of the identified joints explains the IMU.

The screws identified from single-joint arcs at home do not depend on the order of the joints
(arcs run while other joints stand displaced are moved to the reference frame along each
candidate order: ``order_search.chain_screws``), but the IMU readings under any other motion
do: joint ``i``'s axis as the IMU senses it is ``(R_{i+1} ... R_n)^T w_i``, turned only by the
joints between it and the IMU. So wherever two or more joints stand away from home (multi-joint
moves, holds, arcs of one joint while another is displaced), each candidate order predicts a
different gyro, and at holds a different gravity direction; joints with parallel axes commute
in rotation and are told apart by the specific force (their points).

``discover_order`` scores orders on those samples in two stages:

1. every permutation (chains of up to ``MAX_EXHAUSTIVE_DOF`` joints), or a local search over
   joint moves for longer chains (``order_search``), on the gyro and the gravity direction at
   rest, rotations only;
2. the orders that stage 1 cannot tell apart (log-likelihood within ``STAGE_TWO_MARGIN``),
   plus the given one, on the full rigid-body prediction (``ideal_imu``: rate and specific
   force).

Each channel's residual is treated as Gaussian with an unknown variance, so an order's score is
``-(N/2) ln(RSS / N)`` per channel with ``N`` the number of independent samples (the motion's
duration over the smoothing window, times 3 axes). The confidence is the best order's share of
``exp(score)`` among the stage-2 candidates. Where the arcs ran away from home, each candidate
is scored with its own screws and with the gravity and accelerometer bias that fit them best
(the identification formed both along the JointState order). The data may leave
some pairs open (motion that displaces only a few joints): of the orders within ``TIE_MARGIN``
of the best, the one closest to the JointState (or given) order, by the number of pairs put
the other way round, is used.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence

import numpy as np

from screw_calib.core.errors import DataError
from screw_calib.core.identification.order_search import (
    MAX_EXHAUSTIVE_DOF, model_in_order, RotationScorer, window_screws)
from screw_calib.core.identification.verification import (
    HOLD_AWAY_RAD, motion_on_grid, MotionOnGrid, SMOOTHING_S)
from screw_calib.core.kinematics import ArmModel, FloatArray, tip_pose_from_joints
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu

#: Samples kept for the scoring of stage 1 (every order) and stage 2, evenly spread over the
#: informative ones.
STAGE_ONE_SAMPLES = 160
MAX_SAMPLES = 600
#: Informative motion needed before the data decide the order [s].
MIN_INFORMATIVE_S = 1.0
#: Stage-1 orders within this log-likelihood of the best go to stage 2.
STAGE_TWO_MARGIN = 25.0
#: Orders within this log-likelihood of the best are not ruled out by the data.
TIE_MARGIN = 10.0
#: Confidence below which the order found is reported as uncertain (a warning): a wrong order
#: is wrong everywhere away from home, so a one-in-twenty chance of it is worth saying.
UNCERTAIN_CONFIDENCE = 0.95
#: Most orders scored in stage 2.
MAX_STAGE_TWO = 120
#: Residual variance floors (keep the log finite on noise-free data): (rad/s)^2, (m/s^2)^2.
GYRO_FLOOR = 1e-10
ACCEL_FLOOR = 1e-8
#: Window offsets below this count as home in the search: the axes they turn by so little
#: [rad] are far from what tells orders apart.
OFFSET_FLOOR_RAD = 1e-4
#: A joint counts as moving above this smoothed encoder rate [rad/s].
MOVING_RAD_S = 0.01

#: Where the order came from.
ORDER_SOURCES = ('data', 'joint_state', 'given')


@dataclass(frozen=True)
class OrderCandidate:
    """
    One order and how well it explains the informative samples.

    Attributes
    ----------
    order : tuple of str
        Joint names, base first.
    rate_residual_rms : float
        Gyro residual RMS over the informative samples [rad/s].
    specific_force_residual_rms : float
        Specific-force residual RMS [m/s^2].
    score : float
        Log-likelihood (larger is better).

    """

    order: tuple[str, ...]
    rate_residual_rms: float
    specific_force_residual_rms: float
    score: float


@dataclass(frozen=True)
class OrderEvidence:
    """
    The chain order used, where it came from, and what the data say about it.

    Attributes
    ----------
    order : tuple of str
        Chain order used, base first.
    source : str
        ``'data'`` (the JointState order contradicts the data: found here), ``'joint_state'``
        (the JointState order: it agrees with the data, or the recording holds no motion that
        reveals the order) or ``'given'`` (``joint_order`` / ``--joints``).
    confidence : float
        Share of the order used among the candidates the data could not rule out, in [0, 1]
        (NaN when the data did not decide).
    best : OrderCandidate or None
        The order the data point at (None without informative motion).
    runner_up : OrderCandidate or None
        The next best order.
    given : OrderCandidate or None
        The given or JointState order, scored the same way.
    informative_s : float
        Duration of the samples with two or more joints away from home [s].
    candidates : int
        Orders scored in stage 2.
    warnings : tuple of str
        A given order the data contradict, or an order the data cannot pin down.
    note : str
        Why the data did not decide ('' when they did).

    """

    order: tuple[str, ...]
    source: str
    confidence: float
    best: OrderCandidate | None = None
    runner_up: OrderCandidate | None = None
    given: OrderCandidate | None = None
    informative_s: float = 0.0
    candidates: int = 0
    warnings: tuple[str, ...] = ()
    note: str = ''

    def to_dict(self) -> dict:
        """Plain-type summary for the calibration file."""
        def candidate(c: OrderCandidate | None) -> dict | None:
            if c is None:
                return None
            return {'order': list(c.order),
                    'rate_residual_rms': round(c.rate_residual_rms, 7),
                    'specific_force_residual_rms': round(c.specific_force_residual_rms, 6)}
        return {'joints': list(self.order), 'source': self.source,
                'confidence': None if not math.isfinite(self.confidence)
                else round(float(self.confidence), 4),
                'informative_s': round(float(self.informative_s), 3),
                'best': candidate(self.best), 'runner_up': candidate(self.runner_up),
                'given': candidate(self.given), 'warnings': list(self.warnings),
                'note': self.note}


def informative_rows(grid: MotionOnGrid, home: FloatArray) -> np.ndarray:
    """Grid samples with two or more joints farther than ``HOLD_AWAY_RAD`` from home."""
    away = np.abs(grid.positions - home) > HOLD_AWAY_RAD
    return grid.valid & (away.sum(axis=1) >= 2)


def channel_score(rss: FloatArray, samples: int, independent: float, floor: float
                  ) -> FloatArray:
    """``-(N/2) ln(RSS / samples + floor)`` with ``N`` independent samples."""
    if samples == 0:
        return np.zeros_like(rss)
    return -0.5 * independent * np.log(rss / samples + floor)


def reorder(model: ArmModel, order: Sequence[str]) -> ArmModel:
    """Return the model with its joints in ``order`` (same screws)."""
    return ArmModel(tuple(model.joint(name) for name in order),
                    reference_frame=model.reference_frame, imu_frame=model.imu_frame,
                    metadata=dict(model.metadata))


def discover_order(recording: Recording, model: ArmModel, *,
                   gravity_reference: FloatArray | None = None,
                   gyro_bias: FloatArray | None = None, accel_bias: FloatArray | None = None,
                   lag_s: float = 0.0, given: Sequence[str] | None = None,
                   window_offsets: FloatArray | None = None) -> OrderEvidence:
    """
    Find the chain order that explains the IMU where two or more joints are away from home.

    Parameters
    ----------
    recording : Recording
        Encoders and IMU (the recording the model was identified from).
    model : ArmModel
        Identified screws in the IMU-at-home frame (joints in any order).
    gravity_reference : numpy.ndarray, shape (3,), optional
        Gravity in the reference frame [m/s^2] (None or zeros: microgravity).
    gyro_bias, accel_bias : numpy.ndarray, shape (3,), optional
        IMU-frame biases [rad/s], [m/s^2]; default: the median gyro at rest, no accelerometer
        bias.
    lag_s : float
        IMU stamps behind the encoder stamps [s].
    given : sequence of str, optional
        An order the user gave (``--joints``); default: the model's order is the JointState's.
    window_offsets : numpy.ndarray, shape (n, n), optional
        Row ``j``: where every joint stood during joint ``j``'s windows, relative to home
        [rad], model order (``IdentificationResult.metadata['window_offsets']``); default:
        every joint's arcs at home.

    Returns
    -------
    OrderEvidence
        ``source='data'`` with the best order, or the model's order with ``'given'`` /
        ``'joint_state'`` when a user gave it or the data do not decide.

    """
    names = model.names
    fallback_source = 'given' if given is not None else 'joint_state'
    base_order = tuple(given) if given is not None else names
    home = model.home
    missing = [n for n in names if n not in recording.joint_names]
    if missing:
        raise DataError(f'model joints: expected names found in the recording '
                        f'{list(recording.joint_names)}, got unknown {missing}')
    t_enc = (recording.joint_stamp_ns - recording.imu_stamp_ns[0]) * 1e-9
    columns = [recording.joint_names.index(n) for n in names]
    away = (np.abs(recording.joint_positions[:, columns] - home) > HOLD_AWAY_RAD).sum(axis=1) >= 2
    steps = np.diff(t_enc, append=t_enc[-1])
    informative_s = float(steps[away].sum())
    rows = np.zeros(0, dtype=int)
    if informative_s >= MIN_INFORMATIVE_S and model.dof >= 2:
        grid = motion_on_grid(recording, names, lag_s,
                              span_s=(float(t_enc[away][0]), float(t_enc[away][-1])))
        rows = np.flatnonzero(informative_rows(grid, home))
        dt = float(grid.time_s[1] - grid.time_s[0]) if grid.time_s.size > 1 else 1.0
        informative_s = rows.size * dt
    if model.dof < 2 or informative_s < MIN_INFORMATIVE_S:
        reason = (f'the recording holds {informative_s:.2f} s with two or more joints away from '
                  f'home (at least {MIN_INFORMATIVE_S:.0f} s needed: multi-joint moves, holds '
                  f'away from home, or arcs while another joint is displaced)')
        source = 'the given order' if given is not None else 'the JointState order'
        return OrderEvidence(order=base_order, source=fallback_source, confidence=math.nan,
                             informative_s=informative_s,
                             note=f'chain order is {source}, not checked: {reason}')
    offsets = np.zeros((model.dof, model.dof)) if window_offsets is None \
        else np.array(window_offsets, dtype=float)
    np.fill_diagonal(offsets, 0.0)
    offsets[np.abs(offsets) < OFFSET_FLOOR_RAD] = 0.0
    # Arcs run away from home: the screws, and the gravity found with them, follow the order.
    posed = bool(np.any(offsets != 0.0))
    window = window_screws(model, offsets)
    if rows.size > MAX_SAMPLES:
        rows = rows[np.linspace(0, rows.size - 1, MAX_SAMPLES).round().astype(int)]
    independent = 3.0 * min(rows.size, informative_s / SMOOTHING_S)
    gravity = np.zeros(3) if gravity_reference is None else np.asarray(gravity_reference, float)
    if gyro_bias is None:
        rest = grid.valid & (np.abs(grid.velocities).max(axis=1) < MOVING_RAD_S)
        b_g = np.median(grid.gyro[rest], axis=0) if rest.any() else np.zeros(3)
    else:
        b_g = np.asarray(gyro_bias, float)
    b_a = np.zeros(3) if accel_bias is None else np.asarray(accel_bias, float)
    q = grid.positions[rows]
    qd = grid.velocities[rows]
    qdd = grid.accelerations[rows]
    gyro = grid.gyro[rows] - b_g
    accel = grid.accel[rows] - b_a
    static = np.abs(qd).max(axis=1) < MOVING_RAD_S
    moving_s = float((~static).sum()) / rows.size * informative_s
    static_s = informative_s - moving_s
    gravity_on = bool(np.linalg.norm(gravity) > 0.0)
    few = np.linspace(0, rows.size - 1, min(rows.size, STAGE_ONE_SAMPLES)).round().astype(int)
    n_static = int(static[few].sum())
    gyro_independent = 3.0 * min(few.size, moving_s / SMOOTHING_S)
    accel_independent = 3.0 * min(n_static, static_s / SMOOTHING_S)
    use_accel = gravity_on and n_static > 0

    def stage_one_score(gyro_rss: FloatArray, accel_rss: FloatArray) -> FloatArray:
        score = channel_score(gyro_rss, few.size, gyro_independent, GYRO_FLOOR)
        if use_accel:
            score = score + channel_score(accel_rss, n_static, accel_independent, ACCEL_FLOOR)
        return score

    scorer = RotationScorer(
        window[:, :3], offsets, q[few] - home, qd[few], gyro[few], static[few],
        -gravity if gravity_on else None, accel[few], fit_down=posed,
        objective=lambda g, a: float(stage_one_score(np.array([g]), np.array([a]))[0]))
    if model.dof <= MAX_EXHAUSTIVE_DOF:
        scorer.run_exhaustive()
    else:
        scorer.run_local_search([names.index(n) for n in base_order], STAGE_TWO_MARGIN,
                                MAX_STAGE_TWO)
    leaves = list(scorer.leaves.items())
    stage_one = stage_one_score(np.array([leaf[1][0] for leaf in leaves]),
                                np.array([leaf[1][1] for leaf in leaves]))
    ranked = np.argsort(-stage_one)
    keep = [int(i) for i in ranked[:MAX_STAGE_TWO]
            if stage_one[i] >= stage_one[ranked[0]] - STAGE_TWO_MARGIN]
    orders = [tuple(names[k] for k in leaves[i][0]) for i in keep]
    if base_order not in orders and set(base_order) == set(names):
        orders.append(base_order)
    scored = []
    for order in orders:
        columns = [names.index(n) for n in order]
        candidate_model = model_in_order(model, window, offsets, order) if posed \
            else reorder(model, order)
        candidate_gravity, candidate_bias = gravity, np.zeros(3)
        if posed and gravity_on:
            candidate_gravity, candidate_bias = fitted_gravity_and_bias(
                candidate_model, q[:, columns], qd[:, columns], qdd[:, columns], accel)
        gyro_pred, accel_pred = ideal_imu(candidate_model, q[:, columns], qd[:, columns],
                                          qdd[:, columns], candidate_gravity)
        g_rss = float(np.sum((gyro - gyro_pred) ** 2))
        a_rss = float(np.sum((accel - candidate_bias - accel_pred) ** 2))
        score = float(channel_score(np.array([g_rss]), rows.size, independent,
                                    GYRO_FLOOR)[0]
                      + channel_score(np.array([a_rss]), rows.size, independent,
                                      ACCEL_FLOOR)[0])
        scored.append(OrderCandidate(order, math.sqrt(g_rss / rows.size),
                                     math.sqrt(a_rss / rows.size), score))
    scored.sort(key=lambda c: -c.score)
    best = scored[0]
    weights = np.exp(np.array([c.score for c in scored]) - best.score)
    share = {c.order: float(w / weights.sum()) for c, w in zip(scored, weights)}
    plausible = [c for c in scored if c.score >= best.score - TIE_MARGIN]
    given_candidate = next((c for c in scored if c.order == base_order), None)
    # The data constrain the order; what they leave open is taken from the base order.
    chosen = min(plausible, key=lambda c: (kendall_distance(c.order, base_order), -c.score))
    runner_up = next((c for c in scored if c.order != chosen.order), None)
    confidence = share[chosen.order]
    open_note = '' if len(plausible) == 1 else (
        f'; the data leave {len(plausible)} orders open, the one closest to the '
        f'{"given" if given is not None else "JointState"} order is used')
    if chosen.order == base_order:
        source = 'given' if given is not None else 'joint_state'
        note = f'the {"given" if given is not None else "JointState"} order agrees with the data' \
            + open_note
        return OrderEvidence(order=base_order, source=source, confidence=confidence, best=best,
                             runner_up=runner_up, given=given_candidate,
                             informative_s=informative_s, candidates=len(scored), note=note)
    warnings: list[str] = []
    if given is not None:
        reference = given_candidate if given_candidate is not None else best
        warnings.append(
            f'--joints order {list(base_order)} contradicts the data: order '
            f'{list(chosen.order)} explains the {informative_s:.1f} s with two or more joints '
            f'away from home better (gyro residual {chosen.rate_residual_rms:.4g} vs '
            f'{reference.rate_residual_rms:.4g} rad/s RMS, specific force '
            f'{chosen.specific_force_residual_rms:.4g} vs '
            f'{reference.specific_force_residual_rms:.4g} m/s^2 RMS; confidence '
            f'{confidence:.2f}); the given order is kept')
        return OrderEvidence(order=base_order, source='given', confidence=share.get(
            base_order, 0.0), best=chosen, runner_up=runner_up, given=given_candidate,
            informative_s=informative_s, candidates=len(scored), warnings=tuple(warnings),
            note='the given order is kept against the data')
    if confidence < UNCERTAIN_CONFIDENCE and runner_up is not None:
        warnings.append(f'chain order uncertain (confidence {confidence:.2f}): '
                        f'{list(chosen.order)} and {list(runner_up.order)} explain the motion '
                        f'away from home almost equally well (gyro residual '
                        f'{chosen.rate_residual_rms:.4g} vs {runner_up.rate_residual_rms:.4g} '
                        f'rad/s RMS)')
    return OrderEvidence(order=chosen.order, source='data', confidence=confidence, best=chosen,
                         runner_up=runner_up, given=given_candidate,
                         informative_s=informative_s, candidates=len(scored),
                         warnings=tuple(warnings), note='the JointState order contradicts the '
                         'data' + open_note)


def fitted_gravity_and_bias(model: ArmModel, positions: FloatArray, velocities: FloatArray,
                            accelerations: FloatArray, accel: FloatArray
                            ) -> tuple[FloatArray, FloatArray]:
    """
    Gravity in the reference frame and accelerometer bias that best explain the specific force.

    ``a_m = f_m - R_m^T g + b`` with ``f_m`` the prediction without gravity, solved by least
    squares for ``g`` [m/s^2] and ``b`` [m/s^2], shape (3,) each. Both follow the order: the
    identification formed them from the window frames along the JointState order.

    """
    _, free = ideal_imu(model, positions, velocities, accelerations, np.zeros(3))
    rotations = tip_pose_from_joints(model, positions)[:, :3, :3]
    return gravity_and_bias(rotations, free - accel)


def gravity_and_bias(rotations: FloatArray, down: FloatArray
                     ) -> tuple[FloatArray, FloatArray]:
    """
    Least squares ``down_m = R_m^T g - b`` over the samples: ``(g, b)``, shape (3,) each.

    ``rotations`` (M, 3, 3) turn the IMU frame into the reference frame; ``down`` (M, 3) is
    in the IMU frame. A single orientation leaves ``g`` and ``b`` apart only by their norm
    (minimum-norm solution).

    """
    count = rotations.shape[0]
    total = rotations.sum(axis=0)
    normal = np.block([[count * np.eye(3), -total], [-total.T, count * np.eye(3)]])
    rhs = np.concatenate([np.einsum('mij,mj->i', rotations, down), -down.sum(axis=0)])
    solution = np.linalg.lstsq(normal, rhs, rcond=1e-9)[0]
    return solution[:3], solution[3:]


def kendall_distance(first: Sequence[str], second: Sequence[str]) -> int:
    """Count the joint pairs the two orders put the other way round."""
    position = {name: k for k, name in enumerate(second)}
    ranks = [position.get(name, -1) for name in first]
    return sum(1 for i in range(len(ranks)) for j in range(i + 1, len(ranks))
               if ranks[i] > ranks[j])
