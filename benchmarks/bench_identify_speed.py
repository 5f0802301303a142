"""
Speed and memory of ``identify`` on a 100 s, 1 kHz IMU + 250 Hz JointState, 6-joint bag.

Writes the bag with the simulator (Ranger Mark I, BMI088 noise, 9 arcs of 15 deg per joint) in
a temporary folder, then times:

- rosbags' generic path: ``Reader.messages`` + ``deserialize_cdr`` of both topics (a generic
  reader, for reference);
- the two MCAP readers of ``screw_calib.io.mcap_reader`` side by side, each followed by the bulk
  numpy decoders: ``read_indexed`` (the ``mcap`` library for the file structure, payloads cut
  out at the message-index offsets with numpy; what ``load_bag`` uses) and
  ``read_sequentially`` (the library's ``iter_messages``, one object per message);
- our reader (``load_bag``: MCAP index + bulk numpy decoders), in-process and as a cold process,
  and in-process on the same data in sqlite3 storage (rosbags Reader + bulk decoders);
- the whole ``screw-calib identify`` as a process (wall time and peak RSS), also with the
  package's bytecode cached as an installed package has it (a checkout run with
  ``PYTHONDONTWRITEBYTECODE`` compiles every module at each start), and in-process
  with its read / identify / write split;
- the import time of the command alone;
- the rosbags typestore ``load_bag`` builds (Imu and JointState only, ``reader_typestore``)
  beside rosbags' full Jazzy store (``jazzy_typestore``), each in a fresh interpreter that has
  already imported the reader;
- the same identify on the bag plus a 200 MB image topic (memory must not follow it).

Prints a table and writes the figures to ``bench-results/identify_speed.json``. Timings are
wall-clock on a shared 2-core machine; the load average is recorded with them.

Usage: ``python benchmarks/bench_identify_speed.py [--repeats 3] [--no-images] [--keep DIR]``
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1, tip_rms_error_mm
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'identify_speed.json'
#: Wall-time budget of ``screw-calib identify`` end to end on the 100 s, 1 kHz bag [s].
BUDGET_S = 2.0
IMAGE_RATE_HZ = 10.0
IMAGE_BYTES = 200_000


def timed(function: Callable[[], Any], repeats: int) -> tuple[list[float], Any]:
    """Wall times [s] of ``repeats`` calls and the last result."""
    times = []
    result = None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return times, result


#: Prepended to every measured Python program: reports the process's own peak RSS (VmHWM of
#: its memory map) at exit. ``ru_maxrss`` of a child is useless here: it includes the pages of
#: this (large) benchmark process copied by fork before exec.
HWM_REPORT = ('import atexit, sys\n'
              'def _report_hwm():\n'
              "    for line in open('/proc/self/status'):\n"
              "        if line.startswith('VmHWM'):\n"
              "            sys.stderr.write('BENCH_VMHWM_KB ' + line.split()[1] + '\\n')\n"
              'atexit.register(_report_hwm)\n')
#: The umbrella command, run as ``python -c CLI_PROGRAM identify BAG ...``.
CLI_PROGRAM = HWM_REPORT + ('import runpy\n'
                            "sys.argv = ['screw-calib'] + sys.argv[1:]\n"
                            "runpy.run_module('screw_calib.cli', run_name='__main__')\n")


def run_process(args: list[str], env: dict[str, str] | None = None
                ) -> tuple[float, float, int, str, float]:
    """
    Run a command; return wall time [s], peak RSS [MB], exit code, stderr and CPU time [s].

    CPU time (user + system) is less sensitive than wall time to other work on the machine;
    the command is single-threaded, so on an idle machine wall ~ CPU + a little I/O. The peak
    RSS is the child's own report (``HWM_REPORT``), NaN if it printed none.

    """
    start = time.perf_counter()
    process = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               text=True, env=env)
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    stderr = process.stderr.read() if process.stderr else ''
    process.returncode = os.waitstatus_to_exitcode(status)
    peak = float('nan')
    for line in stderr.splitlines():
        if line.startswith('BENCH_VMHWM_KB '):
            peak = int(line.split()[1]) / 1024.0
    return wall, peak, process.returncode, stderr, usage.ru_utime + usage.ru_stime


def generic_read(bag: Path) -> int:
    """Read both topics with rosbags' Reader and generic deserialiser into arrays."""
    from rosbags.rosbag2 import Reader

    from screw_calib.io.messages import jazzy_typestore

    store = jazzy_typestore()
    gyro, positions = [], []
    with Reader(bag) as reader:
        topics = ('/imu/data_raw', '/joint_states')
        wanted = [c for c in reader.connections if c.topic in topics]
        for connection, _, raw in reader.messages(connections=wanted):
            msg = store.deserialize_cdr(raw, connection.msgtype)
            if connection.topic == '/imu/data_raw':
                gyro.append((msg.header.stamp.sec, msg.header.stamp.nanosec,
                             msg.angular_velocity.x, msg.angular_velocity.y,
                             msg.angular_velocity.z, msg.linear_acceleration.x,
                             msg.linear_acceleration.y, msg.linear_acceleration.z))
            else:
                positions.append((msg.header.stamp.sec, msg.header.stamp.nanosec,
                                  list(msg.name), np.asarray(msg.position)))
    return len(gyro) + len(positions)


