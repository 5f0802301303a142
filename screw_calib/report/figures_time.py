"""Figures over time: the recording timeline (figure 1) and the per-joint fit (figure 2)."""

from __future__ import annotations

import numpy as np

from screw_calib.report.inputs import envelope, ReportInputs
from screw_calib.report.svg import (
    Canvas, data_range, INK, joint_colour, MUTED, Panel)

#: Shading of interval kinds other than joint windows and excluded intervals.
KIND_COLOURS = {'imu_pass': '#17becf', 'verification': '#bcbd22', 'other': '#c7c7c7'}
#: Specific-force components x, y, z (measured lines; the model is dashed black).
ACCEL_SHADES = ('#d62728', '#2ca02c', '#1f77b4')
#: Plotted min/max buckets: per timeline line, and per joint in the fit figure.
TIMELINE_BUCKETS = 700
FIT_BUCKETS = 160
#: A shaded interval gets its text label only when at least this many units wide.
MIN_LABEL_WIDTH = 34.0
#: Share of the residual samples the residual panel's range is made for (spikes are clipped).
RESIDUAL_SHARE = 0.999
WIDTH = 1100.0
LEFT, RIGHT = 70.0, 12.0
XLABEL = 'time since the first IMU sample [s]'


def _stacked_panels(canvas: Canvas, top: float, heights: tuple[float, ...], gap: float,
                    xlim: tuple[float, float], ylims: list[tuple[float, float]]) -> list[Panel]:
    panels, y = [], top
    for height, ylim in zip(heights, ylims):
        panels.append(Panel(canvas, (LEFT, y, WIDTH - LEFT - RIGHT, height), xlim, ylim))
        y += height + gap
    return panels


def timeline_svg(inputs: ReportInputs) -> str:
    """
    Figure 1: joint positions and IMU magnitudes over the recording, intervals shaded.

    Every ``LabelledInterval`` of the result is shaded: single-joint windows in the joint's
    colour and named above the top panel, excluded intervals hatched, the IMU pass and the
    verification moves in their own colours and named.

    """
    result = inputs.result
    names = result.model.names
    t_joint, t_imu = inputs.joint_time_s(), inputs.imu_time_s()
    joint_t, offsets = envelope(t_joint, np.degrees(inputs.chain_positions()
                                                    - result.home[None, :]), TIMELINE_BUCKETS)
    gyro_t, gyro = envelope(t_imu, np.degrees(np.linalg.norm(inputs.recording.gyro, axis=1)),
                            TIMELINE_BUCKETS)
    accel_t, accel = envelope(t_imu, np.linalg.norm(inputs.recording.accel, axis=1),
                              TIMELINE_BUCKETS)
    xlim = (float(min(t_imu[0], t_joint[0])), float(max(t_imu[-1], t_joint[-1])))
    canvas = Canvas(WIDTH, 470.0, 'timeline', 'Timeline of the recording')
    gravity = [result.gravity_magnitude] if result.gravity_detected else []
    panels = _stacked_panels(canvas, 40.0, (200.0, 85.0, 85.0), 14.0, xlim, [
        data_range(offsets), data_range(gyro, include=[0.0]),
        data_range(accel, include=gravity)])
    _shade(canvas, panels, inputs)
    for panel, label in zip(panels, ('joint − home [deg]', '|gyro| [deg/s]', '|accel| [m/s²]')):
        panel.frame(XLABEL if panel is panels[-1] else '', label, xticks=panel is panels[-1])
    for k in range(len(names)):
        panels[0].line(joint_t, offsets[:, k], joint_colour(k), 1.1, kind=f'joint {names[k]}')
    panels[1].line(gyro_t, gyro, '#333333', 0.8)
    panels[2].line(accel_t, accel, '#333333', 0.8)
    if result.gravity_detected:
        panels[2].hline(result.gravity_magnitude, '#666666', 0.8, '4 3')
    _legend(canvas, names)
    return canvas.markup()


def _legend(canvas: Canvas, names: tuple[str, ...]) -> None:
    """Joint colours in one row above the plots, right-aligned."""
    x = WIDTH - RIGHT
    for k in reversed(range(len(names))):
        width = 18.0 + 6.2 * len(names[k])
        x -= width + 10.0
        canvas.path(f'M{x:.1f} 12h14', joint_colour(k), 3.0)
        canvas.text(x + 18.0, 12.0, names[k], 10.0, INK, baseline='middle')


def _shade(canvas: Canvas, panels: list[Panel], inputs: ReportInputs) -> None:
    """Shade each labelled interval on every panel; name it above (or inside) the top panel."""
    top = panels[0]
    colour_of = {name: joint_colour(k) for k, name in enumerate(inputs.result.model.names)}
    for interval in inputs.result.intervals:
        start, end = float(interval.start_s), float(interval.end_s)
        wide = float(top.x(end) - top.x(start)) >= MIN_LABEL_WIDTH
        middle = float(top.x(0.5 * (start + end)))
        if interval.kind == 'window':
            colour = colour_of.get(interval.label, KIND_COLOURS['other'])
            for panel in panels:
                panel.span(start, end, colour, 0.10, kind='window')
            if wide:
                canvas.text(middle, top.top - 5.0, interval.label, 10.0, colour, 'middle',
                            weight='600')
        elif interval.kind == 'excluded':
            for panel in panels:
                panel.span(start, end, canvas.hatch(), 0.55, kind='excluded')
            if wide:
                canvas.text(middle, top.top + top.h - 6.0, 'excluded', 9.5, MUTED, 'middle')
        else:
            colour = KIND_COLOURS.get(interval.kind, KIND_COLOURS['other'])
            for panel in panels:
                panel.span(start, end, colour, 0.22, kind=interval.kind)
            if wide:
                canvas.text(middle, top.top + 13.0, interval.label, 10.0, INK, 'middle',
                            weight='600')


