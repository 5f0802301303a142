"""
Live identification.

Ring buffers, on-line arc-group detection and the engine child process.
"""

from screw_calib.core.live.detector import (
    ArcGroup, engine_from_identify, feed_recording, LiveArcDetector, LiveConfig, merge_joint,
    merged_samples, RingBuffer, WindowEngine)
from screw_calib.core.live.engine_process import (
    EngineProcess, EngineProcessConfig, read_frame, write_frame)

__all__ = [
    'ArcGroup',
    'engine_from_identify',
    'EngineProcess',
    'EngineProcessConfig',
    'feed_recording',
    'LiveArcDetector',
    'LiveConfig',
    'merge_joint',
    'merged_samples',
    'read_frame',
    'RingBuffer',
    'WindowEngine',
    'write_frame',
]
