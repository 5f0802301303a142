"""
The IMU terms of the model being served, applied to live windows as offline ``identify`` does.

Offline, ``identify_recording`` corrects the whole recording before fitting the screws: first
an IMU calibration (``imu.calibration``, from an IMU pass or loaded), then the shared sensor
terms (``imu``: gyro and accelerometer matrices, lag drift) when they were applied, and the
accelerometer's delay against the gyro (``accel_delay_s``) when it was applied. The model
keeps both in ``metadata['imu']``, the calibration file's ``imu:`` section. Live windows are
single-joint recordings: their shared terms cannot be estimated from one joint, so the live
identifier applies the served model's terms to each window before the engine fits it, and the
calibration it publishes keeps that ``imu:`` section. From scratch (no model yet) the section
says the terms were not estimated, and why.

The lag drift moves a window's encoder stamps from the window's own start; the constant part
it leaves is the window's own lag estimate, as offline.
"""

from __future__ import annotations

from screw_calib.core.identification import (
    AccelDelay, apply_imu_calibration, apply_sensor_terms, ImuCalibration, SensorTerms,
    shift_accelerometer)
from screw_calib.core.kinematics import ArmModel
from screw_calib.core.recording import Recording

#: The ``unobservable`` entry of a model identified live from scratch.
LIVE_UNOBSERVABLE = ('IMU matrices, lag drift and accelerometer delay: live identification '
                     'fits one joint window at a time and the shared IMU terms need every joint '
                     'at once; identify a recording of all joints offline and serve its '
                     'calibration_file to apply them live')


def model_imu_terms(model: ArmModel | None) -> tuple[ImuCalibration | None, SensorTerms | None]:
    """
    Read the IMU calibration and the sensor terms of a model's ``imu`` metadata.

    Returns
    -------
    calibration : ImuCalibration or None
        ``imu.calibration``, if the model has one.
    terms : SensorTerms or None
        The sensor terms, if the model has an ``imu`` section.

    """
    section = (model.metadata or {}).get('imu') if model is not None else None
    if not section:
        return None, None
    calibration = section.get('calibration')
    return (ImuCalibration.from_dict(calibration, 'model imu.calibration')
            if calibration else None), SensorTerms.from_dict(section)


def apply_model_imu_terms(recording: Recording, model: ArmModel | None) -> Recording:
    """
    Correct a live window with the served model's IMU terms, in the order offline applies them.

    Parameters
    ----------
    recording : Recording
        A window as recorded.
    model : ArmModel or None
        The model being served.

    Returns
    -------
    Recording
        The corrected window (the input when the model has no terms that change it).

    """
    calibration, terms = model_imu_terms(model)
    if calibration is not None:
        recording = apply_imu_calibration(recording, calibration)
    if terms is not None and terms.changes_recording:
        recording = apply_sensor_terms(recording, terms)
    section = (model.metadata or {}).get('imu') if model is not None else None
    delay = AccelDelay.from_dict(section or {})
    if delay.applied:
        recording = shift_accelerometer(recording, delay.delay_s)
    return recording


def live_imu_section() -> dict:
    """Return the ``imu`` section of a model identified live from scratch (nothing estimated)."""
    return SensorTerms(unobservable=(LIVE_UNOBSERVABLE,)).to_dict() | AccelDelay().to_dict()
