"""
Matplotlib figures as inline SVG (text kept as text, ids unique per figure).

matplotlib is imported here only, and this module only when a report is drawn: a run without
a report never pays its import.
"""

from __future__ import annotations

import io
import re
from typing import Any

import matplotlib
from matplotlib.figure import Figure

#: Joint colours (matplotlib's tab10), also used by the HTML page for the joint table.
JOINT_COLOURS = ('#1f77b4', '#ff7f0e', '#2ca02c', '#d62728', '#9467bd', '#8c564b', '#e377c2',
                 '#7f7f7f', '#bcbd22', '#17becf')

STYLE = {
    'font.size': 8.5,
    'axes.titlesize': 9.5,
    'axes.titleweight': 'bold',
    'axes.labelsize': 8.5,
    'axes.spines.top': False,
    'axes.spines.right': False,
    'axes.grid': True,
    'grid.color': '#e3e3e3',
    'grid.linewidth': 0.6,
    'legend.fontsize': 7.5,
    'legend.frameon': False,
    'xtick.labelsize': 7.5,
    'ytick.labelsize': 7.5,
    'svg.fonttype': 'none',
    'font.family': 'sans-serif',
    'font.sans-serif': ['DejaVu Sans', 'Arial', 'Helvetica'],
    'path.simplify': True,
}


def joint_colour(index: int) -> str:
    """Colour of joint ``index`` (0-based), cycling."""
    return JOINT_COLOURS[index % len(JOINT_COLOURS)]


def new_figure(width_in: float, height_in: float, **margins: float) -> Figure:
    """
    Return a figure in the report style (not registered with pyplot: no GUI state).

    ``margins`` are ``subplots_adjust`` fractions; fixed margins instead of a layout engine,
    which would cost most of the drawing time.

    """
    with matplotlib.rc_context(STYLE):
        figure = Figure(figsize=(width_in, height_in))
        figure.subplots_adjust(**margins)
        return figure


def styled(function: Any) -> Any:
    """Run a figure-building function under the report style."""
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with matplotlib.rc_context(STYLE):
            return function(*args, **kwargs)
    wrapper.__name__ = function.__name__
    wrapper.__doc__ = function.__doc__
    return wrapper


def svg_markup(figure: Figure, name: str, label: str) -> str:
    """
    Render a figure as an ``<svg>`` element to inline in HTML.

    Parameters
    ----------
    figure : matplotlib.figure.Figure
        The figure.
    name : str
        Salt of the element ids (clip paths), so that several inline figures never share one.
    label : str
        Accessible name (``aria-label``).

    Returns
    -------
    str
        The ``<svg ...>...</svg>`` text, scaling with its container (``viewBox`` kept, fixed
        width and height dropped).

    """
    buffer = io.StringIO()
    with matplotlib.rc_context({**STYLE, 'svg.hashsalt': name}):
        figure.savefig(buffer, format='svg', metadata={'Date': None, 'Creator': None})
    text = buffer.getvalue()
    text = text[text.index('<svg'):]
    # Element ids (group names such as "axes_1") repeat across figures: prefix them and every
    # reference to them with the figure's name, so that one page holds unique ids.
    text = re.sub(r'(\sid="|href="#|url\(#)', lambda m: f'{m.group(1)}{name}-', text)
    head_end = text.index('>')
    head = re.sub(r'\s(width|height)="[^"]*"', '', text[:head_end])
    safe_label = label.replace('&', '&amp;').replace('"', '&quot;').replace('<', '&lt;')
    head += f' role="img" aria-label="{safe_label}" class="plot"'
    return head + text[head_end:]