#: The typestores a reader could use, timed after the reader's own imports.
TYPESTORES = {'reader_typestore (Imu + JointState)': 'reader_typestore',
              'jazzy_typestore (rosbags ROS2_JAZZY)': 'jazzy_typestore'}


def typestore_seconds(function: str, repeats: int) -> list[float]:
    """Wall times [s] of building a typestore of ``screw_calib.io.messages`` in fresh processes."""
    code = ('import sys, time\n'
            'import screw_calib.io, screw_calib.io.messages as messages\n'
            'start = time.perf_counter()\n'
            f'messages.{function}()\n'
            'print(time.perf_counter() - start)\n')
    return [float(subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                                 check=True).stdout) for _ in range(repeats)]


def mcap_read_and_decode(file: Path, method: Callable[[Path, dict], None]) -> int:
    """Read both topics' payloads with an ``mcap_reader`` method, bulk-decode; return count."""
    from screw_calib.io.fast_cdr import decode_imu, decode_joint_states

    raws: dict[str, list[bytes]] = {'/imu/data_raw': [], '/joint_states': []}
    method(file, raws)
    imu = decode_imu(raws['/imu/data_raw'])
    joints = decode_joint_states(raws['/joint_states'])
    return imu.stamp_ns.size + joints.stamp_ns.size


def add_image_topic(source: Path, target: Path, duration_s: float) -> int:
    """Copy ``source`` into ``target`` plus a CompressedImage topic; return its message count."""
    from rosbags.rosbag2 import Reader

    from screw_calib.io import BagWriter, rosbags_message_types
    from screw_calib.io.messages import header

    types = rosbags_message_types()
    image_type = 'sensor_msgs/msg/CompressedImage'
    rng = np.random.default_rng(0)
    payload = rng.integers(0, 256, IMAGE_BYTES, dtype=np.uint8)
    count = 0
    with Reader(source) as reader, BagWriter(target) as writer:
        for connection in reader.connections:
            writer.add_topic(connection.topic, connection.msgtype)
        writer.add_topic('/camera/image/compressed', image_type)
        start = reader.start_time
        next_image = start
        for connection, stamp, raw in reader.messages():
            while next_image <= stamp and count < int(duration_s * IMAGE_RATE_HZ):
                msg = types(image_type)(header=header(next_image, 'camera', types),
                                        format='jpeg', data=payload)
                writer.write_message('/camera/image/compressed', next_image, msg)
                next_image += int(1e9 / IMAGE_RATE_HZ)
                count += 1
            writer.write(connection.topic, stamp, raw)
    return count


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, print a table, write JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--repeats', type=int, default=3, help='timing repeats (default 3)')
    parser.add_argument('--no-images', action='store_true',
                        help='skip the bag with an extra 200 MB image topic')
    parser.add_argument('--keep', type=Path, default=None,
                        help='keep the bags in this folder instead of a temporary one')
    options = parser.parse_args(argv)
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix='bench_identify_') as temporary:
        folder = options.keep or Path(temporary)
        folder.mkdir(parents=True, exist_ok=True)
        figures = run(folder, options.repeats, not options.no_images)
    figures['load_average_1min_before'] = load_before[0]
    figures['load_average_1min_after'] = os.getloadavg()[0]
    figures['cpu_count'] = os.cpu_count()
    print_table(figures)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(json.dumps(figures, indent=2) + '\n', encoding='utf-8')
    print(f'\nwrote {RESULTS.relative_to(ROOT)}')
    return 0


