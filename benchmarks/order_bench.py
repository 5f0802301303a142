"""
Chain order from the data in ``bench_accuracy``: shuffled JointState orders, no order given.

Arms: Ranger Mark I (6 joints; 2, 3 and 5 parallel at home), UR5e (6; 2, 3 and 4 parallel),
Panda (7; 2, 4 and 6 parallel at home) and seeded modular arms of 8 and 9 joints
(``modular_arm``, some axes parallel), each with the tip IMU of ``imu_mount_transform()`` and
gravity. Each recording's JointState columns are put in a random order per seed, and
``identify_recording`` runs without ``joint_order``. Motions:

- ``verification``: what the commander makes, ``ArcProtocol(repeats=3)`` (3 arcs at each of 2
  speeds per joint) then the default verification motion (4 multi-joint moves with holds);
- ``posed arcs``: no verification motion; each joint's arcs (same protocol) from a pose of its
  own, the next ``dof // 2`` joints displaced by 0.3-0.5 rad (``plan_posed_arcs``), as a bag
  recorded elsewhere may hold;
- ``one move``: the arcs at home, then one multi-joint move with a hold
  (``VerificationProtocol(moves=1)``);
- ``arcs at home``: the arcs only: nothing reveals the order, so the JointState order is kept
  and the file says so (``right`` counts those fallbacks).

IMU: BMI088-class noise and biases, or a ``sensor_profile`` (industrial, consumer) with its
scale, misalignment, g-sensitivity and the rest. A row is right when the identified chain is
the arm's chain order; the tip RMS is against the true model (200 poses within +-0.5 rad of
home).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import time

import numpy as np

from screw_calib.core.identification import identify_recording, OrderEvidence
from screw_calib.core.kinematics import (
    gravity_in_reference, modular_arm, panda, ranger_mark1, tip_rms_error_mm, ur5e)
from screw_calib.core.planning import (
    ArcProtocol, plan_calibration, plan_posed_arcs, plan_verification, PlanSequence,
    VerificationProtocol)
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import (
    ImuNoiseProfile, sensor_profile, simulate_recording, SimulationConfig)

ARMS = {'ranger': ranger_mark1, 'ur5e': ur5e, 'panda': panda,
        'modular8': lambda: modular_arm(8, seed=8), 'modular9': lambda: modular_arm(9, seed=9)}
PROTOCOL = ArcProtocol(repeats=3)
#: Displacement of the other joints for the posed arcs [rad] (random sign).
POSED_RAD = (0.3, 0.5)
MOTIONS = ('verification', 'posed arcs', 'one move', 'arcs at home')


@dataclass(frozen=True)
class OrderCase:
    """One row: arm, motion, IMU (``'bmi088'`` or a ``sensor_profile`` name) and seeds."""

    arm: str
    motion: str = 'verification'
    imu: str = 'bmi088'
    seeds: int | None = None


#: The rows (``seeds=None``: the ``--order-seeds`` count).
CASES = (
    OrderCase('ranger'), OrderCase('ur5e'), OrderCase('panda'),
    OrderCase('ranger', 'posed arcs'), OrderCase('ur5e', 'posed arcs'),
    OrderCase('panda', 'posed arcs'), OrderCase('ranger', 'posed arcs', 'consumer'),
    OrderCase('ranger', 'one move'), OrderCase('panda', 'one move'),
    OrderCase('ranger', 'arcs at home'),
    OrderCase('ranger', imu='industrial'), OrderCase('panda', imu='industrial'),
    OrderCase('ranger', imu='consumer'), OrderCase('panda', imu='consumer'),
    OrderCase('modular8', seeds=3), OrderCase('modular9', seeds=3),
)


def shuffled(recording: Recording, permutation: np.ndarray) -> Recording:
    """Return the recording with its JointState columns in the order ``permutation``."""
    return Recording(recording.imu_stamp_ns, recording.gyro, recording.accel,
                     recording.joint_stamp_ns,
                     tuple(recording.joint_names[p] for p in permutation),
                     recording.joint_positions[:, permutation], recording.imu_frame)


def posed_poses(home: np.ndarray, seed: int) -> np.ndarray:
    """Row ``j``: home with the next ``n // 2`` joints after ``j`` displaced (seeded)."""
    rng = np.random.default_rng(500 + seed)
    n = home.size
    poses = np.tile(home, (n, 1))
    for j in range(n):
        others = [(j + 1 + i) % n for i in range(n // 2)]
        poses[j, others] += rng.choice([-1.0, 1.0], len(others)) * rng.uniform(
            *POSED_RAD, len(others))
    return poses


def case_plan(motion: str, home: np.ndarray, seed: int):
    """Return the commanded motion of one seed."""
    if motion == 'posed arcs':
        return plan_posed_arcs(home, posed_poses(home, seed), PROTOCOL)
    arcs = plan_calibration(home, PROTOCOL)
    if motion == 'arcs at home':
        return arcs
    protocol = VerificationProtocol(moves=1, seed=seed) if motion == 'one move' \
        else VerificationProtocol()
    return PlanSequence([arcs, plan_verification(home, protocol)])


def simulate_case(case: OrderCase, model, gravity: np.ndarray, seed: int) -> Recording:
    """Simulate one seed of a case."""
    plan = case_plan(case.motion, model.home, seed)
    if case.imu == 'bmi088':
        return simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(seed),
                                  SimulationConfig(seed=seed))
    profile = sensor_profile(case.imu, seed)
    return simulate_recording(model, gravity, plan,
                              config=SimulationConfig(imu_rate_hz=profile.imu_rate_hz,
                                                      seed=seed),
                              imu_errors=profile.imu, arm_errors=profile.arm)


def order_margin(order: OrderEvidence) -> float:
    """Log-likelihood by which the order used beats the best other order (NaN: not scored)."""
    used = order.best if order.source == 'data' else order.given
    if used is None or order.runner_up is None:
        return float('nan')
    return float(used.score - order.runner_up.score)


def run_order_case(case: OrderCase, seeds: int) -> dict:
    """Identify ``seeds`` shuffled recordings of one case; rows and a summary."""
    model, base = ARMS[case.arm]()
    gravity = gravity_in_reference(base)
    rows = []
    for seed in range(seeds):
        recording = simulate_case(case, model, gravity, seed)
        permutation = np.random.default_rng(1000 + seed).permutation(model.dof)
        recording = shuffled(recording, permutation)
        start = time.process_time()
        result = identify_recording(recording)
        cpu = time.process_time() - start
        order = result.order
        if case.motion == 'arcs at home':
            right = order.source == 'joint_state' and result.model.names == \
                recording.joint_names and not math.isfinite(order.confidence)
        else:
            right = result.model.names == model.names
        in_chain_order = result.model.names == model.names
        rows.append({'seed': seed, 'joint_state_order': list(recording.joint_names),
                     'found': list(result.model.names), 'right': bool(right),
                     'source': order.source, 'confidence': order.confidence,
                     'note': order.note, 'warnings': list(order.warnings),
                     'margin': order_margin(order),
                     'runner_up': list(order.runner_up.order) if order.runner_up else None,
                     'specific_force_rms': order.best.specific_force_residual_rms
                     if order.best else float('nan'),
                     'runner_up_specific_force_rms':
                         order.runner_up.specific_force_residual_rms if order.runner_up
                         else float('nan'),
                     'tip_mm': float(tip_rms_error_mm(result.model, model)) if in_chain_order
                     else float('nan'),
                     'orientation_error_deg_max':
                         result.verification.orientation_error_deg_max,
                     'cpu_s': cpu})
    confidences = [r['confidence'] for r in rows if math.isfinite(r['confidence'])]
    wrong = [r['confidence'] for r in rows if not r['right'] and math.isfinite(r['confidence'])]
    margins = [r['margin'] for r in rows if math.isfinite(r['margin'])]
    tips = [r['tip_mm'] for r in rows if math.isfinite(r['tip_mm'])]
    holds = [r['orientation_error_deg_max'] for r in rows
             if math.isfinite(r['orientation_error_deg_max'])]
    return {'arm': case.arm, 'dof': model.dof, 'motion': case.motion, 'imu': case.imu,
            'rows': rows, 'right': sum(r['right'] for r in rows), 'seeds': seeds,
            'min_confidence': float(min(confidences)) if confidences else float('nan'),
            'max_confidence_wrong': float(max(wrong)) if wrong else float('nan'),
            'min_margin': float(min(margins)) if margins else float('nan'),
            'tip_mm_mean': float(np.mean(tips)) if tips else float('nan'),
            'tip_mm_worst': float(max(tips)) if tips else float('nan'),
            'hold_error_deg_worst': float(max(holds)) if holds else float('nan'),
            'cpu_s_mean': float(np.mean([r['cpu_s'] for r in rows]))}


def run_order(seeds: int, cases: tuple[OrderCase, ...] = CASES) -> dict:
    """Every case, keyed ``arm/motion/imu``."""
    return {f'{c.arm}/{c.motion}/{c.imu}': run_order_case(c, c.seeds or seeds) for c in cases}


def print_order(cases: dict) -> None:
    """Print one line per case."""
    print('\nChain order from the data (shuffled JointState order, no joint order given; '
          f'{PROTOCOL.repeats} arcs x {len(PROTOCOL.periods_s)} speeds per joint; gravity)\n')
    header = (f"{'arm':9s} {'dof':>3s} {'motion':13s} {'imu':10s} {'right':>7s} "
              f"{'min conf':>9s} {'conf wrong':>11s} {'margin':>7s} {'tip mm mean/worst':>18s} "
              f"{'hold deg':>9s} {'cpu s/run':>10s}")
    print(header)
    print('-' * len(header))
    for case in cases.values():
        print(f"{case['arm']:9s} {case['dof']:3d} {case['motion']:13s} {case['imu']:10s} "
              f"{case['right']:>3d}/{case['seeds']:<3d} {case['min_confidence']:9.3f} "
              f"{case['max_confidence_wrong']:11.3f} {case['min_margin']:7.0f} "
              f"{case['tip_mm_mean']:8.3f} / "
              f"{case['tip_mm_worst']:7.3f} {case['hold_error_deg_worst']:9.4f} "
              f"{case['cpu_s_mean']:10.2f}")
    print('\narcs at home: right = the JointState order kept with no confidence (nothing in '
          'the recording reveals the order); conf wrong: the highest confidence of a wrong '
          'order (nan: none wrong); margin: the smallest log-likelihood by which the order '
          'used beats the best other one')
