"""
Executable ``mock_arm``: a simulated serial arm with a tip IMU, standing in for the hardware.

The chain is a numeric screw model (default: Ranger Mark I, thesis tables 6.3/6.4). It takes
``trajectory_msgs/JointTrajectory`` commands the way ros2_control's joint_trajectory_controller
does and publishes ``/joint_states`` and ``/imu/data_raw`` (REP-145 specific force, no
orientation); the physics is ``screw_calib.core.simulation.ArmSimulator``, this node turns
parameters into its configuration and messages into its commands.

Time: with ``publish_clock`` the node owns ``/clock`` and runs ``time_scale`` simulated seconds
per wall second (every other node then runs with ``use_sim_time``); without it, stamps follow
the wall clock (``time_scale`` must be 1). Physics is stepped in batches: a wall timer at
``tick_rate_hz`` generates every sample that falls in the tick, vectorised, and publishes them
with their own header stamps. If the machine cannot keep up, simulated time runs slower (a
warning says by how much); stamps and ``/clock`` stay consistent.

Ground truth: the true screws (IMU-at-home frame) as calibration YAML on the latched topic
``~/ground_truth`` (``std_msgs/String``) and, if ``ground_truth_file`` is set, in that file.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, replace
import json
import math
from pathlib import Path
import sys
import time
from typing import Any, Sequence

import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMsg

from screw_calib.core.constants import NS_PER_S, S_PER_NS, stamp_ns_from_time, STANDARD_GRAVITY
from screw_calib.core.errors import (
    exit_code_for, exit_code_help, ExitCode, HelpFormatter, ModelError, ScrewCalibError,
    UsageError)
from screw_calib.core.kinematics import (
    arm_from_modified_dh, ArmModel, DEFAULT_IMU_MOUNT_RPY, DEFAULT_IMU_MOUNT_XYZ, FloatArray,
    gravity_in_reference, imu_mount_transform, Joint, ModifiedDHRow, ranger_mark1, seven_dof_arm)
from screw_calib.core.simulation import (
    ArmSimulator, ArmSimulatorConfig, CommandTrajectory, ImuNoiseProfile, PROFILE_NAMES,
    sensor_profile)
from screw_calib.io import (
    dumps_calibration, ImuBatchEncoder, JointStateBatchEncoder, read_calibration,
    time_from_stamp_ns)
from screw_calib.nodes.ros import (
    command_qos, declare_parameters, float_list, IMU_TOPIC, JOINT_STATES_TOPIC, latched_qos,
    ParameterSpec, parse_cli, run_node, sensor_qos, TRAJECTORY_TOPIC)
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

NODE_NAME = 'mock_arm'
CONFIG_FILE = 'mock_arm.yaml'
MODELS = ('ranger_mark1', 'seven_dof', 'dh', 'screws', 'file')
NOISE_PROFILES = ('bmi088', 'icm42688', 'nimu', 'ideal')
#: ``imu_profile`` values: 'none' keeps ``noise_profile``; the others are datasheet profiles.
IMU_PROFILES = ('none',) + PROFILE_NAMES
DEG = math.pi / 180.0

PARAMETERS = (
    ParameterSpec('model', 'ranger_mark1', f'Arm model: one of {MODELS}.'),
    ParameterSpec('model_file', '', "Calibration YAML of the true screws (model 'file')."),
    ParameterSpec('joint_names', [], 'Joint names (empty: joint_1..joint_n).',
                  array_type='string'),
    ParameterSpec('home', [], "Home positions [rad] for 'dh'/'screws' (empty: zeros)."),
    ParameterSpec('dh_alpha_deg', [], "Modified-DH alpha_{i-1} per row [deg] ('dh')."),
    ParameterSpec('dh_a', [], "Modified-DH a_{i-1} per row [m] ('dh')."),
    ParameterSpec('dh_d', [], "Modified-DH d_i per row [m] ('dh')."),
    ParameterSpec('dh_theta_deg', [], "Modified-DH theta_i offset per row [deg] ('dh')."),
    ParameterSpec('dh_types', [], "Row types revolute|prismatic|fixed ('dh'; last = tool).",
                  array_type='string'),
    ParameterSpec('screw_axes', [], "Axes, 3 per joint, reference frame ('screws')."),
    ParameterSpec('screw_points', [], "Points on the axes, 3 per joint [m] ('screws')."),
    ParameterSpec('imu_mount_xyz', list(DEFAULT_IMU_MOUNT_XYZ),
                  'IMU position in the tool frame [m] (DH models).'),
    ParameterSpec('imu_mount_rpy', list(DEFAULT_IMU_MOUNT_RPY),
                  'IMU orientation in the tool frame, fixed-axis roll-pitch-yaw [rad].'),
    ParameterSpec('gravity', [0.0, 0.0, -STANDARD_GRAVITY],
                  'Gravity in the base frame [m/s^2] (reference frame for screw models); '
                  'zeros = microgravity.'),
    ParameterSpec('initial_positions', [], 'Start positions [rad] (empty: home).'),
    ParameterSpec('imu_rate_hz', 1000.0, 'IMU sample rate [Hz].', 1.0, 20000.0),
    ParameterSpec('joint_state_rate_hz', 250.0,
                  'JointState rate [Hz]; imu_rate_hz must be an integer multiple.', 1.0, 20000.0),
    ParameterSpec('imu_time_offset_s', 0.0,
                  'IMU stamps minus true sample time [s] (simulated clock offset).', -1.0, 1.0),
    ParameterSpec('noise_profile', 'bmi088', f'IMU noise profile: one of {NOISE_PROFILES}.'),
    ParameterSpec('imu_profile', 'none',
                  f'Datasheet sensor and arm error profile: one of {IMU_PROFILES}. Any but '
                  "'none' replaces noise_profile with the profile's IMU terms (scale, "
                  'cross-axis, triad rotation, g-sensitivity, bias drift and random walk, '
                  'low-pass, saturation, quantisation, clock rate, jitter, drops, NaN) and '
                  'adds its arm terms (backlash, compliance, controller rate); imu_rate_hz '
                  'and joint_state_rate_hz stay as set.'),
    ParameterSpec('vibration_accel_rms', 0.0,
                  'Extra accelerometer vibration RMS per axis [m/s^2].', 0.0, 1000.0),
    ParameterSpec('vibration_frequency_hz', 50.0, 'Vibration frequency [Hz].', 0.0, 10000.0),
    ParameterSpec('seed', 0, 'Seed of the noise and bias draws.', 0, 2**31 - 1),
    ParameterSpec('encoder_resolution_rad', 2.0 * math.pi / 2 ** 18,
                  'Encoder quantisation step [rad] (0 = exact).', 0.0, 1.0),
    ParameterSpec('tracker_natural_frequency_hz', 8.0,
                  'Joint servo natural frequency [Hz].', 0.01, 1000.0),
    ParameterSpec('tracker_damping', 1.0, 'Joint servo damping ratio.', 0.01, 100.0),
    ParameterSpec('publish_clock', True, 'Own /clock and run simulated time.'),
    ParameterSpec('time_scale', 1.0,
                  'Simulated seconds per wall second (needs publish_clock unless 1).',
                  0.01, 1000.0),
    ParameterSpec('tick_rate_hz', 100.0, 'Wall-clock physics/publish batches per second.',
                  1.0, 2000.0),
    ParameterSpec('max_batch_s', 0.2, 'Most simulated time generated in one tick [s].',
                  0.001, 10.0),
    ParameterSpec('start_time_s', 0.0,
                  'Simulated start time [s since epoch] (0: wall time at start).', 0.0, 2.0e9),
    ParameterSpec('ground_truth_file', '', 'Also write the true calibration YAML here.'),
    ParameterSpec('stats_file', '', 'Write published message counts (JSON) here, each second.'),
    ParameterSpec('imu_frame', 'imu_link', 'frame_id of the IMU messages.'),
    ParameterSpec('queue_depth', 30000, 'Publisher history depth of the sensor topics: with '
                  'reliable delivery, how many samples a slow reader may fall behind.', 10,
                  1_000_000),
    ParameterSpec('imu_topic', IMU_TOPIC, 'IMU topic.'),
    ParameterSpec('joint_states_topic', JOINT_STATES_TOPIC, 'JointState topic.'),
    ParameterSpec('trajectory_topic', TRAJECTORY_TOPIC, 'JointTrajectory command topic.'),
    ParameterSpec('fault_imu_stop_after_s', 0.0,
                  'Fault injection: stop publishing IMU this long (simulated) after the first '
                  'accepted trajectory [s] (0 = never).', 0.0, 1e6),
    ParameterSpec('reliable', True, 'Publish sensor topics reliably (sensor-data depth; '
                  'best-effort subscribers are still served).'),
)


# --- model construction ------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class MockArmConfig(ArmSimulatorConfig):
    """Frozen mock-arm configuration, built from the ROS parameters: the simulator's and more."""

    publish_clock: bool
    time_scale: float
    tick_rate_hz: float
    max_batch_s: float
    start_time_s: float
    ground_truth_file: str
    stats_file: str
    imu_frame: str
    reliable: bool = True
    queue_depth: int = 30000
    imu_topic: str = IMU_TOPIC
    joint_states_topic: str = JOINT_STATES_TOPIC
    trajectory_topic: str = TRAJECTORY_TOPIC
    fault_imu_stop_after_s: float = 0.0


