"""
Accuracy of the identification engine against the thesis recipe on simulated recordings.

Every recording comes from ``core.simulate`` (IMU rigidly mounted with an arbitrary rotation and
a few cm offset, white noise by density, constant biases, encoder quantisation 2^18/rev,
1 kHz IMU, 250 Hz encoders). Default protocol: 15 deg minimum-jerk arcs, 6 repeats at 1.0 s
and 6 at 2.5 s per joint, rests between arcs. For each case and seed both methods run on the
same recording; the table gives mean and worst over the seeds of the tip RMS
(``tip_rms_error_mm``, 200 poses within +-0.5 rad of home) and of the largest axis error.

Cases: Ranger Mark I with gravity and in microgravity (BMI088); the same with a thesis-style
6 s slow pass; the Memsense nIMU of the thesis; a 7-DOF arm; an unknown 3 ms IMU lag. Then the
noise-free thesis table 5.1 arm beside table 5.2, and trend runs (sweep angle, repeats, one or
two speeds) beside the thesis's figures 5.2-5.12.

Then the chain order found from the data on shuffled JointState orders (``order_bench.py``:
three arms with the verification motion, foreign-bag motions, sensor profiles, 8- and 9-joint
modular arms), and the error budget (``error_budget.py``): every sensor and arm error
source alone at its datasheet magnitude, and each sensor profile with all its sources at once,
beside the saved figures of the engine before the real-sensor work (``benchmarks/baselines/``).

Then the honesty of the accuracy estimate (``accuracy_honesty.py``): the calibration file's
``accuracy.tip_rms_mm`` over the true tip RMS, per case and seed.

Usage: ``python benchmarks/bench_accuracy.py [--seeds 3] [--no-trends] [--budget-seeds 2]
[--no-budget | --budget-only] [--save-baseline] [--pass-seeds 2]
[--no-pass | --pass-only] [--honesty-seeds 3] [--no-honesty | --honesty-only]
[--order-seeds 10] [--order-filter TEXT] [--no-order | --order-only]
[--no-verification] [--budget-rows TEXTS]``. Prints the tables and
writes the same figures to ``bench-results/accuracy.json`` (``accuracy_budget.json`` with
``--budget-only``, ``accuracy_order.json`` with ``--order-only``). Timings are
wall-clock on a shared
2-core machine (noisy).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import time

from accuracy_honesty import print_honesty, run_honesty
from error_budget import BASELINE, load_baseline, print_budget, run_budget
from imu_pass_bench import print_pass, run_pass_case
import numpy as np
from order_bench import CASES as ORDER_CASES, print_order, run_order

from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.core.kinematics import (
    axis_errors_deg, gravity_in_reference, point_errors_mm, ranger_mark1, seven_dof_arm,
    thesis_table_5_1_arm, tip_rms_error_mm)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'accuracy.json'
BUDGET_RESULTS = ROOT / 'bench-results' / 'accuracy_budget.json'
HONESTY_RESULTS = ROOT / 'bench-results' / 'accuracy_honesty.json'
PASS_RESULTS = ROOT / 'bench-results' / 'accuracy_imu_pass.json'
ORDER_RESULTS = ROOT / 'bench-results' / 'accuracy_order.json'
DEG = math.pi / 180.0

#: Thesis table 5.2(b), noise-free s0 of the table 5.1 arm (x, y, z per joint) [m].
TABLE_5_2 = np.array([[1.20007398, 0.0, 0.000003669],
                      [0.0, 0.0, 0.0],
                      [0.7000432, -0.0000021398, 0.0],
                      [0.60003699, 0.0, 0.000001835],
                      [0.3000185, -0.000000918, 0.0]])

THESIS_TRENDS = (
    ('fig 5.2', 'measurement error -> screw error: s0 error grows faster above ~30% error; '
                's-hat error ~linear, 1% at 30% measurement error'),
    ('figs 5.3-5.4', '< 10% tip error needs < 25-30% measurement error (1-2 DOF), ~20% (5 DOF)'),
    ('fig 5.5', 'tip error linear in s0 error; < 1.5% s-hat and < 20% s0 error for < 10% tip'),
    ('figs 5.6-5.7', 'larger actuated angles: larger absolute, smaller percent tip error'),
    ('figs 5.8-5.9', 'sweep 5 -> 10 deg: drastic drop; >= 10 deg (1-3 DOF), >= 20 deg (4-5 DOF)'),
    ('figs 5.10-5.11', 'arc period > ~7 s raises s0 error; tip error insensitive to period'),
    ('fig 5.12', 'repeats: 4 halve the error (s-hat < 0.3%, s0 < 1.4%); 8-10 ideal'),
    ('chapter 6', 'hardware (nIMU, Ranger, 10 deg arcs): 17% average tip position error'),
)

GOALS = {
    'gravity_tip_mm': 0.5,
    'micro_tip_mm': 0.3,
    'axis_deg': 0.05,
    'thesis_ratio': 5.0,
    'nimu_tip_mm': 2.0,
    'seven_dof_tip_mm': 0.5,
    'lag_error_ms': 0.2,
}


def ranger(gravity: bool) -> tuple:
    """Ranger Mark I and gravity (or zeros) in its reference frame."""
    model, base_to_reference = ranger_mark1()
    g = gravity_in_reference(base_to_reference) if gravity else np.zeros(3)
    return model, g


def seven(gravity: bool) -> tuple:
    """Return the 7-DOF arm and gravity in its reference frame."""
    model, base_to_reference = seven_dof_arm()
    return model, gravity_in_reference(base_to_reference) if gravity else np.zeros(3)


def run_case(arm: tuple, protocol: ArcProtocol, noise: str, seeds: int, lag_s: float = 0.0,
             thesis: bool = True) -> dict:
    """Simulate ``seeds`` recordings and identify each with both methods."""
    model, gravity = arm
    plan = plan_calibration(model.home, protocol)
    rows = []
    for seed in range(seeds):
        profile = ImuNoiseProfile.nimu(seed) if noise == 'nimu' else ImuNoiseProfile.bmi088(seed)
        recording = simulate_recording(model, gravity, plan, profile,
                                       SimulationConfig(seed=seed, imu_lag_s=lag_s))
        start = time.perf_counter()
        result = identify_recording(recording)
        elapsed = time.perf_counter() - start
        row = {'seed': seed, 'tip_mm': tip_rms_error_mm(result.model, model),
               'axis_deg': float(axis_errors_deg(result.model, model).max()),
               'point_mm': float(point_errors_mm(result.model, model).max()),
               'lag_ms': 1e3 * result.lag_s, 'seconds': elapsed,
               'seconds_per_100s': elapsed * 100.0 / plan.duration_s,
               'warnings': list(result.warnings)}
        z = point_errors_mm(result.model, model) / np.array(
            [j.quality.point_std_mm for j in result.model.joints])
        row['point_z_rms'] = float(np.sqrt(np.mean(z ** 2)))
        if thesis:
            published = identify_recording(recording, IdentificationConfig(method='thesis'))
            row['thesis_tip_mm'] = tip_rms_error_mm(published.model, model)
            row['thesis_axis_deg'] = float(axis_errors_deg(published.model, model).max())
        rows.append(row)
    summary = {'duration_s': plan.duration_s, 'rows': rows}
    for key in ('tip_mm', 'axis_deg', 'point_mm', 'lag_ms', 'seconds_per_100s', 'point_z_rms',
                'thesis_tip_mm', 'thesis_axis_deg'):
        values = [r[key] for r in rows if key in r]
        if values:
            worst = max(values, key=abs) if key == 'lag_ms' else max(values)
            summary[key] = {'mean': float(np.mean(values)), 'worst': float(worst)}
    return summary


def table_5_1() -> dict:
    """Noise-free table 5.1 arm: thesis recipe (no smoothing) and the engine, microgravity."""
    model = thesis_table_5_1_arm()
    protocol = ArcProtocol(repeats=4, periods_s=(1.0,), settle_s=0.5, rest_s=0.3)
    recording = simulate_recording(model, np.zeros(3), plan_calibration(model.home, protocol),
                                   None, SimulationConfig(encoder_resolution_rad=0.0))
    out = {}
    for label, config in (('thesis', IdentificationConfig(method='thesis',
                                                          thesis_smoothing_s=0.0)),
                          ('screw', IdentificationConfig())):
        result = identify_recording(recording, config)
        points = np.array([j.point for j in result.model.joints])
        out[label] = {'points_m': points.tolist(),
                      'max_point_error_mm': float(point_errors_mm(result.model, model).max()),
                      'max_axis_error_deg': float(axis_errors_deg(result.model, model).max())}
    truth = np.array([j.point for j in model.joints])
    out['thesis_table_5_2_max_error_mm'] = float(1e3 * np.abs(TABLE_5_2 - truth).max())
    return out


def trends(seeds: int) -> dict:
    """Engine tip RMS (Ranger, gravity, BMI088) versus sweep, repeats and speeds."""
    arm = ranger(True)
    out: dict = {'sweep_deg': {}, 'repeats': {}, 'speeds': {}}
    for sweep in (5.0, 10.0, 15.0, 20.0):
        protocol = ArcProtocol(sweep_rad=sweep * DEG, repeats=3)
        out['sweep_deg'][sweep] = run_case(arm, protocol, 'bmi088', seeds, thesis=False)
    for repeats in (2, 4, 8):
        protocol = ArcProtocol(repeats=repeats)
        out['repeats'][repeats] = run_case(arm, protocol, 'bmi088', seeds, thesis=False)
    for periods in ((1.0,), (1.0, 2.5), (0.6, 1.0, 2.5)):
        protocol = ArcProtocol(periods_s=periods, repeats=6)
        out['speeds'][str(periods)] = run_case(arm, protocol, 'bmi088', seeds, thesis=False)
    return out


def fmt(summary: dict, key: str) -> str:
    """'mean / worst' of one figure."""
    if key not in summary:
        return '-'
    return f"{summary[key]['mean']:.3f} / {summary[key]['worst']:.3f}"


def main() -> None:
    """Run every case, print the table and write the JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seeds', type=int, default=3, help='recordings per case')
    parser.add_argument('--no-trends', action='store_true', help='skip the trend runs')
    parser.add_argument('--budget-seeds', type=int, default=2,
                        help='recordings per error-budget row')
    parser.add_argument('--no-budget', action='store_true', help='skip the error budget')
    parser.add_argument('--budget-only', action='store_true', help='run only the error budget')
    parser.add_argument('--save-baseline', action='store_true',
                        help=f'also write the budget as the baseline ({BASELINE.name})')
    parser.add_argument('--pass-seeds', type=int, default=2,
                        help='recordings per IMU pass case')
    parser.add_argument('--no-pass', action='store_true', help='skip the IMU pass tables')
    parser.add_argument('--pass-only', action='store_true',
                        help='run only the IMU pass tables')
    parser.add_argument('--honesty-seeds', type=int, default=3,
                        help='recordings per accuracy-estimate case')
    parser.add_argument('--no-honesty', action='store_true',
                        help='skip the accuracy-estimate table')
    parser.add_argument('--honesty-only', action='store_true',
                        help='run only the accuracy-estimate table')
    parser.add_argument('--order-seeds', type=int, default=10,
                        help='shuffled recordings per arm of the chain order table')
    parser.add_argument('--order-filter', default='',
                        help='run only the chain order rows whose arm/motion/imu contains one of '
                        'these (comma-separated)')
    parser.add_argument('--no-order', action='store_true', help='skip the chain order table')
    parser.add_argument('--order-only', action='store_true',
                        help='run only the chain order table')
    parser.add_argument('--no-verification', action='store_true',
                        help='accuracy-estimate and error-budget recordings without the '
                        'verification motion (arcs only)')
    parser.add_argument('--budget-rows', default='',
                        help='comma-separated texts: only the error-budget rows whose label '
                        'holds one (e.g. "arm:,profile: hobby")')
    args = parser.parse_args()
    if args.honesty_only:
        honesty_main(args)
        return
    if args.order_only:
        order_main(args)
        return
    if args.budget_only:
        budget_main(args)
        return
    if args.pass_only:
        pass_main(args)
        return
    default = ArcProtocol()
    slow_pass = ArcProtocol(periods_s=(1.0, 6.0))
    cases = {
        'ranger_gravity_bmi088': run_case(ranger(True), default, 'bmi088', args.seeds),
        'ranger_micro_bmi088': run_case(ranger(False), default, 'bmi088', args.seeds),
        'ranger_gravity_bmi088_6s_slow_pass': run_case(ranger(True), slow_pass, 'bmi088',
                                                       args.seeds),
        'ranger_gravity_nimu': run_case(ranger(True), default, 'nimu', args.seeds),
        'seven_dof_gravity_bmi088': run_case(seven(True), default, 'bmi088', args.seeds),
        'ranger_gravity_bmi088_lag_3ms': run_case(ranger(True), default, 'bmi088', args.seeds,
                                                  lag_s=0.003, thesis=False),
    }
    print(f'\nAccuracy (mean / worst over {args.seeds} seeds; tip RMS over 200 poses '
          f'within +-0.5 rad; thesis = the published recipe on the same recording)\n')
    header = (f"{'case':38s} {'tip mm':>15s} {'axis deg':>15s} {'thesis tip mm':>17s} "
              f"{'thesis/ours':>11s} {'lag ms':>15s} {'z rms':>13s} {'s/100s':>7s}")
    print(header)
    print('-' * len(header))
    for name, summary in cases.items():
        ratio = '-'
        if 'thesis_tip_mm' in summary:
            ratio = f"{summary['thesis_tip_mm']['mean'] / summary['tip_mm']['mean']:.0f}x"
            summary['thesis_ratio'] = (summary['thesis_tip_mm']['mean']
                                       / summary['tip_mm']['mean'])
        print(f"{name:38s} {fmt(summary, 'tip_mm'):>15s} {fmt(summary, 'axis_deg'):>15s} "
              f"{fmt(summary, 'thesis_tip_mm'):>17s} {ratio:>11s} "
              f"{fmt(summary, 'lag_ms'):>15s} {fmt(summary, 'point_z_rms'):>13s} "
              f"{summary['seconds_per_100s']['mean']:7.2f}")
    checks = {
        'gravity tip <= 0.5 mm': cases['ranger_gravity_bmi088']['tip_mm']['worst']
        <= GOALS['gravity_tip_mm'],
        'microgravity tip <= 0.3 mm': cases['ranger_micro_bmi088']['tip_mm']['worst']
        <= GOALS['micro_tip_mm'],
        'every axis within 0.05 deg (BMI088 cases)': all(
            cases[k]['axis_deg']['worst'] <= GOALS['axis_deg']
            for k in cases if 'bmi088' in k),
        'thesis/ours >= 5x with gravity (default protocol)':
            cases['ranger_gravity_bmi088']['thesis_ratio'] >= GOALS['thesis_ratio'],
        'thesis/ours >= 5x with gravity (6 s slow pass)':
            cases['ranger_gravity_bmi088_6s_slow_pass']['thesis_ratio'] >= GOALS['thesis_ratio'],
        'nIMU tip <= 2 mm': cases['ranger_gravity_nimu']['tip_mm']['worst']
        <= GOALS['nimu_tip_mm'],
        '7-DOF tip <= 0.5 mm': cases['seven_dof_gravity_bmi088']['tip_mm']['worst']
        <= GOALS['seven_dof_tip_mm'],
        '3 ms lag found within 0.2 ms': all(
            abs(r['lag_ms'] - 3.0) <= GOALS['lag_error_ms']
            for r in cases['ranger_gravity_bmi088_lag_3ms']['rows']),
    }
    print('\nGoals:')
    for label, ok in checks.items():
        print(f"  [{'PASS' if ok else 'FAIL'}] {label}")

    reference = table_5_1()
    print('\nThesis table 5.1 arm, noise-free, microgravity (table 5.2 beside ours):')
    print(f'  thesis table 5.2 (published): max |s0 error| '
          f"{reference['thesis_table_5_2_max_error_mm']:.4f} mm, axes exact")
    for label in ('thesis', 'screw'):
        print(f'  {label:6s} (this code):           max point error '
              f"{reference[label]['max_point_error_mm']:.4f} mm, max axis error "
              f"{reference[label]['max_axis_error_deg']:.2e} deg")
    print('\nThesis figures 5.2-5.12 (trends, from the text):')
    for figure, text in THESIS_TRENDS:
        print(f'  {figure:15s} {text}')
    trend = None
    if not args.no_trends:
        trend = trends(max(1, min(args.seeds, 2)))
        print('\nThis engine, same trends (Ranger, gravity, BMI088; tip mm mean / worst):')
        for label, key in (('sweep [deg], 3 repeats x 2 speeds', 'sweep_deg'),
                           ('repeats per speed, 15 deg', 'repeats'),
                           ('speeds (periods s), 6 repeats each', 'speeds')):
            cells = ', '.join(f'{value}: {fmt(summary, "tip_mm")}'
                              for value, summary in trend[key].items())
            print(f'  {label:36s} {cells}')
    budget = None if args.no_budget else budget_main(args, write=False)
    imu_pass = None if args.no_pass else pass_main(args, write=False)
    honesty = None if args.no_honesty else honesty_main(args, write=False)
    order = None if args.no_order else order_main(args, write=False)
    write_results(RESULTS, {'cases': cases, 'goals': GOALS, 'budget': budget,
                            'imu_pass': imu_pass, 'honesty': honesty, 'order': order,
                            'checks': {k: bool(v) for k, v in checks.items()},
                            'table_5_1': reference, 'thesis_trends': dict(THESIS_TRENDS),
                            'trends': trend, 'seeds': args.seeds,
                            'standard_gravity': STANDARD_GRAVITY})


