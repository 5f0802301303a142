"""
Speed of the calibration planner, the joint tracker and the recording simulator.

Prints a table and writes the same figures to ``bench-results/simulate.json``. Timings are
wall-clock on a shared machine; treat them as indicative.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
import sys
import time

import numpy as np

from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.sensors import ideal_imu
from screw_calib.core.simulation import (
    ImuNoiseProfile, SecondOrderJointTracker, simulate_recording, SimulationConfig)

RESULTS = Path(__file__).resolve().parents[1] / 'bench-results' / 'simulate.json'


def _best_of(function, repeats: int = 3) -> float:
    """Smallest wall time of ``repeats`` calls [s]."""
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> int:
    """Run the benchmarks, print a table, write JSON."""
    model, base_to_reference = ranger_mark1()
    gravity = gravity_in_reference(base_to_reference)
    # The default protocol (12 arcs per joint at two speeds), 6 joints; figures scaled to 100 s.
    protocol = ArcProtocol(repeats=6, periods_s=(1.0, 2.5), rest_s=0.3)
    plan = plan_calibration(model.home, protocol)
    config = SimulationConfig(imu_rate_hz=1000.0, joint_rate_hz=250.0)
    noise = ImuNoiseProfile.bmi088(seed=1)
    times = np.arange(int(plan.duration_s * 1000) + 1) / 1000.0
    motion = plan.sample(times)
    rows = [
        ('plan.sample, 1 kHz', _best_of(lambda: plan.sample(times))),
        ('ideal_imu, 1 kHz', _best_of(lambda: ideal_imu(model, *motion, gravity), 1)),
        ('simulate_recording, exact plan',
         _best_of(lambda: simulate_recording(model, gravity, plan, noise, config), 1)),
        ('simulate_recording, tracker',
         _best_of(lambda: simulate_recording(model, gravity, plan, noise, config,
                                             tracker=SecondOrderJointTracker(6)), 1)),
    ]
    tracker = SecondOrderJointTracker(6, initial_positions=model.home)
    steps = 5000
    start = time.perf_counter()
    for k in range(steps):
        tracker.step(1e-3, motion[0][k], motion[1][k], motion[2][k])
    step_us = (time.perf_counter() - start) / steps * 1e6
    print(f'plan: {len(plan.arcs)} arcs, {plan.duration_s:.1f} s, {times.size} IMU samples')
    print(f'{"case":40s} {"seconds":>9s} {"s per 100 s":>12s}')
    results = {'duration_s': plan.duration_s, 'imu_samples': int(times.size), 'cases': {}}
    for name, seconds in rows:
        per_100 = seconds * 100.0 / plan.duration_s
        print(f'{name:40s} {seconds:9.3f} {per_100:12.3f}')
        results['cases'][name] = {'seconds': seconds, 'seconds_per_100_s': per_100}
    print(f'{"SecondOrderJointTracker.step (6 joints)":40s} {step_us:9.1f} us')
    results['tracker_step_us'] = step_us
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(results, indent=2) + '\n', encoding='utf-8')
    print(f'wrote {RESULTS}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