def run(folder: Path, repeats: int, images: bool) -> dict[str, Any]:
    """Make the bags and take every measurement."""
    from screw_calib.commands.identify_run import run_identify
    from screw_calib.io import load_bag, write_recording
    from screw_calib.io.mcap_reader import read_indexed, read_sequentially

    model, base = ranger_mark1()
    plan = plan_calibration(model.home, ArcProtocol(repeats=9, periods_s=(1.0,)))
    config = SimulationConfig(imu_rate_hz=1000.0, joint_rate_hz=250.0, seed=7)
    start = time.perf_counter()
    recording = simulate_recording(model, gravity_in_reference(base), plan,
                                   ImuNoiseProfile.bmi088(7), config)
    simulate_s = time.perf_counter() - start
    bag = folder / 'bench_100s'
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    start = time.perf_counter()
    counts = write_recording(recording, bag)
    write_s = time.perf_counter() - start
    figures: dict[str, Any] = {
        'bag': {'duration_s': float(plan.duration_s), 'messages': int(sum(counts.values())),
                'per_topic': counts, 'storage': 'mcap',
                'size_mb': sum(f.stat().st_size for f in bag.iterdir()) / 1e6},
        'setup_s': {'simulate': simulate_s, 'write_recording': write_s},
    }
    generic_times, generic_count = timed(lambda: generic_read(bag), max(1, repeats - 1))
    figures['rosbags_generic_read_s'] = generic_times
    (mcap_file,) = bag.glob('*.mcap')
    figures['mcap_readers_read_decode_s'] = {}
    for name, method in (('read_indexed', read_indexed), ('read_sequentially', read_sequentially)):
        times, count = timed(lambda: mcap_read_and_decode(mcap_file, method), repeats)
        if count != generic_count:
            raise RuntimeError(f'{name} decoded {count} messages, rosbags {generic_count}')
        figures['mcap_readers_read_decode_s'][name] = times
    fast_times, read = timed(lambda: load_bag(bag), repeats)
    figures['fast_read_in_process_s'] = fast_times
    figures['fast_read_path'] = {'raw_reader': read.raw_reader, 'imu': read.imu_decoder,
                                 'joints': read.joint_decoder}
    if generic_count != sum(read.message_counts.values()):
        raise RuntimeError(f'generic read saw {generic_count} messages, ours '
                           f'{read.message_counts}')
    sqlite_bag = folder / 'bench_100s_sqlite3'
    if sqlite_bag.exists():
        import shutil

        shutil.rmtree(sqlite_bag)
    write_recording(recording, sqlite_bag, storage='sqlite3')
    sqlite_times, sqlite_read = timed(lambda: load_bag(sqlite_bag), repeats)
    figures['fast_read_sqlite3_in_process_s'] = sqlite_times
    figures['fast_read_sqlite3_path'] = {'raw_reader': sqlite_read.raw_reader,
                                         'imu': sqlite_read.imu_decoder}
    python = sys.executable
    cold_read = [run_process([python, '-c', HWM_REPORT + 'from screw_calib.io '
                              'import load_bag; load_bag(sys.argv[1])', str(bag)])
                 for _ in range(repeats)]
    figures['fast_read_cold_process_s'] = [w for w, _, _, _, _ in cold_read]
    figures['fast_read_cold_process_cpu_s'] = [c for _, _, _, _, c in cold_read]
    figures['fast_read_cold_process_peak_rss_mb'] = max(r for _, r, _, _, _ in cold_read)
    imports = [run_process([python, '-c', HWM_REPORT + 'import screw_calib.commands.identify_run, '
                            'screw_calib.core.identification, screw_calib.io'])
               for _ in range(repeats)]
    figures['import_only_process_s'] = [w for w, _, _, _, _ in imports]
    figures['import_only_process_cpu_s'] = [c for _, _, _, _, c in imports]
    figures['import_only_process_peak_rss_mb'] = max(r for _, r, _, _, _ in imports)
    figures['typestore_build_s'] = {label: typestore_seconds(function, repeats)
                                    for label, function in TYPESTORES.items()}
    output = folder / 'calibration.yaml'
    in_process = []
    for _ in range(repeats):
        outcome = run_identify(bag, output)
        in_process.append(outcome.timings_s)
    figures['identify_in_process_s'] = in_process
    figures['tip_rms_error_mm'] = float(tip_rms_error_mm(outcome.result.model, model))
    command = [python, '-c', CLI_PROGRAM, 'identify', str(bag), '-o', str(output), '--quiet']
    end_to_end = [run_process(command) for _ in range(repeats)]
    failed = [err for _, _, code, err, _ in end_to_end if code != 0]
    if failed:
        raise RuntimeError(f'identify failed: {failed[0]}')
    figures['identify_process_s'] = [w for w, _, _, _, _ in end_to_end]
    figures['identify_process_cpu_s'] = [c for _, _, _, _, c in end_to_end]
    figures['identify_process_peak_rss_mb'] = max(r for _, r, _, _, _ in end_to_end)
    # An installed package has its modules' bytecode; a source checkout run with
    # PYTHONDONTWRITEBYTECODE compiles every module at each start. Cached in the bench folder.
    figures['sources_compiled_each_run'] = bool(os.environ.get('PYTHONDONTWRITEBYTECODE'))
    cached = {name: value for name, value in os.environ.items()
              if name != 'PYTHONDONTWRITEBYTECODE'}
    cached['PYTHONPYCACHEPREFIX'] = str(folder / 'bytecode')
    run_process(command, cached)
    with_bytecode = [run_process(command, cached) for _ in range(repeats)]
    figures['identify_process_bytecode_cached_s'] = [w for w, _, _, _, _ in with_bytecode]
    figures['identify_process_bytecode_cached_cpu_s'] = [c for _, _, _, _, c in with_bytecode]
    if images:
        big = folder / 'bench_100s_images'
        if big.exists():
            import shutil

            shutil.rmtree(big)
        image_count = add_image_topic(bag, big, plan.duration_s)
        runs = [run_process(command[:4] + [str(big)] + command[5:]) for _ in range(repeats)]
        if any(code != 0 for _, _, code, _, _ in runs):
            raise RuntimeError(f'identify failed on the image bag: {runs[0][3]}')
        figures['with_images'] = {
            'image_messages': image_count,
            'bag_size_mb': sum(f.stat().st_size for f in big.iterdir()) / 1e6,
            'identify_process_s': [w for w, _, _, _, _ in runs],
            'identify_process_cpu_s': [c for _, _, _, _, c in runs],
            'identify_process_peak_rss_mb': max(r for _, r, _, _, _ in runs),
        }
    return figures