def write_results(path: Path, payload: dict) -> None:
    """Write ``payload`` and the load average as JSON to ``path``; print where."""
    path.parent.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    path.write_text(json.dumps({**payload, 'load_average': load}, indent=2, default=str))
    print(f'\nwrote {path.relative_to(ROOT)} (load average {load[0]:.2f})')


def budget_main(args: argparse.Namespace, write: bool = True) -> dict:
    """Run and print the error budget; save it as the baseline if asked."""
    budget = run_budget(args.budget_seeds, not args.no_verification,
                        tuple(text for text in args.budget_rows.split(',') if text))
    print_budget(budget, load_baseline())
    if args.save_baseline:
        write_results(BASELINE, {'budget': budget, 'seeds': args.budget_seeds})
    if write:
        write_results(BUDGET_RESULTS, {'budget': budget, 'seeds': args.budget_seeds,
                                       'verification': not args.no_verification})
    return budget


def pass_main(args: argparse.Namespace, write: bool = True) -> dict:
    """Run the IMU pass cases, print their tables; write ``PASS_RESULTS`` when asked."""
    cases = {'gravity': run_pass_case(args.pass_seeds, gravity_on=True),
             'microgravity': run_pass_case(args.pass_seeds, gravity_on=False),
             'industrial': run_pass_case(args.pass_seeds, profile_name='industrial')}
    print_pass(cases['gravity'], cases['microgravity'], cases['industrial'])
    if write:
        write_results(PASS_RESULTS, {'imu_pass': cases, 'seeds': args.pass_seeds})
    return cases


def honesty_main(args: argparse.Namespace, write: bool = True) -> dict:
    """Run the accuracy-estimate cases, print the table; write ``HONESTY_RESULTS`` if asked."""
    honesty = run_honesty(args.honesty_seeds, verification=not args.no_verification)
    print_honesty(honesty)
    if write:
        write_results(HONESTY_RESULTS, {'honesty': honesty, 'seeds': args.honesty_seeds,
                                        'verification': not args.no_verification})
    return honesty


def order_main(args: argparse.Namespace, write: bool = True) -> dict:
    """Run the chain order cases, print their table; write ``ORDER_RESULTS`` when asked."""
    cases = run_order(args.order_seeds, tuple(
        c for c in ORDER_CASES
        if any(text in f'{c.arm}/{c.motion}/{c.imu}' for text in args.order_filter.split(','))))
    print_order(cases)
    if write:
        write_results(ORDER_RESULTS, {'order': cases, 'seeds': args.order_seeds})
    return cases


if __name__ == '__main__':
    main()
