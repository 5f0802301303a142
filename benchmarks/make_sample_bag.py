"""
Make the sample recording in bags/: the simulated Ranger Mark I running a reduced protocol.

Writes ``bags/ranger_mark1_sample/`` (rosbag2, MCAP) and ``bags/ranger_mark1_sample_truth.yaml``
(the simulator's true screws in the calibration-file format), then identifies the bag offline
and prints the per-joint table and the errors against the truth (the figures in bags/README.md).

Usage: ``.venv/bin/python benchmarks/make_sample_bag.py [--output bags] [--force]``.
Deterministic: every random number comes from the seeds below.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
import shutil
import sys

import numpy as np

from screw_calib.core.kinematics import (
    axis_errors_deg, gravity_in_reference, point_errors_mm, ranger_mark1, tip_rms_error_mm)
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig
from screw_calib.io.bag_writer import write_recording
from screw_calib.io.calibration_file import write_calibration

BAG_NAME = 'ranger_mark1_sample'
TRUTH_NAME = 'ranger_mark1_sample_truth.yaml'
NOISE_SEED = 3
SIMULATION_SEED = 3
IMU_RATE_HZ = 200.0
JOINT_RATE_HZ = 50.0
IMU_LAG_S = 0.002
#: Reduced protocol: 2 arcs at each of two speeds per joint, short rests (bag < 3 MB).
PROTOCOL = ArcProtocol(sweep_rad=math.radians(15.0), repeats=2, periods_s=(0.5, 1.0),
                       rest_s=0.3, hold_s=0.1, settle_s=0.6, alternate=True,
                       profile='minimum_jerk')


def make(output: Path, force: bool) -> dict:
    """Simulate, write the bag and the truth, identify the bag; return the figures."""
    bag = output / BAG_NAME
    if bag.exists():
        if not force:
            raise SystemExit(f'{bag} exists; pass --force to replace it')
        shutil.rmtree(bag)
    model, base_to_reference = ranger_mark1()
    gravity = gravity_in_reference(base_to_reference)
    plan = plan_calibration(model.home, PROTOCOL, joint_names=model.names)
    noise = ImuNoiseProfile.bmi088(NOISE_SEED)
    config = SimulationConfig(imu_rate_hz=IMU_RATE_HZ, joint_rate_hz=JOINT_RATE_HZ,
                              imu_lag_s=IMU_LAG_S, seed=SIMULATION_SEED)
    # The joints follow the plan exactly (no servo tracker): the committed bag is this output.
    recording = simulate_recording(model, gravity, plan, noise, config)
    gyro_variance, accel_variance = noise.covariances(IMU_RATE_HZ)
    counts = write_recording(recording, bag, storage='mcap',
                             gyro_variance=float(np.mean(gyro_variance)),
                             accel_variance=float(np.mean(accel_variance)))
    write_calibration(output / TRUTH_NAME, model,
                      metadata={'source': 'benchmarks/make_sample_bag.py: simulator truth'})
    size = sum(f.stat().st_size for f in bag.iterdir())

    from screw_calib.core.identification import IdentificationConfig, identify_recording
    from screw_calib.io.bag_reader import read_recording

    result = identify_recording(read_recording(bag), IdentificationConfig())
    identified = result.model
    figures = {
        'bag': str(bag), 'bytes': size, 'messages': counts, 'duration_s': plan.duration_s,
        'lag_s': result.lag_s, 'tip_rms_mm': tip_rms_error_mm(identified, model),
        'axis_error_deg': axis_errors_deg(identified, model).tolist(),
        'point_error_mm': point_errors_mm(identified, model).tolist(),
        'warnings': list(result.warnings),
    }
    print(f'{bag}: {size / 1e6:.2f} MB, {counts}, {plan.duration_s:.1f} s')
    print(f'estimated IMU lag {result.lag_s * 1e3:.3f} ms (simulated {IMU_LAG_S * 1e3:.1f} ms)')
    print(f'{"joint":<9}{"axis":<30}{"point [mm]":<28}{"arcs":>5}{"axis sd":>9}{"pt sd":>7}'
          f'{"ax err":>9}{"pt err":>8}')
    for joint, axis_err, point_err in zip(identified.joints, figures['axis_error_deg'],
                                          figures['point_error_mm']):
        q = joint.quality
        axis = ' '.join(f'{v:+.4f}' for v in joint.axis)
        point = ' '.join(f'{1e3 * v:+7.2f}' for v in joint.point)
        print(f'{joint.name:<9}{axis:<30}{point:<28}{q.arcs:>5}{q.axis_std_deg:>8.4f}d'
              f'{q.point_std_mm:>6.2f}m{axis_err:>8.4f}d{point_err:>7.3f}m')
    print(f'tip position RMS vs truth (poses within +-0.5 rad of home): '
          f'{figures["tip_rms_mm"]:.3f} mm')
    if result.warnings:
        print('warnings:', *result.warnings, sep='\n  ')
    return figures


def main(argv: list[str] | None = None) -> int:
    """Command line."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--output', type=Path,
                        default=Path(__file__).resolve().parents[1] / 'bags')
    parser.add_argument('--force', action='store_true', help='replace an existing bag')
    parser.add_argument('--json', type=Path, help='also write the figures here')
    options = parser.parse_args(argv)
    figures = make(options.output, options.force)
    if options.json:
        options.json.write_text(json.dumps(figures, indent=2))
    return 0


if __name__ == '__main__':
    sys.exit(main())
