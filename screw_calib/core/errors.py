"""
Exception types raised by screw_calib.

Every error says which argument or input is wrong and what was expected versus what was
received. Callers catch ``ScrewCalibError`` to handle any of them.
"""


class ScrewCalibError(Exception):
    """Base class of every error raised by screw_calib."""


class ModelError(ScrewCalibError, ValueError):
    """An arm model, joint or calibration file is malformed."""


class ShapeError(ScrewCalibError, ValueError):
    """An array argument has the wrong shape or dtype."""


class DataError(ScrewCalibError, ValueError):
    """Recorded data are unusable: NaN/Inf, too short, out of order, inconsistent."""


class ObservabilityError(DataError):
    """The recording does not contain enough motion to identify the requested quantity."""


class SegmentationError(DataError):
    """Joint motion could not be split into single-joint arcs."""


class BagError(ScrewCalibError):
    """A rosbag2 recording is missing, truncated, corrupt or lacks a required topic."""


class PlanningError(ScrewCalibError, ValueError):
    """A requested motion would violate position, velocity or acceleration limits."""


class ConvergenceError(ScrewCalibError):
    """An iterative solver (e.g. inverse kinematics) did not converge."""


class EngineError(ScrewCalibError):
    """The identification engine's worker process failed, died or did not answer in time."""
