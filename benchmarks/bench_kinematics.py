"""
Kinematics benchmark: screw_calib FK/Jacobians beside modern_robotics, in the same run.

Prints a table and writes the same figures to ``bench-results/kinematics.json``. Timings are the
best of several repeats (least disturbed by other processes); the machine load average is
recorded with them because the machine may be shared.

Usage: ``python benchmarks/bench_kinematics.py [--poses 100000] [--quick]``
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import platform
import sys
import time
from typing import Callable

import numpy as np

from screw_calib.core.kinematics import (
    body_jacobian, chain_for, ranger_mark1, solve_ik, space_jacobian, tip_pose_from_joints)

ROOT = Path(__file__).resolve().parents[1]
BUDGETS = {'batched_fk_poses_per_s': 1_000_000, 'single_fk_us': 20.0, 'space_jacobian_us': 30.0}


CPU_TIMES: dict[str, float] = {}


def best_time(function: Callable[[], object], number: int, repeats: int,
              label: str | None = None) -> float:
    """
    Best mean wall time of ``number`` calls over ``repeats`` repeats [s per call].

    With ``label``, the best process CPU time per call is kept in ``CPU_TIMES[label]`` too
    (less sensitive to other processes on a shared machine).
    """
    best = float('inf')
    best_cpu = float('inf')
    for _ in range(repeats):
        start = time.perf_counter()
        start_cpu = time.process_time()
        for _ in range(number):
            function()
        best = min(best, (time.perf_counter() - start) / number)
        best_cpu = min(best_cpu, (time.process_time() - start_cpu) / number)
    if label is not None:
        CPU_TIMES[label] = best_cpu
    return best


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print the table, write the JSON file."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--poses', type=int, default=100_000, help='batch size (default 100000)')
    parser.add_argument('--quick', action='store_true', help='fewer repeats (smoke test)')
    parser.add_argument('--output', type=Path, default=ROOT / 'bench-results' / 'kinematics.json')
    args = parser.parse_args(argv)
    import modern_robotics as mr

    repeats = 2 if args.quick else 7
    calls = 300 if args.quick else 3000
    model, _ = ranger_mark1()
    rng = np.random.default_rng(0)
    q_batch = model.home + rng.uniform(-np.pi, np.pi, (args.poses, model.dof))
    q_one = q_batch[0]
    dq_one = q_one - model.home
    slist = model.screws.T
    eye = np.eye(4)
    chain_for(model)                       # build the cached chain outside the timings
    tip_pose_from_joints(model, q_batch[:10])

    rows = []
    batch_s = best_time(lambda: tip_pose_from_joints(model, q_batch), 1, repeats, 'batch')
    mr_count = 200 if args.quick else 2000
    mr_batch_s = best_time(lambda: [mr.FKinSpace(eye, slist, q - model.home)
                                    for q in q_batch[:mr_count]], 1, max(2, repeats // 3))
    rows.append(('batched FK, 6 DOF', f'{args.poses} poses', args.poses / batch_s,
                 mr_count / mr_batch_s, 'poses/s'))
    batch_j_s = best_time(lambda: space_jacobian(model, q_batch[:10_000]), 1, repeats)
    rows.append(('batched space Jacobian', '10000 poses', 10_000 / batch_j_s, None, 'poses/s'))

    single = best_time(lambda: tip_pose_from_joints(model, q_one), calls, repeats, 'fk') * 1e6
    mr_single = best_time(lambda: mr.FKinSpace(eye, slist, dq_one), calls // 10, repeats) * 1e6
    rows.append(('single-pose FK', 'latency', single, mr_single, 'us'))
    jac = best_time(lambda: space_jacobian(model, q_one), calls, repeats, 'js') * 1e6
    mr_jac = best_time(lambda: mr.JacobianSpace(slist, dq_one), calls // 10, repeats) * 1e6
    rows.append(('space Jacobian', 'latency', jac, mr_jac, 'us'))
    body = best_time(lambda: body_jacobian(model, q_one), calls, repeats, 'jb') * 1e6
    mr_body = best_time(lambda: mr.JacobianBody(slist, dq_one), calls // 10, repeats) * 1e6
    rows.append(('body Jacobian', 'latency', body, mr_body, 'us'))
    targets = [tip_pose_from_joints(model, model.home + rng.uniform(-0.8, 0.8, model.dof))
               for _ in range(20 if args.quick else 100)]
    start = time.perf_counter()
    results = [solve_ik(model, target, restarts=3) for target in targets]
    ik_ms = (time.perf_counter() - start) / len(targets) * 1e3
    converged = sum(r.converged for r in results)
    rows.append(('IK (DLS), 6 DOF', f'{converged}/{len(targets)} converged', ik_ms, None, 'ms'))

    load = os.getloadavg()
    print(f'screw_calib kinematics benchmark (Ranger Mark I, 6 DOF); load average '
          f'{load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} CPUs')
    print(f'{"measure":<26}{"case":<20}{"screw_calib":>14}{"modern_robotics":>18}  unit')
    for name, case, ours, theirs, unit in rows:
        theirs_text = f'{theirs:18.1f}' if theirs is not None else f'{"-":>18}'
        print(f'{name:<26}{case:<20}{ours:14.1f}{theirs_text}  {unit}')
    figures = {
        'batched_fk_poses_per_s': rows[0][2],
        'modern_robotics_fk_poses_per_s': rows[0][3],
        'batched_space_jacobian_poses_per_s': rows[1][2],
        'single_fk_us': single,
        'modern_robotics_fk_us': mr_single,
        'space_jacobian_us': jac,
        'modern_robotics_jacobian_space_us': mr_jac,
        'body_jacobian_us': body,
        'modern_robotics_jacobian_body_us': mr_body,
        'ik_ms_per_solve': ik_ms,
        'ik_converged': converged,
        'ik_targets': len(targets),
    }
    figures['cpu_time'] = {
        'batched_fk_poses_per_s': args.poses / CPU_TIMES['batch'],
        'single_fk_us': CPU_TIMES['fk'] * 1e6,
        'space_jacobian_us': CPU_TIMES['js'] * 1e6,
        'body_jacobian_us': CPU_TIMES['jb'] * 1e6,
    }
    print('process CPU time (less disturbed by other load): '
          + ', '.join(f'{key} {value:.1f}' for key, value in figures['cpu_time'].items()))

    def judge(values: dict) -> dict:
        return {key: (values[key] >= budget if key.endswith('per_s') else values[key] <= budget)
                for key, budget in BUDGETS.items()}

    within = judge(figures)
    within_cpu = judge(figures['cpu_time'])
    for label, verdict in (('wall', within), ('cpu', within_cpu)):
        print(f'budgets ({label} time): ' + ', '.join(
            f'{key} {"within" if ok else "OVER"} (budget {BUDGETS[key]:g})'
            for key, ok in verdict.items()))
    record = {
        'benchmark': 'kinematics',
        'model': 'ranger_mark1 (6 revolute)',
        'batch_poses': args.poses,
        'quick': args.quick,
        'load_average': list(load),
        'cpus': os.cpu_count(),
        'python': sys.version.split()[0],
        'numpy': np.__version__,
        'machine': platform.machine(),
        'figures': figures,
        'budgets': BUDGETS,
        'within_budget': within,
        'within_budget_cpu_time': within_cpu,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(record, indent=2) + '\n', encoding='utf-8')
    print(f'wrote {args.output}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
