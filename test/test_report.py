"""
report.html from ``identify --report``: self-contained, six figures, rendered by Chromium.

The browser test loads each report in headless Chromium (Debian's ``chromium``) over the
DevTools protocol, checks that the page logs nothing and fetches nothing, that every figure is
drawn, and saves screenshots under the test's tmp_path:
``report_sample_viewport.png``, ``report_sample_full.png``, ``report_microgravity_full.png``.
"""

from __future__ import annotations

from dataclasses import replace
import json
from pathlib import Path
import re
import subprocess
import sys

from chromium_support import Browser, find_chromium
import numpy as np
import pytest

from screw_calib.commands.identify import main
from screw_calib.core.errors import ExitCode
from screw_calib.core.identification import (
    IdentificationConfig, identify_recording, LabelledInterval)
from screw_calib.core.kinematics import ranger_mark1
from screw_calib.core.planning import ArcProtocol, plan_calibration
from screw_calib.core.simulation import ImuNoiseProfile, simulate_recording, SimulationConfig
from screw_calib.io import load_bag
from screw_calib.io.bag_writer import write_recording
from screw_calib.report import envelope, render_report, ReportInputs

SAMPLE_BAG = Path(__file__).resolve().parents[1] / 'bags' / 'ranger_mark1_sample'
FIGURES = ('1', '2', '3', '4', '5', '6')
#: Figures drawn as plots (figure 6 is a table).
PLOTS = ('1', '2', '3', '4', '5')


@pytest.fixture(scope='module')
def sample_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp('sample_report')
    assert main(['identify', str(SAMPLE_BAG), '-o', str(folder / 'c.yaml'), '--report',
                 str(folder / 'report.html'), '--quiet']) == ExitCode.OK
    return folder / 'report.html'


@pytest.fixture(scope='module')
def microgravity_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp('microgravity_report')
    model, _ = ranger_mark1()
    recording = simulate_recording(
        model, np.zeros(3), plan_calibration(model.home, ArcProtocol(repeats=3,
                                                                     periods_s=(1.0,))),
        ImuNoiseProfile.bmi088(3), SimulationConfig(imu_rate_hz=400.0, joint_rate_hz=100.0,
                                                    seed=3))
    write_recording(recording, folder / 'bag')
    assert main(['identify', str(folder / 'bag'), '-o', str(folder / 'c.yaml'), '--report',
                 str(folder / 'report.html'), '--quiet']) == ExitCode.OK
    return folder / 'report.html'


def figure_blocks(html: str) -> dict[str, str]:
    """Markup of each ``<figure data-figure="N">`` by number."""
    return dict(re.findall(r'<figure data-figure="(\d)"[^>]*>(.*?)</figure>', html, re.S))


@pytest.mark.parametrize('which', ['sample_report', 'microgravity_report'])
def test_report_is_one_self_contained_file_with_six_figures(which, request):
    path = request.getfixturevalue(which)
    html = path.read_text(encoding='utf-8')
    assert path.stat().st_size < 3_000_000
    assert '<script' not in html                       # nothing runs, nothing is fetched
    references = re.findall(r'(?:src|href)\s*=\s*["\']([^"\']+)', html)
    references += re.findall(r'url\(([^)]*)\)', html)
    assert all(ref.startswith(('#', 'data:')) for ref in references), references
    blocks = figure_blocks(html)
    assert tuple(sorted(blocks)) == FIGURES
    for number in PLOTS:
        assert blocks[number].count('<path') > 20, f'figure {number} draws almost nothing'
    ids = re.findall(r'\sid="([^"]+)"', html)
    assert len(ids) == len(set(ids)), 'inline figures share element ids'


def test_microgravity_report_says_gravity_is_off(microgravity_report):
    html = microgravity_report.read_text(encoding='utf-8')
    assert 'microgravity' in html
    assert 'not separable' not in html      # without gravity the accelerometer bias is shown
    # Without gravity the sensor matrices are not estimated: said so, not drawn as '+0 ± -'.
    assert figure_blocks(html)['5'].count('data-kind="matrix not estimated"') == 2


def test_identify_without_report_never_imports_the_plotting_library_or_the_renderer(tmp_path):
    script = ('import sys\n'
              'from screw_calib.commands.identify import main\n'
              f'code = main(["identify", {str(SAMPLE_BAG)!r}, "-o", '
              f'{str(tmp_path / "c.yaml")!r}, "--quiet"])\n'
              'print(code, "matplotlib" in sys.modules, "tqdm" in sys.modules, '
              '"screw_calib.report.render" in sys.modules)\n')
    done = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                          timeout=300)
    assert done.stdout.split() == [str(int(ExitCode.OK)), 'False', 'False', 'False'], \
        done.stderr


