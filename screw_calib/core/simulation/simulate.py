"""
Simulated calibration recordings: IMU and encoders of an arm running a plan.

Noise convention
----------------
A noise density ``N`` (gyro [rad/s/sqrt(Hz)], accelerometer [m/s^2/sqrt(Hz)]) becomes white
noise of per-sample standard deviation ``N * sqrt(rate_hz)`` at a sample rate ``rate_hz``. This
is the continuous-time (two-sided spectral density) convention of Kalibr and most IMU noise
models: ``sigma_d = N / sqrt(dt)``. A datasheet density measured one-sided over the Nyquist
band would give ``N * sqrt(rate_hz / 2)``; the chosen convention is therefore the more
pessimistic one by ``sqrt(2)``.

Time convention
---------------
Plan time 0 is ``SimulationConfig.start_stamp_ns``. IMU sample ``k`` is taken at true time
``k / imu_rate_hz`` and stamped ``start + k / imu_rate_hz + imu_lag_s``; encoder sample ``m``
is taken and stamped at ``start + m / joint_rate_hz``. Both streams cover ``[0, duration_s]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.constants import NS_PER_S, STANDARD_GRAVITY
from screw_calib.core.errors import ModelError, ShapeError
from screw_calib.core.kinematics import ArmModel, as_nonnegative, as_vector, FloatArray
from screw_calib.core.planning import (
    CalibrationPlan, ImuPassPlan, PlanSequence, PosedArcsPlan, VerificationPlan)
from screw_calib.core.recording import Recording
from screw_calib.core.sensors import ideal_imu, ImuErrorModel
from screw_calib.core.simulation.arm_errors import ArmErrorModel
from screw_calib.core.simulation.joint_tracker import SecondOrderJointTracker

DEG = math.pi / 180.0
#: Default smallest rate a tracker is stepped at [Hz] (``SimulationConfig.tracker_rate_hz``).
TRACKER_RATE_HZ = 4000.0
#: Tracker steps per block (bounds the memory of the fine grid).
TRACKER_BLOCK_STEPS = 65536
MICRO_G = 1e-6 * STANDARD_GRAVITY
MILLI_G = 1e-3 * STANDARD_GRAVITY


def _uniform_bias(rng: np.random.Generator, magnitude: float) -> FloatArray:
    """Per-axis bias drawn uniformly in ``[-magnitude, magnitude]``, shape (3,)."""
    return rng.uniform(-magnitude, magnitude, size=3)


@dataclass(frozen=True)
class ImuNoiseProfile:
    """
    IMU error model: white noise, constant bias, saturation and optional motor vibration.

    Attributes
    ----------
    gyro_noise_density : float
        [rad/s/sqrt(Hz)]; per-sample std ``density * sqrt(rate_hz)`` (module docstring).
    accel_noise_density : float
        [m/s^2/sqrt(Hz)].
    gyro_bias : numpy.ndarray, shape (3,)
        Constant gyro offset [rad/s].
    accel_bias : numpy.ndarray, shape (3,)
        Constant accelerometer offset [m/s^2].
    gyro_range : float
        Saturation [rad/s] (outputs clipped to +-range; inf = none).
    accel_range : float
        Saturation [m/s^2].
    vibration_accel_rms : float
        RMS per axis of a sinusoidal accelerometer vibration [m/s^2] (0 = none), random
        phase per axis.
    vibration_frequency_hz : float
        Vibration frequency [Hz].
    name : str
        Label for reports.

    """

    gyro_noise_density: float = 0.0
    accel_noise_density: float = 0.0
    gyro_bias: FloatArray = field(default_factory=lambda: np.zeros(3))
    accel_bias: FloatArray = field(default_factory=lambda: np.zeros(3))
    gyro_range: float = math.inf
    accel_range: float = math.inf
    vibration_accel_rms: float = 0.0
    vibration_frequency_hz: float = 50.0
    name: str = 'custom'

    def __post_init__(self) -> None:
        """Validate and freeze the fields."""
        for label in ('gyro_noise_density', 'accel_noise_density', 'vibration_accel_rms',
                      'vibration_frequency_hz'):
            object.__setattr__(self, label, as_nonnegative(getattr(self, label),
                                                           f'ImuNoiseProfile.{label}'))
        for label in ('gyro_range', 'accel_range'):
            value = getattr(self, label)
            try:
                number = float(value)
            except (TypeError, ValueError) as err:
                raise ShapeError(f'ImuNoiseProfile.{label}: expected a number > 0, '
                                 f'got {value!r}') from err
            if not number > 0.0:
                raise ShapeError(f'ImuNoiseProfile.{label}: expected a number > 0, '
                                 f'got {value!r}')
            object.__setattr__(self, label, number)
        for label in ('gyro_bias', 'accel_bias'):
            vector = as_vector(getattr(self, label), 3, f'ImuNoiseProfile.{label}')
            vector.setflags(write=False)
            object.__setattr__(self, label, vector)

    @classmethod
    def ideal(cls) -> 'ImuNoiseProfile':
        """Return a perfect IMU: no noise, no bias, no saturation."""
        return cls(name='ideal')

    @classmethod
    def bmi088(cls, seed: int | None = 0) -> 'ImuNoiseProfile':
        """
        Bosch BMI088-class IMU (datasheet figures).

        Gyro 0.014 deg/s/sqrt(Hz), accelerometer 175 ug/sqrt(Hz), biases uniform per axis up to
        0.5 deg/s and 0.15 m/s^2 (drawn from ``seed``), ranges 2000 deg/s and 24 g.

        """
        rng = np.random.default_rng(seed)
        return cls(gyro_noise_density=0.014 * DEG, accel_noise_density=175.0 * MICRO_G,
                   gyro_bias=_uniform_bias(rng, 0.5 * DEG),
                   accel_bias=_uniform_bias(rng, 0.15),
                   gyro_range=2000.0 * DEG, accel_range=24.0 * STANDARD_GRAVITY, name='bmi088')

    @classmethod
    def icm42688(cls, seed: int | None = 0) -> 'ImuNoiseProfile':
        """
        TDK ICM-42688-P-class IMU (datasheet figures).

        Gyro 0.0028 deg/s/sqrt(Hz), accelerometer 70 ug/sqrt(Hz), biases uniform per axis up to
        0.5 deg/s (gyro zero-rate offset) and 20 mg (accelerometer zero-g offset), ranges
        2000 deg/s and 16 g.

        """
        rng = np.random.default_rng(seed)
        return cls(gyro_noise_density=0.0028 * DEG, accel_noise_density=70.0 * MICRO_G,
                   gyro_bias=_uniform_bias(rng, 0.5 * DEG),
                   accel_bias=_uniform_bias(rng, 20.0 * MILLI_G),
                   gyro_range=2000.0 * DEG, accel_range=16.0 * STANDARD_GRAVITY,
                   name='icm42688')

    @classmethod
    def nimu(cls, seed: int | None = 0, rate_hz: float = 1000.0) -> 'ImuNoiseProfile':
        """
        Memsense nIMU as in thesis table 6.1 (the thesis hardware).

        The table gives gyro noise 0.35-0.95 deg/s, offset up to +-1.5 deg/s, accelerometer
        noise 6-8 mg, offset up to +-30 mg. The noise figures are read as per-sample standard
        deviations at ``rate_hz`` (the upper ends, 0.95 deg/s and 8 mg, are used) and turned
        into densities ``std / sqrt(rate_hz)``, so that ``apply`` at ``rate_hz`` reproduces
        them. Biases are drawn uniformly per axis up to the offsets. Ranges are not in the
        table; 300 deg/s and 5 g are assumed.

        """
        rate = as_nonnegative(rate_hz, 'rate_hz')
        if rate == 0.0:
            raise ShapeError(f'rate_hz: expected a number > 0, got {rate_hz!r}')
        rng = np.random.default_rng(seed)
        root = math.sqrt(rate)
        return cls(gyro_noise_density=0.95 * DEG / root,
                   accel_noise_density=8.0 * MILLI_G / root,
                   gyro_bias=_uniform_bias(rng, 1.5 * DEG),
                   accel_bias=_uniform_bias(rng, 30.0 * MILLI_G),
                   gyro_range=300.0 * DEG, accel_range=5.0 * STANDARD_GRAVITY, name='nimu')

    def noise_std(self, rate_hz: float) -> tuple[float, float]:
        """Per-sample white-noise standard deviations (gyro [rad/s], accel [m/s^2]) at a rate."""
        root = math.sqrt(_positive_rate(rate_hz))
        return self.gyro_noise_density * root, self.accel_noise_density * root

    def covariances(self, rate_hz: float) -> tuple[FloatArray, FloatArray]:
        """
        Per-axis variances for ``sensor_msgs/Imu`` covariance diagonals.

        Parameters
        ----------
        rate_hz : float
            Sample rate [Hz].

        Returns
        -------
        gyro_var : numpy.ndarray, shape (3,)
            [(rad/s)^2]: white-noise variance.
        accel_var : numpy.ndarray, shape (3,)
            [(m/s^2)^2]: white-noise variance plus the vibration variance ``rms^2``.

        """
        gyro_std, accel_std = self.noise_std(rate_hz)
        gyro_var = np.full(3, gyro_std ** 2)
        accel_var = np.full(3, accel_std ** 2 + self.vibration_accel_rms ** 2)
        return gyro_var, accel_var

    def apply(self, gyro: ArrayLike, accel: ArrayLike, rate_hz: float,
              rng: np.random.Generator, first_sample: int = 0,
              vibration_phase_rad: ArrayLike | None = None) -> tuple[FloatArray, FloatArray]:
        """
        Corrupt ideal IMU samples: add white noise, bias and vibration, then saturate.

        Parameters
        ----------
        gyro, accel : array_like, shape (N, 3)
            Ideal angular rate [rad/s] and specific force [m/s^2] at uniform ``rate_hz``.
        rate_hz : float
            Sample rate [Hz] (sets the noise std and the vibration phase per sample).
        rng : numpy.random.Generator
            Source of the noise.
        first_sample : int
            Index of the first row in the stream (vibration time ``k / rate_hz``); lets a
            streaming caller apply the profile chunk by chunk with a continuous vibration.
        vibration_phase_rad : array_like, shape (3,), optional
            Per-axis vibration phase [rad]; default drawn from ``rng`` (only when vibration is
            on). Pass the same phases for every chunk of one stream.

        Returns
        -------
        gyro, accel : numpy.ndarray, shape (N, 3)
            Measured values (new arrays).

        """
        gyro = np.array(gyro, dtype=np.float64)
        accel = np.array(accel, dtype=np.float64)
        if gyro.ndim != 2 or gyro.shape[1] != 3 or accel.shape != gyro.shape:
            raise ShapeError(f'gyro, accel: expected two arrays of shape (N, 3), got '
                             f'{gyro.shape} and {accel.shape}')
        gyro_std, accel_std = self.noise_std(rate_hz)
        count = gyro.shape[0]
        if gyro_std > 0.0:
            gyro += rng.standard_normal((count, 3)) * gyro_std
        if accel_std > 0.0:
            accel += rng.standard_normal((count, 3)) * accel_std
        if self.vibration_accel_rms > 0.0:
            if vibration_phase_rad is None:
                phase = rng.uniform(0.0, 2.0 * math.pi, size=3)
            else:
                phase = as_vector(vibration_phase_rad, 3, 'vibration_phase_rad')
            index = np.arange(int(first_sample), int(first_sample) + count)
            angle = 2.0 * math.pi * self.vibration_frequency_hz * index / rate_hz
            accel += math.sqrt(2.0) * self.vibration_accel_rms * np.sin(
                angle[:, None] + phase[None, :])
        gyro += self.gyro_bias
        accel += self.accel_bias
        np.clip(gyro, -self.gyro_range, self.gyro_range, out=gyro)
        np.clip(accel, -self.accel_range, self.accel_range, out=accel)
        return gyro, accel


def _positive_rate(rate_hz: float, name: str = 'rate_hz') -> float:
    """Return ``rate_hz`` as a float, raising ``ShapeError`` unless finite and > 0."""
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError) as err:
        raise ShapeError(f'{name}: expected a number > 0, got {rate_hz!r}') from err
    if not (math.isfinite(rate) and rate > 0.0):
        raise ShapeError(f'{name}: expected a finite number > 0, got {rate_hz!r}')
    return rate


@dataclass(frozen=True)
class SimulationConfig:
    """
    Sampling of a simulated recording.

    Attributes
    ----------
    imu_rate_hz : float
        IMU sample rate [Hz].
    joint_rate_hz : float
        Encoder (``joint_states``) sample rate [Hz].
    encoder_resolution_rad : float
        Encoder quantisation step [rad] (positions rounded to multiples of it); 0 = none.
    imu_lag_s : float
        IMU stamps are later than the true sample time by this amount [s] (a constant
        IMU-versus-encoder clock offset; may be negative).
    start_stamp_ns : int
        Stamp of plan time 0 [ns].
    seed : int or None
        Seed of the noise generator.
    imu_frame : str
        ``Recording.imu_frame``.
    tracker_rate_hz : float
        With a tracker: the joints are stepped at ``imu_rate_hz`` times the smallest integer
        reaching this rate [Hz], and read at the IMU samples. The tracker's first-order hold
        puts a kink in the joint acceleration at every step; on the IMU grid itself (the
        former behaviour, ``tracker_rate_hz <= imu_rate_hz``) those kinks sit exactly at the
        samples and bias every sampled integral of the motion by about ``(w dt)^2 / 12``
        (w: tracker natural frequency), which cost 1.6 mm of tip error at 200 Hz.

    """

    imu_rate_hz: float = 1000.0
    joint_rate_hz: float = 250.0
    encoder_resolution_rad: float = 2.0 * math.pi / 2 ** 18
    imu_lag_s: float = 0.0
    start_stamp_ns: int = 1_700_000_000 * NS_PER_S
    seed: int | None = 0
    imu_frame: str = 'imu_link'
    tracker_rate_hz: float = TRACKER_RATE_HZ

    def __post_init__(self) -> None:
        """Validate the fields."""
        object.__setattr__(self, 'imu_rate_hz',
                           _positive_rate(self.imu_rate_hz, 'SimulationConfig.imu_rate_hz'))
        object.__setattr__(self, 'joint_rate_hz',
                           _positive_rate(self.joint_rate_hz, 'SimulationConfig.joint_rate_hz'))
        object.__setattr__(self, 'tracker_rate_hz', _positive_rate(
            self.tracker_rate_hz, 'SimulationConfig.tracker_rate_hz'))
        object.__setattr__(self, 'encoder_resolution_rad', as_nonnegative(
            self.encoder_resolution_rad, 'SimulationConfig.encoder_resolution_rad'))
        lag = float(self.imu_lag_s)
        if not math.isfinite(lag):
            raise ShapeError(f'SimulationConfig.imu_lag_s: expected a finite number, '
                             f'got {self.imu_lag_s!r}')
        object.__setattr__(self, 'imu_lag_s', lag)
        if isinstance(self.start_stamp_ns, bool) or not isinstance(
                self.start_stamp_ns, (int, np.integer)) or self.start_stamp_ns < 0:
            raise ShapeError(f'SimulationConfig.start_stamp_ns: expected an integer >= 0, '
                             f'got {self.start_stamp_ns!r}')


def quantise(positions: ArrayLike, resolution_rad: float) -> FloatArray:
    """Round positions to the nearest multiple of ``resolution_rad`` (0 = unchanged)."""
    positions = np.asarray(positions, dtype=np.float64)
    if resolution_rad <= 0.0:
        return positions.copy()
    return np.round(positions / resolution_rad) * resolution_rad


def _sample_times(duration_s: float, rate_hz: float) -> FloatArray:
    """``k / rate_hz`` for every k with ``k / rate_hz <= duration_s``, shape (K,)."""
    count = int(math.floor(duration_s * rate_hz + 1e-9)) + 1
    return np.arange(count) / rate_hz


def _stamps(start_ns: int, times_s: FloatArray) -> np.ndarray:
    """Integer stamps ``start_ns + round(t * NS_PER_S)`` [ns], int64."""
    return np.int64(start_ns) + np.round(times_s * NS_PER_S).astype(np.int64)


def _hermite(times: FloatArray, grid_dt: float, q: FloatArray, qd: FloatArray) -> FloatArray:
    """
    Cubic Hermite interpolation of positions on a uniform grid (positions and rates known).

    Parameters
    ----------
    times : numpy.ndarray, shape (M,)
        Query times [s], within ``[0, (K - 1) grid_dt]``.
    grid_dt : float
        Grid spacing [s].
    q, qd : numpy.ndarray, shape (K, n)
        Positions and velocities at ``k * grid_dt``.

    Returns
    -------
    numpy.ndarray, shape (M, n)

    """
    last = q.shape[0] - 1
    x = times / grid_dt
    k = np.clip(np.floor(x).astype(np.intp), 0, max(last - 1, 0))
    s = np.clip(x - k, 0.0, 1.0)[:, None]
    if last == 0:
        return np.repeat(q[:1], times.size, axis=0)
    h00 = 2 * s ** 3 - 3 * s ** 2 + 1
    h10 = s ** 3 - 2 * s ** 2 + s
    h01 = -2 * s ** 3 + 3 * s ** 2
    h11 = s ** 3 - s ** 2
    return (h00 * q[k] + h10 * grid_dt * qd[k] + h01 * q[k + 1] + h11 * grid_dt * qd[k + 1])


@dataclass(frozen=True)
class SimulationTruth:
    """
    What the simulator knew: the true joint motion at the IMU sample times.

    Attributes
    ----------
    times_s : numpy.ndarray, shape (N,)
        True IMU sample times [s from plan start].
    positions, velocities, accelerations : numpy.ndarray, shape (N, n)
        True joint motion (after the tracker, if any).
    gyro, accel : numpy.ndarray, shape (N, 3)
        Noise-free IMU output.

    """

    times_s: FloatArray
    positions: FloatArray
    velocities: FloatArray
    accelerations: FloatArray
    gyro: FloatArray
    accel: FloatArray


def _track(plan: CalibrationPlan, tracker: SecondOrderJointTracker, count: int,
           config: SimulationConfig, arm: ArmErrorModel | None = None
           ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """
    Step the tracker through the plan on a fine grid; return its state at the IMU samples.

    Parameters
    ----------
    plan : CalibrationPlan
        Commanded motion.
    tracker : SecondOrderJointTracker
        Reset to the plan's home at rest, then stepped ``substeps`` times per IMU interval.
    count : int
        Number of IMU samples (times ``k / imu_rate_hz``).
    config : SimulationConfig
        ``imu_rate_hz`` and ``tracker_rate_hz``.
    arm : ArmErrorModel, optional
        Its position controller holds the command between ticks (``held_command_times``).

    Returns
    -------
    q, qd, qdd : numpy.ndarray, shape (count, n)
        Joint positions [rad], velocities [rad/s] and accelerations [rad/s^2].

    """
    substeps = max(1, math.ceil(config.tracker_rate_hz / config.imu_rate_hz - 1e-9))
    fine_rate = config.imu_rate_hz * substeps
    tracker.reset(plan.home)
    q = np.empty((count, plan.dof))
    qd = np.zeros((count, plan.dof))
    qdd = np.zeros((count, plan.dof))
    q[0] = plan.home
    block = max(1, TRACKER_BLOCK_STEPS // substeps)
    for start in range(1, count, block):
        stop = min(count, start + block)
        # Fine steps ending at IMU samples start .. stop - 1.
        fine = np.arange((start - 1) * substeps + 1, (stop - 1) * substeps + 1) / fine_rate
        commanded = fine if arm is None else arm.held_command_times(fine)
        states = tracker.track(1.0 / fine_rate, *plan.sample(commanded))
        for out, state in zip((q, qd, qdd), states):
            out[start:stop] = state[substeps - 1::substeps]
    return q, qd, qdd


def simulate_recording(model: ArmModel, gravity_reference: ArrayLike,
                       plan: CalibrationPlan | PlanSequence | VerificationPlan,
                       noise: ImuNoiseProfile | None = None,
                       config: SimulationConfig | None = None,
                       tracker: SecondOrderJointTracker | None = None,
                       return_truth: bool = False,
                       imu_errors: ImuErrorModel | None = None,
                       arm_errors: ArmErrorModel | None = None
                       ) -> Recording | tuple[Recording, SimulationTruth]:
    """
    Simulate the IMU and encoder streams of an arm executing a calibration plan.

    Parameters
    ----------
    model : ArmModel
        True chain (reference frame = IMU at home); ``plan.home`` is the commanded home.
    gravity_reference : array_like, shape (3,)
        Gravity in the reference frame [m/s^2] (zeros for microgravity).
    plan : CalibrationPlan, ImuPassPlan, VerificationPlan, PosedArcsPlan or PlanSequence
        Commanded motion, ``plan.dof == model.dof`` (e.g. the arcs then the verification
        motion: ``PlanSequence([arcs, verification])``).
    noise : ImuNoiseProfile, optional
        IMU errors (default ``ImuNoiseProfile.ideal()``).
    config : SimulationConfig, optional
        Rates, quantisation, lag, stamps, seed (default ``SimulationConfig()``).
    tracker : SecondOrderJointTracker, optional
        When given, the joints follow the plan through it (reset to the plan's home at rest
        and stepped exactly on a grid ``ceil(tracker_rate_hz / imu_rate_hz)`` times finer
        than the IMU's, read at the IMU samples), so encoders and IMU see the lagging motion
        as on hardware. Encoder times between IMU samples are filled by cubic Hermite
        interpolation of the tracked state (error ~ dt^4, far below quantisation).
        Default: the joints follow the plan exactly.
    return_truth : bool
        Also return a ``SimulationTruth``.
    imu_errors : ImuErrorModel, optional
        Datasheet IMU errors (``core.sensors``), applied instead of ``noise`` (which must then
        be None): axis errors, biases, noise, filters, saturation and quantisation on
        the samples; clock rate, receipt jitter, dropped and NaN samples on the delivery.
    arm_errors : ArmErrorModel, optional
        Encoder backlash and compliance, a stepped position controller (a default
        ``SecondOrderJointTracker`` is used when none is given), the JointState rate and its
        stamp jitter.

    Returns
    -------
    Recording, or (Recording, SimulationTruth)
        Joint names from ``model``; stamps as in the module docstring.

    """
    if imu_errors is not None and noise is not None:
        raise ShapeError('noise: expected None with imu_errors (imu_errors has its own noise '
                         f'terms), got {noise.name!r}')
    noise = ImuNoiseProfile.ideal() if noise is None else noise
    config = SimulationConfig() if config is None else config
    arm = ArmErrorModel() if arm_errors is None else arm_errors
    if not isinstance(model, ArmModel):
        raise ModelError(f'model: expected ArmModel, got {type(model).__name__}')
    if not isinstance(plan, (CalibrationPlan, ImuPassPlan, PlanSequence, PosedArcsPlan,
                             VerificationPlan)):
        raise ShapeError(f'plan: expected CalibrationPlan, ImuPassPlan, VerificationPlan, '
                         f'PosedArcsPlan or PlanSequence, got {type(plan).__name__}')
    if plan.dof != model.dof:
        raise ShapeError(f'plan: expected {model.dof} joints like the model, got {plan.dof}')
    gravity = as_vector(gravity_reference, 3, 'gravity_reference')
    rng = np.random.default_rng(config.seed)
    imu_times = _sample_times(plan.duration_s, config.imu_rate_hz)
    joint_times = _sample_times(plan.duration_s, arm.joint_rate_hz or config.joint_rate_hz)
    if tracker is None and arm.controller_rate_hz > 0.0:
        tracker = SecondOrderJointTracker(model.dof)
    if tracker is None:
        q, qd, qdd = plan.sample(imu_times)
        encoder = plan.sample(joint_times)[0]
    else:
        if not isinstance(tracker, SecondOrderJointTracker) or tracker.n != model.dof:
            raise ShapeError(f'tracker: expected a SecondOrderJointTracker for {model.dof} '
                             f'joints, got {tracker!r}')
        dt = 1.0 / config.imu_rate_hz
        q, qd, qdd = _track(plan, tracker, imu_times.size, config, arm)
        encoder = _hermite(joint_times, dt, q, qd)
    encoder = arm.encoder_readings(model, encoder, gravity)
    gyro_true, accel_true = ideal_imu(model, q, qd, qdd, gravity)
    imu_stamp_times = imu_times
    if imu_errors is None:
        gyro, accel = noise.apply(gyro_true, accel_true, config.imu_rate_hz, rng)
    else:
        gyro, accel = imu_errors.apply(gyro_true, accel_true, config.imu_rate_hz, rng)
        imu_stamp_times, delivered, nan = imu_errors.deliver(imu_times, rng)
        gyro[nan] = np.nan
        accel[nan] = np.nan
        imu_stamp_times, gyro, accel = imu_stamp_times[delivered], gyro[delivered], accel[
            delivered]
    joint_stamp_times = joint_times
    if arm.joint_stamp_jitter_s > 0.0:
        late = joint_times + np.abs(rng.standard_normal(joint_times.size)) * (
            arm.joint_stamp_jitter_s)
        step = 1e-9 * np.arange(joint_times.size)
        joint_stamp_times = np.maximum.accumulate(late - step) + step
    recording = Recording(
        imu_stamp_ns=_stamps(config.start_stamp_ns, imu_stamp_times + config.imu_lag_s),
        gyro=gyro, accel=accel,
        joint_stamp_ns=_stamps(config.start_stamp_ns, joint_stamp_times),
        joint_names=model.names,
        joint_positions=quantise(encoder, config.encoder_resolution_rad),
        imu_frame=config.imu_frame)
    if not return_truth:
        return recording
    truth = SimulationTruth(imu_times, q, qd, qdd, gyro_true, accel_true)
    return recording, truth