def fit_svg(inputs: ReportInputs) -> str:
    """
    Figure 2: per joint, measured vs modelled filtered gyro and specific force, and residuals.

    The joints' windows follow one another in time, so one time axis holds every joint (its
    span shaded and named as in figure 1): the gyro rate about the joint's own axis, the
    specific force (x, y, z in the IMU frame; measured in colour, modelled dashed black) and
    the specific-force residual, with each joint's residual RMS.

    """
    traces = [(k, d.fit_trace) for k, d in enumerate(inputs.result.joints)
              if getattr(d, 'fit_trace', None) is not None]
    if not traces:
        canvas = Canvas(WIDTH, 60.0, 'fit', 'Per-joint fit: not available')
        canvas.text(WIDTH / 2, 30.0, 'this result carries no fit traces', 12.0, MUTED,
                    'middle', baseline='middle')
        return canvas.markup()
    series = []
    for index, trace in traces:
        rows = np.column_stack([trace.gyro @ trace.body_axis, trace.gyro_model @ trace.body_axis,
                                trace.accel, trace.accel_model])
        time, rows = envelope(trace.time_s, rows, FIT_BUCKETS)
        time, rows = _broken_at_gaps(time, rows)
        rms = float(np.sqrt(np.mean((trace.accel - trace.accel_model) ** 2)))
        series.append((index, time, rows, rms, float(trace.time_s[0]), float(trace.time_s[-1])))
    gyro = np.degrees(np.concatenate([rows[:, :2] for _, _, rows, *_ in series]))
    accel = np.concatenate([rows[:, 2:8] for _, _, rows, *_ in series])
    residual = np.concatenate([rows[:, 2:5] - rows[:, 5:8] for _, _, rows, *_ in series])
    xlim = (min(s[4] for s in series), max(s[5] for s in series))
    canvas = Canvas(WIDTH, 470.0, 'fit', 'Per-joint fit: measured vs modelled')
    panels = _stacked_panels(canvas, 40.0, (110.0, 150.0, 110.0), 14.0, xlim, [
        data_range(gyro), data_range(accel),
        data_range(residual, include=[0.0], share=RESIDUAL_SHARE, pad=0.25)])
    top = panels[0]
    for index, time, rows, rms, start, end in series:
        colour = joint_colour(index)
        for panel in panels:
            panel.span(start, end, colour, 0.07, kind='window')
        canvas.text(float(top.x(0.5 * (start + end))), top.top - 5.0,
                    inputs.result.joints[index].name, 10.0, colour, 'middle', weight='600')
        bottom = panels[2]
        canvas.text(float(bottom.x(0.5 * (start + end))), bottom.top + 11.0, f'RMS {rms:.4f}',
                    9.5, INK, 'middle')
    labels = ('gyro · axis [deg/s]', 'specific force [m/s²]', 'residual [m/s²]')
    for panel, label in zip(panels, labels):
        panel.frame(XLABEL if panel is panels[-1] else '', label, xticks=panel is panels[-1])
    for index, time, rows, rms, start, end in series:
        top.line(time, np.degrees(rows[:, 0]), joint_colour(index), 1.0)
        top.line(time, np.degrees(rows[:, 1]), '#222222', 0.7, '4 2')
        for c, shade in enumerate(ACCEL_SHADES):
            panels[1].line(time, rows[:, 2 + c], shade, 0.9)
            panels[1].line(time, rows[:, 5 + c], '#222222', 0.6, '4 2')
            panels[2].line(time, rows[:, 2 + c] - rows[:, 5 + c], shade, 0.7)
    panels[2].hline(0.0, '#444444', 0.7)
    x = WIDTH - RIGHT - 330.0
    for text, colour, dash in (('measured x', ACCEL_SHADES[0], ''), ('y', ACCEL_SHADES[1], ''),
                               ('z', ACCEL_SHADES[2], ''), ('model', '#222222', '4 2')):
        canvas.path(f'M{x:.1f} 12h16', colour, 1.6, dash=dash)
        canvas.text(x + 20.0, 12.0, text, 10.0, INK, baseline='middle')
        x += 28.0 + 6.2 * len(text)
    return canvas.markup()


def _broken_at_gaps(time: np.ndarray, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert a NaN row wherever rows are more than 3 median steps apart (no line across)."""
    steps = np.diff(time)
    if steps.size == 0:
        return time, rows
    cuts = np.flatnonzero(steps > 3.0 * np.median(steps)) + 1
    return np.insert(time, cuts, np.nan), np.insert(rows, cuts, np.nan, axis=0)
