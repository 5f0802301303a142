"""
Screw identification from a recording.

``identify_recording`` (settings ``IdentificationConfig``, result ``IdentificationResult``) runs
the data checks, segments the motion into single-joint windows and fits each joint; the checks,
the segmentation and its arc detector (``excursions``, also used live) are public for callers
that need them alone. ``verify_model`` compares a model's predicted IMU with the measured one on
motion it was not fitted on.
"""

from screw_calib.core.identification.accel_delay import AccelDelay, shift_accelerometer
from screw_calib.core.identification.accuracy import (
    AccuracyEstimate, assess_accuracy, band_noise, estimate_accuracy, VERIFICATION_FAIL_RATIO)
from screw_calib.core.identification.checks import check_recording, DataIssue
from screw_calib.core.identification.config import IdentificationConfig
from screw_calib.core.identification.imu_calibration import (
    apply_imu_calibration, calibrate_imu, crop_recording, ImuCalibration, PassSearch)
from screw_calib.core.identification.order import OrderEvidence
from screw_calib.core.identification.pipeline import identify_recording
from screw_calib.core.identification.results import (
    FitTrace, IdentificationResult, INTERVAL_KINDS, JointDiagnostics, labelled_intervals,
    LabelledInterval)
from screw_calib.core.identification.screening import (
    leave_out_bad_rows, MAX_BACKWARD_STEP_NS, MAX_LEFT_OUT_FRACTION, MIN_JOINT_STEP_PERIODS,
    screen_recording)
from screw_calib.core.identification.segmentation import excursions, segment_motion
from screw_calib.core.identification.sensor_terms import apply_sensor_terms, SensorTerms
from screw_calib.core.identification.verification import (
    VerificationHold, VerificationMove, VerificationResult, VerificationTrace, verify_model)

__all__ = [
    'AccelDelay',
    'AccuracyEstimate',
    'apply_imu_calibration',
    'apply_sensor_terms',
    'assess_accuracy',
    'band_noise',
    'calibrate_imu',
    'check_recording',
    'crop_recording',
    'DataIssue',
    'estimate_accuracy',
    'excursions',
    'FitTrace',
    'IdentificationConfig',
    'IdentificationResult',
    'identify_recording',
    'ImuCalibration',
    'INTERVAL_KINDS',
    'JointDiagnostics',
    'labelled_intervals',
    'LabelledInterval',
    'leave_out_bad_rows',
    'MAX_BACKWARD_STEP_NS',
    'MAX_LEFT_OUT_FRACTION',
    'MIN_JOINT_STEP_PERIODS',
    'OrderEvidence',
    'PassSearch',
    'screen_recording',
    'segment_motion',
    'shift_accelerometer',
    'VERIFICATION_FAIL_RATIO',
    'SensorTerms',
    'VerificationHold',
    'VerificationMove',
    'VerificationResult',
    'VerificationTrace',
    'verify_model',
]
