"""
Inline SVG plots written directly: panels with ticks, lines, shaded spans, bars and points.

The report's figures are a few thousand vertices of lines, spans and labels. Writing their SVG
here costs milliseconds; the plotting library it replaces cost about 0.7-1 s of import and
0.3 s per figure (``benchmarks/bench_report.py`` measures both). Coordinates are viewBox units
(about CSS pixels: the page scales the figure to its column), rounded to 0.1.
"""

from __future__ import annotations

from html import escape
import math
from typing import Iterable, Sequence

import numpy as np

#: Joint colours (tab10), also used by the HTML page for the joint table.
JOINT_COLOURS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
                 '#7f7f7f', '#bcbd22', '#17becf')
INK = '#1d2430'
MUTED = '#5b6472'
GRID = '#e6e8eb'
FONT = "system-ui, -apple-system, 'Segoe UI', 'DejaVu Sans', Arial, sans-serif"
#: Viridis at nine equal steps (the colour scale of the uncertainty figure).
VIRIDIS = ('#440154', '#472d7b', '#3b528b', '#2c728e', '#21918c', '#28ae80', '#5ec962',
           '#addc30', '#fde725')


def joint_colour(index: int) -> str:
    """Return the colour of joint ``index`` (0-based), cycling."""
    return JOINT_COLOURS[index % len(JOINT_COLOURS)]


def viridis(share: np.ndarray) -> list[str]:
    """Return viridis colours for values in [0, 1] (clipped), one per value."""
    stops = np.array([[int(c[i:i + 2], 16) for i in (1, 3, 5)] for c in VIRIDIS], dtype=float)
    where = np.clip(np.asarray(share, dtype=float), 0.0, 1.0) * (len(VIRIDIS) - 1)
    low = np.minimum(where.astype(int), len(VIRIDIS) - 2)
    mix = (where - low)[:, None]
    rgb = np.rint(stops[low] * (1.0 - mix) + stops[low + 1] * mix).astype(int)
    return [f'#{r:02x}{g:02x}{b:02x}' for r, g, b in rgb]


def nice_ticks(low: float, high: float, count: int = 5) -> np.ndarray:
    """Return about ``count`` round tick values (1, 2, 5 x 10^k steps) within [low, high]."""
    if not (math.isfinite(low) and math.isfinite(high)) or high <= low:
        return np.array([low]) if math.isfinite(low) else np.array([])
    raw = (high - low) / max(count, 1)
    power = 10.0 ** math.floor(math.log10(raw))
    step = next(m * power for m in (1.0, 2.0, 2.5, 5.0, 10.0) if m * power >= raw)
    first = math.ceil(low / step - 1e-9) * step
    ticks = np.arange(first, high + step * 1e-9, step)
    return np.where(np.abs(ticks) < step * 1e-9, 0.0, ticks)


def tick_text(values: np.ndarray) -> list[str]:
    """Format tick values with the fewest decimals (up to 6) that show them exactly."""
    decimals = next((d for d in range(7)
                     if np.allclose(values * 10 ** d, np.round(values * 10 ** d), atol=1e-6)), 6)
    return [f'{v:.{decimals}f}'.replace('-', '\u2212') for v in values]


def data_range(*arrays: np.ndarray, pad: float = 0.06, include: Sequence[float] = (),
               share: float = 1.0) -> tuple[float, float]:
    """
    Return the finite range of the arrays (and ``include``), widened by ``pad``.

    ``share`` < 1 keeps the central share of the values only (a residual's rare spikes then
    leave the panel instead of flattening the rest; lines are clipped at its edge).

    """
    finite = [a[np.isfinite(a)] for a in (np.asarray(x, dtype=float).ravel() for x in arrays)]
    finite = [a for a in finite if a.size]
    if finite and share < 1.0:
        values = np.concatenate(finite)
        tail = 50.0 * (1.0 - share)
        finite = [np.percentile(values, [tail, 100.0 - tail])]
    finite.append(np.asarray(include, dtype=float))
    values = np.concatenate(finite)
    if values.size == 0:
        return -1.0, 1.0
    low, high = float(values.min()), float(values.max())
    if high - low < 1e-12:
        half = max(abs(high) * 0.1, 1e-9)
        return low - half, high + half
    margin = pad * (high - low)
    return low - margin, high + margin


def _number(value: float) -> str:
    return f'{value:.1f}'.rstrip('0').rstrip('.') if math.isfinite(value) else '0'