def _names(values: Sequence[str], count: int) -> list[str] | None:
    names = [str(v) for v in values if str(v)]
    if not names:
        return None
    if len(names) != count:
        raise ModelError(f'parameter joint_names: expected {count} names, got {len(names)}')
    return names


def build_model(values: dict[str, Any]) -> tuple[ArmModel, FloatArray]:
    """
    Build the true arm and gravity in its reference frame from parameter values.

    Returns
    -------
    model : ArmModel
        Screws in the IMU-at-home frame.
    gravity_reference : numpy.ndarray, shape (3,)
        Gravity in that frame [m/s^2].

    """
    kind = values['model']
    gravity = np.array(float_list(values['gravity'], 'gravity', 3))
    mount = imu_mount_transform(tuple(float_list(values['imu_mount_xyz'], 'imu_mount_xyz', 3)),
                                tuple(float_list(values['imu_mount_rpy'], 'imu_mount_rpy', 3)))
    if kind == 'ranger_mark1':
        model, base_to_ref = ranger_mark1(mount)
    elif kind == 'seven_dof':
        model, base_to_ref = seven_dof_arm(mount)
    elif kind == 'dh':
        alpha = float_list(values['dh_alpha_deg'], 'dh_alpha_deg')
        count = len(alpha)
        a = float_list(values['dh_a'], 'dh_a', count)
        d = float_list(values['dh_d'], 'dh_d', count)
        theta = float_list(values['dh_theta_deg'], 'dh_theta_deg', count)
        types = [str(t) for t in values['dh_types'] if str(t)] or ['revolute'] * count
        if len(types) != count:
            raise ModelError(f'parameter dh_types: expected {count} entries, got {len(types)}')
        rows = [ModifiedDHRow(al * DEG, aa, dd, th * DEG, type=ty)
                for al, aa, dd, th, ty in zip(alpha, a, d, theta, types)]
        moving = sum(1 for t in types if t != 'fixed')
        home = float_list(values['home'], 'home') or [0.0] * moving
        model, base_to_ref = arm_from_modified_dh(rows, home, imu_mount=mount,
                                                  names=_names(values['joint_names'], moving))
    elif kind == 'screws':
        axes = np.array(float_list(values['screw_axes'], 'screw_axes'))
        points = np.array(float_list(values['screw_points'], 'screw_points'))
        if axes.size == 0 or axes.size % 3 or points.size != axes.size:
            raise ModelError(f'parameters screw_axes/screw_points: expected 3 numbers per joint '
                             f'each, got {axes.size} and {points.size}')
        count = axes.size // 3
        names = _names(values['joint_names'], count) or [f'joint_{i + 1}' for i in range(count)]
        home = float_list(values['home'], 'home') or [0.0] * count
        if len(home) != count:
            raise ModelError(f'parameter home: expected {count} positions, got {len(home)}')
        joints = []
        for i in range(count):
            axis = axes[3 * i:3 * i + 3]
            joints.append(Joint(names[i], 'revolute', axis / np.linalg.norm(axis),
                                points[3 * i:3 * i + 3], home=home[i]))
        model, base_to_ref = ArmModel(tuple(joints)), np.eye(4)
    elif kind == 'file':
        if not values['model_file']:
            raise ModelError("parameter model_file: expected a path for model 'file', got ''")
        model, base_to_ref = read_calibration(values['model_file']), np.eye(4)
    else:
        raise ModelError(f'parameter model: expected one of {MODELS}, got {kind!r}')
    return model, gravity_in_reference(base_to_ref, tuple(gravity))


