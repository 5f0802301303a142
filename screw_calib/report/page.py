"""
The report page: one self-contained HTML file (inline CSS and SVG, no script, no fetches).

Layout, top to bottom: a verdict banner and the key figures, then the six figures (timeline,
per-joint fit, chain, tip uncertainty, IMU terms, warnings with what to do), then the per-joint
table. Every figure is a ``<figure data-figure="N">``.
"""

from __future__ import annotations

import datetime
from html import escape
import math

import numpy as np

from screw_calib.report.advice import advice_for
from screw_calib.report.inputs import accuracy_section, finite_or_nan, ReportInputs
from screw_calib.report.svg import joint_colour

CSS = """
:root { --ink: #1d2430; --muted: #5b6472; --line: #dde1e6; --card: #ffffff; --bg: #f3f5f7;
        --ok: #1e7b34; --warn: #a15c00; --ok-bg: #e6f4ea; --warn-bg: #fff4e0; }
* { box-sizing: border-box; }
body { margin: 0; background: var(--bg); color: var(--ink);
       font: 14px/1.45 system-ui, -apple-system, 'Segoe UI', 'DejaVu Sans', sans-serif; }
main { max-width: 1440px; margin: 0 auto; padding: 18px 22px 40px; }
header h1 { font-size: 21px; margin: 0 0 2px; }
header p { margin: 0; color: var(--muted); font-size: 12.5px; }
.banner { margin: 12px 0; padding: 10px 14px; border-radius: 6px; font-weight: 600; }
.banner.ok { background: var(--ok-bg); color: var(--ok); border: 1px solid #b7dfc2; }
.banner.warn { background: var(--warn-bg); color: var(--warn); border: 1px solid #f0d29c; }
.banner a { color: inherit; }
.tiles { display: grid; grid-template-columns: repeat(auto-fit, minmax(165px, 1fr));
         gap: 10px; margin-bottom: 14px; }
.tile { background: var(--card); border: 1px solid var(--line); border-radius: 6px;
        padding: 8px 12px; }
.tile .label { color: var(--muted); font-size: 11.5px; font-weight: 600;
               letter-spacing: .03em; }
.tile .value { font-size: 19px; font-weight: 650; overflow-wrap: anywhere; }
.tile .note { color: var(--muted); font-size: 11.5px; }
.grid { display: grid; grid-template-columns: repeat(2, minmax(0, 1fr)); gap: 14px; }
.wide { grid-column: 1 / -1; }
figure { margin: 0; background: var(--card); border: 1px solid var(--line); border-radius: 6px;
         padding: 10px 12px 12px; min-width: 0; overflow-x: auto; }
figure h2 { font-size: 15px; margin: 0 0 4px; }
figcaption { color: var(--muted); font-size: 12.5px; margin-top: 4px; }
svg.plot { width: 100%; height: auto; display: block; }
table { border-collapse: collapse; width: 100%; font-size: 12.5px; }
th, td { text-align: left; padding: 5px 8px; border-bottom: 1px solid var(--line);
         vertical-align: top; }
th { color: var(--muted); font-weight: 600; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.swatch { display: inline-block; width: 10px; height: 10px; border-radius: 2px;
          margin-right: 6px; }
.none { color: var(--ok); font-weight: 600; }
.stack { display: flex; flex-direction: column; gap: 14px; min-width: 0; }
table.terms { margin-top: 6px; }
table.terms td:first-child { min-width: 170px; }
ul.warnings { margin: 0; padding-left: 16px; }
ul.warnings li + li { margin-top: 3px; }
table.joints { font-size: 12px; }
table.joints td { white-space: nowrap; padding: 4px 5px; }
table.joints th { padding: 4px 5px; }
@media (max-width: 900px) { .grid { grid-template-columns: 1fr; } }
@media print { body { background: #fff; } figure { break-inside: avoid; } }
"""


