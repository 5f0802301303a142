"""Commander settings: the ROS parameters and the frozen ``CommanderConfig`` they make."""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from screw_calib.core.errors import PlanningError, UsageError
from screw_calib.core.planning import ArcProtocol, JointLimits, VerificationProtocol
from screw_calib.nodes.ros import IMU_TOPIC, JOINT_STATES_TOPIC, ParameterSpec, TRAJECTORY_TOPIC

DEG = math.pi / 180.0

PARAMETERS = (
    ParameterSpec('joints', [], 'Joints to calibrate, base first (empty: all, in JointState '
                  'order).', array_type='string'),
    ParameterSpec('home', [], 'Home positions [rad] (empty: current position at start).'),
    ParameterSpec('sweep_deg', 15.0, 'Arc amplitude [deg].', 0.1, 180.0),
    ParameterSpec('repeats', 6, 'Arcs per speed.', 1, 1000),
    ParameterSpec('periods_s', [1.0, 2.5], 'Out-and-back arc durations, one per speed [s].',
                  0.01, 1000.0),
    ParameterSpec('rest_s', 0.5, 'Rest at home between arcs [s].', 0.0, 1000.0),
    ParameterSpec('hold_s', 0.2, 'Hold at the arc extreme [s].', 0.0, 1000.0),
    ParameterSpec('settle_s', 1.0, 'Rest before the first and after the last arc [s].',
                  0.0, 1000.0),
    ParameterSpec('alternate', True, 'Alternate arc direction.'),
    ParameterSpec('profile', 'minimum_jerk', 'Arc profile: minimum_jerk or trapezoid.'),
    ParameterSpec('verification', True, 'After the arcs, drive the verification motion: '
                  'multi-joint moves through poses away from home, with holds (it checks the '
                  'model and shows the chain order).'),
    ParameterSpec('verification_moves', 4, 'Poses of the verification motion (one more move '
                  'returns home).', 1, 100),
    ParameterSpec('verification_amplitude_deg', 20.0, 'Offset of every joint from home at '
                  'each verification pose [deg] (less, or the other way, near a limit).',
                  0.1, 90.0),
    ParameterSpec('verification_move_s', 2.0, 'Shortest duration of each verification move '
                  '[s] (longer where the velocity/acceleration limits need it).', 0.1, 100.0),
    ParameterSpec('verification_hold_s', 1.0, 'Hold at each verification pose [s].',
                  0.05, 100.0),
    ParameterSpec('limits_lower', [], 'Lower position limits per joint [rad] (empty: none).'),
    ParameterSpec('limits_upper', [], 'Upper position limits per joint [rad] (empty: none).'),
    ParameterSpec('max_velocity', [], 'Velocity limits per joint [rad/s] (empty: none).'),
    ParameterSpec('max_acceleration', [], 'Acceleration limits per joint [rad/s^2] '
                  '(empty: none).'),
    ParameterSpec('limit_margin', 0.05,
                  "Fraction of the velocity/acceleration limits kept free for the servo's "
                  'tracking overshoot: plans must stay within (1 - margin) x limit.', 0.0, 0.9),
    ParameterSpec('joint_states_timeout_s', 10.0,
                  'Wall time to wait for the first JointState [s].', 0.1, 3600.0),
    ParameterSpec('watchdog_timeout_s', 2.0,
                  'Abort when no JointState/IMU message arrives for this long [s, wall].',
                  0.01, 3600.0),
    ParameterSpec('watch_imu', True, 'Also abort when the IMU stops.'),
    ParameterSpec('tracking_error_limit_rad', 0.05,
                  'Abort when a joint is further than this from the plan [rad].', 1e-6, 10.0),
    ParameterSpec('waypoint_rate_hz', 50.0, 'Trajectory point rate [Hz].', 1.0, 10000.0),
    ParameterSpec('start_lead_s', 0.2, 'Delay between sending and starting a window [s].',
                  0.0, 60.0),
    ParameterSpec('dry_run', False, 'Print the planned motion and move nothing.'),
    ParameterSpec('imu_pass', False, 'Run the IMU intrinsics pass (holds in spread '
                  'orientations, one large rotation) before the arcs, when the limits allow.'),
    ParameterSpec('imu_pass_orientations', 14, 'Held orientations of the IMU pass.', 10, 100),
    ParameterSpec('imu_pass_hold_s', 1.2, 'Hold at each orientation of the IMU pass [s].',
                  0.3, 10.0),
    ParameterSpec('imu_pass_max_s', 60.0, 'Longest IMU pass [s]: fewer orientations beyond.',
                  5.0, 600.0),
    ParameterSpec('imu_topic', IMU_TOPIC, 'IMU topic watched by the watchdog.'),
    ParameterSpec('joint_states_topic', JOINT_STATES_TOPIC, 'JointState topic.'),
    ParameterSpec('trajectory_topic', TRAJECTORY_TOPIC, 'JointTrajectory command topic.'),
)


