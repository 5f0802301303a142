"""
Soak benchmark (``make bench-soak``): IMU and JointState through recorder and identifier.

For each IMU rate (default 1 kHz, then 2 kHz) the mock arm publishes ``/imu/data_raw`` and
500 Hz ``/joint_states`` on its own simulated clock (``publish_clock``, ``time_scale``) for
``--duration-s`` simulated seconds (default 600 s), while a recorder writes them to an MCAP bag
and an identifier (calibration = the mock's ground truth, live identification on) serves tip
poses for every JointState. Every process runs with the loopback Fast DDS profile in one
ROS_DOMAIN_ID (``--domain``, default $ROS_DOMAIN_ID or 231).

Reported per rate:

- published (the mock's own counts, ``stats_file``) vs recorded (counted in the closed bag);
  the loss is split into *startup* (published before the recorder's first message: DDS
  discovery), *inside* (missing header stamps between the first and last recorded message)
  and *end* (published after the last recorded one);
- peak RSS of the recorder and the identifier (``/proc/<pid>/status`` VmRSS sampled every wall
  second) and their RSS growth from the end of the first 20 % to the end of the run
  (flat memory = growth near 0);
- simulated seconds per wall second actually reached (the mock slows its clock if it cannot
  keep up; the machine is shared, so figures are noisy).

Prints a table and writes the same figures to ``bench-results/soak.json``.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any

from screw_calib.core.constants import NS_PER_S

PROJECT_ROOT = Path(__file__).resolve().parents[1]
PROFILE = PROJECT_ROOT / 'config' / 'fastdds_loopback.xml'
START_TIME_S = 1_700_000_000.0


def node_env(domain: int) -> dict[str, str]:
    """Environment of every node: loopback Fast DDS profile, the given domain."""
    if not PROFILE.is_file():
        raise SystemExit(f'bench_soak: loopback profile {PROFILE} missing')
    env = dict(os.environ)
    env.update(FASTRTPS_DEFAULT_PROFILES_FILE=str(PROFILE), RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
               ROS_DOMAIN_ID=str(domain), PYTHONUNBUFFERED='1')
    return env


def start(module: str, args: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen:
    """``python -m module args`` with output in ``log``."""
    stream = open(log, 'w', encoding='utf-8')
    return subprocess.Popen([sys.executable, '-m', module, *args], stdout=stream,
                            stderr=subprocess.STDOUT, env=env, cwd=PROJECT_ROOT)


def stop(process: subprocess.Popen, timeout_s: float = 60.0) -> int:
    """SIGINT, wait, SIGKILL after ``timeout_s``; returns the exit code."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait(10.0)
    return int(process.returncode)


def rss_kib(pid: int) -> int:
    """Resident set size [KiB] of a live process (0 once it is gone)."""
    try:
        for line in Path(f'/proc/{pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
    except (OSError, ValueError):
        pass
    return 0


def wait_for(predicate: Any, timeout_s: float, what: str, processes: dict[str, Any]) -> None:
    """Poll ``predicate()`` every 0.1 s; raise naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        for name, process in processes.items():
            if process.poll() is not None:
                raise RuntimeError(f'{name} exited with {process.returncode} while waiting '
                                   f'for {what}')
        time.sleep(0.1)
    raise RuntimeError(f'timed out after {timeout_s:.0f} s waiting for {what}')


def read_stats(path: Path) -> dict[str, Any]:
    """Read the mock's stats file ({} while absent or being replaced)."""
    try:
        return json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError):
        return {}


def bag_stamps(bag: Path) -> dict[str, Any]:
    """Return the header stamps [ns] per topic of the recorded bag (project's reader)."""
    import numpy as np
    from screw_calib.io.bag_reader import load_bag

    result = load_bag(bag, joints=None)
    recording = result.recording
    return {'/imu/data_raw': np.asarray(recording.imu_stamp_ns),
            '/joint_states': np.asarray(recording.joint_stamp_ns),
            'counts': dict(result.message_counts), 'warnings': list(result.warnings)}


def loss_split(stamps: Any, published: int, rate_hz: float) -> dict[str, int]:
    """
    Split ``published - recorded`` into startup, inside and end losses by header stamp.

    The mock stamps sample k at ``START_TIME_S + k / rate_hz`` exactly.

    """
    import numpy as np

    step = NS_PER_S / rate_hz
    start_ns = int(START_TIME_S * NS_PER_S)
    if stamps.size == 0:
        return {'recorded': 0, 'startup': published, 'inside': 0, 'end': 0}
    first = int(round((int(stamps[0]) - start_ns) / step))
    last = int(round((int(stamps[-1]) - start_ns) / step))
    inside = (last - first + 1) - int(np.unique(stamps).size)
    return {'recorded': int(stamps.size), 'startup': first, 'inside': int(inside),
            'end': max(published - 1 - last, 0)}


