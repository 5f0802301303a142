"""Figures over time: the recording timeline (figure 1) and the per-joint fit (figure 2)."""

from __future__ import annotations

import numpy as np

from screw_calib.report.inputs import envelope, ReportInputs
from screw_calib.report.svg import joint_colour, new_figure, styled, svg_markup

#: Shading of interval kinds other than joint windows and excluded intervals.
KIND_COLOURS = {'imu_pass': '#17becf', 'verification': '#bcbd22', 'other': '#c7c7c7'}
EXCLUDED_COLOUR = '#b0b0b0'
#: Specific-force components x, y, z (measured lines; the model is dashed black).
ACCEL_SHADES = ('#d62728', '#2ca02c', '#1f77b4')
#: Plotted points per joint in the fit figure (min/max buckets of its filtered rows).
FIT_BUCKETS = 300
#: A shaded interval gets its text label only when at least this share of the time axis wide.
MIN_LABEL_SHARE = 0.025


@styled
def timeline_svg(inputs: ReportInputs) -> str:
    """
    Figure 1: joint positions and IMU magnitudes over the recording, intervals shaded.

    Single-joint windows the fit used are shaded in the joint's colour and labelled with its
    name, excluded intervals grey and hatched, run phases (IMU pass, verification) in their
    own colours.

    """
    result = inputs.result
    names = result.model.names
    t_joint = inputs.joint_time_s()
    t_imu = inputs.imu_time_s()
    figure = new_figure(11.0, 4.4, left=0.06, right=0.99, top=0.94, bottom=0.1,
                        hspace=0.12)
    axes = figure.subplots(3, 1, sharex=True, height_ratios=(2.0, 1.0, 1.0))
    offsets = np.degrees(inputs.chain_positions() - result.home[None, :])
    times, values = envelope(t_joint, offsets)
    for k, name in enumerate(names):
        axes[0].plot(times, values[:, k], color=joint_colour(k), lw=1.0, label=name)
    axes[0].set_ylabel('joint - home [deg]')
    times, gyro = envelope(t_imu, np.degrees(np.linalg.norm(inputs.recording.gyro, axis=1)))
    axes[1].plot(times, gyro, color='#333333', lw=0.7)
    axes[1].set_ylabel('|gyro| [deg/s]')
    times, accel = envelope(t_imu, np.linalg.norm(inputs.recording.accel, axis=1))
    axes[2].plot(times, accel, color='#333333', lw=0.7)
    if result.gravity_detected:
        axes[2].axhline(result.gravity_magnitude, color='#666666', lw=0.6, ls='--')
    axes[2].set_ylabel('|accel| [m/s²]')
    axes[2].set_xlabel('time since the first IMU sample [s]')
    span = max(float(t_imu[-1] - t_imu[0]), 1e-9)
    axes[2].set_xlim(float(min(t_imu[0], t_joint[0])), float(max(t_imu[-1], t_joint[-1])))
    labelled = _shade(axes, inputs, span)
    if len(labelled) < len(names):    # some window too narrow to carry its joint's name
        axes[0].legend(loc='upper right', ncols=min(len(names), 8), handlelength=1.2,
                       columnspacing=1.0, framealpha=0.9, frameon=True)
    return svg_markup(figure, 'timeline', 'Timeline of the recording')


def _shade(axes, inputs: ReportInputs, span: float) -> set[str]:
    """
    Shade the result's labelled intervals on every panel; label them above the top one.

    Windows in their joint's colour (labelled with its name), excluded intervals grey and
    hatched, the IMU pass and the verification moves in their own colours. Returns the names
    of the joints whose windows got a label.

    """
    top = axes[0]
    transform = top.get_xaxis_transform()
    colour_of = {name: joint_colour(k) for k, name in enumerate(inputs.result.model.names)}
    labelled = set()
    for interval in inputs.result.intervals:
        wide = (interval.end_s - interval.start_s) / span >= MIN_LABEL_SHARE
        middle = 0.5 * (interval.start_s + interval.end_s)
        if interval.kind == 'window':
            colour = colour_of.get(interval.label, KIND_COLOURS['other'])
            for ax in axes:
                ax.axvspan(interval.start_s, interval.end_s, color=colour, alpha=0.10, lw=0)
            if wide:
                top.text(middle, 1.01, interval.label, transform=transform, ha='center',
                         va='bottom', fontsize=7.5, color=colour, fontweight='bold')
                labelled.add(interval.label)
        elif interval.kind == 'excluded':
            for ax in axes:
                ax.axvspan(interval.start_s, interval.end_s, facecolor='none', hatch='////',
                           edgecolor=EXCLUDED_COLOUR, lw=0)
            if wide:
                top.text(middle, 0.03, 'excluded', transform=transform, ha='center',
                         va='bottom', fontsize=7, color='#555555')
        else:
            colour = KIND_COLOURS.get(interval.kind, KIND_COLOURS['other'])
            for ax in axes:
                ax.axvspan(interval.start_s, interval.end_s, color=colour, alpha=0.18, lw=0)
            if wide:
                top.text(middle, 0.97, interval.label, transform=transform, ha='center',
                         va='top', fontsize=7, color='#333333')
    return labelled


