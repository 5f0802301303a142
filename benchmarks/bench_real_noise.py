"""
The point fit's residual rows on the real ABB recordings: their level and their correlation.

Each recording of ``shared/real/abb_imu_dataset`` (``bench_real.py``) is identified with the
fit traces kept (``IdentificationConfig.fit_traces``). Per joint, the filtered accelerometer
rows' residual (measured minus modelled) is split by the motion the model gives the row: at
rest (rate under ``REST_RAD_S``), turning with the rate nearly steady (cruise: the rate's change
under ``CRUISE_FRACTION`` of the phase's largest), and speeding up or slowing down (ramp). The
RMS of each class shows how the noise grows with the motion; the residual's autocorrelation
at one and three kernel supports shows how far it is correlated (white accelerometer noise
through the kernel is uncorrelated beyond one support).

Usage: ``python benchmarks/bench_real_noise.py [--data DIR]``. Prints a table and writes
``bench-results/bench_real_noise.json``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from screw_calib.core.identification import IdentificationConfig, identify_recording
from screw_calib.io.abb_imu_dataset import (
    dataset_files, JOINT_NAMES, load_dataset_file, locate_dataset)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'bench_real_noise.json'
#: Rows turning slower than this are at rest [rad/s].
REST_RAD_S = 0.05
#: Turning rows whose rate changes by less than this fraction of the phase's largest change
#: per row are cruising; the others ramp.
CRUISE_FRACTION = 0.1
#: Kernel supports at which the autocorrelation is reported.
SUPPORTS = (1, 3)


def autocorrelation(parts: list[np.ndarray], lag: int) -> float:
    """Pooled autocorrelation of residual rows (pieces (K, 3)) at one lag [rows]."""
    num = sum(float(np.sum(p[:-lag] * p[lag:])) for p in parts if p.shape[0] > lag)
    pairs = sum(3 * (p.shape[0] - lag) for p in parts if p.shape[0] > lag)
    power = sum(float(np.sum(p * p)) for p in parts) / sum(p.size for p in parts)
    return num / max(pairs, 1) / power


def joint_noise(trace, kernel_width_s: float) -> dict:
    """RMS of the residual rows at rest, cruising and ramping; autocorrelation at supports."""
    residual = trace.accel - trace.accel_model
    rate = trace.gyro_model @ trace.body_axis
    spacing = float(np.median(np.diff(trace.time_s)))
    cuts = np.flatnonzero(np.diff(trace.time_s) > 1.5 * spacing) + 1
    change = np.concatenate([np.abs(np.gradient(piece)) if piece.size > 1 else np.zeros(1)
                             for piece in np.split(rate, cuts)])
    rest = np.abs(rate) < REST_RAD_S
    cruise = ~rest & (change < CRUISE_FRACTION * float(change.max()))
    ramp = ~rest & ~cruise
    power = np.sum(residual ** 2, axis=1) / 3.0

    def rms(mask: np.ndarray) -> float:
        return float(np.sqrt(np.mean(power[mask]))) if mask.any() else float('nan')
    support_rows = kernel_width_s / spacing
    parts = np.split(residual, cuts)
    return {'rows': int(rate.size), 'rest_rms': rms(rest), 'cruise_rms': rms(cruise),
            'ramp_rms': rms(ramp),
            'autocorrelation': {
                str(s): autocorrelation(parts, max(1, int(round(s * support_rows))))
                for s in SUPPORTS}}


def main() -> None:
    """Identify each recording with traces; print and write the residual figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--data', type=Path, default=None, help='dataset folder')
    parser.add_argument('--output', type=Path, default=RESULTS, help='JSON to write')
    args = parser.parse_args()
    data = args.data or locate_dataset(ROOT / 'benchmarks')
    if data is None:
        parser.error('shared/real/abb_imu_dataset not found beside the repository; pass --data')
    config = IdentificationConfig(fit_traces=True)
    rows = []
    for path in dataset_files(data):
        converted = load_dataset_file(path)
        result = identify_recording(converted.recording, config)
        joints = {d.name: joint_noise(d.fit_trace, config.kernel_width_s)
                  for d in result.joints if d.fit_trace is not None}
        rows.append({'recording': converted.label, 'joints': joints})
    header = (f"{'recording':22s} {'joint':6s} {'rows':>5s} {'rest':>7s} {'cruise':>7s} "
              f"{'ramp':>7s} {'ramp/rest':>9s} "
              + ' '.join(f'{"acf " + str(s) + " sup":>9s}' for s in SUPPORTS))
    print('\nResidual of the filtered accelerometer rows [m/s^2 RMS per axis] by motion, and its '
          'autocorrelation at kernel supports (0 for white noise through the kernel)\n')
    print(header)
    print('-' * len(header))
    for row in rows:
        for name in JOINT_NAMES:
            j = row['joints'].get(name)
            if j is None:
                continue
            acfs = ' '.join(f"{j['autocorrelation'][str(s)]:9.2f}" for s in SUPPORTS)
            print(f"{row['recording']:22s} {name:6s} {j['rows']:5d} {j['rest_rms']:7.3f} "
                  f"{j['cruise_rms']:7.3f} {j['ramp_rms']:7.3f} "
                  f"{j['ramp_rms'] / j['rest_rms']:9.1f} {acfs}")
    args.output.parent.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()
    args.output.write_text(json.dumps({'rows': rows, 'load_average': load}, indent=2))
    print(f'\nwrote {args.output} (load average {load[0]:.2f})')


if __name__ == '__main__':
    main()
