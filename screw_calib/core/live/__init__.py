"""
Live identification.

``config`` (detection settings), ``ring_buffer`` (bounded history), ``detector`` (on-line
arc-group detection; its arcs are counted by the offline segmentation's ``excursions``),
``engine`` (one window's identification, merged into the model) and ``engine_process`` (the
engine in a child process).
"""

from screw_calib.core.live.config import LiveConfig
from screw_calib.core.live.detector import (
    ArcGroup, feed_recording, LiveArcDetector, merged_samples)
from screw_calib.core.live.engine import engine_from_identify, merge_joint, WindowEngine
from screw_calib.core.live.engine_process import (
    EngineProcess, EngineProcessConfig, read_frame, write_frame)
from screw_calib.core.live.imu_terms import (
    apply_model_imu_terms, live_imu_section, LIVE_UNOBSERVABLE, model_imu_terms)
from screw_calib.core.live.ring_buffer import RingBuffer

__all__ = [
    'apply_model_imu_terms',
    'ArcGroup',
    'engine_from_identify',
    'EngineProcess',
    'EngineProcessConfig',
    'feed_recording',
    'live_imu_section',
    'LIVE_UNOBSERVABLE',
    'LiveArcDetector',
    'LiveConfig',
    'merge_joint',
    'merged_samples',
    'model_imu_terms',
    'read_frame',
    'RingBuffer',
    'WindowEngine',
    'write_frame',
]
