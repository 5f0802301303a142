"""
The error budget of ``bench_accuracy``: every sensor and arm error alone, then each profile.

Ranger Mark I with gravity, the default protocol (6 arcs x 2 speeds per joint). Each row
simulates with ``core.simulation`` and identifies with the engine:

- one row per error source at its datasheet magnitude, alone on top of the ideal IMU's white
  noise and constant bias: the consumer profile's level for IMU terms (``sensor_profile``),
  the hobby profile's for dropped and NaN samples (a wired consumer IMU has none), and
  ``ARM_TERM_MAGNITUDES`` for the arm terms, and the hobby profile's compliance alone;
- one row per profile (ideal, industrial, consumer, hobby) with all its sources at once.

Each recording is what ``calibrate`` records: the arcs, then the default verification motion
(``plan_verification``; ``verification=False`` for arcs alone). Each row gives the tip RMS after
the best rotation of the identified reference frame onto the true one
(``aligned_tip_rms_error_mm``: a sensor's sensing axes are not its case), the worst axis error,
whether a warning fired (the note that no IMU pass was found, which every such recording gets,
is not counted), the accuracy estimate the calibration file gets (``assess_accuracy``:
``tip_rms_mm``) and its ratio to the tip RMS, as mean / worst over the seeds (the ratio as
its range). A failed identification is a row too (its error). The JSON rows also hold the
worst axis error after the frame rotation (``aligned_axis_deg``), the IMU matrix terms applied
(``matrix_terms``) and the frame floor (``frame_floor_deg``): the angle between the simulated
case frame (the truth's reference) and the orthonormal frame nearest the accelerometer's
sensing axes (the engine's reference, the polar factor of the accelerometer matrix), which no
recording can observe.

On an arm whose joints give under gravity the tip RMS compares the identified model with the
rigid true one, whose home differs from the encoders' by the sag at home; the arm itself sags
as well. ``in_use_tip_rms_mm`` is the error a user of the model sees on that arm: the
identified tip at the encoder readings against the true tip at the link angles those readings
come from (rows with compliance only), and the truth their ratio is taken against.

``run_budget`` results saved with ``--save-baseline`` are printed beside later runs:
``benchmarks/baselines/accuracy_budget_before.json`` holds the engine before the real-sensor
work.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import json
import math
from pathlib import Path
import time

import numpy as np

from screw_calib.core.identification import assess_accuracy, identify_recording
from screw_calib.core.kinematics import (
    aligned_axis_errors_deg, aligned_tip_rms_error_mm, ArmModel, axis_errors_deg, best_rotation,
    gravity_in_reference, invert_transform, ranger_mark1, tip_pose_from_joints, workspace_poses)
from screw_calib.core.planning import (
    ArcProtocol, plan_calibration, plan_verification, PlanSequence)
from screw_calib.core.sensors import IMU_TERMS, ImuErrorModel
from screw_calib.core.simulation import (
    ARM_TERM_MAGNITUDES, ARM_TERMS, ArmErrorModel, PROFILE_NAMES, sensor_profile,
    simulate_recording, SimulationConfig)

BASELINE = Path(__file__).resolve().parent / 'baselines' / 'accuracy_budget_before.json'
#: IMU terms whose datasheet magnitude comes from the hobby profile (none in the consumer one).
HOBBY_TERMS = ('dropped', 'nan')
#: Start of the note every recording without an IMU pass gets (the verification holds are too
#: few orientations for one): not counted as a warning of the row's error source.
PASS_NOTE = 'IMU pass not used'
#: Terms every single-source row keeps: the ideal IMU's white noise and constant bias.
FLOOR_TERMS = ('noise', 'bias')


@dataclass(frozen=True)
class BudgetCase:
    """One row: a label and how to build its errors for a seed."""

    label: str
    kind: str
    term: str


def budget_cases() -> list[BudgetCase]:
    """Every single-source row, then every profile row."""
    cases = [BudgetCase(f'imu: {term}', 'imu', term) for term in IMU_TERMS
             if term not in FLOOR_TERMS]
    cases += [BudgetCase(f'arm: {term}', 'arm', term) for term in ARM_TERMS]
    # A hobby servo arm's compliance alone (20 x the budget's): the sag the engine names.
    cases += [BudgetCase('arm: compliance, hobby level', 'hobby_arm', 'compliance')]
    cases += [BudgetCase(f'profile: {name}', 'profile', name) for name in PROFILE_NAMES]
    return cases


def case_errors(case: BudgetCase, seed: int) -> tuple:
    """IMU errors, arm errors and IMU rate of a row for one seed."""
    ideal = sensor_profile('ideal', seed)
    if case.kind == 'profile':
        profile = sensor_profile(case.term, seed)
        return profile.imu, profile.arm, profile.imu_rate_hz
    if case.kind == 'arm':
        return ideal.imu, ARM_TERM_MAGNITUDES.only(case.term), ideal.imu_rate_hz
    if case.kind == 'hobby_arm':
        return ideal.imu, sensor_profile('hobby', seed).arm.only(case.term), ideal.imu_rate_hz
    source = sensor_profile('hobby' if case.term in HOBBY_TERMS else 'consumer', seed).imu
    # The single source on top of the ideal IMU's own noise and bias.
    floor = {name: getattr(ideal.imu, name) for term in FLOOR_TERMS for name in IMU_TERMS[term]}
    imu = replace(source.only(case.term), name=case.label, **floor)
    return imu, ArmErrorModel(), ideal.imu_rate_hz


def in_use_tip_rms_mm(identified: ArmModel, truth: ArmModel, arm: ArmErrorModel,
                      gravity: np.ndarray) -> float:
    """
    Tip RMS [mm] of the identified model on the compliant true arm, after the frame rotation.

    Over the workspace sample of ``aligned_tip_rms_error_mm``: the identified tip at each
    encoder reading against the true tip at the link angles behind it, in the frame of the IMU
    at home (the links at ``truth.home``, where the recording's rests were: the identified
    frame's origin; the encoders read the sag on top of it there).
    """
    readings = workspace_poses(truth, 200, 0.5, 0)
    links = arm.sagged_links(truth, readings, gravity)
    true_tip = (invert_transform(tip_pose_from_joints(truth, truth.home[None, :])[0])
                @ tip_pose_from_joints(truth, links))[:, :3, 3]
    estimated = tip_pose_from_joints(identified, readings)[:, :3, 3]
    error = estimated @ best_rotation(estimated, true_tip).T - true_tip
    return float(1e3 * np.sqrt(np.mean(np.sum(error ** 2, axis=1))))


def frame_floor_deg(imu: ImuErrorModel) -> float:
    """Angle [deg] of the rotation between a sensor's case and its accelerometer's polar frame."""
    rotation = imu.sensing_frame_rotation()
    return math.degrees(math.acos(min(1.0, (float(np.trace(rotation)) - 1.0) / 2.0)))


def run_row(case: BudgetCase, seeds: int, verification: bool = True) -> dict:
    """Simulate, identify and estimate one row for every seed (arcs, then the verification)."""
    model, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    plan = plan_calibration(model.home, ArcProtocol())
    if verification:
        plan = PlanSequence([plan, plan_verification(model.home)])
    rows = []
    for seed in range(seeds):
        imu, arm, rate = case_errors(case, seed)
        recording = simulate_recording(model, gravity, plan,
                                       config=SimulationConfig(imu_rate_hz=rate, seed=seed),
                                       imu_errors=imu, arm_errors=arm)
        start = time.perf_counter()
        try:
            result = identify_recording(recording)
        except Exception as err:  # noqa: B902 - a failure is a figure of the budget
            rows.append({'seed': seed, 'error': f'{type(err).__name__}: {err}'[:300]})
            continue
        seconds = time.perf_counter() - start
        estimate = assess_accuracy(result, recording)[1]
        warnings = [w for w in result.warnings + estimate.warnings
                    if not w.startswith(PASS_NOTE)]
        tip = aligned_tip_rms_error_mm(result.model, model)
        row = {'seed': seed, 'seconds': seconds, 'tip_mm': tip,
               'axis_deg': float(axis_errors_deg(result.model, model).max()),
               'warned': bool(warnings), 'warnings': warnings,
               'estimate_mm': estimate.tip_rms_mm,
               'verification_ratio': estimate.verification_ratio,
               'aligned_axis_deg': float(aligned_axis_errors_deg(result.model, model).max()),
               'matrix_terms': list((result.model.metadata.get('imu') or {}).get(
                   'matrix_terms') or []),
               'frame_floor_deg': frame_floor_deg(imu)}
        if arm.compliance_rad_per_nm > 0.0:
            row['in_use_tip_mm'] = in_use_tip_rms_mm(result.model, model, arm, gravity)
        # The estimate is of the error in use: on a sagging arm, against that truth.
        row['ratio'] = estimate.tip_rms_mm / row.get('in_use_tip_mm', tip)
        rows.append(row)
    done = [r for r in rows if 'error' not in r]
    out: dict = {'label': case.label, 'rows': rows, 'failed': len(rows) - len(done)}
    if done:
        for key in ('tip_mm', 'axis_deg', 'estimate_mm', 'in_use_tip_mm'):
            values = [r[key] for r in done if key in r]
            if values:
                out[key] = {'mean': float(np.mean(values)), 'worst': float(max(values))}
        ratios = [r['ratio'] for r in done]
        out['ratio'] = {'min': float(min(ratios)), 'max': float(max(ratios))}
        out['warned'] = f"{sum(r['warned'] for r in done)}/{len(done)}"
    return out


def run_budget(seeds: int, verification: bool = True,
               only: tuple[str, ...] = ()) -> dict[str, dict]:
    """Every row of the budget (or those whose label holds a text of ``only``), by label."""
    return {case.label: run_row(case, seeds, verification) for case in budget_cases()
            if not only or any(text in case.label for text in only)}


def _cell(row: dict | None, key: str) -> str:
    if row is None:
        return '-'
    if key not in row:
        return 'FAILED' if row.get('failed') and key == 'tip_mm' else '-'
    if key == 'ratio':
        return f"{row[key]['min']:.2f}-{row[key]['max']:.2f}"
    return f"{row[key]['mean']:.3f} / {row[key]['worst']:.3f}"


def print_budget(budget: dict[str, dict], baseline: dict[str, dict] | None) -> None:
    """Print the two tables (single sources, then profiles), the baseline beside if given."""
    for title, prefix in (('one error source alone (at its datasheet magnitude, on top of the '
                           'ideal IMU noise and bias)', ('imu:', 'arm:')),
                          ('each profile, all its sources at once', ('profile:',))):
        print(f'\nError budget: {title}; tip RMS after the best frame rotation, mm and deg as '
              'mean / worst over the seeds; estimate = accuracy.tip_rms_mm, ratio = estimate / '
              'truth (range; the in-use tip RMS where there is one); in use = the tip RMS on '
              'the sagging arm\n')
        header = (f"{'source':28s} {'tip mm':>15s} {'worst axis deg':>15s} {'warned':>7s} "
                  f"{'estimate mm':>15s} {'ratio':>9s} {'in use mm':>15s}  "
                  f"{'before: tip mm':>15s} {'axis deg':>15s} {'warned':>7s}")
        print(header)
        print('-' * len(header))
        for label, row in budget.items():
            if not label.startswith(prefix):
                continue
            before = None if baseline is None else baseline.get(label)
            print(f"{label:28s} {_cell(row, 'tip_mm'):>15s} {_cell(row, 'axis_deg'):>15s} "
                  f"{row.get('warned', '-'):>7s} {_cell(row, 'estimate_mm'):>15s} "
                  f"{_cell(row, 'ratio'):>9s} {_cell(row, 'in_use_tip_mm'):>15s}  "
                  f"{_cell(before, 'tip_mm'):>15s} "
                  f"{_cell(before, 'axis_deg'):>15s} "
                  f"{(before or {}).get('warned', '-'):>7s}")
            errors = {r['error'] for r in row['rows'] if 'error' in r}
            for error in sorted(errors):
                print(f'    failed: {error[:110]}')


def load_baseline(path: Path = BASELINE) -> dict[str, dict] | None:
    """Return the saved budget rows of the engine before, or None when the file is absent."""
    if not path.is_file():
        return None
    return json.loads(path.read_text())['budget']
