"""
Chain order from the data in ``bench_accuracy``: shuffled JointState orders, no order given.

Arms: Ranger Mark I (6 joints; 2, 3 and 5 parallel at home), UR5e (6; 2, 3 and 4 parallel) and
Panda (7; 2, 4 and 6 parallel at home), each with the tip IMU of ``imu_mount_transform()``,
gravity, BMI088-class noise and biases. Each recording is what the commander makes with
``ArcProtocol(repeats=3)`` (3 arcs at each of 2 speeds per joint) then the default verification
motion (``plan_verification``: 4 multi-joint moves with holds); its JointState columns are put
in a random order per seed, and ``identify_recording`` runs without ``joint_order``. A row is
right when the identified chain is the arm's chain order; the tip RMS is against the true model
(200 poses within +-0.5 rad of home).
"""

from __future__ import annotations

import time

import numpy as np

from screw_calib.core.identification import identify_recording
from screw_calib.core.kinematics import (
    gravity_in_reference, panda, ranger_mark1, tip_rms_error_mm, ur5e)
from screw_calib.core.planning import (
    ArcProtocol, plan_calibration, plan_verification, PlanSequence)
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

ARMS = {'ranger': ranger_mark1, 'ur5e': ur5e, 'panda': panda}
PROTOCOL = ArcProtocol(repeats=3)


def shuffled(recording: Recording, permutation: np.ndarray) -> Recording:
    """Return the recording with its JointState columns in the order ``permutation``."""
    return Recording(recording.imu_stamp_ns, recording.gyro, recording.accel,
                     recording.joint_stamp_ns,
                     tuple(recording.joint_names[p] for p in permutation),
                     recording.joint_positions[:, permutation], recording.imu_frame)


def run_order_case(arm: str, seeds: int) -> dict:
    """Identify ``seeds`` shuffled recordings of one arm; rows and a summary."""
    model, base = ARMS[arm]()
    gravity = gravity_in_reference(base)
    plan = PlanSequence([plan_calibration(model.home, PROTOCOL),
                         plan_verification(model.home)])
    rows = []
    for seed in range(seeds):
        recording = simulate_recording(model, gravity, plan, ImuNoiseProfile.bmi088(seed),
                                       SimulationConfig(seed=seed))
        permutation = np.random.default_rng(1000 + seed).permutation(model.dof)
        recording = shuffled(recording, permutation)
        start = time.process_time()
        result = identify_recording(recording)
        cpu = time.process_time() - start
        right = result.model.names == model.names
        order = result.order
        rows.append({'seed': seed, 'joint_state_order': list(recording.joint_names),
                     'found': list(result.model.names), 'right': right,
                     'source': order.source, 'confidence': order.confidence,
                     'tip_mm': float(tip_rms_error_mm(result.model, model)) if right
                     else float('nan'),
                     'orientation_error_deg_max': result.verification.orientation_error_deg_max,
                     'cpu_s': cpu})
    return {'arm': arm, 'dof': model.dof, 'rows': rows,
            'right': sum(r['right'] for r in rows), 'seeds': seeds,
            'min_confidence': float(min(r['confidence'] for r in rows)),
            'tip_mm_worst': float(max(r['tip_mm'] for r in rows)),
            'cpu_s_mean': float(np.mean([r['cpu_s'] for r in rows]))}


def run_order(seeds: int) -> dict:
    """Every arm's case."""
    return {arm: run_order_case(arm, seeds) for arm in ARMS}


def print_order(cases: dict) -> None:
    """Print one line per arm."""
    print('\nChain order from the data (shuffled JointState order, no joint order given; '
          f'{PROTOCOL.repeats} arcs x {len(PROTOCOL.periods_s)} speeds per joint, then the '
          'verification motion; BMI088, gravity)\n')
    header = (f"{'arm':8s} {'dof':>3s} {'right':>8s} {'min confidence':>15s} "
              f"{'worst tip mm':>13s} {'worst hold err deg':>19s} {'cpu s/run':>10s}")
    print(header)
    print('-' * len(header))
    for case in cases.values():
        hold = max(r['orientation_error_deg_max'] for r in case['rows'])
        print(f"{case['arm']:8s} {case['dof']:3d} {case['right']:>4d}/{case['seeds']:<3d} "
              f"{case['min_confidence']:15.3f} {case['tip_mm_worst']:13.3f} {hold:19.4f} "
              f"{case['cpu_s_mean']:10.2f}")
