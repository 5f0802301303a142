"""
Honesty of the accuracy estimate (``estimate_accuracy``) for ``bench_accuracy``.

Each case simulates recordings with ``core.simulation`` (default arc protocol, then the
default verification motion unless ``verification=False``), identifies them, estimates
``tip_rms_mm`` from the data alone (``assess_accuracy``, as ``identify`` writes it) and
compares it with the true tip RMS over the same 200 poses within +-0.5 rad of home:
``aligned_tip_rms_error_mm`` (after the best rotation of the identified frame, the
accelerometer's sensing axes, onto the true one: a frame rotation is no error of ``T(q)`` in
its own frame); the unaligned figure is printed beside it.
The ratio estimate / truth should lie within ``RATIO_BOUNDS``.

Even an exactly honest estimate leaves a single recording's ratio a draw: the true tip RMS of
one recording is one draw of the error the covariance describes, broad when a few modes carry
most of it. Each row therefore also draws ``HONEST_DRAWS`` models from the covariances the
estimate stands for (``AccuracyEstimate.axis_covariances``, ``point_covariances``, scaled to
``tip_rms_mm``), takes each draw's tip RMS over the same poses aligned as the truth is
(``drawn_tip_rms_mm``) and gives the share of ratios estimate / draw within ``RATIO_BOUNDS``
an honest estimator would show, and where the true tip RMS falls among the draws (uniform
over 0-1 if the estimate is honest). Their complements summed over the rows are the count out
of the bounds that honesty itself gives.

Cases: Ranger Mark I with gravity and in microgravity and a 7-DOF arm with the ideal IMU
(``sensor_profile('ideal')``); the Ranger with the industrial and the consumer profiles, with
the IMU sensor terms estimated (``IdentificationConfig.estimate_sensor_terms``) and without;
the Ranger with the consumer profile and the IMU intrinsics pass (``plan_imu_pass``) before
the arcs, as ``calibrate`` records it.
"""

from __future__ import annotations

from dataclasses import dataclass
import time

import numpy as np

from screw_calib.core.identification import (
    AccuracyEstimate, assess_accuracy, IdentificationConfig, IdentificationResult,
    identify_recording)
from screw_calib.core.kinematics import (
    aligned_tip_rms_error_mm, ArmModel, drawn_tip_rms_mm, gravity_in_reference, ranger_mark1,
    seven_dof_arm, tip_position_covariance, tip_rms_error_mm, workspace_poses)
from screw_calib.core.planning import (
    ArcProtocol, JointLimits, plan_calibration, plan_imu_pass, plan_verification, PlanSequence)
from screw_calib.core.recording import Recording
from screw_calib.core.simulation import sensor_profile, simulate_recording, SimulationConfig

#: Bounds of estimate / true tip RMS that count as honest.
RATIO_BOUNDS = (0.5, 2.0)
#: Models drawn per row for the ratios an honest estimate would show.
HONEST_DRAWS = 500


@dataclass(frozen=True)
class HonestyCase:
    """One row: arm, gravity, sensor profile, sensor terms estimated, IMU pass recorded."""

    label: str
    arm: str
    gravity: bool
    profile: str
    sensor_terms: bool = True
    imu_pass: bool = False


CASES = (
    HonestyCase('ranger ideal gravity', 'ranger', True, 'ideal'),
    HonestyCase('ranger ideal microgravity', 'ranger', False, 'ideal'),
    HonestyCase('7-DOF ideal gravity', 'seven', True, 'ideal'),
    HonestyCase('ranger industrial, sensor terms', 'ranger', True, 'industrial'),
    HonestyCase('ranger industrial, no sensor terms', 'ranger', True, 'industrial', False),
    HonestyCase('ranger consumer, sensor terms', 'ranger', True, 'consumer'),
    HonestyCase('ranger consumer, no sensor terms', 'ranger', True, 'consumer', False),
    HonestyCase('ranger consumer, IMU pass', 'ranger', True, 'consumer', imu_pass=True),
)


def simulate_case(case: HonestyCase, seed: int, verification: bool = True):
    """Return the true model, the simulated recording and the identification settings."""
    model, base = ranger_mark1() if case.arm == 'ranger' else seven_dof_arm()
    gravity = gravity_in_reference(base) if case.gravity else np.zeros(3)
    profile = sensor_profile(case.profile, seed)
    plans = [plan_calibration(model.home, ArcProtocol())]
    if case.imu_pass:
        plans.insert(0, plan_imu_pass(model.home, JointLimits.from_model(model), model,
                                      gravity))
    if verification:
        plans.append(plan_verification(model.home))
    recording = simulate_recording(
        model, gravity, plans[0] if len(plans) == 1 else PlanSequence(plans),
        config=SimulationConfig(imu_rate_hz=profile.imu_rate_hz, seed=seed),
        imu_errors=profile.imu, arm_errors=profile.arm)
    config = IdentificationConfig(estimate_sensor_terms=case.sensor_terms)
    return model, recording, config


def run_case(case: HonestyCase, seed: int, verification: bool = True) -> dict:
    """Simulate, identify and estimate one seed of a case (with the verification motion)."""
    model, recording, config = simulate_case(case, seed, verification)
    return score_case(model, recording, config, identify_recording(recording, config), seed)


