"""
Arm-side error terms of a simulated recording: what the encoders and the servo add.

- encoder on the motor, before a gearbox with backlash: the reading leads or trails the link
  by up to half the play, depending on the direction the motor last pushed;
- joint compliance under gravity: the link sags by ``tau_gravity / k`` below what the motor
  encoder reads (a point mass at the tip loads every joint);
- a position controller stepped at a finite rate: the servo sees its command held between
  controller ticks (``simulate_recording`` feeds the tracker a zero-order-held plan);
- JointState at its own rate, stamped on receipt with jitter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from screw_calib.core.kinematics import (
    ArmModel, as_nonnegative, FloatArray, gravity_torques)
from screw_calib.core.sensors import SwitchableTerms

#: Term name -> the ``ArmErrorModel`` fields it switches.
ARM_TERMS = {
    'backlash': ('backlash_rad',),
    'compliance': ('compliance_rad_per_nm',),
    'controller_rate': ('controller_rate_hz',),
    'joint_rate': ('joint_rate_hz',),
    'joint_jitter': ('joint_stamp_jitter_s',),
}


@dataclass(frozen=True)
class ArmErrorModel(SwitchableTerms):
    """
    Arm and encoder errors (defaults: none).

    Attributes
    ----------
    backlash_rad : float
        Gearbox play between motor and link [rad] (the encoder reads the motor).
    compliance_rad_per_nm : float
        Joint deflection per gravity torque [rad/(N m)].
    tip_mass_kg : float
        Point mass at the tip (IMU origin) whose weight loads the joints [kg].
    controller_rate_hz : float
        Position controller update rate [Hz]; 0 = continuous command.
    controller_clock_error_ppm : float
        Rate error of the controller's clock against the IMU's: on independent clocks the tick
        phase walks through the IMU samples instead of staying locked to them.
    joint_rate_hz : float
        JointState rate [Hz]; 0 = the simulation's ``joint_rate_hz``.
    joint_stamp_jitter_s : float
        Each JointState stamp is late by ``|N(0, jitter)|`` [s], in arrival order.
    name : str
        Label for reports.

    """

    backlash_rad: float = 0.0
    compliance_rad_per_nm: float = 0.0
    tip_mass_kg: float = 1.0
    controller_rate_hz: float = 0.0
    controller_clock_error_ppm: float = 100.0
    joint_rate_hz: float = 0.0
    joint_stamp_jitter_s: float = 0.0
    name: str = 'ideal'
    TERMS = ARM_TERMS

    def __post_init__(self) -> None:
        """Check every number is finite and >= 0."""
        for label in ('backlash_rad', 'compliance_rad_per_nm', 'tip_mass_kg',
                      'controller_rate_hz', 'controller_clock_error_ppm', 'joint_rate_hz',
                      'joint_stamp_jitter_s'):
            object.__setattr__(self, label, as_nonnegative(getattr(self, label),
                                                           f'ArmErrorModel.{label}'))

    def held_command_times(self, times_s: ArrayLike) -> FloatArray:
        """
        Return when the command seen at each time was last updated (zero-order hold).

        Parameters
        ----------
        times_s : array_like, shape (N,)
            Times [s] since the controller started.

        Returns
        -------
        numpy.ndarray, shape (N,)
            The last controller tick at or before each time; the times themselves when
            ``controller_rate_hz`` is 0.

        """
        times = np.asarray(times_s, dtype=np.float64)
        if self.controller_rate_hz <= 0.0:
            return times
        rate = self.controller_rate_hz * (1.0 + 1e-6 * self.controller_clock_error_ppm)
        return np.floor(times * rate + 1e-9) / rate

    def encoder_readings(self, model: ArmModel, positions: ArrayLike,
                         gravity_reference: ArrayLike) -> FloatArray:
        """
        Return what motor-side encoders read while the links are at ``positions``.

        Parameters
        ----------
        model : ArmModel
            True chain.
        positions : array_like, shape (M, n)
            True link positions [rad], in time order.
        gravity_reference : array_like, shape (3,)
            Gravity in the reference frame [m/s^2].

        Returns
        -------
        numpy.ndarray, shape (M, n)

        """
        q = model.positions_rows(positions)
        reading = q.copy()
        if self.compliance_rad_per_nm > 0.0 and q.shape[0]:
            reading += self.compliance_rad_per_nm * gravity_torques(
                model, q, gravity_reference, self.tip_mass_kg)
        if self.backlash_rad > 0.0 and q.shape[0]:
            reading += backlash_offsets(q, self.backlash_rad)
        return reading

    def sagged_links(self, model: ArmModel, readings: ArrayLike,
                     gravity_reference: ArrayLike) -> FloatArray:
        """
        Return the link positions at which the compliant encoders read ``readings``.

        The compliance term of ``encoder_readings`` inverted by fixed-point iteration (its
        deflection is far below a radian); backlash is left out (it depends on the path).

        Parameters
        ----------
        model : ArmModel
            True chain.
        readings : array_like, shape (M, n)
            Encoder readings [rad].
        gravity_reference : array_like, shape (3,)
            Gravity in the reference frame [m/s^2].

        Returns
        -------
        numpy.ndarray, shape (M, n)

        """
        e = model.positions_rows(readings, 'readings')
        q = e.copy()
        if self.compliance_rad_per_nm > 0.0:
            for _ in range(6):
                q = e - self.compliance_rad_per_nm * gravity_torques(
                    model, q, gravity_reference, self.tip_mass_kg)
        return q


def backlash_offsets(positions: FloatArray, play_rad: float) -> FloatArray:
    """
    Motor minus link angle through a gearbox with ``play_rad`` of backlash, shape (M, n).

    The motor pushes the link from one side of the play: while the link turns positive the
    motor leads by half the play, while it turns negative it trails by half; while the link
    stands still the motor stays where it was (starting centred).
    """
    half = 0.5 * play_rad
    # A follower dragged along by the link within +-half trails it by half the play; the
    # motor sits on the other side of the link, leading by the same amount.
    follower = np.empty_like(positions)
    current = positions[0].copy()
    for k, link in enumerate(positions):
        current = np.clip(current, link - half, link + half)
        follower[k] = current
    return positions - follower
