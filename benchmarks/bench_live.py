"""
Live benchmark of the identifier node across processes (``make bench-live``).

Phase 1, tip poses: a publisher process sends ``sensor_msgs/JointState`` at ``--rate`` (1 kHz)
for ``--duration`` seconds (60), header stamp = wall clock at publish; the identifier process
(``screw_calib.nodes.identifier`` with a calibration file) answers each with a PoseStamped
carrying the same stamp; a receiver process takes them raw and records receipt minus stamp.
Reports p50/p99/max latency, drops (published minus received, split into JointStates the
identifier never got and poses that never arrived) and the identifier's CPU use.

Phase 2, live identification: the publisher replays a simulated Ranger Mark I calibration in
real time with a 2 kHz IMU and 1 kHz JointState (``--live-joints`` joints' arc groups, default
all six, about 40 s) to an identifier in live mode (sensor-data QoS, as on a robot). Reports
IMU and JointState messages received by the identifier against those sent, groups identified,
the identifier's and the engine process's CPU and memory, and the tip-pose latency meanwhile,
measured from each JointState's actual publish (so the publisher's own lag behind its schedule,
reported apart, is not counted), overall and for the poses whose JointState went out while a
group was being identified (windows taken from the identifier's log). ``--engine thread`` runs
the engine in a thread of the identifier instead (``live.engine_process:=false``), for
comparison (written to ``bench-results/live_thread.json``).

The receiver also takes the JointStates themselves with the identifier's QoS: their latency is
what DDS and the machine alone cost, the floor under the tip-pose figures.

Prints a table and writes the same figures to ``bench-results/live.json``. Every process runs
on the loopback DDS profile in one ``ROS_DOMAIN_ID`` (the caller's, or 229). Timing figures
are noisy when other work shares the two cores; the table prints the load average.
"""

from __future__ import annotations

import argparse
import json
import math
import os
from pathlib import Path
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

from screw_calib.core.constants import NS_PER_S, split_stamp_ns

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / 'bench-results' / 'live.json'  # live_<engine>.json for --engine thread
LOGS = ROOT / 'bench-results' / 'live_logs'