def score_case(model: ArmModel, recording: Recording, config: IdentificationConfig,
               result: IdentificationResult, seed: int) -> dict:
    """Estimate the accuracy of one identification and score it against the true model."""
    start = time.process_time()
    estimate = assess_accuracy(result, recording, config)[1]
    cpu = time.process_time() - start
    truth = aligned_tip_rms_error_mm(result.model, model)
    drawn = honest_draws_mm(result.model, estimate, seed)
    ratios = estimate.tip_rms_mm / drawn
    return {'seed': seed, 'estimate_mm': estimate.tip_rms_mm, 'true_mm': truth,
            'true_unaligned_mm': tip_rms_error_mm(result.model, model),
            'sigma_mm': estimate.tip_sigma_rms_mm, 'ratio': estimate.tip_rms_mm / truth,
            'inflation': estimate.residual_inflation,
            'verification_ratio': estimate.verification_ratio,
            'honest_in_bounds': float(np.mean((ratios >= RATIO_BOUNDS[0])
                                              & (ratios <= RATIO_BOUNDS[1]))),
            'honest_ratio_p05_p50_p95': np.percentile(ratios, [5, 50, 95]).tolist(),
            'truth_quantile': float(np.mean(drawn < truth)),
            'estimate_cpu_s': cpu, 'basis': list(estimate.basis)}


def honest_draws_mm(model: ArmModel, estimate: AccuracyEstimate, seed: int) -> np.ndarray:
    """
    Tip RMS [mm] of ``HONEST_DRAWS`` models drawn from what ``estimate`` claims, shape (D,).

    The covariances the estimate stands for give the draws' shape; they are scaled so that
    their unaligned mean square is ``tip_rms_mm^2`` (which also holds the link sag, if any).
    Each draw is taken over the estimate's pose sample, aligned as the truth is.
    """
    q = workspace_poses(model, estimate.poses, estimate.spread_rad)
    claimed = np.mean(np.trace(tip_position_covariance(
        model, q, estimate.axis_covariances, estimate.point_covariances), axis1=1, axis2=2))
    drawn = drawn_tip_rms_mm(model, q, estimate.axis_covariances, estimate.point_covariances,
                             draws=HONEST_DRAWS, seed=seed)
    return drawn * estimate.tip_rms_mm / (1e3 * np.sqrt(claimed))


def run_honesty(seeds: int, cases: tuple[HonestyCase, ...] = CASES,
                verification: bool = True) -> dict[str, dict]:
    """Every case for seeds ``0 .. seeds - 1``: rows and the ratio range, by label."""
    out = {}
    for case in cases:
        rows = [run_case(case, seed, verification) for seed in range(seeds)]
        ratios = [r['ratio'] for r in rows]
        out[case.label] = {'rows': rows, 'ratio_min': float(min(ratios)),
                           'ratio_max': float(max(ratios)),
                           'out_of_bounds': sum(not RATIO_BOUNDS[0] <= r <= RATIO_BOUNDS[1]
                                                for r in ratios),
                           'honest_out_of_bounds': float(sum(1.0 - r['honest_in_bounds']
                                                             for r in rows)),
                           'honest': bool(RATIO_BOUNDS[0] <= min(ratios)
                                          and max(ratios) <= RATIO_BOUNDS[1])}
    return out


def print_honesty(honesty: dict[str, dict]) -> None:
    """Print one line per case and seed: estimate, truth, ratio, what honesty would give."""
    print('\nAccuracy estimate vs truth (tip RMS over 200 poses within +-0.5 rad; truth after '
          f'the best frame rotation; ratio bounds {RATIO_BOUNDS[0]:g}-{RATIO_BOUNDS[1]:g}; '
          f'honest: {HONEST_DRAWS} models drawn from what the estimate claims, aligned as the '
          'truth is: share of ratios within the bounds, 5-95 % of the ratio, quantile of the '
          'truth among the draws)\n')
    header = (f"{'case':36s} {'seed':>4s} {'estimate mm':>11s} {'true mm':>8s} "
              f"{'ratio':>6s} {'sigma mm':>8s} {'inflation':>9s} {'verif.':>6s} "
              f"{'unaligned mm':>12s} {'honest in':>9s} {'honest 5-95 %':>13s} "
              f"{'truth q':>7s}")
    print(header)
    print('-' * len(header))
    for label, case in honesty.items():
        for row in case['rows']:
            verification = row['verification_ratio']
            low, _, high = row['honest_ratio_p05_p50_p95']
            print(f"{label:36s} {row['seed']:4d} {row['estimate_mm']:11.3f} "
                  f"{row['true_mm']:8.3f} {row['ratio']:6.2f} {row['sigma_mm']:8.3f} "
                  f"{row['inflation']:9.2f} "
                  f"{'-' if verification is None else f'{verification:.2f}':>6s} "
                  f"{row['true_unaligned_mm']:12.3f} {row['honest_in_bounds']:9.3f} "
                  f"{f'{low:.2f}-{high:.2f}':>13s} {row['truth_quantile']:7.3f}")
    inside = sum(case['honest'] for case in honesty.values())
    rows = sum(len(case['rows']) for case in honesty.values())
    print(f'\ncases with every ratio within {RATIO_BOUNDS[0]:g}-{RATIO_BOUNDS[1]:g}: '
          f'{inside} of {len(honesty)}; ratios out of the bounds: '
          f"{sum(case['out_of_bounds'] for case in honesty.values())} of {rows}, "
          'an honest estimate would leave '
          f"{sum(case['honest_out_of_bounds'] for case in honesty.values()):.1f} out")