def run_rate(imu_rate_hz: float, args: argparse.Namespace, work: Path) -> dict[str, Any]:
    """One soak run at one IMU rate; returns its figures."""
    env = node_env(args.domain)
    tag = f'imu{int(imu_rate_hz)}'
    bag = work / f'{tag}_bag'
    stats_file = work / f'{tag}_mock_stats.json'
    truth = work / f'{tag}_truth.yaml'
    logs = {name: work / f'{tag}_{name}.log' for name in ('recorder', 'mock_arm', 'identifier')}
    processes: dict[str, subprocess.Popen] = {}
    samples: list[dict[str, float]] = []
    try:
        processes['recorder'] = start('screw_calib.nodes.recorder', [
            '--output', str(bag), '--ros-args', '-p', 'reliability:=reliable',
            '-p', f'imu_rate_hz:={imu_rate_hz}',
            '-p', f'joint_state_rate_hz:={args.joint_rate_hz}',
            '-p', f'queue_depth:={args.queue_depth}',
            '-p', 'use_sim_time:=true'], logs['recorder'], env)
        wait_for(lambda: 'recording to' in logs['recorder'].read_text(encoding='utf-8'), 60,
                 'the recorder to open its bag', processes)
        processes['mock_arm'] = start('screw_calib.nodes.mock_arm', [
            '--ros-args', '-p', f'imu_rate_hz:={imu_rate_hz}',
            '-p', f'joint_state_rate_hz:={args.joint_rate_hz}',
            '-p', f'time_scale:={args.time_scale}', '-p', 'publish_clock:=true',
            '-p', f'start_time_s:={START_TIME_S}', '-p', f'stats_file:={stats_file}',
            '-p', f'ground_truth_file:={truth}'], logs['mock_arm'], env)
        wait_for(truth.is_file, 60, 'the mock arm to write its ground truth', processes)
        processes['identifier'] = start('screw_calib.nodes.identifier', [
            '--calibration-file', str(truth), '--live', '--ros-args',
            '-p', 'use_sim_time:=true'], logs['identifier'], env)
        wall_start = time.monotonic()
        sim_end_ns = int((START_TIME_S + args.duration_s) * NS_PER_S)
        sim_now = 0
        next_print = wall_start
        while True:
            time.sleep(1.0)
            stats = read_stats(stats_file)
            sim_now = int(stats.get('sim_time_ns', 0))
            elapsed = time.monotonic() - wall_start
            samples.append({'wall_s': round(elapsed, 2),
                            'sim_s': round(sim_now / NS_PER_S - START_TIME_S, 3)
                            if sim_now else 0.0,
                            **{f'{name}_rss_kib': rss_kib(p.pid)
                               for name, p in processes.items()}})
            for name, process in processes.items():
                if process.poll() is not None:
                    raise RuntimeError(f'{name} exited with {process.returncode} during the '
                                       f'run; see {logs[name]}')
            if sim_now >= sim_end_ns:
                break
            if elapsed > args.wall_limit_s:
                print(f'  wall limit {args.wall_limit_s:.0f} s reached at sim '
                      f'{samples[-1]["sim_s"]:.0f} s', flush=True)
                break
            if time.monotonic() >= next_print:
                print(f'  {tag}: wall {elapsed:6.1f} s, sim {samples[-1]["sim_s"]:7.1f} s, '
                      f'recorder {samples[-1]["recorder_rss_kib"] / 1024:6.1f} MiB, identifier '
                      f'{samples[-1]["identifier_rss_kib"] / 1024:6.1f} MiB', flush=True)
                next_print += 30.0
        wall = time.monotonic() - wall_start
        codes = {'mock_arm': stop(processes.pop('mock_arm'))}
        time.sleep(2.0)   # let the last messages reach the recorder
        codes['identifier'] = stop(processes.pop('identifier'))
        codes['recorder'] = stop(processes.pop('recorder'), timeout_s=300.0)
    finally:
        for process in processes.values():
            stop(process, timeout_s=10.0)
    stats = read_stats(stats_file)
    published = {topic: int(count) for topic, count in stats.get('published', {}).items()}
    recorded = bag_stamps(bag)
    topics = {'/imu/data_raw': imu_rate_hz, '/joint_states': args.joint_rate_hz}
    losses = {topic: {'published': published.get(topic, 0),
                      **loss_split(recorded[topic], published.get(topic, 0), rate)}
              for topic, rate in topics.items()}
    sim_s = stats.get('sim_time_ns', 0) / NS_PER_S - START_TIME_S
    memory = {}
    for name in ('recorder', 'identifier', 'mock_arm'):
        series = [s[f'{name}_rss_kib'] for s in samples if s.get(f'{name}_rss_kib')]
        if not series:
            continue
        early = series[max(int(0.2 * len(series)) - 1, 0)]
        memory[name] = {'peak_mib': round(max(series) / 1024, 1),
                        'at_20pct_mib': round(early / 1024, 1),
                        'final_mib': round(series[-1] / 1024, 1),
                        'growth_after_20pct_mib': round((series[-1] - early) / 1024, 1)}
    return {'imu_rate_hz': imu_rate_hz, 'joint_rate_hz': args.joint_rate_hz,
            'sim_duration_s': round(sim_s, 1), 'wall_s': round(wall, 1),
            'sim_per_wall': round(sim_s / wall, 2) if wall > 0 else 0.0,
            'time_scale_asked': args.time_scale, 'exit_codes': codes, 'topics': losses,
            'memory': memory, 'bag_warnings': recorded['warnings'],
            'rss_series': samples if args.keep_series else samples[:: max(len(samples) // 60, 1)]}


def print_table(results: list[dict[str, Any]]) -> None:
    """Print the figures as a table."""
    print()
    print(f'{"IMU Hz":>7} {"sim s":>7} {"sim/wall":>8} {"topic":<15} {"published":>10} '
          f'{"recorded":>9} {"startup":>8} {"inside":>7} {"end":>5}')
    for r in results:
        for topic, loss in r['topics'].items():
            print(f'{r["imu_rate_hz"]:>7.0f} {r["sim_duration_s"]:>7.1f} '
                  f'{r["sim_per_wall"]:>8.2f} {topic:<15} {loss["published"]:>10} '
                  f'{loss["recorded"]:>9} {loss["startup"]:>8} {loss["inside"]:>7} '
                  f'{loss["end"]:>5}')
    print()
    print(f'{"IMU Hz":>7} {"process":<11} {"peak MiB":>9} {"at 20% MiB":>11} {"final MiB":>10} '
          f'{"growth MiB":>11}')
    for r in results:
        for name, m in r['memory'].items():
            print(f'{r["imu_rate_hz"]:>7.0f} {name:<11} {m["peak_mib"]:>9.1f} '
                  f'{m["at_20pct_mib"]:>11.1f} {m["final_mib"]:>10.1f} '
                  f'{m["growth_after_20pct_mib"]:>11.1f}')


def main(argv: list[str] | None = None) -> int:
    """Run the soak at each IMU rate, print the table, write bench-results/soak.json."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--duration-s', type=float, default=600.0,
                        help='simulated seconds per rate (default: %(default)s)')
    parser.add_argument('--imu-rates', default='1000,2000',
                        help='comma-separated IMU rates [Hz] (default: %(default)s)')
    parser.add_argument('--joint-rate-hz', type=float, default=500.0,
                        help='JointState rate [Hz] (default: %(default)s)')
    parser.add_argument('--time-scale', type=float, default=5.0,
                        help='simulated seconds per wall second asked of the mock '
                             '(default: %(default)s)')
    parser.add_argument('--queue-depth', type=int, default=50000,
                        help='recorder subscription queue depth (default: %(default)s)')
    parser.add_argument('--wall-limit-s', type=float, default=3600.0,
                        help='stop a run after this many wall seconds (default: %(default)s)')
    parser.add_argument('--domain', type=int,
                        default=int(os.environ.get('ROS_DOMAIN_ID', '231') or 231),
                        help='ROS_DOMAIN_ID of every node (default: $ROS_DOMAIN_ID or 231)')
    parser.add_argument('--output', default=str(PROJECT_ROOT / 'bench-results' / 'soak.json'))
    parser.add_argument('--keep', action='store_true', help='keep bags and logs')
    parser.add_argument('--keep-series', action='store_true',
                        help='store every RSS sample in the JSON (default: about 60 per run)')
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    if not 0 <= args.domain <= 232:
        parser.error(f'--domain: expected 0-232 (Fast DDS port range), got {args.domain}')
    rates = [float(r) for r in args.imu_rates.split(',') if r.strip()]
    work = Path(tempfile.mkdtemp(prefix='bench_soak_'))
    results = []
    for rate in rates:
        print(f'soak: IMU {rate:.0f} Hz, JointState {args.joint_rate_hz:.0f} Hz, '
              f'{args.duration_s:.0f} s sim at time_scale {args.time_scale:g}, domain '
              f'{args.domain}', flush=True)
        results.append(run_rate(rate, args, work))
    print_table(results)
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(json.dumps({'benchmark': 'soak', 'runs': results,
                                  'work_dir': str(work) if args.keep else None}, indent=1),
                      encoding='utf-8')
    print(f'\nwrote {output}' + (f'; bags and logs in {work}' if args.keep else ''))
    if not args.keep:
        import shutil

        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
