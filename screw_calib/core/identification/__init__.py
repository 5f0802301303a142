"""
Screw identification from a recording.

Data checks, segmentation into single-joint windows, the per-joint fit and the thesis recipe for
comparison.
"""

from screw_calib.core.identification.checks import (
    check_plausible_values, check_recording, check_saturation, check_stream_alignment,
    check_stream_gaps, check_vibration, DataIssue, raise_for_errors, reports_accelerometer_tone)
from screw_calib.core.identification.engine import (
    IdentificationConfig, IdentificationResult, identify_recording)
from screw_calib.core.identification.segmentation import (
    dominant_position, encoder_rate, segment_motion)
from screw_calib.core.identification.thesis_method import moving_average, truncated_svd_solve

__all__ = [
    'check_plausible_values',
    'check_recording',
    'check_saturation',
    'check_stream_alignment',
    'check_stream_gaps',
    'check_vibration',
    'DataIssue',
    'dominant_position',
    'encoder_rate',
    'IdentificationConfig',
    'IdentificationResult',
    'identify_recording',
    'moving_average',
    'raise_for_errors',
    'reports_accelerometer_tone',
    'segment_motion',
    'truncated_svd_solve',
]