def noise_profile(name: str, seed: int, rate_hz: float) -> ImuNoiseProfile:
    """Return the named IMU noise profile with biases drawn from ``seed``."""
    if name == 'bmi088':
        return ImuNoiseProfile.bmi088(seed)
    if name == 'icm42688':
        return ImuNoiseProfile.icm42688(seed)
    if name == 'nimu':
        return ImuNoiseProfile.nimu(seed, rate_hz)
    if name == 'ideal':
        return ImuNoiseProfile.ideal()
    raise ModelError(f'parameter noise_profile: expected one of {NOISE_PROFILES}, got {name!r}')


def config_from_parameters(values: dict[str, Any]) -> MockArmConfig:
    """
    Validate parameter values and freeze them.

    Raises
    ------
    ModelError or UsageError
        Naming the parameter, expected versus got.

    """
    model, gravity_ref = build_model(values)
    initial = float_list(values['initial_positions'], 'initial_positions')
    initial_positions = model.home.copy() if not initial else np.array(initial)
    if initial_positions.shape != (model.dof,):
        raise ModelError(f'parameter initial_positions: expected {model.dof} positions, '
                         f'got {initial_positions.size}')
    imu_rate = float(values['imu_rate_hz'])
    joint_rate = float(values['joint_state_rate_hz'])
    ratio = imu_rate / joint_rate
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise UsageError(f'parameter joint_state_rate_hz: expected imu_rate_hz ({imu_rate:g}) '
                         f'to be an integer multiple of it, got {joint_rate:g}')
    if not values['publish_clock'] and float(values['time_scale']) != 1.0:
        raise UsageError(f'parameter time_scale: expected 1.0 without publish_clock, '
                         f'got {values["time_scale"]}')
    noise = noise_profile(values['noise_profile'], int(values['seed']), imu_rate)
    profile_name = str(values['imu_profile'])
    if profile_name not in IMU_PROFILES:
        raise ModelError(f'parameter imu_profile: expected one of {IMU_PROFILES}, '
                         f'got {profile_name!r}')
    errors = None if profile_name == 'none' else sensor_profile(profile_name,
                                                                int(values['seed']))
    if errors is not None:
        noise = ImuNoiseProfile.ideal()
    if values['vibration_accel_rms'] > 0.0:
        noise = replace(noise, vibration_accel_rms=float(values['vibration_accel_rms']),
                        vibration_frequency_hz=float(values['vibration_frequency_hz']))
    return MockArmConfig(
        model=model, gravity_reference=gravity_ref, initial_positions=initial_positions,
        imu_rate_hz=imu_rate, joint_state_rate_hz=joint_rate,
        imu_time_offset_s=float(values['imu_time_offset_s']), noise=noise,
        seed=int(values['seed']),
        encoder_resolution_rad=float(values['encoder_resolution_rad']),
        tracker_natural_frequency_hz=float(values['tracker_natural_frequency_hz']),
        tracker_damping=float(values['tracker_damping']),
        publish_clock=bool(values['publish_clock']), time_scale=float(values['time_scale']),
        tick_rate_hz=float(values['tick_rate_hz']), max_batch_s=float(values['max_batch_s']),
        start_time_s=float(values['start_time_s']),
        ground_truth_file=str(values['ground_truth_file']),
        stats_file=str(values['stats_file']), imu_frame=str(values['imu_frame']),
        reliable=bool(values['reliable']), queue_depth=int(values['queue_depth']),
        imu_topic=str(values['imu_topic']), joint_states_topic=str(values['joint_states_topic']),
        trajectory_topic=str(values['trajectory_topic']),
        fault_imu_stop_after_s=float(values['fault_imu_stop_after_s']),
        sensor_errors=errors)