@pytest.fixture(scope='module')
def sample_inputs() -> ReportInputs:
    read = load_bag(SAMPLE_BAG)
    result = identify_recording(read.recording, IdentificationConfig(fit_traces=True))
    return ReportInputs(result, read.recording, str(SAMPLE_BAG), 'test', tuple(result.warnings))


def shaded_kinds(block: str) -> list[str]:
    """Return the ``data-kind`` of every shaded span in a figure's markup."""
    return re.findall(r'<path d="M[^"]*" fill="[^"]*"[^>]*data-kind="([^"]+)"', block)


def test_timeline_shades_and_names_an_imu_pass_and_verification_moves(sample_inputs):
    result = sample_inputs.result
    end = float(sample_inputs.imu_time_s()[-1])
    with_phases = result.with_intervals([
        LabelledInterval('imu_pass', 'IMU pass', 0.0, 0.3 * end),
        LabelledInterval('verification', 'verification moves', 0.7 * end, end)])
    plain = figure_blocks(render_report(sample_inputs))['1']
    html = render_report(ReportInputs(with_phases, sample_inputs.recording, 'x', 'test'))
    block = figure_blocks(html)['1']
    windows = sum(len(j.windows) for j in result.joints)
    # Three panels: each interval is shaded once per panel.
    assert shaded_kinds(plain).count('window') == 3 * windows
    assert shaded_kinds(plain).count('imu_pass') == 0
    assert shaded_kinds(block).count('imu_pass') == 3
    assert shaded_kinds(block).count('verification') == 3
    assert '>IMU pass</text>' in block and '>verification moves</text>' in block


def test_imu_terms_name_the_gyro_scale_the_lever_arms_were_fitted_with(sample_inputs):
    """The sample's ideal gyro: scale 1 everywhere; a joint fitted with 0.9512 is named."""
    plain = figure_blocks(render_report(sample_inputs))['5']
    assert '1 on every joint (no significant gyro scale)' in plain
    joints = list(sample_inputs.result.joints)
    joints[1] = replace(joints[1], gyro_scale=0.9512)
    scaled = replace(sample_inputs.result, joints=tuple(joints))
    inputs = ReportInputs(scaled, sample_inputs.recording, 'x', 'test')
    block = figure_blocks(render_report(inputs))['5']
    assert f'{joints[1].name} 0.9512' in block
    assert f'{joints[0].name} 1.0000' not in block
    assert 'no significant gyro scale' not in block


def test_uncertainty_figure_shows_the_accuracy_section_and_says_when_there_is_none(
        sample_inputs):
    plain = figure_blocks(render_report(sample_inputs))['4']
    assert 'no accuracy estimate in the calibration' in plain
    assert 'data-kind="accuracy estimate"' not in plain
    accuracy = {'tip_rms_mm': 1.234, 'basis': ['covariance', 'residual inflation 1.8'],
                'tip_sigma_rms_mm': 0.9, 'tip_sigma_p95_mm': 1.5, 'per_joint_mm': [0.1] * 6}
    inputs = ReportInputs(sample_inputs.result, sample_inputs.recording, 'x', 'test',
                          calibration={'screw_calib': {'accuracy': accuracy}})
    html = render_report(inputs)
    block = figure_blocks(html)['4']
    assert 'estimated tip RMS error 1.23 mm' in block
    assert 'accuracy basis: covariance; residual inflation 1.8' in block
    assert block.count('data-kind="accuracy estimate"') == 1
    assert 'no accuracy estimate' not in block
    assert '1.23 mm</div>' in html           # the key figures name it too


def test_imu_terms_figure_shows_the_imu_section_with_its_uncertainties(sample_inputs):
    terms = sample_inputs.result.model.metadata['imu']
    block = figure_blocks(render_report(sample_inputs))['5']
    for key in ('accel_matrix', 'gyro_matrix'):
        for i in range(3):
            for j in range(3):
                value = 1e6 * (terms[key][i][j] - (1.0 if i == j else 0.0))
                std = 1e6 * terms[f'{key}_std'][i][j]
                shown = f'{value:+.0f}'.replace('-', '\u2212')
                assert f'>{shown}</text>' in block, (key, i, j)
                assert f'>± {std:.0f}</text>' in block, (key, i, j)
    assert f'lag {sample_inputs.result.lag_s * 1e3 + 0.0:+.3f} ms' in block
    assert block.count('data-kind="matrix cell"') == 18