class Canvas:
    """
    One SVG figure: a list of elements written out by ``markup``.

    Parameters
    ----------
    width, height : float
        viewBox size [units; about CSS pixels at full width].
    name : str
        Prefix of every element id (several inline figures never share one).
    label : str
        Accessible name of the figure.

    """

    def __init__(self, width: float, height: float, name: str, label: str) -> None:
        """Start an empty figure."""
        self.width, self.height, self.name, self.label = width, height, name, label
        self.parts: list[str] = []
        self.defs: list[str] = []

    def add(self, markup: str) -> None:
        """Append raw SVG markup."""
        self.parts.append(markup)

    def path(self, d: str, stroke: str = 'none', width: float = 1.0, fill: str = 'none',
             dash: str = '', opacity: float = 1.0, kind: str = '') -> None:
        """Append a ``<path>`` (``kind`` becomes its ``data-kind``, for readers and tests)."""
        attributes = [f'd="{d}"', f'fill="{fill}"']
        if stroke != 'none':
            attributes += [f'stroke="{stroke}"', f'stroke-width="{width:g}"',
                           'stroke-linejoin="round"']
        if dash:
            attributes.append(f'stroke-dasharray="{dash}"')
        if opacity < 1.0:
            attributes.append(f'opacity="{opacity:g}"')
        if kind:
            attributes.append(f'data-kind="{escape(kind)}"')
        self.parts.append(f'<path {" ".join(attributes)}/>')

    def rect(self, x: float, y: float, w: float, h: float, fill: str, opacity: float = 1.0,
             stroke: str = 'none', kind: str = '') -> None:
        """Append a rectangle (as a path)."""
        self.path(f'M{_number(x)} {_number(y)}h{_number(w)}v{_number(h)}h{_number(-w)}Z',
                  stroke=stroke, width=0.8, fill=fill, opacity=opacity, kind=kind)

    def text(self, x: float, y: float, text: str, size: float = 11.0, colour: str = INK,
             anchor: str = 'start', weight: str = '', rotate: float = 0.0,
             baseline: str = '') -> None:
        """Append a text label (``baseline`` 'middle' or 'hanging': placed by centre or top)."""
        attributes = [f'x="{_number(x)}"', f'y="{_number(y)}"', f'font-size="{size:g}"',
                      f'fill="{colour}"']
        if anchor != 'start':
            attributes.append(f'text-anchor="{anchor}"')
        if weight:
            attributes.append(f'font-weight="{weight}"')
        if baseline:
            attributes.append(f'dominant-baseline="{baseline}"')
        if rotate:
            attributes.append(f'transform="rotate({rotate:g} {_number(x)} {_number(y)})"')
        self.parts.append(f'<text {" ".join(attributes)}>{escape(text)}</text>')

    def hatch(self) -> str:
        """Return the ``fill`` value of a grey diagonal hatch pattern, defined once per figure."""
        key = f'{self.name}-hatch'
        if not self.defs:
            self.defs.append(f'<pattern id="{key}" width="6" height="6" patternUnits='
                             '"userSpaceOnUse" patternTransform="rotate(45)"><path d="M0 0V6" '
                             'stroke="#9a9a9a" stroke-width="1.2"/></pattern>')
        return f'url(#{key})'

    def markup(self) -> str:
        """Return the ``<svg>`` element (scales with its container; text stays text)."""
        defs = f'<defs>{"".join(self.defs)}</defs>' if self.defs else ''
        return (f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {self.width:g} '
                f'{self.height:g}" class="plot" role="img" aria-label="{escape(self.label)}" '
                f'font-family="{escape(FONT)}">{defs}{"".join(self.parts)}</svg>')