# --- commands from messages --------------------------------------------------------------------

def trajectory_from_message(msg: Any, joint_names: Sequence[str], now_ns: int,
                            current: tuple[FloatArray, FloatArray, FloatArray]
                            ) -> CommandTrajectory:
    """
    Turn a ``JointTrajectory`` into a ``CommandTrajectory`` of all joints.

    Joints missing from the message hold their current command. ``header.stamp`` zero means
    start now; a start in the past skips the points already due. Motion from the current
    command state to the first point is interpolated, as joint_trajectory_controller does.

    Raises
    ------
    ValueError
        Unknown joint names, inconsistent point lengths, non-increasing times.

    """
    names = list(joint_names)
    index = []
    for name in msg.joint_names:
        if name not in names:
            raise ValueError(f'joint_names: expected names among {names}, got {name!r}')
        index.append(names.index(name))
    if len(set(index)) != len(index):
        raise ValueError(f'joint_names: expected unique names, got {list(msg.joint_names)}')
    if not msg.points:
        raise ValueError('points: expected at least one point, got none')
    stamp_ns = stamp_ns_from_time(msg.header.stamp)
    start_ns = now_ns if stamp_ns == 0 else stamp_ns
    q_now, qd_now, qdd_now = current
    count = len(msg.points)
    times = np.empty(count)
    positions = np.repeat(q_now[None], count, axis=0)
    has_velocity = all(len(p.velocities) for p in msg.points)
    has_acceleration = has_velocity and all(len(p.accelerations) for p in msg.points)
    velocities = np.zeros((count, len(names)))
    accelerations = np.zeros((count, len(names)))
    for k, point in enumerate(msg.points):
        times[k] = point.time_from_start.sec + point.time_from_start.nanosec * S_PER_NS
        if len(point.positions) != len(index):
            raise ValueError(f'points[{k}].positions: expected {len(index)} values, '
                             f'got {len(point.positions)}')
        positions[k, index] = np.asarray(point.positions, dtype=np.float64)
        if has_velocity:
            if len(point.velocities) != len(index):
                raise ValueError(f'points[{k}].velocities: expected {len(index)} values, '
                                 f'got {len(point.velocities)}')
            velocities[k, index] = np.asarray(point.velocities, dtype=np.float64)
        if has_acceleration:
            if len(point.accelerations) != len(index):
                raise ValueError(f'points[{k}].accelerations: expected {len(index)} values, '
                                 f'got {len(point.accelerations)}')
            accelerations[k, index] = np.asarray(point.accelerations, dtype=np.float64)
    if not np.all(np.isfinite(positions)) or not np.all(np.isfinite(velocities)) \
            or not np.all(np.isfinite(accelerations)):
        raise ValueError('points: expected finite positions/velocities/accelerations')
    elapsed = max(0.0, (now_ns - start_ns) * S_PER_NS)
    keep = times > elapsed + 1e-9
    if not keep.any():
        return CommandTrajectory.hold(now_ns, positions[-1])
    first = elapsed if times[keep][0] > elapsed else None
    times, positions = times[keep], positions[keep]
    velocities, accelerations = velocities[keep], accelerations[keep]
    if first is not None:
        times = np.concatenate([[first], times])
        positions = np.vstack([q_now[None], positions])
        velocities = np.vstack([qd_now[None], velocities])
        accelerations = np.vstack([qdd_now[None], accelerations])
    return CommandTrajectory(start_ns, times, positions,
                             velocities if has_velocity else None,
                             accelerations if has_acceleration else None)


