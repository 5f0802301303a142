"""
Sensor and arm error profiles from real datasheets: ideal, industrial, consumer, hobby.

Fixed errors (scale, cross-axis, triad rotation, biases, warm-up drift) are drawn per axis
uniformly within +-the datasheet tolerance from ``seed``; the random processes are drawn by the
simulation from its own seed. Sources:

- BMI088: Bosch BST-BMI088-DS001 (gyro sensitivity tolerance +-1 %, cross-axis 1 %, zero-rate
  offset +-1 deg/s, g-sensitivity 0.1 deg/s/g, noise 0.014 deg/s/sqrt(Hz); accelerometer
  zero-g offset +-20 mg, cross-axis 0.5 %, noise 175 ug/sqrt(Hz); 2000 deg/s, 24 g, 16 bit).
- ICM-42688-P: TDK DS-000347 (gyro noise 0.0028 deg/s/sqrt(Hz), accel 70 ug/sqrt(Hz),
  sensitivity tolerance +-0.5 %, cross-axis +-1.25 % gyro / +-1 % accel).
- MPU-6500: TDK PS-MPU-6500A-01 (sensitivity tolerance +-3 %, cross-axis +-2 %).
- MPU-6050: InvenSense PS-MPU-6000A-00 rev 3.4, tables 6.1-6.2 (sensitivity tolerance +-3 %,
  cross-axis +-2 %, initial ZRO +-20 deg/s, linear acceleration sensitivity 0.1 deg/s/g,
  rate noise 0.005 deg/s/sqrt(Hz); accelerometer calibration tolerance +-3 %, cross-axis
  +-2 %, zero-g +-50 mg (x, y) / +-80 mg (z), noise 400 ug/sqrt(Hz); DLPF 5-260 Hz).
- ADIS16470: Analog Devices data sheet rev C (rate noise 0.008 deg/s/sqrt(Hz), in-run bias
  stability 8 deg/h and 13 ug, factory-calibrated sensitivity, bias and axial alignment,
  2000 deg/s, 40 g). Xsens MTi-3 / MTi-630 data sheets give the same class (gyro noise
  0.007 deg/s/sqrt(Hz), accel 60-120 ug/sqrt(Hz), bias stability 8-10 deg/h).

Ideal is a perfect-geometry IMU that still has white noise and a constant bias (BMI088 figures,
as ``ImuNoiseProfile.bmi088``). Consumer is the uncalibrated-part tolerance of the BMI088 /
ICM-42688-P / MPU-6500 class at the levels of the project's method notes (scale and
cross-axis up to 1 %, gyro triad 0.5 deg off the accelerometer, internal low-pass 100 Hz gyro /
50 Hz accel, 300 ppm clock, 0.2 ms jitter).
Where a factory-calibrated data sheet gives no residual for a term (scale, cross-axis, triad
rotation, g-sensitivity after compensation), industrial uses a tenth of the consumer level.
Warm-up drift is the temperature coefficient over an assumed 5 K warm-up; clock figures of
the IMUs are not in their data sheets and are assumed (crystal 50 ppm, RC oscillator 300 ppm,
MPU-6050 internal oscillator 1000 ppm).
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from screw_calib.core.constants import STANDARD_GRAVITY
from screw_calib.core.errors import ShapeError
from screw_calib.core.sensors import ImuErrorModel
from screw_calib.core.simulation.arm_errors import ArmErrorModel

DEG = math.pi / 180.0
MICRO_G = 1e-6 * STANDARD_GRAVITY
MILLI_G = 1e-3 * STANDARD_GRAVITY
PROFILE_NAMES = ('ideal', 'industrial', 'consumer', 'hobby')


@dataclass(frozen=True)
class SensorProfile:
    """
    One named set of IMU and arm errors and the rates they come with.

    Attributes
    ----------
    name : str
        One of ``PROFILE_NAMES``.
    imu : ImuErrorModel
        IMU error terms.
    arm : ArmErrorModel
        Arm and encoder error terms.
    imu_rate_hz : float
        IMU output data rate [Hz].

    """

    name: str
    imu: ImuErrorModel
    arm: ArmErrorModel
    imu_rate_hz: float


def _uniform(rng: np.random.Generator, magnitude: float | np.ndarray) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, size=3) * magnitude


def _cross(rng: np.random.Generator, magnitude: float) -> np.ndarray:
    matrix = rng.uniform(-magnitude, magnitude, size=(3, 3))
    np.fill_diagonal(matrix, 0.0)
    return matrix


def _direction(rng: np.random.Generator, angle_rad: float) -> np.ndarray:
    vector = rng.standard_normal(3)
    return angle_rad * vector / np.linalg.norm(vector)


def _consumer_imu(seed: int | None, level: float = 1.0, name: str = 'consumer') -> ImuErrorModel:
    """BMI088 / ICM-42688-P / MPU-6500-class uncalibrated part, errors scaled by ``level``."""
    rng = np.random.default_rng(seed)
    return ImuErrorModel(
        gyro_scale=_uniform(rng, 0.01 * level), accel_scale=_uniform(rng, 0.01 * level),
        gyro_cross_axis=_cross(rng, 0.01 * level), accel_cross_axis=_cross(rng, 0.01 * level),
        gyro_triad_rotation_rad=_direction(rng, 0.5 * DEG * level),
        gyro_g_sensitivity=_cross(rng, 0.0) + np.diag(
            _uniform(rng, 0.1 * DEG / STANDARD_GRAVITY * level)),
        gyro_bias=_uniform(rng, 1.0 * DEG), accel_bias=_uniform(rng, 20.0 * MILLI_G),
        # BMI088 TCO: 0.015 deg/s/K gyro, 0.2 mg/K accelerometer, over 5 K.
        gyro_warmup_drift=_uniform(rng, 0.075 * DEG), accel_warmup_drift=_uniform(
            rng, 1.0 * MILLI_G),
        warmup_time_constant_s=60.0,
        # Random walks that reach about the bias stability (2 deg/h, 40 ug) in 100 s.
        gyro_bias_random_walk=1e-6, accel_bias_random_walk=4e-5,
        gyro_noise_density=0.014 * DEG, accel_noise_density=175.0 * MICRO_G,
        gyro_lowpass_hz=100.0, accel_lowpass_hz=50.0,
        gyro_range=2000.0 * DEG, accel_range=24.0 * STANDARD_GRAVITY,
        gyro_resolution=2000.0 * DEG / 2 ** 15, accel_resolution=24.0 * STANDARD_GRAVITY / 2 ** 15,
        clock_rate_error_ppm=300.0, stamp_jitter_s=0.2e-3, name=name)


def _industrial_imu(seed: int | None) -> ImuErrorModel:
    """ADIS16470 / Xsens MTi class: factory calibrated, a tenth of consumer axis errors."""
    base = _consumer_imu(seed, level=0.1, name='industrial')
    rng = np.random.default_rng(None if seed is None else seed + 1)
    return ImuErrorModel(
        gyro_scale=base.gyro_scale, accel_scale=base.accel_scale,
        gyro_cross_axis=base.gyro_cross_axis, accel_cross_axis=base.accel_cross_axis,
        gyro_triad_rotation_rad=base.gyro_triad_rotation_rad,
        gyro_g_sensitivity=base.gyro_g_sensitivity,
        # Calibrated bias: a few times the in-run stability (8 deg/h, 13 ug).
        gyro_bias=_uniform(rng, 0.01 * DEG), accel_bias=_uniform(rng, 0.5 * MILLI_G),
        gyro_warmup_drift=_uniform(rng, 0.005 * DEG), accel_warmup_drift=_uniform(
            rng, 0.1 * MILLI_G),
        gyro_bias_random_walk=2e-7, accel_bias_random_walk=5e-6,
        gyro_noise_density=0.008 * DEG, accel_noise_density=63.0 * MICRO_G,
        gyro_lowpass_hz=550.0, accel_lowpass_hz=550.0,
        gyro_range=2000.0 * DEG, accel_range=40.0 * STANDARD_GRAVITY,
        clock_rate_error_ppm=50.0, stamp_jitter_s=0.05e-3, name='industrial')


def _hobby_imu(seed: int | None) -> ImuErrorModel:
    """MPU-6050 on a breakout board over a wireless link at 100 Hz (PS-MPU-6000A-00)."""
    rng = np.random.default_rng(seed)
    return ImuErrorModel(
        gyro_scale=_uniform(rng, 0.03), accel_scale=_uniform(rng, 0.03),
        gyro_cross_axis=_cross(rng, 0.02), accel_cross_axis=_cross(rng, 0.02),
        gyro_triad_rotation_rad=_direction(rng, 1.0 * DEG),
        gyro_g_sensitivity=np.diag(_uniform(rng, 0.1 * DEG / STANDARD_GRAVITY)),
        gyro_bias=_uniform(rng, 20.0 * DEG),
        accel_bias=_uniform(rng, np.array([50.0, 50.0, 80.0]) * MILLI_G),
        gyro_warmup_drift=_uniform(rng, 0.5 * DEG), accel_warmup_drift=_uniform(
            rng, 5.0 * MILLI_G),
        warmup_time_constant_s=60.0,
        gyro_bias_random_walk=5e-6, accel_bias_random_walk=1e-4,
        gyro_noise_density=0.005 * DEG, accel_noise_density=400.0 * MICRO_G,
        # DLPF_CFG = 3: 42 Hz gyro, 44 Hz accelerometer.
        gyro_lowpass_hz=42.0, accel_lowpass_hz=44.0,
        gyro_range=2000.0 * DEG, accel_range=16.0 * STANDARD_GRAVITY,
        gyro_resolution=2000.0 * DEG / 2 ** 15, accel_resolution=16.0 * STANDARD_GRAVITY / 2 ** 15,
        clock_rate_error_ppm=1000.0, stamp_jitter_s=3e-3, drop_fraction=0.005,
        nan_fraction=0.0005, name='hobby')


def sensor_profile(name: str, seed: int | None = 0) -> SensorProfile:
    """
    Return the named profile with its fixed errors drawn from ``seed``.

    Parameters
    ----------
    name : str
        One of ``PROFILE_NAMES``.
    seed : int or None
        Seed of the per-axis draws.

    Raises
    ------
    ShapeError
        If the name is unknown.

    """
    if name == 'ideal':
        # The simulator's plain IMU: BMI088 white noise and constant bias, nothing else.
        rng = np.random.default_rng(seed)
        imu = ImuErrorModel(gyro_noise_density=0.014 * DEG, accel_noise_density=175.0 * MICRO_G,
                            gyro_bias=_uniform(rng, 0.5 * DEG), accel_bias=_uniform(rng, 0.15),
                            name='ideal')
        return SensorProfile('ideal', imu, ArmErrorModel(), 1000.0)
    if name == 'industrial':
        return SensorProfile('industrial', _industrial_imu(seed), ArmErrorModel(), 1000.0)
    if name == 'consumer':
        return SensorProfile('consumer', _consumer_imu(seed), ArmErrorModel(), 1000.0)
    if name == 'hobby':
        # Hobby servos: 0.5 deg gear play, a 100 Hz position loop, JointState at 50 Hz.
        arm = ArmErrorModel(backlash_rad=0.5 * DEG, compliance_rad_per_nm=2e-3,
                            controller_rate_hz=100.0, joint_rate_hz=50.0,
                            joint_stamp_jitter_s=2e-3, name='hobby')
        return SensorProfile('hobby', _hobby_imu(seed), arm, 100.0)
    raise ShapeError(f'name: expected one of {PROFILE_NAMES}, got {name!r}')


#: Arm terms at a typical industrial-arm magnitude (one row each in the error budget):
#: harmonic-drive lost motion 1 arcmin, 1e-4 rad/(N m) under a 1 kg tip, a 125 Hz position
#: loop, JointState at 50 Hz with 1 ms jitter.
ARM_TERM_MAGNITUDES = ArmErrorModel(
    backlash_rad=DEG / 60.0, compliance_rad_per_nm=1e-4, tip_mass_kg=1.0,
    controller_rate_hz=125.0, joint_rate_hz=50.0, joint_stamp_jitter_s=1e-3, name='arm')