class Panel:
    """
    A rectangle of a canvas with data axes: ``x``/``y`` map data to canvas units.

    Parameters
    ----------
    canvas : Canvas
    box : (left, top, width, height)
        Plot area in canvas units.
    xlim, ylim : (float, float)
        Data ranges.

    """

    def __init__(self, canvas: Canvas, box: tuple[float, float, float, float],
                 xlim: tuple[float, float], ylim: tuple[float, float]) -> None:
        """Map the data ranges onto the box."""
        self.canvas = canvas
        self.left, self.top, self.w, self.h = box
        self.xlim, self.ylim = xlim, ylim

    def x(self, values):
        """Return the canvas abscissa of data values."""
        low, high = self.xlim
        return self.left + (np.asarray(values, dtype=float) - low) / (high - low) * self.w

    def y(self, values):
        """Return the canvas ordinate of data values, up being up."""
        low, high = self.ylim
        return self.top + self.h - (np.asarray(values, dtype=float) - low) / (high - low) * self.h

    def frame(self, xlabel: str = '', ylabel: str = '', xticks: bool = True,
              title: str = '', yticks: bool = True, tick_count: int = 5) -> None:
        """Draw the grid, the left and bottom axis lines, tick labels, axis labels, title."""
        c = self.canvas
        bottom = self.top + self.h
        grid = []
        if yticks:
            values = nice_ticks(*self.ylim, count=max(2, min(tick_count, int(self.h / 22))))
            for value, text in zip(values, tick_text(values)):
                y = float(self.y(value))
                grid.append(f'M{_number(self.left)} {_number(y)}h{_number(self.w)}')
                c.text(self.left - 5, y, text, 9.5, MUTED, 'end', baseline='middle')
        if xticks is not None:
            values = nice_ticks(*self.xlim, count=max(3, min(10, int(self.w / 70))))
            for value, text in zip(values, tick_text(values)):
                x = float(self.x(value))
                grid.append(f'M{_number(x)} {_number(self.top)}v{_number(self.h)}')
                if xticks:
                    c.text(x, bottom + 13, text, 9.5, MUTED, 'middle')
        if grid:
            c.path(''.join(grid), GRID, 0.7)
        c.path(f'M{_number(self.left)} {_number(self.top)}V{_number(bottom)}'
               f'H{_number(self.left + self.w)}', '#8a9099', 0.9)
        if xlabel:
            c.text(self.left + self.w / 2, bottom + 29, xlabel, 10.5, INK, 'middle')
        if ylabel:
            c.text(self.left - 44, self.top + self.h / 2, ylabel, 10.5, INK, 'middle',
                   rotate=-90.0)
        if title:
            c.text(self.left, self.top - 8, title, 11.5, INK, weight='600')

    def line(self, x: np.ndarray, y: np.ndarray, colour: str, width: float = 1.0,
             dash: str = '', opacity: float = 1.0, kind: str = '') -> None:
        """Draw a polyline; NaN in ``x`` or ``y`` breaks it, values beyond ``ylim`` are clipped."""
        px, py = self.x(x), np.clip(self.y(y), self.top, self.top + self.h)
        good = np.isfinite(px) & np.isfinite(py)
        if not good.any():
            return
        starts = good & ~np.concatenate([[False], good[:-1]])
        commands = np.where(starts, 'M', 'L')
        d = ''.join(f'{m}{a:.1f} {b:.1f}' for m, a, b in zip(commands[good], px[good], py[good]))
        self.canvas.path(d, colour, width, dash=dash, opacity=opacity, kind=kind)

    def span(self, start: float, end: float, fill: str, opacity: float,
             kind: str = '') -> None:
        """Shade the data interval [start, end] over the panel's height (clipped to it)."""
        left = float(np.clip(self.x(start), self.left, self.left + self.w))
        right = float(np.clip(self.x(end), self.left, self.left + self.w))
        if right > left:
            self.canvas.rect(left, self.top, max(right - left, 0.6), self.h, fill, opacity,
                             kind=kind)

    def hline(self, value: float, colour: str, width: float = 0.9, dash: str = '') -> None:
        """Draw a horizontal line at data y ``value`` across the panel."""
        y = float(self.y(value))
        self.canvas.path(f'M{_number(self.left)} {_number(y)}h{_number(self.w)}', colour,
                         width, dash=dash)

    def vline(self, value: float, colour: str, width: float = 0.9, dash: str = '',
              kind: str = '') -> None:
        """Draw a vertical line at data x ``value`` over the panel."""
        x = float(self.x(value))
        self.canvas.path(f'M{_number(x)} {_number(self.top)}v{_number(self.h)}', colour,
                         width, dash=dash, kind=kind)

    def points(self, x: np.ndarray, y: np.ndarray, colours: Iterable[str] | str,
               radius: float = 2.5) -> None:
        """Draw dots, one path per colour (each dot a zero-length round-capped segment)."""
        px, py = self.x(x), self.y(y)
        palette = [colours] * len(px) if isinstance(colours, str) else list(colours)
        by_colour: dict[str, list[str]] = {}
        for a, b, colour in zip(px, py, palette):
            if math.isfinite(a) and math.isfinite(b):
                by_colour.setdefault(colour, []).append(f'M{a:.1f} {b:.1f}h0')
        for colour, segments in by_colour.items():
            self.canvas.add(f'<path d="{"".join(segments)}" stroke="{colour}" '
                            f'stroke-width="{2 * radius:g}" stroke-linecap="round"/>')

    def bars(self, x: Sequence[float], heights: Sequence[float], width: float,
             colours: Sequence[str] | str, errors: Sequence[float] | None = None,
             horizontal: bool = False) -> None:
        """Draw bars from 0 (vertical, or horizontal: ``x`` is then the bar's row)."""
        palette = [colours] * len(x) if isinstance(colours, str) else list(colours)
        for k, (at, value) in enumerate(zip(x, heights)):
            if not math.isfinite(value):
                continue
            if horizontal:
                y0, y1 = float(self.y(at + width / 2)), float(self.y(at - width / 2))
                x0, x1 = sorted((float(self.x(0.0)), float(self.x(value))))
            else:
                x0, x1 = float(self.x(at - width / 2)), float(self.x(at + width / 2))
                y0, y1 = sorted((float(self.y(value)), float(self.y(0.0))))
            self.canvas.rect(x0, y0, max(x1 - x0, 0.8), max(y1 - y0, 0.8), palette[k])
            if errors is not None and math.isfinite(errors[k]) and not horizontal:
                xc = float(self.x(at))
                top, low = float(self.y(value + errors[k])), float(self.y(value - errors[k]))
                self.canvas.path(f'M{xc:.1f} {top:.1f}V{low:.1f}M{xc - 4:.1f} {top:.1f}h8'
                                 f'M{xc - 4:.1f} {low:.1f}h8', INK, 1.0)