def print_table(figures: dict[str, Any]) -> None:
    """Print the figures as a table (best / median of the repeats)."""
    def row(label: str, values: list[float], unit: str = 's') -> None:
        print(f'{label:<52} {min(values):>8.3f} {statistics.median(values):>8.3f}  {unit}')

    bag = figures['bag']
    print(f"bag: {bag['duration_s']:.1f} s, {bag['messages']} messages {bag['per_topic']}, "
          f"{bag['size_mb']:.1f} MB MCAP")
    print(f"setup: simulate {figures['setup_s']['simulate']:.2f} s, write_recording "
          f"{figures['setup_s']['write_recording']:.2f} s")
    print(f'{"measurement":<52} {"best":>8} {"median":>8}')
    row('rosbags generic read + deserialise (both topics)', figures['rosbags_generic_read_s'])
    readers = figures['mcap_readers_read_decode_s']
    row('MCAP read_indexed + bulk decode (library + numpy)', readers['read_indexed'])
    row('MCAP read_sequentially + bulk decode (iter_messages)', readers['read_sequentially'])
    path = figures['fast_read_path']
    row(f"our load_bag in-process ({path['raw_reader']}, {path['imu']} decoder)",
        figures['fast_read_in_process_s'])
    row('our load_bag in-process, same data in sqlite3', figures['fast_read_sqlite3_in_process_s'])
    row('our load_bag as a cold process (incl. imports)', figures['fast_read_cold_process_s'])
    row('  CPU time of that process', figures['fast_read_cold_process_cpu_s'])
    print(f"{'  peak RSS':<52} {figures['fast_read_cold_process_peak_rss_mb']:>8.1f}  MB")
    row('import identify + engine + reader (process)', figures['import_only_process_s'])
    row('  CPU time of that process', figures['import_only_process_cpu_s'])
    print(f"{'  peak RSS':<52} {figures['import_only_process_peak_rss_mb']:>8.1f}  MB")
    for label, times in figures['typestore_build_s'].items():
        row(f'typestore {label}', times)
    for key in ('read_s', 'identify_s', 'accuracy_s', 'write_s', 'total_s'):
        row(f'identify in-process: {key[:-2]}',
            [t[key] for t in figures['identify_in_process_s']])
    row('screw-calib identify, end to end (process)', figures['identify_process_s'])
    row('  CPU time of that process', figures['identify_process_cpu_s'])
    print(f"{'  peak RSS':<52} {figures['identify_process_peak_rss_mb']:>8.1f}  MB")
    if figures['sources_compiled_each_run']:
        print('  (PYTHONDONTWRITEBYTECODE is set: that process compiled every module it imports)')
    row('  the same with the bytecode cached, as installed',
        figures['identify_process_bytecode_cached_s'])
    row('  CPU time of that process', figures['identify_process_bytecode_cached_cpu_s'])
    best = min(figures['identify_process_s'])
    print(f"  end to end best {best:.2f} s wall, {min(figures['identify_process_cpu_s']):.2f} s "
          f"CPU: {'within' if best <= BUDGET_S else 'OVER'} the {BUDGET_S:.0f} s wall budget "
          f"(load average {figures.get('load_average_1min_before', 0):.2f} before, "
          f"{figures.get('load_average_1min_after', 0):.2f} after)")
    print(f"tip RMS error of that calibration: {figures['tip_rms_error_mm']:.3f} mm")
    if 'with_images' in figures:
        extra = figures['with_images']
        print(f"with {extra['image_messages']} extra images ({extra['bag_size_mb']:.0f} MB "
              'bag):')
        row('  screw-calib identify, end to end (process)', extra['identify_process_s'])
        row('  CPU time of that process', extra['identify_process_cpu_s'])
        print(f"{'  peak RSS':<52} {extra['identify_process_peak_rss_mb']:>8.1f}  MB")


if __name__ == '__main__':
    sys.exit(main())
