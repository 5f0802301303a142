"""
Figures of the identified model: chain in 3D, tip uncertainty, IMU terms (figures 3, 4, 5).

Drawings are turned so that "up" is against the identified gravity (or along the first joint's
axis in microgravity): the reference frame is the IMU at home, whose z axis is rarely up.
"""

from __future__ import annotations

import numpy as np

from screw_calib.core.description import link_sketch
from screw_calib.core.kinematics import FloatArray, WorkspaceUncertainty
from screw_calib.report.inputs import ReportInputs
from screw_calib.report.svg import joint_colour, new_figure, styled, svg_markup

IMU_AXIS_COLOURS = ('#d62728', '#2ca02c', '#1f77b4')


def view_rotation(inputs: ReportInputs) -> FloatArray:
    """
    Rotation from the reference frame to the drawing frame (z up), shape (3, 3).

    Up is ``-gravity`` when gravity was identified, else the first joint's axis. The drawing's
    x axis is the reference x axis made horizontal (or y when x is nearly vertical).

    """
    result = inputs.result
    gravity = np.asarray(result.gravity_reference, dtype=np.float64)
    if result.gravity_detected and np.linalg.norm(gravity) > 0.0:
        up = -gravity / np.linalg.norm(gravity)
    else:
        up = np.asarray(result.model.joints[0].axis, dtype=np.float64)
    seed = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x_axis = seed - (seed @ up) * up
    x_axis /= np.linalg.norm(x_axis)
    return np.vstack([x_axis, np.cross(up, x_axis), up])


@styled
def chain_svg(inputs: ReportInputs) -> str:
    """
    Figure 3: the identified chain at home in 3D.

    The link sketch (the polyline the URDF visuals follow), each joint axis as a coloured line
    through its sketch point, and the IMU frame at the tip (x red, y green, z blue).

    """
    model = inputs.result.model
    turn = view_rotation(inputs)
    sketch = link_sketch(model)
    points = sketch.points @ turn.T
    extent = float(np.max(np.ptp(points, axis=0))) or 1.0
    figure = new_figure(5.6, 4.8, left=0.0, right=1.0, top=1.0, bottom=0.02)
    ax = figure.add_subplot(projection='3d')
    ax.plot(*points.T, color='#444444', lw=2.4, solid_capstyle='round', label='link sketch')
    half = 0.18 * extent
    for k, (joint, centre, axis) in enumerate(zip(model.joints, sketch.axis_points,
                                                  sketch.axes)):
        c, a = turn @ centre, turn @ axis
        ends = np.vstack([c - half * a, c + half * a])
        ax.plot(*ends.T, color=joint_colour(k), lw=1.6)
        ax.scatter(*c, color=joint_colour(k), s=18, depthshade=False)
        ax.text(*(c + 1.12 * half * a), joint.name, color=joint_colour(k), fontsize=7.5,
                ha='center', va='center')
    tip = points[-1]
    for column, colour in enumerate(IMU_AXIS_COLOURS):
        direction = turn[:, column] * 0.12 * extent
        ax.quiver(*tip, *direction, color=colour, lw=1.4, arrow_length_ratio=0.25)
    ax.text(*(tip - np.array([0.0, 0.0, 0.06 * extent])), 'IMU', fontsize=7.5)
    _equal_box(ax, np.vstack([points, sketch.axis_points @ turn.T]), extent)
    ax.set_xlabel('x [m]', labelpad=-6)
    ax.set_ylabel('y [m]', labelpad=-6)
    ax.set_zlabel('up [m]', labelpad=-6)
    ax.tick_params(pad=-2, labelsize=6.5)
    ax.view_init(elev=22, azim=-58)
    return svg_markup(figure, 'chain', 'Identified chain in 3D')


def _equal_box(ax, points: FloatArray, extent: float) -> None:
    """Equal scales on the three axes around the points."""
    centre = 0.5 * (points.min(axis=0) + points.max(axis=0))
    half = 0.6 * max(extent, 1e-3)
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


