"""Draw the figures and write the page."""

from __future__ import annotations

from pathlib import Path

from screw_calib.report.figures_model import chain_svg, imu_terms_svg, uncertainty_svg
from screw_calib.report.figures_time import fit_svg, timeline_svg
from screw_calib.report.inputs import ReportInputs
from screw_calib.report.page import page_html


def render_report(inputs: ReportInputs) -> str:
    """
    Draw the six figures and return the HTML document.

    Parameters
    ----------
    inputs : ReportInputs
        The run to report.

    Returns
    -------
    str
        A self-contained HTML page (inline CSS and SVG; no script, nothing fetched).

    """
    workspace = inputs.workspace()
    figures = {1: timeline_svg(inputs), 2: fit_svg(inputs), 3: chain_svg(inputs),
               4: uncertainty_svg(inputs, workspace), 5: imu_terms_svg(inputs)}
    return page_html(inputs, figures, workspace.sigma_mm)


def write_report(path: str | Path, inputs: ReportInputs) -> Path:
    """
    Render the report and write it to ``path`` (parent folders created).

    Returns
    -------
    pathlib.Path
        The file written.

    Raises
    ------
    OSError
        If the file cannot be written.

    """
    target = Path(path)
    text = render_report(inputs)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(text, encoding='utf-8')
    return target