def command_from_message(sim: ArmSimulator, msg: Any) -> CommandTrajectory:
    """
    Return the command a ``JointTrajectory`` gives ``sim`` now (joint_trajectory_controller).

    A zero ``header.stamp`` starts now; a start in the past starts from the current command
    state with the points already due skipped.

    Raises
    ------
    ValueError
        See ``trajectory_from_message``.

    """
    now = sim.now_ns
    stamp_ns = stamp_ns_from_time(msg.header.stamp)
    start = now if stamp_ns == 0 else max(stamp_ns, now)
    return trajectory_from_message(msg, sim.names, now, sim.command_state(start))


# --- the node ----------------------------------------------------------------------------------

class MockArmNode(Node):
    """ROS wrapper of ``ArmSimulator``: command subscription, sensor and clock publishers."""

    def __init__(self) -> None:
        """Declare parameters, build the simulator, start the wall-clock tick."""
        super().__init__(NODE_NAME)
        if self.get_parameter('use_sim_time').value:
            raise UsageError('parameter use_sim_time: expected false for mock_arm (it '
                             'owns /clock), got true')
        self.config = config_from_parameters(declare_parameters(self, PARAMETERS))
        cfg = self.config
        start_ns = (int(round(cfg.start_time_s * NS_PER_S)) if cfg.start_time_s > 0
                    else (time.time_ns() // 1_000_000) * 1_000_000)
        self.sim = ArmSimulator(cfg, start_ns)
        gyro_var, accel_var = cfg.noise.covariances(cfg.imu_rate_hz)
        self._imu_cdr = ImuBatchEncoder(cfg.imu_frame, np.diag(gyro_var), np.diag(accel_var))
        self._joint_cdr = JointStateBatchEncoder(cfg.model.names)
        qos = sensor_qos(cfg.queue_depth, reliable=cfg.reliable)
        self._imu_pub = self.create_publisher(Imu, cfg.imu_topic, qos)
        self._joint_pub = self.create_publisher(JointState, cfg.joint_states_topic, qos)
        self._clock_pub = (self.create_publisher(ClockMsg, '/clock', 10)
                           if cfg.publish_clock else None)
        self._truth_pub = self.create_publisher(String, '~/ground_truth', latched_qos())
        self.create_subscription(JointTrajectory, cfg.trajectory_topic, self._on_trajectory,
                                 command_qos())
        self.counts = {cfg.imu_topic: 0, cfg.joint_states_topic: 0}
        self._imu_stop_ns: int | None = None
        truth = dumps_calibration(cfg.model, {
            'source': 'mock_arm ground truth',
            'gravity_reference': [float(g) for g in cfg.gravity_reference]})
        self._truth_pub.publish(String(data=truth))
        if cfg.ground_truth_file:
            path = Path(cfg.ground_truth_file)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(truth, encoding='utf-8')
        self._wall_clock = Clock(clock_type=ClockType.STEADY_TIME)
        self._wall_start = time.monotonic()
        self._sim_start_ns = start_ns
        self._target_ns = start_ns
        self._last_stats = 0.0
        self._slow_warned = False
        self._publish_clock(start_ns)
        self.create_timer(1.0 / cfg.tick_rate_hz, self._tick, clock=self._wall_clock)
        self.get_logger().info(
            f'mock arm: {cfg.model.dof} joints {list(cfg.model.names)}, IMU '
            f'{cfg.imu_rate_hz:g} Hz ({cfg.noise.name}), joints '
            f'{cfg.joint_state_rate_hz:g} Hz, gravity_ref '
            f'{np.round(cfg.gravity_reference, 4).tolist()}, '
            + (f'/clock at {cfg.time_scale:g}x' if cfg.publish_clock else 'wall clock'))

    def _publish_clock(self, stamp_ns: int) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=time_from_stamp_ns(stamp_ns)))

    def _on_trajectory(self, msg: Any) -> None:
        stamp_ns = stamp_ns_from_time(msg.header.stamp)
        if stamp_ns and stamp_ns < self.sim.now_ns:
            self.get_logger().warning(
                f'trajectory starts {(self.sim.now_ns - stamp_ns) * S_PER_NS:.3f} s in the past: '
                'the points already due are skipped')
        try:
            trajectory = command_from_message(self.sim, msg)
        except (ValueError, ScrewCalibError) as err:
            self.get_logger().error(f'rejected trajectory: {err}')
            return
        self.sim.accept(trajectory)
        self.get_logger().debug(
            f'trajectory accepted: {trajectory.times_s.size} points, '
            f'{trajectory.times_s[-1]:.3f} s')
        fault_s = self.config.fault_imu_stop_after_s
        if fault_s > 0.0 and self._imu_stop_ns is None:
            self._imu_stop_ns = self.sim.now_ns + int(fault_s * NS_PER_S)
            self.get_logger().warning(f'fault injection: IMU stops in {fault_s:g} s')

    def _tick(self) -> None:
        cfg = self.config
        elapsed = time.monotonic() - self._wall_start
        wanted = self._sim_start_ns + int(elapsed * cfg.time_scale * NS_PER_S)
        limit = self._target_ns + int(cfg.max_batch_s * NS_PER_S)
        if wanted > limit:
            if not self._slow_warned and elapsed > 2.0:
                self.get_logger().warning(
                    f'cannot keep up with time_scale {cfg.time_scale:g}: simulated time '
                    'runs slower than asked')
                self._slow_warned = True
            # Drop the backlog instead of bursting: simulated time slows down.
            self._wall_start += (wanted - limit) / (cfg.time_scale * NS_PER_S)
        self._target_ns = min(wanted, limit)
        batch = self.sim.advance(self._target_ns)
        if batch is not None:
            keep = (slice(None) if self._imu_stop_ns is None
                    else batch.imu_stamp_ns < self._imu_stop_ns)
            stamps = batch.imu_stamp_ns[keep]
            for raw in self._imu_cdr.encode(stamps, batch.gyro[keep], batch.accel[keep]):
                self._imu_pub.publish(raw)
            self.counts[cfg.imu_topic] += stamps.size
            if batch.joint_stamp_ns.size:
                for raw in self._joint_cdr.encode(batch.joint_stamp_ns, batch.joint_positions,
                                                  batch.joint_velocities):
                    self._joint_pub.publish(raw)
                self.counts[cfg.joint_states_topic] += batch.joint_stamp_ns.size
            self._publish_clock(self.sim.now_ns)
        if cfg.stats_file and time.monotonic() - self._last_stats > 1.0:
            self.write_stats()

    def write_stats(self) -> None:
        """Write the published counts to ``stats_file`` (atomically)."""
        self._last_stats = time.monotonic()
        path = Path(self.config.stats_file)
        tmp = path.with_suffix(path.suffix + '.tmp')
        tmp.write_text(json.dumps({'published': self.counts,
                                   'sim_time_ns': self.sim.now_ns}), encoding='utf-8')
        tmp.replace(path)

    def destroy_node(self) -> None:
        """Write final counts, then destroy."""
        if getattr(self, 'config', None) is not None and self.config.stats_file:
            self.write_stats()
        super().destroy_node()


