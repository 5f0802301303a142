"""
An arm that follows joint commands, simulated in batches: the physics of the mock arm node.

Commands have joint_trajectory_controller semantics (``CommandTrajectory``); a damped
second-order servo (``SecondOrderJointTracker``) tracks them on a grid finer than the IMU's; the
IMU readings are the exact rigid-body kinematics of the tracked state (``ideal_imu``) plus the
noise profile, the encoder readings its quantised positions.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Any

import numpy as np

from screw_calib.core.constants import NS_PER_S, S_PER_NS
from screw_calib.core.kinematics import ArmModel, FloatArray
from screw_calib.core.sensors import ideal_imu, ImuErrorStream
from screw_calib.core.simulation.arm_errors import ArmErrorModel, backlash_offsets
from screw_calib.core.simulation.joint_tracker import SecondOrderJointTracker
from screw_calib.core.simulation.profiles import SensorProfile
from screw_calib.core.simulation.simulate import ImuNoiseProfile, quantise, TRACKER_RATE_HZ


# --- joint_trajectory_controller semantics -------------------------------------------------------

def _segment_coefficients(t: FloatArray, p: FloatArray, v: FloatArray | None,
                          a: FloatArray | None) -> FloatArray:
    """
    Polynomial coefficients of each segment between consecutive points.

    Quintic when velocities and accelerations are given, cubic with velocities only, linear
    with positions only (joint_trajectory_controller's spline rules).

    Parameters
    ----------
    t : numpy.ndarray, shape (K,)
        Point times [s], strictly increasing.
    p, v, a : numpy.ndarray, shape (K, n)
        Positions, velocities, accelerations (v, a may be None).

    Returns
    -------
    numpy.ndarray, shape (K - 1, 6, n)
        ``c_0..c_5`` of ``p(s) = sum c_k s^k``, s = time since the segment start.

    """
    dt = np.diff(t)[:, None]
    p0, p1 = p[:-1], p[1:]
    coeffs = np.zeros((t.size - 1, 6, p.shape[1]))
    coeffs[:, 0] = p0
    if v is None:
        coeffs[:, 1] = (p1 - p0) / dt
        return coeffs
    v0, v1 = v[:-1], v[1:]
    coeffs[:, 1] = v0
    if a is None:
        coeffs[:, 2] = (3.0 * (p1 - p0) - (2.0 * v0 + v1) * dt) / dt ** 2
        coeffs[:, 3] = (2.0 * (p0 - p1) + (v0 + v1) * dt) / dt ** 3
        return coeffs
    a0, a1 = a[:-1], a[1:]
    coeffs[:, 2] = 0.5 * a0
    coeffs[:, 3] = (20.0 * (p1 - p0) - (8.0 * v1 + 12.0 * v0) * dt
                    - (3.0 * a0 - a1) * dt ** 2) / (2.0 * dt ** 3)
    coeffs[:, 4] = (30.0 * (p0 - p1) + (14.0 * v1 + 16.0 * v0) * dt
                    + (3.0 * a0 - 2.0 * a1) * dt ** 2) / (2.0 * dt ** 4)
    coeffs[:, 5] = (12.0 * (p1 - p0) - 6.0 * (v1 + v0) * dt
                    - (a0 - a1) * dt ** 2) / (2.0 * dt ** 5)
    return coeffs


class CommandTrajectory:
    """
    A joint-space command with joint_trajectory_controller semantics (all joints, chain order).

    Before ``start_ns`` it is not active; from the first point it interpolates segment by
    segment; after the last point it holds the last positions at rest.

    Parameters
    ----------
    start_ns : int
        Time of ``time_from_start = 0`` [ns].
    times_s : numpy.ndarray, shape (K,)
        Point times from start [s], strictly increasing, K >= 1.
    positions : numpy.ndarray, shape (K, n)
    velocities, accelerations : numpy.ndarray, shape (K, n), optional

    """

    def __init__(self, start_ns: int, times_s: FloatArray, positions: FloatArray,
                 velocities: FloatArray | None = None,
                 accelerations: FloatArray | None = None) -> None:
        """Precompute the segment polynomials."""
        self.start_ns = int(start_ns)
        self.times_s = np.asarray(times_s, dtype=np.float64)
        self.positions = np.asarray(positions, dtype=np.float64)
        if self.times_s.size > 1 and np.any(np.diff(self.times_s) <= 0.0):
            raise ValueError('time_from_start: expected strictly increasing point times')
        self._coeffs = (_segment_coefficients(self.times_s, self.positions, velocities,
                                              accelerations)
                        if self.times_s.size > 1 else None)

    @classmethod
    def hold(cls, start_ns: int, positions: FloatArray) -> 'CommandTrajectory':
        """Hold ``positions`` from ``start_ns`` on."""
        return cls(start_ns, np.zeros(1), np.asarray(positions, dtype=np.float64)[None])

    @property
    def end_ns(self) -> int:
        """Time of the last point [ns]."""
        return self.start_ns + int(round(self.times_s[-1] * NS_PER_S))

    def sample(self, stamps_ns: np.ndarray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Commanded positions, velocities, accelerations at the given times, shape (N, n) each."""
        s = (np.asarray(stamps_ns, dtype=np.int64) - self.start_ns) * S_PER_NS
        n = self.positions.shape[1]
        q = np.repeat(self.positions[-1][None], s.size, axis=0)
        qd = np.zeros((s.size, n))
        qdd = np.zeros((s.size, n))
        if self._coeffs is None:
            return q, qd, qdd
        inside = (s >= self.times_s[0]) & (s < self.times_s[-1])
        before = s < self.times_s[0]
        q[before] = self.positions[0]
        if inside.any():
            index = np.clip(np.searchsorted(self.times_s, s[inside], side='right') - 1, 0,
                            self.times_s.size - 2)
            c = self._coeffs[index]                                   # (m, 6, n)
            x = (s[inside] - self.times_s[index])[:, None]
            q[inside] = c[:, 0] + x * (c[:, 1] + x * (c[:, 2] + x * (c[:, 3] + x * (
                c[:, 4] + x * c[:, 5]))))
            qd[inside] = c[:, 1] + x * (2 * c[:, 2] + x * (3 * c[:, 3] + x * (
                4 * c[:, 4] + x * 5 * c[:, 5])))
            qdd[inside] = 2 * c[:, 2] + x * (6 * c[:, 3] + x * (12 * c[:, 4] + x * 20 * c[:, 5]))
        return q, qd, qdd


@dataclass(frozen=True, kw_only=True)
class ArmSimulatorConfig:
    """
    What the simulated arm is and how it is sampled.

    Attributes
    ----------
    model : ArmModel
        True screws (IMU-at-home frame).
    gravity_reference : numpy.ndarray, shape (3,)
        Gravity in the reference frame [m/s^2].
    initial_positions : numpy.ndarray, shape (n,)
        Joint positions at start [rad or m].
    imu_rate_hz, joint_state_rate_hz : float
        Sample rates [Hz]; the IMU's an integer multiple of the encoders'.
    imu_time_offset_s : float
        IMU stamps minus true sample time [s].
    noise : ImuNoiseProfile
        IMU noise, biases and vibration.
    seed : int
        Seed of the noise draws.
    encoder_resolution_rad : float
        Encoder quantisation step [rad] (0: exact).
    tracker_natural_frequency_hz, tracker_damping : float
        Joint servo natural frequency [Hz] and damping ratio.
    sensor_errors : SensorProfile or None
        Datasheet sensor and arm error terms; None: ``noise`` alone, an ideal arm.

    """

    model: ArmModel
    gravity_reference: FloatArray
    initial_positions: FloatArray
    imu_rate_hz: float
    joint_state_rate_hz: float
    imu_time_offset_s: float
    noise: ImuNoiseProfile
    seed: int
    encoder_resolution_rad: float
    tracker_natural_frequency_hz: float
    tracker_damping: float
    sensor_errors: SensorProfile | None = None


# --- the simulator -------------------------------------------------------------------------------

@dataclass
class SampleBatch:
    """
    Samples generated in one tick.

    Attributes
    ----------
    imu_stamp_ns : numpy.ndarray of int64, shape (N,)
    gyro, accel : numpy.ndarray, shape (N, 3)
    joint_stamp_ns : numpy.ndarray of int64, shape (M,)
    joint_positions, joint_velocities : numpy.ndarray, shape (M, n)
        Encoder readings (quantised) and joint rates.

    """

    imu_stamp_ns: np.ndarray
    gyro: FloatArray
    accel: FloatArray
    joint_stamp_ns: np.ndarray
    joint_positions: FloatArray
    joint_velocities: FloatArray


class ArmSimulator:
    """
    Batch physics of the mock arm: commands -> joint tracker -> exact IMU + noise, encoders.

    Sample ``k`` is at ``start_ns + k / imu_rate_hz``; every ``imu_rate_hz /
    joint_state_rate_hz``-th sample also gives a JointState.

    """

    def __init__(self, config: ArmSimulatorConfig, start_ns: int) -> None:
        """Start at rest at ``config.initial_positions``."""
        self.config = config
        self.start_ns = int(start_ns)
        self.names = config.model.names
        self._next = 0
        self._ratio = int(round(config.imu_rate_hz / config.joint_state_rate_hz))
        self._dt = 1.0 / config.imu_rate_hz
        # Step the servo on a grid finer than the IMU's: stepped on the IMU grid, its first-order
        # hold kinks the acceleration at every sample and biases the identification (see
        # core.simulate.SimulationConfig.tracker_rate_hz).
        self._substeps = max(1, math.ceil(TRACKER_RATE_HZ / config.imu_rate_hz - 1e-9))
        self._tracker = SecondOrderJointTracker(
            config.model.dof, config.tracker_natural_frequency_hz, config.tracker_damping,
            config.initial_positions)
        self._rng = np.random.default_rng(config.seed + 1)
        self._noise = replace(config.noise, vibration_accel_rms=0.0)
        errors = config.sensor_errors
        self._arm = errors.arm if errors is not None else ArmErrorModel()
        self._imu_errors = None if errors is None else ImuErrorStream(
            errors.imu, config.imu_rate_hz, self._rng)
        self._follower = config.initial_positions.copy()
        self._vibration_phase = self._rng.uniform(0.0, 2.0 * math.pi, size=3)
        self._offset_ns = int(round(config.imu_time_offset_s * NS_PER_S))
        self.active = CommandTrajectory.hold(self.start_ns, config.initial_positions)
        self.pending: list[CommandTrajectory] = []
        self.last_joint_positions = config.initial_positions.copy()

    def stamp_of(self, k: int | np.ndarray) -> Any:
        """Return the true time of sample index ``k`` [ns]."""
        return self.start_ns + (np.asarray(k, dtype=np.int64) * NS_PER_S) // int(
            round(self.config.imu_rate_hz)) if float(self.config.imu_rate_hz).is_integer() \
            else self.start_ns + np.round(np.asarray(k) * self._dt * NS_PER_S).astype(np.int64)

    @property
    def now_ns(self) -> int:
        """Time of the last generated sample [ns] (simulated clock)."""
        return int(self.stamp_of(max(self._next - 1, 0)))

    def command_state(self, stamp_ns: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Commanded (q, qd, qdd) at ``stamp_ns``, each shape (n,)."""
        q, qd, qdd = self._command(np.array([stamp_ns], dtype=np.int64))
        return q[0], qd[0], qdd[0]

    def accept(self, trajectory: CommandTrajectory) -> None:
        """Queue a command: it replaces the current one from its start time on."""
        self.pending = [t for t in self.pending if t.start_ns < trajectory.start_ns]
        self.pending.append(trajectory)

    def _command(self, stamps: np.ndarray) -> tuple[FloatArray, FloatArray, FloatArray]:
        q, qd, qdd = self.active.sample(stamps)
        for trajectory in self.pending:
            later = stamps >= trajectory.start_ns
            if later.any():
                q[later], qd[later], qdd[later] = trajectory.sample(stamps[later])
        return q, qd, qdd

    def advance(self, until_ns: int) -> SampleBatch | None:
        """
        Generate every sample with true time <= ``until_ns``.

        Returns
        -------
        SampleBatch or None
            None when no sample falls due.

        """
        last = int(math.floor((until_ns - self.start_ns) * S_PER_NS * self.config.imu_rate_hz
                              + 1e-9))
        if last < self._next:
            return None
        k = np.arange(self._next, last + 1)
        self._next = last + 1
        stamps = self.stamp_of(k)
        substeps = self._substeps
        previous = self.stamp_of(k - 1)
        fraction = np.arange(1, substeps + 1) / substeps
        fine = np.round(previous[:, None] + fraction[None, :] * (stamps - previous)[:, None])
        fine = fine.astype(np.int64).reshape(-1)
        if self._arm.controller_rate_hz > 0.0:
            # The servo's command only changes at controller ticks (zero-order hold).
            held = self._arm.held_command_times((fine - self.start_ns) * 1e-9)
            fine = self.start_ns + np.round(held * NS_PER_S).astype(np.int64)
        qc, qdc, qddc = self._command(fine)
        while self.pending and self.pending[0].start_ns <= stamps[-1]:
            self.active = self.pending.pop(0)
        q, qd, qdd = (state[substeps - 1::substeps] for state in self._tracker.track(
            self._dt / substeps, qc, qdc, qddc))
        gyro, accel = ideal_imu(self.config.model, q, qd, qdd, self.config.gravity_reference)
        imu_stamps = stamps + self._offset_ns
        if self._imu_errors is None:
            gyro, accel = self._noise.apply(gyro, accel, self.config.imu_rate_hz, self._rng)
        else:
            gyro, accel = self._imu_errors.apply(gyro, accel)
            host_s, delivered, nan = self._imu_errors.deliver((stamps - self.start_ns) * S_PER_NS)
            gyro[nan] = np.nan
            accel[nan] = np.nan
            imu_stamps = self.start_ns + self._offset_ns + np.round(host_s * NS_PER_S).astype(
                np.int64)
        vibration = self.config.noise.vibration_accel_rms
        if vibration > 0.0:
            angle = 2.0 * math.pi * self.config.noise.vibration_frequency_hz * k * self._dt
            accel = accel + math.sqrt(2.0) * vibration * np.sin(
                angle[:, None] + self._vibration_phase[None, :])
        joint = (k % self._ratio) == 0
        links = q[joint]
        readings = self._arm.without('backlash').encoder_readings(
            self.config.model, links, self.config.gravity_reference)
        if self._arm.backlash_rad > 0.0 and links.shape[0]:
            offsets = backlash_offsets(np.vstack([self._follower, links]), self._arm.backlash_rad)
            readings += offsets[1:]
            self._follower = links[-1] - offsets[-1]
        encoders = quantise(readings, self.config.encoder_resolution_rad)
        if encoders.shape[0]:
            self.last_joint_positions = encoders[-1].copy()
        if self._imu_errors is not None:
            imu_stamps, gyro, accel = (imu_stamps[delivered], gyro[delivered],
                                       accel[delivered])
        return SampleBatch(imu_stamps, gyro, accel, stamps[joint], encoders, qd[joint])
