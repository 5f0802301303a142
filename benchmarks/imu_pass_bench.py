"""
The IMU intrinsics pass in ``bench_accuracy``: each recording with the pass beside itself without.

Ranger Mark I, consumer profile (``sensor_profile('consumer', seed)``, every term on; also the
industrial profile with gravity), the planned pass (``plan_imu_pass``, the Ranger's nominal
model and gravity) followed by the default arcs (6 arcs x 2 speeds per joint). Each recording
is identified as it is (the engine finds the pass) and with the pass cut off (the same samples
from the end of the pass on, no pass to find).
Rows: tip RMS after the best frame rotation, the largest axis error after the same rotation, the
recovered accelerometer and gyro matrices against the simulated ones (element by element, in the
engine's frame: the symmetric polar factor of the simulated accelerometer matrix), and the
microgravity case (what the engine does with a pass it cannot use).
"""

from __future__ import annotations

import math
import time

import numpy as np

from screw_calib.core.identification import (
    crop_recording, IdentificationConfig, identify_recording)
from screw_calib.core.kinematics import (
    aligned_axis_errors_deg, aligned_tip_rms_error_mm, gravity_in_reference, ranger_mark1)
from screw_calib.core.planning import (
    ArcProtocol, JointLimits, plan_calibration, plan_imu_pass, PlanSequence)
from screw_calib.core.simulation import sensor_profile, simulate_recording, SimulationConfig


def engine_frame_matrices(imu) -> tuple[np.ndarray, np.ndarray]:
    """Return the simulated accelerometer and gyro matrices in the engine's (polar) frame."""
    rotation = imu.sensing_frame_rotation()
    return imu.accel_matrix() @ rotation.T, imu.gyro_matrix() @ rotation.T


def _identify(recording, config, model) -> dict:
    start = time.process_time()
    try:
        result = identify_recording(recording, config)
    except Exception as err:  # noqa: B902 - a failure is a figure of the benchmark
        return {'error': f'{type(err).__name__}: {err}'[:200]}
    return {'tip_mm': aligned_tip_rms_error_mm(result.model, model),
            'axis_deg': float(aligned_axis_errors_deg(result.model, model).max()),
            'cpu_s': time.process_time() - start, 'result': result}


def run_pass_case(seeds: int, gravity_on: bool = True, profile_name: str = 'consumer') -> dict:
    """Simulate ``seeds`` pass + arcs recordings and identify each with and without the pass."""
    model, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    imu_pass = plan_imu_pass(model.home, JointLimits.from_model(model), model, gravity)
    arcs = plan_calibration(model.home, ArcProtocol())
    plan = PlanSequence([imu_pass, arcs])
    rows = []
    for seed in range(seeds):
        profile = sensor_profile(profile_name, seed)
        recording = simulate_recording(
            model, gravity if gravity_on else np.zeros(3), plan,
            config=SimulationConfig(imu_rate_hz=profile.imu_rate_hz, seed=seed),
            imu_errors=profile.imu, arm_errors=profile.arm)
        with_pass = _identify(recording, IdentificationConfig(), model)
        cut = imu_pass.duration_s - 0.5 * imu_pass.hold_s
        without = _identify(crop_recording(recording, cut, math.inf),
                            IdentificationConfig(imu_pass=False), model)
        row = {'seed': seed, 'with': {k: v for k, v in with_pass.items() if k != 'result'},
               'without': {k: v for k, v in without.items() if k != 'result'}}
        result = with_pass.get('result')
        calibration = None if result is None else result.metadata.get('imu_calibration')
        if calibration is not None:
            accel_true, gyro_true = engine_frame_matrices(profile.imu)
            row['accel_matrix_error_pct'] = float(
                100 * np.abs(calibration.accel_matrix - accel_true).max())
            row['gyro_matrix_error_pct'] = float(
                100 * np.abs(calibration.gyro_matrix - gyro_true).max())
            row['accel_uncalibrated_pct'] = float(100 * np.abs(accel_true - np.eye(3)).max())
            row['gyro_uncalibrated_pct'] = float(100 * np.abs(gyro_true - np.eye(3)).max())
            row['spread'] = calibration.orientation_spread
        elif result is not None:
            row['pass_warnings'] = [w for w in result.warnings if 'IMU pass' in w]
        rows.append(row)
    return {'profile': profile_name, 'pass_duration_s': imu_pass.duration_s,
            'orientations': imu_pass.orientations, 'plan_spread': imu_pass.spread,
            'arcs_duration_s': arcs.duration_s, 'rows': rows}


def _stat(rows: list[dict], *keys: str) -> str:
    values = []
    for row in rows:
        value = row
        for key in keys:
            value = value.get(key, {}) if isinstance(value, dict) else {}
        if isinstance(value, float):
            values.append(value)
    if not values:
        return 'FAILED' if any('error' in r.get(keys[0], {}) for r in rows) else '-'
    return f'{np.mean(values):.3f} / {max(values):.3f}'


def print_pass(gravity: dict, micro: dict, industrial: dict | None = None) -> None:
    """Print the pass tables (mean / worst over the seeds); the industrial case when given."""
    print(f"\nIMU pass (Ranger): {gravity['orientations']} orientations, "
          f"{gravity['pass_duration_s']:.1f} s of arm time before {gravity['arcs_duration_s']:.0f}"
          f" s of arcs, planned spread {gravity['plan_spread']:.3f}; mean / worst over "
          f"{len(gravity['rows'])} seeds\n")
    header = f"{'case':72s} {'tip mm':>15s} {'axis deg':>15s}"
    print(header)
    print('-' * len(header))
    cases = [('consumer, gravity, pass + 6 arcs x 2 speeds', gravity),
             ('consumer, microgravity, pass + 6 arcs x 2 speeds', micro)]
    if industrial is not None:
        cases.append(('industrial, gravity, pass + 6 arcs x 2 speeds', industrial))
    for label, case in cases:
        for which, name in (('with', 'pass found in the recording'),
                            ('without', 'same recording, pass cut off')):
            print(f"{label + ': ' + name:72s} {_stat(case['rows'], which, 'tip_mm'):>15s} "
                  f"{_stat(case['rows'], which, 'axis_deg'):>15s}")
    print(f"\n{'consumer matrix (largest element error, %)':72s} {'recovered':>15s} "
          f"{'uncalibrated':>15s}")
    for key in ('accel', 'gyro'):
        print(f"{key + 'erometer' if key == 'accel' else key:72s} "
              f"{_stat(gravity['rows'], key + '_matrix_error_pct'):>15s} "
              f"{_stat(gravity['rows'], key + '_uncalibrated_pct'):>15s}")
    reasons = {w for row in micro['rows'] for w in row.get('pass_warnings', [])}
    for reason in sorted(reasons):
        print(f'microgravity: {reason}')