#: Exit codes of ``mock_arm`` (SIGINT/SIGTERM is its normal stop).
EXIT_CODES = (ExitCode.OK, ExitCode.USAGE, ExitCode.MODEL, ExitCode.OUTPUT, ExitCode.INTERNAL)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options (the ROS parameters are given with ``--ros-args``)."""
    return argparse.ArgumentParser(
        prog='mock_arm', formatter_class=HelpFormatter,
        description='Simulated arm with a tip IMU: follows JointTrajectory '
        f'commands on {TRAJECTORY_TOPIC}, publishes {JOINT_STATES_TOPIC}, {IMU_TOPIC}, '
        '/clock and ~/ground_truth. Parameters: config/mock_arm.yaml, override with '
        '--ros-args -p name:=value or --params-file.',
        epilog=exit_code_help(EXIT_CODES, {ExitCode.OK: 'stopped by SIGINT/SIGTERM',
                                           ExitCode.OUTPUT: 'ground_truth_file or stats_file'}))


def main(args: list[str] | None = None) -> int:
    """
    Entry point; ``args`` is the full argument vector including the program name.

    Returns
    -------
    int
        Exit code (``EXIT_CODES``, listed by ``--help``).

    """
    argv = list(sys.argv if args is None else args)
    parse_cli(build_parser(), argv)
    try:
        return run_node(MockArmNode, argv, CONFIG_FILE)
    except (ScrewCalibError, OSError) as err:
        print(f'mock_arm: error: {err}', file=sys.stderr)
        return exit_code_for(err)


if __name__ == '__main__':
    sys.exit(main())