def page_html(inputs: ReportInputs, figures: dict[int, str], sigma_mm: np.ndarray) -> str:
    """
    Assemble the page.

    Parameters
    ----------
    inputs : ReportInputs
        The run.
    figures : dict of int to str
        Inline SVG markup of figures 1-5 by number.
    sigma_mm : numpy.ndarray, shape (P,)
        Tip 1-sigma over the workspace sample [mm] (for the key figures).

    Returns
    -------
    str
        The HTML document.

    """
    result = inputs.result
    warnings = tuple(inputs.warnings)
    written = datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d %H:%M UTC')
    if warnings:
        banner = (f'<div class="banner warn">{len(warnings)} warning'
                  f'{"s" if len(warnings) != 1 else ""}: the calibration was written, but '
                  f'<a href="#warnings">read what to do</a> before trusting it.</div>')
    else:
        banner = ('<div class="banner ok">Calibration written, no warnings: every joint was '
                  'observed well.</div>')
    body = [
        '<header>',
        f'<h1>screw_calib calibration report &middot; {result.model.dof} joints</h1>',
        f'<p>{escape(inputs.source)} &middot; {escape(inputs.tool)} &middot; method '
        f'{escape(str(result.method))} &middot; written {written}</p>',
        '</header>', banner, _tiles(inputs, sigma_mm), '<div class="grid">',
        _figure(1, 'Recording timeline', figures[1],
                'Joint positions relative to home, gyro and accelerometer magnitudes. Shaded: '
                'the single-joint windows the fit used (joint colour), hatched: excluded '
                'intervals (several joints moving), teal: the IMU pass, olive: the '
                'verification moves (when the run had them).', wide=True),
        _figure(2, 'Per-joint fit', figures[2],
                "The identification's filtered rows over each joint's windows: gyro rate "
                'about the joint axis, specific force x/y/z (red/green/blue) in the IMU frame, '
                'measured (solid) and modelled (dashed black), and the specific-force residual. '
                'A good fit leaves a flat, noise-like residual.', wide=True),
        _figure(3, 'Identified chain', figures[3],
                'At home: the link sketch the URDF visuals follow (grey), each joint axis '
                '(colour) and the IMU frame at the tip (x red, y green, z blue). Up is against '
                'gravity (first joint axis in microgravity).'),
        _figure(4, 'Tip uncertainty over the workspace', figures[4],
                'First-order tip position 1σ from the identified axis and point covariances, '
                'at random poses within ±0.5 rad of home, with the estimated tip RMS error of '
                "the calibration file's accuracy section when it has one (red); below, the "
                'tip positions seen from above coloured by their 1σ.'),
        _figure(5, 'IMU terms', figures[5] + _imu_terms_table(result),
                "Biases: mean of the joints' independent estimates, error bar ±1σ across "
                'them (dots: each joint). Scale: gyro rate over encoder rate about each axis '
                "(0 ppm = encoders in radians). Matrices: the calibration file's imu: "
                'section, accelerometer and gyro matrix minus identity, each cell its value '
                'and 1σ in ppm (applied: the identification corrected the samples with it). '
                'Lag: IMU stamps behind encoder stamps, with the clock drift.'),
        '<div class="stack">', _warnings_figure(warnings), _joint_table(result), '</div>',
        '</div>',
    ]
    return ('<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f'<title>screw_calib report: {escape(inputs.source)}</title>\n'
            f'<style>{CSS}</style>\n</head>\n<body>\n<main>\n' + '\n'.join(body)
            + '\n</main>\n</body>\n</html>\n')


def _figure(number: int, title: str, svg: str, caption: str, wide: bool = False) -> str:
    css = ' class="wide"' if wide else ''
    return (f'<figure data-figure="{number}" id="figure-{number}"{css}>'
            f'<h2>{number}. {escape(title)}</h2>{svg}'
            f'<figcaption>{escape(caption)}</figcaption></figure>')


def _tile(label: str, value: str, note: str = '') -> str:
    note_html = f'<div class="note">{escape(note)}</div>' if note else ''
    return (f'<div class="tile"><div class="label">{escape(label)}</div>'
            f'<div class="value">{escape(value)}</div>{note_html}</div>')


def _tiles(inputs: ReportInputs, sigma_mm: np.ndarray) -> str:
    result = inputs.result
    recording = inputs.recording
    duration = float((recording.imu_stamp_ns[-1] - recording.imu_stamp_ns[0]) * 1e-9)
    median, p95 = np.percentile(sigma_mm, [50.0, 95.0])
    arcs = sum(len(j.arcs) for j in result.joints)
    tiles = [
        _tile('tip 1σ (median / 95 %)', f'{median:.2f} / {p95:.2f} mm',
              'workspace ±0.5 rad of home'),
    ]
    accuracy = accuracy_section(inputs.calibration)
    estimate = finite_or_nan(accuracy.get('tip_rms_mm'))
    if math.isfinite(estimate):
        tiles.append(_tile('estimated tip RMS error', f'{estimate:.2f} mm',
                           'accuracy section of the calibration'))
    if inputs.truth_tip_rms_mm is not None:
        tiles.append(_tile('tip RMS vs truth', f'{inputs.truth_tip_rms_mm:.2f} mm',
                           'mock arm ground truth'))
    worst_axis = max((finite_or_nan(j.quality.axis_std_deg) for j in result.model.joints
                      if j.quality is not None), default=math.nan)
    tiles += [
        _tile('worst axis 1σ', f'{worst_axis:.4f} deg'),
        _tile('IMU-encoder lag', f'{result.lag_s * 1e3 + 0.0:+.2f} ms', 'IMU stamps behind'),
        _tile('gravity', f'{result.gravity_magnitude:.3f} m/s²' if result.gravity_detected
              else 'off', 'modelled' if result.gravity_detected else 'microgravity'),
        _tile('recording', f'{duration:.1f} s',
              f'{recording.imu_stamp_ns.size} IMU, {recording.joint_stamp_ns.size} joint '
              f'samples, {arcs} arcs'),
    ]
    tiles += [_tile(label, value, note) for label, (value, note) in inputs.facts.items()]
    return '<div class="tiles">' + ''.join(tiles) + '</div>'