@styled
def fit_svg(inputs: ReportInputs) -> str:
    """
    Figure 2: per joint, measured vs modelled filtered gyro and specific force, and residuals.

    The joints' windows follow one another in time, so one time axis holds every joint (its
    windows shaded and named as in figure 1): the gyro rate about the joint's own axis, the
    specific force (x, y, z in the IMU frame; measured in colour, modelled dashed black) and
    the specific-force residual, with each joint's residual RMS.

    """
    traces = [(k, d.fit_trace) for k, d in enumerate(inputs.result.joints)
              if getattr(d, 'fit_trace', None) is not None]
    if not traces:
        figure = new_figure(11.0, 0.8)
        figure.text(0.5, 0.5, 'this result carries no fit traces', ha='center', va='center')
        return svg_markup(figure, 'fit', 'Per-joint fit: not available')
    figure = new_figure(11.0, 4.4, left=0.06, right=0.99, top=0.94, bottom=0.1, hspace=0.12)
    axes = figure.subplots(3, 1, sharex=True, height_ratios=(1.0, 1.4, 1.0))
    for index, trace in traces:
        colour = joint_colour(index)
        rows = np.column_stack([trace.gyro @ trace.body_axis, trace.gyro_model @ trace.body_axis,
                                trace.accel, trace.accel_model])
        time, rows = envelope(trace.time_s, rows, FIT_BUCKETS)
        time, gyro, gyro_model, accel, accel_model = _broken_at_gaps(
            time, rows[:, 0], rows[:, 1], rows[:, 2:5], rows[:, 5:8])
        axes[0].plot(time, np.degrees(gyro), color=colour, lw=0.9)
        axes[0].plot(time, np.degrees(gyro_model), color='#222222', lw=0.6, ls='--')
        for c, shade in enumerate(ACCEL_SHADES):
            axes[1].plot(time, accel[:, c], color=shade, lw=0.8)
            axes[1].plot(time, accel_model[:, c], color='#222222', lw=0.5, ls='--')
            axes[2].plot(time, accel[:, c] - accel_model[:, c], color=shade, lw=0.6)
        rms = float(np.sqrt(np.mean((trace.accel - trace.accel_model) ** 2)))
        start, end = float(trace.time_s[0]), float(trace.time_s[-1])
        for ax in axes:
            ax.axvspan(start, end, color=colour, alpha=0.07, lw=0)
        name = inputs.result.joints[index].name
        axes[0].text(0.5 * (start + end), 1.01, name, transform=axes[0].get_xaxis_transform(),
                     ha='center', va='bottom', fontsize=7.5, color=colour, fontweight='bold')
        axes[2].text(0.5 * (start + end), 0.97, f'RMS {rms:.4f}',
                     transform=axes[2].get_xaxis_transform(), ha='center', va='top',
                     fontsize=7, color='#333333')
    axes[0].set_ylabel('gyro·axis [deg/s]')
    axes[1].set_ylabel('specific force [m/s²]')
    axes[2].set_ylabel('residual [m/s²]')
    axes[2].set_xlabel('time since the first IMU sample [s]')
    return svg_markup(figure, 'fit', 'Per-joint fit: measured vs modelled')


def _broken_at_gaps(time: np.ndarray, *series: np.ndarray) -> list[np.ndarray]:
    """Insert a NaN row wherever rows are more than 3 median steps apart (no line across)."""
    steps = np.diff(time)
    if steps.size == 0:
        return [time, *series]
    cuts = np.flatnonzero(steps > 3.0 * np.median(steps)) + 1
    return [np.insert(np.asarray(values, dtype=np.float64), cuts, np.nan, axis=0)
            for values in (time, *series)]