def test_imu_terms_figure_shows_the_imu_pass_matrices_that_were_applied(sample_inputs):
    result = sample_inputs.result
    terms = dict(result.model.metadata['imu'])
    accel = [[1.002, 0.0003, 0.0], [0.0003, 0.999, 0.0], [0.0, 0.0, 1.0]]
    gyro = [[1.0, 0.0, 0.0], [0.0, 1.0015, 0.0], [0.0, 0.0, 0.9991]]
    small = [[1e-5] * 3] * 3
    terms['calibration'] = {'accel_matrix': accel, 'gyro_matrix': gyro,
                            'accel_matrix_std': small, 'gyro_matrix_std': small}
    metadata = dict(result.model.metadata, imu=terms)
    inputs = ReportInputs(replace(result, model=replace(result.model, metadata=metadata)),
                          sample_inputs.recording, 'x', 'test')
    block = figure_blocks(render_report(inputs))['5']
    assert '(imu.calibration: IMU pass)' in block
    assert block.count('(applied)') == 2
    for shown in ('+2000', '+300', '\u22121000', '+1500', '\u2212900'):
        assert f'>{shown}</text>' in block, shown
    assert block.count('data-kind="matrix cell"') == 18


def test_warnings_that_call_for_the_same_fix_share_one_row(sample_inputs):
    warnings = ('joint_1: only 2 arcs', 'joint_2: only 2 arcs', 'IMU stamps irregular (3 of 9)')
    html = render_report(ReportInputs(sample_inputs.result, sample_inputs.recording, 'x', 'test',
                                      warnings))
    block = figure_blocks(html)['6']
    assert block.count('<tr><td><ul') == 2
    assert block.count('Record again with more repeats') == 1
    assert all(f'<li>{text}</li>' in block for text in warnings)


def test_envelope_keeps_every_extreme_and_bounds_the_points():
    rng = np.random.default_rng(2)
    times = np.arange(100_000) * 1e-3
    values = rng.normal(size=(times.size, 2))
    values[31_337, 0] = 50.0
    values[77_001, 1] = -40.0
    out_times, out_values = envelope(times, values, buckets=500)
    assert out_values.shape == (1000, 2) and out_times.shape == (1000,)
    assert out_values[:, 0].max() == 50.0 and out_values[:, 1].min() == -40.0
    assert np.all(np.diff(out_times) >= 0.0)
    short_times, short_values = envelope(times[:300], values[:300, 0], buckets=500)
    assert short_values.shape == (300,)


PAGE_PROBE = """JSON.stringify({
  overflow: document.documentElement.scrollWidth - window.innerWidth,
  figures: [...document.querySelectorAll('figure[data-figure]')].map(f => {
    const svg = f.querySelector('svg.plot');
    const box = f.getBoundingClientRect();
    const drawn = svg ? svg.getBoundingClientRect() : {width: 0, height: 0};
    return {n: f.dataset.figure, width: box.width, height: box.height,
            svgWidth: drawn.width, svgHeight: drawn.height,
            marks: svg ? svg.querySelectorAll('path, use, text, image').length : 0,
            rows: f.querySelectorAll('tbody tr').length};
  })})"""


@pytest.fixture(scope='module')
def chromium() -> str:
    executable = find_chromium()
    if executable is None:
        pytest.skip('no Chromium installed (Debian/Ubuntu: apt-get install chromium); the '
                    'report browser test needs one')
    return executable


@pytest.mark.parametrize('which, shots', [
    ('sample_report', ('report_sample_viewport.png', 'report_sample_full.png')),
    ('microgravity_report', (None, 'report_microgravity_full.png'))])
def test_report_renders_in_chromium_without_messages_or_requests(which, shots, request,
                                                                 chromium, tmp_path):
    report = request.getfixturevalue(which)
    browser = Browser(chromium, tmp_path / 'profile')
    try:
        browser.load(report, 1440, 900)
        probe = json.loads(browser.evaluate(PAGE_PROBE))
        messages, requests = browser.messages(), browser.requests()
        viewport, full = shots
        if viewport:
            browser.screenshot(tmp_path / viewport)
        browser.screenshot(tmp_path / full, full_page=True)
    finally:
        browser.close()
    assert messages == []
    assert [url for url in requests if not url.startswith('data:')] == [report.as_uri()]
    assert probe['overflow'] <= 0, 'the page is wider than the window'
    figures = {f['n']: f for f in probe['figures']}
    assert tuple(sorted(figures)) == FIGURES
    for number in PLOTS:
        figure = figures[number]
        assert figure['svgWidth'] > 300 and figure['svgHeight'] > 150, figure
        assert figure['marks'] > 20, figure
    assert figures['6']['rows'] >= 1
    assert (tmp_path / full).stat().st_size > 50_000