def _warnings_figure(warnings: tuple[str, ...]) -> str:
    if warnings:
        # One row per action: warnings that call for the same fix are listed together.
        grouped: dict[str, list[str]] = {}
        for text in warnings:
            grouped.setdefault(advice_for(text), []).append(text)
        rows = ''.join(
            '<tr><td><ul class="warnings">' + ''.join(f'<li>{escape(t)}</li>' for t in texts)
            + f'</ul></td><td>{escape(advice)}</td></tr>' for advice, texts in grouped.items())
        content = (f'<table><thead><tr><th>warning</th><th>what to do</th></tr></thead>'
                   f'<tbody>{rows}</tbody></table>')
    else:
        content = ('<table><tbody><tr><td class="none">No warnings: nothing to do.</td></tr>'
                   '</tbody></table>')
    return (f'<figure data-figure="6" id="warnings"><h2>6. Warnings and what to do</h2>'
            f'{content}</figure>')


def _imu_terms_table(result) -> str:
    """Biases (mean and spread across the joints' estimates), lag, and the scale per joint."""
    diagnostics = result.joints
    rows = []
    gyro = np.degrees(np.array([d.gyro_bias for d in diagnostics]))
    rows.append(_spread_row('gyro bias [deg/s]', gyro, 4))
    accel = [d.accel_bias for d in diagnostics if d.accel_bias is not None]
    if accel:
        rows.append(_spread_row('accel bias [m/s²]', np.array(accel), 4))
    else:
        rows.append('<tr><td>accel bias</td><td colspan="3">not separable from gravity in '
                    'these arcs</td></tr>')
    scales = ', '.join(f'{escape(d.name)} {1e6 * (d.encoder_scale - 1.0):+.0f}'
                       for d in diagnostics)
    rows.append(f'<tr><td>gyro/encoder rate − 1 [ppm]</td><td colspan="3">{scales}</td></tr>')
    used = ', '.join(f'{escape(d.name)} {d.gyro_scale:.4f}' for d in diagnostics
                     if d.gyro_scale != 1.0)
    rows.append('<tr><td>gyro scale in the lever arms</td><td colspan="3">'
                f'{used or "1 on every joint (no significant gyro scale)"}</td></tr>')
    rows.append(f'<tr><td>lag [ms]</td><td colspan="3">{result.lag_s * 1e3 + 0.0:+.3f} '
                '(IMU stamps behind encoder stamps)</td></tr>')
    terms = result.model.metadata.get('imu') or {}
    for note in terms.get('unobservable') or []:
        rows.append(f'<tr><td>weakly observable</td><td colspan="3">{escape(str(note))}'
                    '</td></tr>')
    return ('<table class="terms"><thead><tr><th>term</th><th>x</th><th>y</th><th>z</th>'
            '</tr></thead><tbody>' + ''.join(rows) + '</tbody></table>')


def _spread_row(label: str, estimates: np.ndarray, digits: int) -> str:
    mean = estimates.mean(axis=0)
    spread = estimates.std(axis=0, ddof=1) if estimates.shape[0] > 1 else np.full(3, math.nan)
    cells = ''.join(f'<td class="num">{m:+.{digits}f} ± {s:.{digits}f}</td>'
                    for m, s in zip(mean, spread))
    return (f'<tr><td>{escape(label)}<br><small>mean ± 1σ of {estimates.shape[0]} joints'
            f'</small></td>{cells}</tr>')


def _joint_table(result) -> str:
    rows = []
    for k, joint in enumerate(result.model.joints):
        quality = joint.quality
        axis = ', '.join(f'{v:+.3f}' for v in joint.axis)
        point = ', '.join(f'{1e3 * v:+.1f}' for v in joint.point)
        arcs = quality.arcs if quality else 0
        values = [finite_or_nan(getattr(quality, name, math.nan))
                  for name in ('residual_rms', 'axis_std_deg', 'point_std_mm')]
        rows.append(
            f'<tr><td><span class="swatch" style="background:{joint_colour(k)}"></span>'
            f'{escape(joint.name)}</td><td class="num">[{axis}]</td>'
            f'<td class="num">[{point}]</td><td class="num">{arcs}</td>'
            f'<td class="num">{values[0]:.4f}</td><td class="num">{values[1]:.4f}</td>'
            f'<td class="num">{values[2]:.3f}</td></tr>')
    return ('<figure id="joints"><h2>Joints (reference frame: IMU at home)</h2>'
            '<table class="joints"><thead><tr><th>joint</th><th>axis (unit)</th>'
            '<th>point [mm]</th><th>arcs</th><th>resid. [m/s²]</th><th>axis 1σ [°]</th>'
            '<th>point 1σ [mm]</th></tr></thead><tbody>' + ''.join(rows)
            + '</tbody></table></figure>')
