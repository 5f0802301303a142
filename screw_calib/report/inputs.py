"""
What a report is drawn from: the identification result, the recording and the run's context.

Everything here is plain data from ``core``: the report's figures read only a ``ReportInputs``
and the decimated series it offers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Any, Mapping

import numpy as np

from screw_calib.core.kinematics import FloatArray, workspace_uncertainty, WorkspaceUncertainty
from screw_calib.core.recording import Recording

#: Points per plotted line: buckets of the min/max envelope (twice as many vertices).
PLOT_BUCKETS = 1200
#: Workspace sample of the uncertainty figure: the project's accuracy metric sample.
WORKSPACE_POSES = 200
WORKSPACE_SPREAD_RAD = 0.5


@dataclass(frozen=True)
class ReportInputs:
    """
    Everything one report shows.

    Attributes
    ----------
    result : IdentificationResult
        The identification (model, diagnostics, labelled intervals, warnings).
    recording : Recording
        The samples the identification read.
    source : str
        Where the data came from (bag path), shown in the header.
    tool : str
        Program and version that wrote the report.
    warnings : tuple of str
        Every warning of the run (reader, checks, identification), in order.
    facts : dict
        Extra key figures for the header: label to ``(value, note)`` (motion outcome, message
        counters).
    truth_tip_rms_mm : float or None
        Tip RMS error against a known truth (mock arm), when there is one.
    calibration : dict or None
        The calibration file as written (parsed YAML), for its ``accuracy`` section.

    """

    result: Any
    recording: Recording
    source: str
    tool: str
    warnings: tuple[str, ...] = ()
    facts: dict[str, tuple[str, str]] = field(default_factory=dict)
    truth_tip_rms_mm: float | None = None
    calibration: Mapping[str, Any] | None = None

    @property
    def start_ns(self) -> int:
        """Return the zero of the report's time axis: the result's first IMU stamp [ns]."""
        return int(self.result.start_stamp_ns)

    def imu_time_s(self) -> FloatArray:
        """Return the IMU sample times on the report's time axis [s], shape (N,)."""
        return (self.recording.imu_stamp_ns - self.start_ns) * 1e-9

    def joint_time_s(self) -> FloatArray:
        """Return the encoder sample times on the report's time axis [s], shape (M,)."""
        return (self.recording.joint_stamp_ns - self.start_ns) * 1e-9

    def chain_positions(self) -> FloatArray:
        """Return the encoder positions in chain order, shape (M, n) (columns by name)."""
        names = list(self.recording.joint_names)
        columns = [names.index(name) for name in self.result.model.names]
        return self.recording.joint_positions[:, columns]

    def workspace(self) -> WorkspaceUncertainty:
        """Return the tip 1-sigma over the workspace sample (joint axis/point covariances)."""
        diagnostics = self.result.joints
        axis_cov = np.array([np.asarray(d.axis_covariance, dtype=np.float64)
                             for d in diagnostics])
        point_cov = np.array([np.asarray(d.point_covariance, dtype=np.float64)
                              for d in diagnostics])
        return workspace_uncertainty(self.result.model, np.nan_to_num(axis_cov),
                                     np.nan_to_num(point_cov), WORKSPACE_POSES,
                                     WORKSPACE_SPREAD_RAD)


def envelope(times: FloatArray, values: FloatArray,
             buckets: int = PLOT_BUCKETS) -> tuple[FloatArray, FloatArray]:
    """
    Decimate a signal for plotting, keeping its extremes (min/max per time bucket).

    Parameters
    ----------
    times : numpy.ndarray, shape (N,)
        Sample times [s], increasing.
    values : numpy.ndarray, shape (N,) or (N, k)
        Samples (columns decimated independently).
    buckets : int
        Number of equal-count buckets; each gives its minimum and maximum in time order.

    Returns
    -------
    times, values : numpy.ndarray, shapes (P,) and (P,) or (P, k)
        At most ``2 * buckets`` points; the input itself when it is that short.

    """
    count = times.shape[0]
    if count <= 2 * buckets:
        return times, values
    edges = np.linspace(0, count, buckets + 1).astype(np.int64)
    size = int(np.min(np.diff(edges)))
    starts = edges[:-1]
    index = starts[:, None] + np.arange(size)[None, :]      # (buckets, size)
    data = values if values.ndim == 2 else values[:, None]
    block = data[index]                                       # (buckets, size, k)
    low = np.argmin(block, axis=1)
    high = np.argmax(block, axis=1)
    first = np.minimum(low, high)
    second = np.maximum(low, high)
    columns = np.arange(data.shape[1])[None, :]
    out_values = np.empty((2 * buckets, data.shape[1]))
    out_values[0::2] = block[np.arange(buckets)[:, None], first, columns]
    out_values[1::2] = block[np.arange(buckets)[:, None], second, columns]
    # One time per vertex: the bucket's first and last sample times (shared by all columns).
    out_times = np.empty(2 * buckets)
    out_times[0::2] = times[starts]
    out_times[1::2] = times[starts + size - 1]
    return out_times, out_values if values.ndim == 2 else out_values[:, 0]


def finite_or_nan(value: Any) -> float:
    """Return a float for display: ``nan`` for None or anything not a finite number."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        return math.nan
    return number if math.isfinite(number) else math.nan


def accuracy_section(calibration: Mapping[str, Any] | None) -> dict[str, Any]:
    """
    Return the calibration file's ``accuracy`` section, or an empty dict when it has none.

    It is looked up under ``screw_calib`` (and, for a bare section, at the top level); its keys
    are ``tip_rms_mm``, ``basis``, ``tip_sigma_rms_mm``, ``tip_sigma_p95_mm``, ``per_joint_mm``.

    """
    if not isinstance(calibration, Mapping):
        return {}
    inner = calibration.get('screw_calib')
    section = inner.get('accuracy') if isinstance(inner, Mapping) else None
    if section is None:
        section = calibration.get('accuracy')
    return dict(section) if isinstance(section, Mapping) else {}
