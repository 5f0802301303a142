"""
Figures of the identified model: chain in 3D, tip uncertainty, IMU terms (figures 3, 4, 5).

Drawings are turned so that "up" is against the identified gravity (or along the first joint's
axis in microgravity): the reference frame is the IMU at home, whose z axis is rarely up.
"""

from __future__ import annotations

import math

import numpy as np

from screw_calib.core.description import link_sketch
from screw_calib.core.kinematics import FloatArray, WorkspaceUncertainty
from screw_calib.report.inputs import accuracy_section, finite_or_nan, ReportInputs
from screw_calib.report.svg import (
    Canvas, data_range, INK, joint_colour, MUTED, nice_ticks, Panel, VIRIDIS, viridis)

IMU_AXIS_COLOURS = ('#d62728', '#2ca02c', '#1f77b4')
#: Camera of the 3D figure: azimuth about "up" and elevation above the horizon [rad].
AZIMUTH_RAD = math.radians(-58.0)
ELEVATION_RAD = math.radians(22.0)
SIDE = 560.0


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


def camera() -> FloatArray:
    """Orthographic camera, shape (2, 3): drawing-frame point to (right, up) on the screen."""
    ca, sa = math.cos(AZIMUTH_RAD), math.sin(AZIMUTH_RAD)
    ce, se = math.cos(ELEVATION_RAD), math.sin(ELEVATION_RAD)
    return np.array([[-sa, ca, 0.0], [-se * ca, -se * sa, ce]])


def chain_svg(inputs: ReportInputs) -> str:
    """
    Figure 3: the identified chain at home in 3D (orthographic, fixed view).

    The link sketch (the polyline the URDF visuals follow), each joint axis as a coloured line
    through its sketch point, the IMU frame at the tip (x red, y green, z blue), and a floor
    grid under the arm for scale.

    """
    model = inputs.result.model
    turn = view_rotation(inputs)
    sketch = link_sketch(model)
    points = sketch.points @ turn.T
    centres = sketch.axis_points @ turn.T
    axes = sketch.axes @ turn.T
    extent = float(np.max(np.ptp(np.vstack([points, centres]), axis=0))) or 1.0
    half = 0.18 * extent
    every = np.vstack([points, centres - half * axes, centres + half * axes])
    step = float(nice_ticks(0.0, extent, 4)[1]) if extent > 0 else 0.1
    low = np.floor(every[:, :2].min(axis=0) / step) * step
    high = np.ceil(every[:, :2].max(axis=0) / step) * step
    floor_z = float(every[:, 2].min())
    grid = [np.array([[x, low[1], floor_z], [x, high[1], floor_z]])
            for x in np.arange(low[0], high[0] + step / 2, step)]
    grid += [np.array([[low[0], y, floor_z], [high[0], y, floor_z]])
             for y in np.arange(low[1], high[1] + step / 2, step)]
    view = camera()
    screen_all = np.vstack([every, *grid]) @ view.T
    margin = 36.0
    scale = min((SIDE - 2 * margin) / max(np.ptp(screen_all[:, 0]), 1e-9),
                (480.0 - 2 * margin) / max(np.ptp(screen_all[:, 1]), 1e-9))
    centre = 0.5 * (screen_all.min(axis=0) + screen_all.max(axis=0))

    def to_canvas(xyz: FloatArray) -> FloatArray:
        flat = (np.atleast_2d(xyz) @ view.T - centre) * scale
        return np.column_stack([SIDE / 2 + flat[:, 0], 240.0 - flat[:, 1]])

    canvas = Canvas(SIDE, 480.0, 'chain', 'Identified chain in 3D')

    def polyline(xyz: FloatArray, colour: str, width: float, kind: str = '') -> None:
        xy = to_canvas(xyz)
        canvas.path('M' + 'L'.join(f'{a:.1f} {b:.1f}' for a, b in xy), colour, width,
                    kind=kind)

    for segment in grid:
        polyline(segment, '#dfe3e8', 0.8)
    corner = to_canvas(np.array([low[0], low[1], floor_z]))[0]
    canvas.text(corner[0], corner[1] + 16.0, f'floor grid {step:g} m', 9.5, MUTED, 'middle')
    polyline(points, '#4a4f57', 3.2, 'link sketch')
    for k, (joint, c, a) in enumerate(zip(model.joints, centres, axes)):
        colour = joint_colour(k)
        polyline(np.vstack([c - half * a, c + half * a]), colour, 2.0, f'axis {joint.name}')
        dot = to_canvas(c)[0]
        canvas.path(f'M{dot[0]:.1f} {dot[1]:.1f}h0', colour, 7.0)
        label = to_canvas(c + 1.18 * half * a)[0]
        canvas.text(label[0], label[1], joint.name, 10.0, colour, 'middle', weight='600',
                    baseline='middle')
    tip = points[-1]
    for column, colour in enumerate(IMU_AXIS_COLOURS):
        polyline(np.vstack([tip, tip + turn[:, column] * 0.12 * extent]), colour, 2.0,
                 f'IMU {"xyz"[column]}')
    where = to_canvas(tip)[0]
    canvas.text(where[0] + 8.0, where[1] + 16.0, 'IMU', 10.0, INK, weight='600')
    # The drawing frame's directions, bottom left.
    origin = np.array([34.0, 446.0])
    for k, name in enumerate(('x', 'y', 'up')):
        direction = view[:, k] * np.array([1.0, -1.0]) * 22.0
        end = origin + direction
        canvas.path(f'M{origin[0]:.1f} {origin[1]:.1f}L{end[0]:.1f} {end[1]:.1f}', MUTED, 1.2)
        canvas.text(end[0] + 3.0 * np.sign(direction[0] or 1.0), end[1] - 3.0, name, 9.5,
                    MUTED, 'middle')
    return canvas.markup()