def ros_env() -> dict[str, str]:
    """Child environment: loopback profile, Fast DDS, one domain."""
    env = dict(os.environ)
    env['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(ROOT / 'config' / 'fastdds_loopback.xml')
    env['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
    env.setdefault('ROS_DOMAIN_ID', '229')
    env['PYTHONUNBUFFERED'] = '1'
    return env


def percentiles(values: np.ndarray) -> dict:
    """p50 / p99 / p99.9 / max and count of a latency sample [same unit]."""
    if not values.size:
        return {'p50': math.nan, 'p99': math.nan, 'p999': math.nan, 'max': math.nan,
                'samples': 0}
    p50, p99, p999 = np.percentile(values, (50, 99, 99.9))
    return {'p50': float(p50), 'p99': float(p99), 'p999': float(p999),
            'max': float(values.max()), 'samples': int(values.size)}


def identification_windows(log: Path) -> list[tuple[int, int]]:
    """(start, end) wall times [ns] of the live identifications logged by the identifier."""
    pattern = re.compile(r'\[(\d+)\.(\d+)\] \[[^]]*\]: live: joint \S+ identified from .* '
                         r'in ([0-9.]+) s:')
    windows = []
    for line in log.read_text(errors='replace').splitlines():
        match = pattern.search(line)
        if match:
            end_ns = int(match.group(1)) * NS_PER_S + int(match.group(2).ljust(9, '0')[:9])
            windows.append((end_ns - int(float(match.group(3)) * NS_PER_S), end_ns))
    return windows


def rss_mib(pid: int) -> float:
    """Resident memory of a process [MiB] (Linux /proc)."""
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return math.nan


def cpu_seconds(pid: int) -> float:
    """User plus system CPU time of a process so far [s] (Linux /proc)."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


# --- roles (each runs in its own process) -------------------------------------------------------

def role_receiver(args: argparse.Namespace) -> dict:
    """
    Take tip poses raw, and the JointStates themselves as a transport-only reference.

    For each message: header stamp and receipt wall time. The JointStates are taken with the
    identifier's sensor-data QoS, so their latency is what DDS alone costs on this machine.

    """
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from screw_calib.io.fast_cdr import stamp_ns_from_cdr
    from screw_calib.nodes.ros import sensor_qos

    rclpy.init()
    node = rclpy.create_node('bench_receiver')
    capacity = int(args.expected * 1.2) + 1000
    series = {kind: (np.zeros(capacity, dtype=np.int64), np.zeros(capacity, dtype=np.int64),
                     [0]) for kind in ('pose', 'joint')}
    last = [time.monotonic()]

    def on_message(kind: str, raw: bytes) -> None:
        now = time.time_ns()
        stamps, receipts, count = series[kind]
        if count[0] < capacity:
            receipts[count[0]] = now
            stamps[count[0]] = stamp_ns_from_cdr(raw)
        count[0] += 1
        if kind == 'pose':
            last[0] = time.monotonic()

    qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                     reliability=ReliabilityPolicy.RELIABLE)
    subscriptions = [
        ('pose', PoseStamped, node.create_subscription(
            PoseStamped, '/identifier/tip_pose', lambda _m: None, qos, raw=True)),
        ('joint', JointState, node.create_subscription(
            JointState, '/joint_states', lambda _m: None, sensor_qos(), raw=True)),
    ]
    Path(args.ready).write_text('ready')
    # Take messages straight off a wait set (no executor), so the receiver adds little.
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    wait_set = _rclpy.WaitSet(len(subscriptions), 0, 0, 0, 0, 0, node.context.handle)
    deadline = time.monotonic() + args.timeout
    handles = [sub.handle for _, _, sub in subscriptions]
    for handle in handles:
        handle.__enter__()
    try:
        while time.monotonic() < deadline:
            wait_set.clear_entities()
            for handle in handles:
                wait_set.add_subscription(handle)
            wait_set.wait(100_000_000)
            for kind, msg_type, sub in subscriptions:
                while True:
                    taken = sub.handle.take_message(msg_type, True)
                    if taken is None:
                        break
                    on_message(kind, taken[0])
            if series['pose'][2][0] and time.monotonic() - last[0] > args.quiet:
                break
    finally:
        for handle in handles:
            handle.__exit__(None, None, None)
    node.destroy_node()
    rclpy.try_shutdown()
    result: dict = {'received': series['pose'][2][0]}
    for kind, (stamps, receipts, count) in series.items():
        kept = min(count[0], capacity)
        result[f'{kind}_stamp_ns'] = stamps[:kept].tolist()
        result[f'{kind}_receipt_ns'] = receipts[:kept].tolist()
    return result


def role_joint_publisher(args: argparse.Namespace) -> dict:
    """Publish JointState at ``rate`` Hz for ``duration`` s, stamped with the wall clock."""
    import rclpy
    from sensor_msgs.msg import JointState

    from screw_calib.core.kinematics import ranger_mark1
    from screw_calib.nodes.ros import sensor_qos

    rclpy.init()
    node = rclpy.create_node('bench_joint_publisher')
    publisher = node.create_publisher(JointState, '/joint_states', sensor_qos())
    deadline = time.monotonic() + 30.0
    # Two readers of /joint_states: the identifier and the receiver's transport reference.
    while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(args.settle)
    model, _ = ranger_mark1()
    msg = JointState()
    msg.name = list(model.names)
    home = model.home
    period = 1.0 / args.rate
    total = int(round(args.duration * args.rate))
    start = time.monotonic()
    late = 0
    for k in range(total):
        due = start + k * period
        ahead = due - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
        elif ahead < -period:
            late += 1
        q = home + 0.3 * np.sin(2 * np.pi * 0.2 * k * period + np.arange(home.size))
        msg.position = q.tolist()
        stamp = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = split_stamp_ns(stamp)
        publisher.publish(msg)
    elapsed = time.monotonic() - start
    node.destroy_node()
    rclpy.try_shutdown()
    return {'published': total, 'achieved_rate_hz': total / elapsed, 'late': late}


def role_live_publisher(args: argparse.Namespace) -> dict:
    """Publish a simulated calibration (IMU 2 kHz, JointState 1 kHz) in real time, raw CDR."""
    import rclpy

    from screw_calib.core.kinematics import gravity_in_reference, ranger_mark1
    from screw_calib.core.planning import ArcProtocol, plan_calibration
    from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig
    from screw_calib.io.fast_cdr import ImuBatchEncoder, JointStateBatchEncoder
    from screw_calib.nodes.ros import sensor_qos
    from sensor_msgs.msg import Imu, JointState

    model, base = ranger_mark1()
    protocol = ArcProtocol(repeats=2, periods_s=(0.5, 1.0), rest_s=0.3, hold_s=0.1,
                           settle_s=1.0)
    plan = plan_calibration(model.home, protocol, joints=list(range(args.live_joints)))
    noise = ImuNoiseProfile.bmi088(1)
    start_ns = time.time_ns() + int(5 * NS_PER_S)
    recording = simulate_recording(model, gravity_in_reference(base), plan, noise,
                                   SimulationConfig(imu_rate_hz=args.imu_rate,
                                                    joint_rate_hz=args.rate, seed=1,
                                                    start_stamp_ns=start_ns))
    gyro_var, accel_var = noise.covariances(args.imu_rate)
    imu_raw = ImuBatchEncoder('imu_link', np.diag(gyro_var), np.diag(accel_var)).encode(
        recording.imu_stamp_ns, recording.gyro, recording.accel)
    joint_raw = JointStateBatchEncoder(model.names).encode(
        recording.joint_stamp_ns, recording.joint_positions,
        np.zeros_like(recording.joint_positions))
    rclpy.init()
    node = rclpy.create_node('bench_live_publisher')
    imu_pub = node.create_publisher(Imu, '/imu/data_raw', sensor_qos())
    joint_pub = node.create_publisher(JointState, '/joint_states', sensor_qos())
    deadline = time.monotonic() + 30.0
    while (imu_pub.get_subscription_count() < 1 or joint_pub.get_subscription_count() < 2) \
            and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(args.settle)
    stamps = np.concatenate([recording.imu_stamp_ns, recording.joint_stamp_ns])
    kinds = np.concatenate([np.zeros(len(imu_raw), dtype=int), np.ones(len(joint_raw),
                                                                       dtype=int)])
    index = np.concatenate([np.arange(len(imu_raw)), np.arange(len(joint_raw))])
    order = np.lexsort((kinds, stamps))
    first = int(stamps[order[0]])
    wall_start = time.monotonic()
    # Message i is due at wall_start + (stamp_i - first); the wall clock at each JointState's
    # actual publish is kept, so latency = receipt - publish excludes this process's own lag.
    offset_ns = time.time_ns() - first
    publish_ns = np.zeros(len(joint_raw), dtype=np.int64)
    lag_s = np.zeros(len(joint_raw))
    for i in order:
        due = wall_start + (int(stamps[i]) - first) / NS_PER_S
        ahead = due - time.monotonic()
        if ahead > 2e-4:
            time.sleep(ahead)
        if kinds[i] == 0:
            imu_pub.publish(imu_raw[index[i]])
        else:
            j = index[i]
            lag_s[j] = time.monotonic() - due
            publish_ns[j] = time.time_ns()
            joint_pub.publish(joint_raw[j])
    elapsed = time.monotonic() - wall_start
    node.destroy_node()
    rclpy.try_shutdown()
    return {'imu_published': len(imu_raw), 'joint_published': len(joint_raw),
            'duration_s': elapsed, 'bag_span_s': (int(stamps.max()) - first) / NS_PER_S,
            'groups_expected': args.live_joints, 'stamp_offset_ns': offset_ns,
            'joint_stamp_ns': recording.joint_stamp_ns.tolist(),
            'joint_publish_ns': publish_ns.tolist(),
            'publisher_lag_ms': {'p50': float(np.percentile(lag_s, 50) * 1e3),
                                 'p99': float(np.percentile(lag_s, 99) * 1e3),
                                 'max': float(lag_s.max() * 1e3)}}


def role_status(args: argparse.Namespace) -> dict:
    """Read the identifier's latched ~/live_status."""
    import rclpy
    from std_msgs.msg import String

    from screw_calib.nodes.ros import latched_qos

    rclpy.init()
    node = rclpy.create_node('bench_status')
    got: list[str] = []
    node.create_subscription(String, '/identifier/live_status', lambda m: got.append(m.data),
                             latched_qos())
    deadline = time.monotonic() + 10.0
    while not got and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown()
    return json.loads(got[-1]) if got else {}


ROLES = {'receiver': role_receiver, 'joint_publisher': role_joint_publisher,
         'live_publisher': role_live_publisher, 'status': role_status}


# --- orchestration ------------------------------------------------------------------------------

def run_role(role: str, options: list[str], work: Path, env: dict) -> subprocess.Popen:
    """Start one role in its own process; its JSON result goes to ``work/<role>.json``."""
    return subprocess.Popen([sys.executable, __file__, '--role', role, '--out',
                             str(work / f'{role}.json')] + options, env=env)


def wait_file(path: Path, timeout_s: float) -> None:
    """Wait for a file to appear (or raise after ``timeout_s``)."""
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if time.monotonic() > deadline:
            raise SystemExit(f'bench_live: {path.name} did not appear within {timeout_s} s')
        time.sleep(0.05)


def phase(name: str, identifier_args: list[str], publisher: str, publisher_opts: list[str],
          expected: int, args: argparse.Namespace, work: Path, env: dict) -> dict:
    """Run identifier + receiver + one publisher; return their figures."""
    from screw_calib.core.kinematics import ranger_mark1
    from screw_calib.io.calibration_file import write_calibration

    model, _ = ranger_mark1()
    calibration = write_calibration(work / 'truth.yaml', model)
    identifier = subprocess.Popen(
        [sys.executable, '-m', 'screw_calib.nodes.identifier', '--calibration-file',
         str(calibration)] + identifier_args, env=env, stdout=subprocess.DEVNULL,
        stderr=open(LOGS / f'{name}_identifier.log', 'w'))
    ready = work / f'{name}_receiver.ready'
    receiver = run_role('receiver', ['--expected', str(expected), '--ready', str(ready),
                                     '--timeout', str(args.duration * 3 + 60)], work, env)
    wait_file(ready, 60)
    time.sleep(1.0)
    cpu_before = cpu_seconds(identifier.pid)
    wall_before = time.monotonic()
    pub = run_role(publisher, publisher_opts, work, env)
    pub.wait(timeout=args.duration * 3 + 120)
    cpu_identifier = cpu_seconds(identifier.pid) - cpu_before
    wall = time.monotonic() - wall_before
    receiver.wait(timeout=args.duration * 3 + 120)
    time.sleep(2.0 if name == 'tip_pose' else 4.0)
    status_proc = run_role('status', [], work, env)
    status_proc.wait(timeout=60)
    memory = {'identifier_rss_mib': rss_mib(identifier.pid)}
    engine_pid = json.loads((work / 'status.json').read_text()).get('engine_pid')
    if engine_pid:
        memory['engine_rss_mib'] = rss_mib(engine_pid)
        memory['engine_cpu_s'] = cpu_seconds(engine_pid)
    identifier.terminate()
    try:
        identifier.wait(timeout=20)
    except subprocess.TimeoutExpired:
        identifier.kill()
        identifier.wait(timeout=10)
        print(f'bench_live: identifier ({name}) ignored SIGTERM for 20 s: killed',
              file=sys.stderr)
    results = {key: json.loads((work / f'{key}.json').read_text())
               for key in ('receiver', publisher, 'status')}
    for key in ('receiver', publisher, 'status'):
        (work / f'{key}.json').rename(work / f'{name}_{key}.json')
    receiver = results['receiver']
    sent = results[publisher]
    sent_stamp = np.asarray(sent.pop('joint_stamp_ns', []), dtype=np.int64)
    sent_wall = np.asarray(sent.pop('joint_publish_ns', []), dtype=np.int64)

    def latency_of(kind: str) -> tuple[np.ndarray, np.ndarray]:
        """Publish wall time [ns] and receipt minus publish [us] of one kind's messages."""
        stamp = np.asarray(receiver.pop(f'{kind}_stamp_ns'), dtype=np.int64)
        receipt = np.asarray(receiver.pop(f'{kind}_receipt_ns'), dtype=np.int64)
        if not sent_stamp.size:
            return stamp, (receipt - stamp) / 1e3  # stamped with the wall clock at publish
        where = np.clip(np.searchsorted(sent_stamp, stamp), 0, sent_stamp.size - 1)
        matched = sent_stamp[where] == stamp
        published = sent_wall[where[matched]]
        return published, (receipt[matched] - published) / 1e3

    published, latency = latency_of('pose')
    _, transport = latency_of('joint')
    # Poses whose JointState went out while the engine was identifying a group (from the
    # identifier's log: end time and duration of each identification), plus 50 ms after.
    windows = identification_windows(LOGS / f'{name}_identifier.log')
    during = np.zeros(latency.size, dtype=bool)
    around = []
    for start_ns, end_ns in windows:
        during |= (published >= start_ns) & (published <= end_ns + 50_000_000)
        # Worst pose delay in the 200 ms before, while the engine ran, and the 50 ms after.
        parts = {}
        for label, a, b in (('before', start_ns - 200_000_000, start_ns),
                            ('engine', start_ns, end_ns),
                            ('after', end_ns, end_ns + 50_000_000)):
            part = latency[(published >= a) & (published < b)]
            parts[f'{label}_max_us'] = float(part.max()) if part.size else None
        around.append(parts)

    figures = {
        'publisher': results[publisher], 'identifier_status': results['status'],
        'poses_received': results['receiver']['received'],
        'identifier_cpu_percent': 100.0 * cpu_identifier / wall, **memory,
        'latency_us': percentiles(latency),
        'identifications': len(windows),
        'identification_s': [round((b - a) / NS_PER_S, 4) for a, b in windows],
        'latency_around_identifications': around,
        'latency_during_identification_us': percentiles(latency[during]),
        'transport_latency_us': percentiles(transport),
    }
    return figures


def main(argv: list[str] | None = None) -> int:
    """Run both phases (or one role when called with ``--role``)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=60.0,
                        help='phase 1 length [s] (default 60)')
    parser.add_argument('--rate', type=float, default=1000.0,
                        help='JointState rate [Hz] (default 1000)')
    parser.add_argument('--imu-rate', type=float, default=2000.0,
                        help='phase 2 IMU rate [Hz] (default 2000)')
    parser.add_argument('--live-joints', type=int, default=6,
                        help='joints moved in phase 2 (default 6, about 40 s)')
    parser.add_argument('--skip-live', action='store_true', help='phase 1 only')
    parser.add_argument('--engine', choices=('process', 'thread'), default='process',
                        help="phase 2 engine: the default child 'process' or the in-process "
                             "'thread' (live.engine_process:=false), for comparison")
    parser.add_argument('--role', choices=sorted(ROLES), help=argparse.SUPPRESS)
    parser.add_argument('--out', help=argparse.SUPPRESS)
    parser.add_argument('--expected', type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument('--ready', help=argparse.SUPPRESS)
    parser.add_argument('--timeout', type=float, default=120.0, help=argparse.SUPPRESS)
    parser.add_argument('--quiet', type=float, default=3.0, help=argparse.SUPPRESS)
    parser.add_argument('--settle', type=float, default=1.0, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role:
        Path(args.out).write_text(json.dumps(ROLES[args.role](args)))
        return 0
    env = ros_env()
    LOGS.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix='bench_live_') as tmp:
        work = Path(tmp)
        common = ['--duration', str(args.duration), '--rate', str(args.rate)]
        tip = phase('tip_pose', [], 'joint_publisher', common,
                    int(args.duration * args.rate), args, work, env)
        live = None
        if not args.skip_live:
            engine_args = ([] if args.engine == 'process'
                           else ['--ros-args', '-p', 'live.engine_process:=false'])
            live = phase('live', ['--live'] + engine_args, 'live_publisher',
                         common + ['--imu-rate', str(args.imu_rate), '--live-joints',
                                   str(args.live_joints)],
                         int(max(args.duration, 15.0 * args.live_joints) * args.rate), args, work,
                         env)
    sent = tip['publisher']['published']
    status = tip['identifier_status']
    results = {
        'load_average': os.getloadavg(), 'domain': env['ROS_DOMAIN_ID'],
        'tip_pose': {
            'rate_hz': args.rate, 'duration_s': args.duration, 'published': sent,
            'achieved_rate_hz': tip['publisher']['achieved_rate_hz'],
            'identifier_received': status.get('joint_states_received'),
            'poses_received': tip['poses_received'],
            'drops': sent - tip['poses_received'],
            'drops_before_identifier': sent - status.get('joint_states_received', 0),
            'latency_us': tip['latency_us'],
            'transport_latency_us': tip['transport_latency_us'],
            'identifier_cpu_percent': tip['identifier_cpu_percent'],
            'identifier_rss_mib': tip['identifier_rss_mib'],
        },
    }
    if live is not None:
        status = live['identifier_status']
        pub = live['publisher']
        results['live_identification'] = {
            'imu_rate_hz': args.imu_rate, 'joint_rate_hz': args.rate,
            'duration_s': pub['duration_s'], 'imu_published': pub['imu_published'],
            'imu_received': status.get('imu_samples'),
            'joint_published': pub['joint_published'],
            'joint_received': status.get('joint_samples'),
            'groups_expected': pub['groups_expected'],
            'groups_completed': status.get('groups_completed'),
            'groups_skipped': status.get('groups_skipped'),
            'identified_joints': status.get('identified_joints'),
            'tip_latency_us': live['latency_us'],
            'transport_latency_us': live['transport_latency_us'],
            'identification_s': live['identification_s'],
            'tip_latency_during_identification_us': live['latency_during_identification_us'],
            'tip_latency_around_identifications': live['latency_around_identifications'],
            'publisher_lag_ms': pub['publisher_lag_ms'],
            'identifier_cpu_percent': live['identifier_cpu_percent'],
            'identifier_rss_mib': live['identifier_rss_mib'],
            'engine': status.get('engine'),
            'engine_rss_mib': live.get('engine_rss_mib'),
            'engine_cpu_s': live.get('engine_cpu_s'),
        }
    results['engine'] = args.engine
    target = RESULTS if args.engine == 'process' else RESULTS.with_name('live_thread.json')
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(results, indent=2))
    t = results['tip_pose']
    lat = t['latency_us']
    print(f'load average {results["load_average"][0]:.1f} (2 cores; figures are noisy when '
          f'shared)')
    print(f'{"figure":<52}{"value":>14}{"budget":>12}')
    rows = [
        (f'tip pose: JointState sent ({t["rate_hz"]:.0f} Hz x {t["duration_s"]:.0f} s)',
         f'{t["published"]}', ''),
        ('tip pose: achieved publish rate [Hz]', f'{t["achieved_rate_hz"]:.1f}', ''),
        ('tip pose: latency p50 [ms]', f'{lat["p50"] / 1e3:.3f}', ''),
        ('tip pose: latency p99 [ms]', f'{lat["p99"] / 1e3:.3f}', '<= 2'),
        ('tip pose: latency p99.9 [ms]', f'{lat["p999"] / 1e3:.3f}', ''),
        ('tip pose: latency max [ms]', f'{lat["max"] / 1e3:.3f}', ''),
        ('  DDS alone (JointState to the receiver) p99 [ms]',
         f'{t["transport_latency_us"]["p99"] / 1e3:.3f}', ''),
        ('tip pose: drops (sent - poses received)', f'{t["drops"]}', '0'),
        ('tip pose: of which never reached the identifier', f'{t["drops_before_identifier"]}',
         ''),
        ('tip pose: identifier CPU [% of one core]', f'{t["identifier_cpu_percent"]:.1f}', ''),
        ('tip pose: identifier RSS at the end [MiB]', f'{t["identifier_rss_mib"]:.0f}', ''),
    ]
    if live is not None:
        v = results['live_identification']
        rows += [
            (f'live: IMU received / sent ({v["imu_rate_hz"]:.0f} Hz)',
             f'{v["imu_received"]}/{v["imu_published"]}', 'all'),
            (f'live: JointState received / sent ({v["joint_rate_hz"]:.0f} Hz)',
             f'{v["joint_received"]}/{v["joint_published"]}', 'all'),
            ('live: groups identified / expected',
             f'{len(v["identified_joints"] or [])}/{v["groups_expected"]}', 'all'),
            (f'live: engine ({v["engine"]}) CPU [s] / RSS [MiB]',
             f'{v["engine_cpu_s"] or math.nan:.1f} / {v["engine_rss_mib"] or math.nan:.0f}', ''),
            ('live: tip latency p50 meanwhile [ms]', f'{v["tip_latency_us"]["p50"] / 1e3:.3f}',
             ''),
            ('live: tip latency p99 meanwhile [ms]', f'{v["tip_latency_us"]["p99"] / 1e3:.3f}',
             ''),
            ('live: tip latency max meanwhile [ms]', f'{v["tip_latency_us"]["max"] / 1e3:.3f}',
             ''),
            ('live: identifications / longest [s]',
             f'{len(v["identification_s"])} / {max(v["identification_s"] or [math.nan]):.3f}',
             ''),
            ('live: tip latency max while identifying [ms]',
             f'{v["tip_latency_during_identification_us"]["max"] / 1e3:.3f}', ''),
            ('  DDS alone (JointState to the receiver) p99 / max [ms]',
             f'{v["transport_latency_us"]["p99"] / 1e3:.3f} / '
             f'{v["transport_latency_us"]["max"] / 1e3:.3f}', ''),
            ('live: tip poses received / JointState sent',
             f'{v["tip_latency_us"]["samples"]}/{v["joint_published"]}', ''),
            ('live: publisher lag behind schedule p99 [ms]', f'{v["publisher_lag_ms"]["p99"]:.3f}',
             ''),
            ('live: identifier CPU [% of one core]', f'{v["identifier_cpu_percent"]:.1f}', ''),
            ('live: identifier RSS at the end [MiB]', f'{v["identifier_rss_mib"]:.0f}', ''),
        ]
    for label, value, budget in rows:
        print(f'{label:<52}{value:>14}{budget:>12}')
    print(f'written {target}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
