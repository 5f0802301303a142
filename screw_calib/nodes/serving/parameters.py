"""The identifier node's ROS parameters, and the live detector's settings made from them."""

from __future__ import annotations

import math
from typing import Any

from screw_calib.core.constants import GRAVITY_MODES
from screw_calib.core.live import LiveConfig
from screw_calib.nodes.ros import ParameterSpec

#: Parameters (config/identifier.yaml holds the same defaults; a test checks they agree).
PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('calibration_file', '',
                  'Calibration YAML to serve (screw_calib schema v1); empty: no file (a model '
                  'given in-process, or live identification from scratch).'),
    ParameterSpec('imu_calibration_file', '',
                  'Calibration YAML whose IMU calibration (imu.calibration, from an IMU pass) '
                  'the live identification applies to every window; empty: none.'),
    ParameterSpec('publish_jacobian', False,
                  'Also publish the Jacobian on ~/jacobian for every JointState.'),
    ParameterSpec('jacobian_frame', 'space',
                  "Jacobian kind: 'space' (tip twist in the reference frame) or 'body' (tip "
                  'twist in the IMU frame).', choices=('space', 'body')),
    ParameterSpec('reliable_input', False,
                  'Subscribe with reliable keep-all QoS instead of sensor-data QoS (lossless '
                  'bag replay; replay --rate 0 paces on acknowledgements).'),
    ParameterSpec('missing_joint_warn_period_s', 5.0,
                  'Period of the throttled warning about unusable JointStates [s].', 0.1, 3600.0),
    ParameterSpec('joints', '',
                  'Chain order for live identification from scratch, comma-separated, base '
                  "first; '': the names of the first JointState, in its order."),
    ParameterSpec('reference_frame', 'imu_home',
                  'Reference frame of a model identified from scratch.'),
    ParameterSpec('imu_frame', '',
                  "IMU frame of a model identified from scratch; '': the Imu frame_id."),
    ParameterSpec('live_identification', False,
                  'Subscribe to imu/data_raw too and identify joints from completed '
                  'single-joint arc groups as they happen.'),
    ParameterSpec('live.buffer_s', 120.0,
                  'History kept in the ring buffers [s]; longer groups are skipped.', 1.0, 3600.0),
    ParameterSpec('live.imu_rate_max_hz', 2500.0,
                  'Highest IMU rate expected; sizes the IMU ring [Hz].', 1.0, 20000.0),
    ParameterSpec('live.joint_rate_max_hz', 1200.0,
                  'Highest JointState rate expected; sizes the joint ring [Hz].', 1.0, 20000.0),
    ParameterSpec('live.motion_threshold_deg', 0.5,
                  'A joint farther than this from the rest pose is moving [deg].', 0.001, 20.0),
    ParameterSpec('live.settle_s', 0.5,
                  'All joints still this long makes a rest pose [s].', 0.0, 60.0),
    ParameterSpec('live.group_end_rest_s', 1.5,
                  'The moving joint back at rest this long completes its group [s]; choose it '
                  'longer than the rests between the arcs of one joint.', 0.01, 60.0),
    ParameterSpec('live.pre_rest_s', 1.0,
                  'Rest kept in the window before the first motion of a group [s].', 0.0, 60.0),
    ParameterSpec('live.min_end_rest_s', 0.3,
                  'Least rest after the motion that still completes a group when another joint '
                  'starts moving or the data end [s].', 0.0, 60.0),
    ParameterSpec('live.min_arcs', 2, 'Fewest arcs a group needs.', 1, 1000),
    ParameterSpec('live.min_sweep_deg', 5.0,
                  'Smallest largest-excursion a group needs [deg].', 0.0, 180.0),
    ParameterSpec('live.home_tolerance_deg', 0.5,
                  'A rest pose within this of home (every joint) counts as home [deg].',
                  0.001, 20.0),
    ParameterSpec('live.imu_wait_s', 30.0,
                  'How far joint stamps may run past a group end while its IMU samples are '
                  'awaited [s].', 0.0, 60.0),
    ParameterSpec('live.idle_flush_s', 1.0,
                  'No Imu or JointState for this long (wall time) ends the data: a group whose '
                  'joint is back at rest is completed [s].', 0.05, 3600.0),
    ParameterSpec('live.gravity', 'auto',
                  "Engine gravity model: 'auto', 'on' or 'off' (microgravity).",
                  choices=GRAVITY_MODES),
    ParameterSpec('live.engine_process', True,
                  'Run the identification engine in a child process (tip poses never wait on '
                  'it; its memory is its own); false: in a thread of this process.'),
    ParameterSpec('live.engine_timeout_s', 120.0,
                  'Longest wait for one identification; the worker is then killed and '
                  'restarted [s].', 1.0, 3600.0),
    ParameterSpec('live.engine_niceness', 10,
                  'Niceness added to the engine process, so serving keeps the CPU it needs.',
                  0, 19),
    ParameterSpec('live.output_file', '',
                  'Write the live-updated calibration YAML here after every update; empty: do '
                  'not write.'),
)


def live_config(params: dict[str, Any], chain: tuple[str, ...],
                home: tuple[float, ...] | None) -> LiveConfig:
    """``LiveConfig`` of the ``live.*`` parameters for ``chain`` (``home`` None: detect it)."""
    p = params
    return LiveConfig(
            joint_names=chain, buffer_s=p['live.buffer_s'],
            imu_rate_max_hz=p['live.imu_rate_max_hz'],
            joint_rate_max_hz=p['live.joint_rate_max_hz'],
            motion_threshold_rad=math.radians(p['live.motion_threshold_deg']),
            settle_s=p['live.settle_s'], group_end_rest_s=p['live.group_end_rest_s'],
            pre_rest_s=p['live.pre_rest_s'], min_end_rest_s=p['live.min_end_rest_s'],
            min_arcs=p['live.min_arcs'],
            min_sweep_rad=math.radians(p['live.min_sweep_deg']), home=home,
            home_tolerance_rad=math.radians(p['live.home_tolerance_deg']),
            imu_wait_s=p['live.imu_wait_s'])