def uncertainty_svg(inputs: ReportInputs, workspace: WorkspaceUncertainty) -> str:
    """
    Figure 4: tip 1-sigma over the workspace sample: a histogram, and the tips seen from above.

    With the calibration file's ``accuracy`` section, its estimated tip RMS error is drawn on
    the histogram and named with its basis; without it the figure shows the 1-sigma alone.

    """
    sigma = np.asarray(workspace.sigma_mm, dtype=float)
    accuracy = accuracy_section(inputs.calibration)
    estimate = finite_or_nan(accuracy.get('tip_rms_mm')) if accuracy else math.nan
    truth = inputs.truth_tip_rms_mm
    canvas = Canvas(SIDE, 520.0, 'uncertainty', 'Tip uncertainty over the workspace')
    edges = np.linspace(0.0, max(float(sigma.max()), 1e-9) * 1.02, 25)
    counts, _ = np.histogram(sigma, edges)
    marks = [v for v in (estimate, truth) if v is not None and math.isfinite(v)]
    histogram = Panel(canvas, (62.0, 96.0, SIDE - 62.0 - 16.0, 120.0),
                      data_range(edges, include=marks, pad=0.02),
                      (0.0, float(counts.max()) * 1.12 or 1.0))
    histogram.frame('tip position 1σ [mm]', 'poses', tick_count=4)
    width = float(edges[1] - edges[0])
    histogram.bars(0.5 * (edges[:-1] + edges[1:]), counts.astype(float), 0.92 * width, '#4c72b0')
    median, p95 = np.percentile(sigma, [50.0, 95.0])
    histogram.vline(float(median), INK, 1.1, '5 3', kind='median')
    histogram.vline(float(p95), INK, 1.1, '2 2', kind='p95')
    legend = [(f'median 1σ {median:.2f} mm', INK, '5 3'), (f'95 % {p95:.2f} mm', INK, '2 2')]
    if math.isfinite(estimate):
        histogram.vline(estimate, '#d62728', 1.8, kind='accuracy estimate')
        legend.append((f'estimated tip RMS error {estimate:.2f} mm', '#d62728', ''))
    if truth is not None:
        histogram.vline(truth, '#2ca02c', 1.8, kind='truth')
        legend.append((f'true tip RMS error {truth:.2f} mm', '#2ca02c', ''))
    for k, (text, colour, dash) in enumerate(legend):    # two columns above the plot
        x, y = 62.0 + 240.0 * (k % 2), 56.0 + 15.0 * (k // 2)
        canvas.path(f'M{x:.1f} {y:.1f}h18', colour, 1.8, dash=dash)
        canvas.text(x + 23.0, y, text, 9.5, INK, baseline='middle')
    canvas.text(62.0, 18.0, f'{sigma.size} poses within ±{workspace.spread_rad:.1f} rad of home',
                11.5, INK, weight='600')
    if accuracy:
        basis = accuracy.get('basis', '')
        basis = '; '.join(map(str, basis)) if isinstance(basis, (list, tuple)) else str(basis)
        canvas.text(62.0, 36.0, f'accuracy basis: {basis}'[:96], 9.5, MUTED)
    else:
        canvas.text(62.0, 36.0, 'no accuracy estimate in the calibration: 1σ from the fit '
                    'covariances only', 9.5, MUTED)
    _top_view(canvas, inputs, workspace, sigma)
    return canvas.markup()


def _top_view(canvas: Canvas, inputs: ReportInputs, workspace: WorkspaceUncertainty,
              sigma: FloatArray) -> None:
    """Tip positions seen from above, coloured by their 1-sigma, with a colour bar."""
    positions = workspace.tip_positions @ view_rotation(inputs).T
    box = (62.0, 280.0, 360.0, 200.0)
    xlim = data_range(positions[:, 0], include=[0.0])
    ylim = data_range(positions[:, 1], include=[0.0])
    # Equal scales: widen the narrower range to the box's aspect.
    per_unit = min(box[2] / (xlim[1] - xlim[0]), box[3] / (ylim[1] - ylim[0]))
    xs, ys = 0.5 * box[2] / per_unit, 0.5 * box[3] / per_unit
    xm, ym = 0.5 * sum(xlim), 0.5 * sum(ylim)
    panel = Panel(canvas, box, (xm - xs, xm + xs), (ym - ys, ym + ys))
    panel.frame('x [m] (seen from above)', 'y [m]', tick_count=5)
    low, high = float(sigma.min()), float(sigma.max())
    share = (sigma - low) / (high - low) if high > low else np.zeros_like(sigma)
    order = np.argsort(sigma)
    panel.points(positions[order, 0], positions[order, 1],
                 viridis(share[order]), 2.6)
    home = panel.x(0.0), panel.y(0.0)
    canvas.path(f'M{home[0] - 6:.1f} {home[1]:.1f}h12M{home[0]:.1f} {home[1] - 6:.1f}v12',
                '#d62728', 1.8, kind='tip at home')
    canvas.path(f'M{box[0] + 4:.1f} {box[1] - 14:.1f}h10M{box[0] + 9:.1f} {box[1] - 19:.1f}v10',
                '#d62728', 1.6)
    canvas.text(box[0] + 18.0, box[1] - 14.0, 'tip at home; dots: the tip at each pose', 9.5,
                INK, baseline='middle')
    bar_left, steps = box[0] + box[2] + 40.0, len(VIRIDIS) * 4
    colours = viridis(np.linspace(0.0, 1.0, steps))
    for k, colour in enumerate(colours):
        canvas.rect(bar_left, box[1] + box[3] * (1.0 - (k + 1) / steps), 14.0,
                    box[3] / steps + 0.5, colour)
    scale = Panel(canvas, (bar_left + 14.0, box[1], 1.0, box[3]), (0.0, 1.0),
                  (low, high if high > low else low + 1e-9))
    for value in nice_ticks(low, high, 5):
        y = float(scale.y(value))
        canvas.path(f'M{bar_left + 14:.1f} {y:.1f}h4', INK, 0.8)
        canvas.text(bar_left + 21.0, y, f'{value:.2f}', 9.5, MUTED, baseline='middle')
    canvas.text(bar_left + 7.0, box[1] - 10.0, '1σ [mm]', 10.0, INK, 'middle')


def imu_terms_svg(inputs: ReportInputs) -> str:
    """
    Figure 5: biases, gyro/encoder scales, and the imu: section's matrices and lag.

    Top: gyro and accelerometer biases (every joint's windows give an independent estimate;
    the bar is their mean, the error bar one standard deviation across joints, the dots the
    estimates) and the gyro/encoder scale per joint. Bottom: the accelerometer and gyro
    matrices minus identity with their standard deviations [ppm] (the ``imu:`` section), and
    the lag line.

    """
    diagnostics = inputs.result.joints
    canvas = Canvas(SIDE, 470.0, 'imu_terms', 'IMU terms: biases, scales, matrices, lag')
    gyro = np.degrees(np.array([d.gyro_bias for d in diagnostics]))
    _bias_bars(Panel(canvas, (52.0, 34.0, 120.0, 150.0), (-0.6, 2.6), _bias_range(gyro)),
               gyro, 'gyro bias [deg/s]')
    accel = [d.accel_bias for d in diagnostics if d.accel_bias is not None]
    if accel:
        values = np.array(accel)
        _bias_bars(Panel(canvas, (232.0, 34.0, 120.0, 150.0), (-0.6, 2.6), _bias_range(values)),
                   values, 'accel bias [m/s²]')
    else:
        canvas.text(232.0, 26.0, 'accel bias', 11.5, INK, weight='600')
        for k, line in enumerate(('not separable', 'from gravity', 'in these arcs')):
            canvas.text(292.0, 90.0 + 14.0 * k, line, 10.0, MUTED, 'middle')
    names = [d.name for d in diagnostics]
    scale_ppm = 1e6 * (np.array([d.encoder_scale for d in diagnostics]) - 1.0)
    rows = np.arange(len(names), dtype=float)[::-1]
    panel = Panel(canvas, (440.0, 34.0, 104.0, 150.0), data_range(scale_ppm, include=[0.0]),
                  (-0.6, len(names) - 0.4))
    panel.frame('[ppm]', '', yticks=False, title='gyro/encoder − 1')
    panel.bars(rows, scale_ppm, 0.7, [joint_colour(k) for k in range(len(names))],
               horizontal=True)
    panel.vline(0.0, '#444444', 0.8)
    for row, name in zip(rows, names):
        canvas.text(panel.left - 4.0, float(panel.y(row)), name, 9.5, INK, 'end',
                    baseline='middle')
    _matrices(canvas, inputs)
    return canvas.markup()


def _bias_range(estimates: FloatArray) -> tuple[float, float]:
    mean = estimates.mean(axis=0)
    spread = estimates.std(axis=0, ddof=1) if estimates.shape[0] > 1 else np.zeros(3)
    return data_range(estimates, mean + spread, mean - spread, include=[0.0], pad=0.12)


def _bias_bars(panel: Panel, estimates: FloatArray, title: str) -> None:
    """Bars of the mean per axis, error bars of the spread, dots of each joint's estimate."""
    mean = estimates.mean(axis=0)
    spread = estimates.std(axis=0, ddof=1) if estimates.shape[0] > 1 else np.zeros(3)
    panel.frame('', '', title=title, tick_count=5, xticks=False)
    panel.bars(np.arange(3.0), mean, 0.62, '#8da0cb', errors=spread)
    count = estimates.shape[0]
    panel.points(np.repeat(np.arange(3) + 0.2, count), estimates.T.ravel(),
                 [joint_colour(k) for _ in range(3) for k in range(count)], 2.2)
    panel.hline(0.0, '#444444', 0.8)
    for k, axis in enumerate('xyz'):
        panel.canvas.text(float(panel.x(k)), panel.top + panel.h + 14.0, axis, 10.0, INK,
                          'middle')


def _matrices(canvas: Canvas, inputs: ReportInputs) -> None:
    """Draw the imu: section's matrices minus identity (value ± std per cell [ppm]) and the lag."""
    terms = inputs.result.model.metadata.get('imu') or {}
    # An IMU pass (or a loaded IMU calibration) is what corrected the samples: show its matrices.
    matrices = terms.get('calibration') or terms
    source = 'imu.calibration: IMU pass' if terms.get('calibration') else 'imu: section'
    top = 250.0
    canvas.text(20.0, top - 22.0, f'sensor matrices − identity [ppm] ({source})', 11.5, INK,
                weight='600')
    for m, (key, title) in enumerate((('accel_matrix', 'accelerometer'),
                                      ('gyro_matrix', 'gyro'))):
        left = 20.0 + m * 272.0
        applied = 'applied' if terms.get('calibration') or terms.get('matrices_applied') \
            else 'not applied'
        canvas.text(left, top - 6.0, f'{title} ({applied})', 10.0, MUTED)
        value = _matrix(matrices.get(key))
        std = _matrix(matrices.get(f'{key}_std'))
        if not np.isfinite(std).any():
            canvas.rect(left, top, 254.0, 128.0, '#eef1f4', kind='matrix not estimated')
            canvas.text(left + 127.0, top + 64.0, 'not estimated from this recording', 10.5,
                        MUTED, 'middle', baseline='middle')
            continue
        for i in range(3):
            for j in range(3):
                x, y = left + 86.0 * j, top + 44.0 * i
                ppm = 1e6 * (value[i, j] - (1.0 if i == j else 0.0))
                sig = 1e6 * std[i, j]
                ratio = abs(ppm) / sig if sig > 0 else 0.0
                shade = '#fde0c5' if ratio > 3.0 else '#eef1f4'
                canvas.rect(x, y, 82.0, 40.0, shade, kind='matrix cell')
                canvas.text(x + 41.0, y + 17.0, _ppm(ppm), 11.0, INK, 'middle')
                canvas.text(x + 41.0, y + 31.0, f'± {_ppm(sig, signed=False)}', 9.0, MUTED,
                            'middle')
    lag = inputs.result.lag_s * 1e3 + 0.0
    drift = finite_or_nan(terms.get('lag_drift'))
    drift_std = finite_or_nan(terms.get('lag_drift_std'))
    offset = finite_or_nan(terms.get('lag_offset_s'))
    line = f'lag {lag:+.3f} ms (IMU stamps behind encoder stamps)'
    if math.isfinite(drift):
        line += f'; clock drift {drift * 1e6:+.1f} ± {drift_std * 1e6:.1f} ppm'
    if math.isfinite(offset):
        line += f', offset {offset * 1e3:+.3f} ms'
    canvas.text(20.0, top + 152.0, line, 10.0, INK)
    notes = terms.get('unobservable') or []
    if notes:
        canvas.text(20.0, top + 170.0, f'{len(notes)} term group(s) weakly observable: see '
                    'the table below', 9.5, MUTED)
    canvas.text(20.0, top + 188.0, 'orange cell: more than 3σ from identity', 9.5, MUTED)


def _matrix(value) -> FloatArray:
    try:
        array = np.array([[math.nan if v is None else float(v) for v in row] for row in value])
    except (TypeError, ValueError):
        return np.full((3, 3), math.nan)
    return array if array.shape == (3, 3) else np.full((3, 3), math.nan)


def _ppm(value: float, signed: bool = True) -> str:
    if not math.isfinite(value):
        return '–'
    return (f'{value:+.0f}' if signed else f'{value:.0f}').replace('-', '−')