@styled
def uncertainty_svg(inputs: ReportInputs, workspace: WorkspaceUncertainty) -> str:
    """Figure 4: tip 1-sigma over the workspace sample, a histogram and a top view coloured."""
    sigma = workspace.sigma_mm
    figure = new_figure(5.6, 4.8, left=0.12, right=0.97, top=0.93, bottom=0.09, hspace=0.45)
    top, bottom = figure.subplots(2, 1, height_ratios=(1.0, 1.3))
    top.hist(sigma, bins=24, color='#4c72b0', edgecolor='white', linewidth=0.5)
    median, p95 = np.percentile(sigma, [50.0, 95.0])
    top.axvline(median, color='#222222', lw=0.9, ls='--', label=f'median {median:.2f} mm')
    top.axvline(p95, color='#222222', lw=0.9, ls=':', label=f'95 % {p95:.2f} mm')
    if inputs.truth_tip_rms_mm is not None:
        top.axvline(inputs.truth_tip_rms_mm, color='#d62728', lw=1.2,
                    label=f'true RMS error {inputs.truth_tip_rms_mm:.2f} mm')
    top.legend(loc='upper left', fontsize=7, framealpha=0.9, frameon=True)
    top.set_xlabel('tip position 1σ [mm]')
    top.set_ylabel('poses')
    top.set_title(f'{sigma.size} poses within ±{workspace.spread_rad:.1f} rad of home')
    positions = workspace.tip_positions @ view_rotation(inputs).T
    order = np.argsort(sigma)
    scatter = bottom.scatter(positions[order, 0], positions[order, 1], c=sigma[order], s=9,
                             cmap='viridis', linewidths=0)
    bottom.scatter([0.0], [0.0], marker='+', color='#d62728', s=60, label='tip at home')
    bottom.set_aspect('equal', adjustable='datalim')
    bottom.set_xlabel('x [m] (seen from above)')
    bottom.set_ylabel('y [m]')
    bottom.legend(loc='lower right', fontsize=6.5)
    colourbar = figure.colorbar(scatter, ax=bottom, shrink=0.9)
    colourbar.set_label('1σ [mm]')
    return svg_markup(figure, 'uncertainty', 'Tip uncertainty over the workspace')


@styled
def imu_terms_svg(inputs: ReportInputs) -> str:
    """
    Figure 5: gyro and accelerometer biases and the gyro/encoder scale per joint, with spreads.

    Every joint's windows give an independent bias estimate; the bar is their mean and the
    error bar one standard deviation of the estimates across joints (dots: the estimates).

    """
    diagnostics = inputs.result.joints
    figure = new_figure(5.6, 3.2, left=0.1, right=0.98, top=0.9, bottom=0.14, wspace=0.6)
    gyro_ax, accel_ax, scale_ax = figure.subplots(1, 3, width_ratios=(1.0, 1.0, 1.3))
    gyro = np.degrees(np.array([d.gyro_bias for d in diagnostics]))
    _bias_bars(gyro_ax, gyro, 'gyro bias [deg/s]')
    accel = [d.accel_bias for d in diagnostics if d.accel_bias is not None]
    if accel:
        _bias_bars(accel_ax, np.array(accel), 'accel bias [m/s²]')
    else:
        accel_ax.text(0.5, 0.5, 'accelerometer bias\nnot separable\nfrom gravity here',
                      ha='center', va='center', fontsize=7.5, transform=accel_ax.transAxes)
        accel_ax.set_xticks([])
        accel_ax.set_yticks([])
        accel_ax.set_title('accel bias')
    names = [d.name for d in diagnostics]
    scale_ppm = 1e6 * (np.array([d.encoder_scale for d in diagnostics]) - 1.0)
    scale_ax.barh(range(len(names)), scale_ppm,
                  color=[joint_colour(k) for k in range(len(names))])
    scale_ax.set_yticks(range(len(names)), names)
    scale_ax.invert_yaxis()
    scale_ax.axvline(0.0, color='#444444', lw=0.6)
    scale_ax.set_xlabel('[ppm]')
    scale_ax.set_title('gyro/encoder scale − 1', fontsize=8.5)
    return svg_markup(figure, 'imu_terms', 'IMU terms: biases, scales, lag')


def _bias_bars(ax, estimates: FloatArray, title: str) -> None:
    """Bars of the mean per axis, error bars of the spread, dots of each joint's estimate."""
    mean = estimates.mean(axis=0)
    spread = estimates.std(axis=0, ddof=1) if estimates.shape[0] > 1 else np.zeros(3)
    ax.bar(range(3), mean, yerr=spread, color='#8da0cb', capsize=3, error_kw={'lw': 0.8})
    count = estimates.shape[0]
    ax.scatter(np.tile(np.arange(3) + 0.18, count), estimates.ravel(), s=7, zorder=3,
               c=[joint_colour(k) for k in range(count) for _ in range(3)])  # one collection
    ax.axhline(0.0, color='#444444', lw=0.6)
    ax.set_xticks(range(3), ['x', 'y', 'z'])
    ax.set_title(title, fontsize=8.5)
