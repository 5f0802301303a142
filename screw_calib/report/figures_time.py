"""Figures over time: the recording timeline (figure 1) and the per-joint fit (figure 2)."""

from __future__ import annotations

import math

import numpy as np

from screw_calib.report.inputs import envelope, ReportInputs
from screw_calib.report.svg import joint_colour, new_figure, styled, svg_markup

PHASE_COLOURS = {'imu_pass': '#17becf', 'verification': '#bcbd22', 'arcs': '#9edae5',
                 'other': '#c7c7c7'}
EXCLUDED_COLOUR = '#b0b0b0'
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
    Shade windows, excluded intervals and phases on every panel; label them above the top one.

    Returns the names of the joints whose windows got a label.

    """
    top = axes[0]
    transform = top.get_xaxis_transform()
    labelled = set()
    for k, joint in enumerate(inputs.result.joints):
        for start, end in joint.windows:
            for ax in axes:
                ax.axvspan(start, end, color=joint_colour(k), alpha=0.10, lw=0)
            if (end - start) / span >= MIN_LABEL_SHARE:
                top.text(0.5 * (start + end), 1.01, joint.name, transform=transform,
                         ha='center', va='bottom', fontsize=7.5, color=joint_colour(k),
                         fontweight='bold')
                labelled.add(joint.name)
    for skipped in inputs.result.skipped_intervals:
        for ax in axes:
            ax.axvspan(skipped.start_s, skipped.end_s, facecolor='none', hatch='////',
                       edgecolor=EXCLUDED_COLOUR, lw=0)
        if (skipped.end_s - skipped.start_s) / span >= MIN_LABEL_SHARE:
            top.text(0.5 * (skipped.start_s + skipped.end_s), 0.03, 'excluded',
                     transform=transform, ha='center', va='bottom', fontsize=7,
                     color='#555555')
    for phase in inputs.phases:
        colour = PHASE_COLOURS.get(phase.kind, PHASE_COLOURS['other'])
        for ax in axes:
            ax.axvspan(phase.start_s, phase.end_s, color=colour, alpha=0.18, lw=0)
        if (phase.end_s - phase.start_s) / span >= MIN_LABEL_SHARE:
            top.text(0.5 * (phase.start_s + phase.end_s), 0.97, phase.label,
                     transform=transform, ha='center', va='top', fontsize=7, color='#333333')
    return labelled


@styled
def fit_svg(inputs: ReportInputs) -> str:
    """
    Figure 2: per joint, measured vs modelled filtered gyro and specific force, and residuals.

    One column per joint: the gyro rate about the joint axis and the specific-force magnitude
    over the joint's arcs (measured solid, modelled dashed), then their residuals.

    """
    traces = getattr(inputs.result, 'fit_traces', None) or ()
    n = len(traces)
    if n == 0:
        figure = new_figure(11.0, 0.8)
        figure.text(0.5, 0.5, 'no fit traces in this result', ha='center', va='center')
        return svg_markup(figure, 'fit', 'Per-joint fit: not available')
    columns = min(n, 4)
    rows = math.ceil(n / columns)
    figure = new_figure(11.0, 2.7 * rows)
    grid = figure.subfigures(rows, columns, squeeze=False)
    for k, trace in enumerate(traces):
        sub = grid[k // columns][k % columns]
        axes = sub.subplots(2, 1, sharex=True, height_ratios=(2.0, 1.0))
        index = inputs.result.model.names.index(trace.name)
        colour = joint_colour(index)
        time, measured = envelope(trace.time_s, trace.measured_accel)
        _, modelled = envelope(trace.time_s, trace.modelled_accel)
        axes[0].plot(time, np.linalg.norm(measured, axis=1), color=colour, lw=0.9,
                     label='measured |f|')
        axes[0].plot(time, np.linalg.norm(modelled, axis=1), color='#222222', lw=0.8,
                     ls='--', label='model |f|')
        gyro_axis = trace.measured_gyro @ trace.body_axis
        model_axis = trace.modelled_gyro @ trace.body_axis
        time, gyro_pair = envelope(trace.time_s, np.column_stack([gyro_axis, model_axis]))
        twin = axes[0].twinx()
        twin.plot(time, np.degrees(gyro_pair[:, 0]), color=colour, lw=0.6, alpha=0.45)
        twin.plot(time, np.degrees(gyro_pair[:, 1]), color='#222222', lw=0.5, ls=':',
                  alpha=0.7)
        twin.set_ylabel('gyro about axis [deg/s]', fontsize=7)
        twin.grid(False)
        axes[0].set_title(f'{trace.name}: {len(trace.arc_starts_s)} arcs')
        axes[0].set_ylabel('|f| [m/s²]')
        axes[0].legend(loc='upper right', fontsize=6.5)
        residual = np.linalg.norm(trace.measured_accel - trace.modelled_accel, axis=1)
        time, residual = envelope(trace.time_s, residual)
        axes[1].plot(time, residual, color=colour, lw=0.7)
        axes[1].set_ylabel('|residual| [m/s²]', fontsize=7)
        axes[1].set_xlabel("time in the joint's windows [s]", fontsize=7)
    return svg_markup(figure, 'fit', 'Per-joint fit: measured vs modelled')