@dataclass(frozen=True)
class CommanderConfig:
    """Frozen commander settings (from ROS parameters or built directly)."""

    protocol: ArcProtocol
    joints: tuple[str, ...] = ()
    verification: VerificationProtocol | None = VerificationProtocol()
    home: tuple[float, ...] = ()
    limits_lower: tuple[float, ...] = ()
    limits_upper: tuple[float, ...] = ()
    max_velocity: tuple[float, ...] = ()
    max_acceleration: tuple[float, ...] = ()
    limit_margin: float = 0.05
    joint_states_timeout_s: float = 10.0
    watchdog_timeout_s: float = 2.0
    watch_imu: bool = True
    tracking_error_limit_rad: float = 0.05
    waypoint_rate_hz: float = 50.0
    start_lead_s: float = 0.2
    dry_run: bool = False
    imu_pass: bool = False
    imu_pass_orientations: int = 14
    imu_pass_hold_s: float = 1.2
    imu_pass_max_s: float = 60.0
    imu_topic: str = IMU_TOPIC
    joint_states_topic: str = JOINT_STATES_TOPIC
    trajectory_topic: str = TRAJECTORY_TOPIC

    def limits(self, n: int) -> JointLimits | None:
        """
        ``JointLimits`` for ``n`` joints (missing entries unlimited), or None when none given.

        Raises
        ------
        PlanningError
            If a limit list has a length other than 0 or ``n``.

        """
        lists = {'limits_lower': self.limits_lower, 'limits_upper': self.limits_upper,
                 'max_velocity': self.max_velocity, 'max_acceleration': self.max_acceleration}
        if not any(lists.values()):
            return None
        fill = {'limits_lower': -math.inf, 'limits_upper': math.inf,
                'max_velocity': math.inf, 'max_acceleration': math.inf}
        arrays = {}
        for name, values in lists.items():
            if values and len(values) != n:
                raise PlanningError(f'parameter {name}: expected {n} values (one per joint in '
                                    f'joints), got {len(values)}')
            arrays[name] = np.array(values, dtype=float) if values else np.full(n, fill[name])
        return JointLimits(arrays['limits_lower'], arrays['limits_upper'],
                           arrays['max_velocity'], arrays['max_acceleration'])


def config_from_parameters(values: dict[str, Any]) -> CommanderConfig:
    """
    Freeze parameter values into a ``CommanderConfig``.

    Raises
    ------
    UsageError
        Bad protocol values (message names the parameter).

    """
    try:
        protocol = ArcProtocol(sweep_rad=float(values['sweep_deg']) * DEG,
                               repeats=int(values['repeats']),
                               periods_s=tuple(float(p) for p in values['periods_s']),
                               rest_s=float(values['rest_s']), hold_s=float(values['hold_s']),
                               settle_s=float(values['settle_s']),
                               alternate=bool(values['alternate']),
                               profile=str(values['profile']))
        verification = VerificationProtocol(
            moves=int(values['verification_moves']),
            amplitude_rad=float(values['verification_amplitude_deg']) * DEG,
            move_s=float(values['verification_move_s']),
            hold_s=float(values['verification_hold_s'])) if bool(values['verification']) \
            else None
    except PlanningError as err:
        raise UsageError(str(err)) from err
    floats = {name: tuple(float(v) for v in values[name])
              for name in ('home', 'limits_lower', 'limits_upper', 'max_velocity',
                           'max_acceleration')}
    return CommanderConfig(
        protocol=protocol, joints=tuple(str(j) for j in values['joints'] if str(j)),
        verification=verification,
        limit_margin=float(values['limit_margin']),
        joint_states_timeout_s=float(values['joint_states_timeout_s']),
        watchdog_timeout_s=float(values['watchdog_timeout_s']),
        watch_imu=bool(values['watch_imu']),
        tracking_error_limit_rad=float(values['tracking_error_limit_rad']),
        waypoint_rate_hz=float(values['waypoint_rate_hz']),
        start_lead_s=float(values['start_lead_s']), dry_run=bool(values['dry_run']),
        imu_pass=bool(values['imu_pass']),
        imu_pass_orientations=int(values['imu_pass_orientations']),
        imu_pass_hold_s=float(values['imu_pass_hold_s']),
        imu_pass_max_s=float(values['imu_pass_max_s']),
        imu_topic=str(values['imu_topic']),
        joint_states_topic=str(values['joint_states_topic']),
        trajectory_topic=str(values['trajectory_topic']), **floats)
