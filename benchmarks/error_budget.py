"""
The error budget of ``bench_accuracy``: every sensor and arm error alone, then each profile.

Ranger Mark I with gravity, the default protocol (6 arcs x 2 speeds per joint). Each row
simulates with ``core.simulation`` and identifies with the engine:

- one row per error source at its datasheet magnitude, alone on top of the ideal IMU's white
  noise and constant bias: the consumer profile's level for IMU terms (``sensor_profile``),
  the hobby profile's for dropped and NaN samples (a wired consumer IMU has none), and
  ``ARM_TERM_MAGNITUDES`` for the arm terms;
- one row per profile (ideal, industrial, consumer, hobby) with all its sources at once.

Each row gives the tip RMS after the best rotation of the identified reference frame onto the
true one (``aligned_tip_rms_error_mm``: a sensor's sensing axes are not its case), the worst
axis error, and whether a warning fired, as mean / worst over the seeds. A failed
identification is a row too (its error). ``run_budget`` results saved with ``--save-baseline``
are printed beside later runs: ``benchmarks/baselines/accuracy_budget_before.json`` holds the
engine before the real-sensor work.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import json
from pathlib import Path
import time

import numpy as np

from screw_calib.core.identification import identify_recording
from screw_calib.core.kinematics import (
    aligned_tip_rms_error_mm, axis_errors_deg, gravity_in_reference, ranger_mark1)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.sensors import IMU_TERMS
from screw_calib.core.simulation import (
    ARM_TERM_MAGNITUDES, ARM_TERMS, ArmErrorModel, PROFILE_NAMES, sensor_profile,
    simulate_recording, SimulationConfig)

BASELINE = Path(__file__).resolve().parent / 'baselines' / 'accuracy_budget_before.json'
#: IMU terms whose datasheet magnitude comes from the hobby profile (none in the consumer one).
HOBBY_TERMS = ('dropped', 'nan')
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
    source = sensor_profile('hobby' if case.term in HOBBY_TERMS else 'consumer', seed).imu
    # The single source on top of the ideal IMU's own noise and bias.
    floor = {name: getattr(ideal.imu, name) for term in FLOOR_TERMS for name in IMU_TERMS[term]}
    imu = replace(source.only(case.term), name=case.label, **floor)
    return imu, ArmErrorModel(), ideal.imu_rate_hz


def run_row(case: BudgetCase, seeds: int) -> dict:
    """Simulate and identify one row for every seed."""
    model, base = ranger_mark1()
    gravity = gravity_in_reference(base)
    plan = plan_calibration(model.home, ArcProtocol())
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
        rows.append({'seed': seed, 'seconds': time.perf_counter() - start,
                     'tip_mm': aligned_tip_rms_error_mm(result.model, model),
                     'axis_deg': float(axis_errors_deg(result.model, model).max()),
                     'warned': bool(result.warnings), 'warnings': len(result.warnings)})
    done = [r for r in rows if 'error' not in r]
    out: dict = {'label': case.label, 'rows': rows, 'failed': len(rows) - len(done)}
    if done:
        for key in ('tip_mm', 'axis_deg'):
            values = [r[key] for r in done]
            out[key] = {'mean': float(np.mean(values)), 'worst': float(max(values))}
        out['warned'] = f"{sum(r['warned'] for r in done)}/{len(done)}"
    return out


def run_budget(seeds: int) -> dict[str, dict]:
    """Every row of the budget, by label."""
    return {case.label: run_row(case, seeds) for case in budget_cases()}


def _cell(row: dict | None, key: str) -> str:
    if row is None:
        return '-'
    if key not in row:
        return 'FAILED' if row.get('failed') else '-'
    return f"{row[key]['mean']:.3f} / {row[key]['worst']:.3f}"


def print_budget(budget: dict[str, dict], baseline: dict[str, dict] | None) -> None:
    """Print the two tables (single sources, then profiles), the baseline beside if given."""
    for title, prefix in (('one error source alone (at its datasheet magnitude, on top of the '
                           'ideal IMU noise and bias)', ('imu:', 'arm:')),
                          ('each profile, all its sources at once', ('profile:',))):
        print(f'\nError budget: {title}; tip RMS after the best frame rotation, mm and deg as '
              'mean / worst over the seeds\n')
        header = (f"{'source':28s} {'tip mm':>15s} {'worst axis deg':>15s} {'warned':>7s}  "
                  f"{'before: tip mm':>15s} {'axis deg':>15s} {'warned':>7s}")
        print(header)
        print('-' * len(header))
        for label, row in budget.items():
            if not label.startswith(prefix):
                continue
            before = None if baseline is None else baseline.get(label)
            print(f"{label:28s} {_cell(row, 'tip_mm'):>15s} {_cell(row, 'axis_deg'):>15s} "
                  f"{row.get('warned', '-'):>7s}  {_cell(before, 'tip_mm'):>15s} "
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
