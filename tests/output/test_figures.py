"""Figures (the paper's Figs. 4-6 and the TCPE selection) and the self-contained HTML reports."""

from __future__ import annotations

import base64
import dataclasses
import html
import json
import os
import re
import shutil
import struct
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _shared import ROOT

from tcpe_cli.output import figures  # imports matplotlib, a core dependency
from tcpe_cli.output.figure_data import FigureSummary, summarise_trial
from tcpe_cli.output.html import batch_html, trial_html, write_batch_html
from tcpe_cli.output.paths import output_paths
from tcpe_cli.output.report import table_markdown
from tcpe_cli.pipeline.analysis import analyse_trial
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.pipeline.table1 import pooled_report, table1, trial_errors
from tcpe_cli.simulate import simulate_trial
from tcpe_cli.trial import Trial

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
FIGURES = ("angles", "strain", "rotation", "selection")


def small_trial(seed: int = 3) -> Trial:
    """A short pendulum trial of the simulator."""
    return dataclasses.replace(
        simulate_trial(seed, n_cycles=1), source=Path(f"pendulum_seed{seed}.c3d")
    )


def analysed(settings: Settings):
    trial = small_trial()
    tr = analyse_trial(trial, settings, keep_tcpes=True)
    te = trial_errors(tr)
    return tr, table1([te], te.trial, warnings=te.warnings)


@pytest.fixture(scope="module")
def with_reference():
    return analysed(Settings())


@pytest.fixture(scope="module")
def without_reference():
    return analysed(Settings(reference=None))


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) from the PNG signature and the IHDR chunk, parsed by hand."""
    assert data[:8] == PNG_SIGNATURE
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    return struct.unpack(">II", data[16:24])


def check_png(path: Path, key: str) -> bytes:
    data = path.read_bytes()
    width, height = png_size(data)
    w_in, h_in = figures.FIGURE_SIZES[key]
    assert (width, height) == (round(w_in * figures.DPI), round(h_in * figures.DPI))
    assert width <= 1600
    from matplotlib.image import imread

    pixels = imread(path)
    assert pixels.shape[:2] == (height, width)
    assert pixels.std() > 0  # something is drawn
    return data


def write_all(tmp_path: Path, tr, report):
    paths = output_paths(tmp_path, report.trial)
    figures.write_trial_figures(tr, report, paths)
    return paths


def embedded_pngs(page: str) -> list[bytes]:
    return [
        base64.b64decode(m)
        for m in re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    ]


@pytest.mark.slow
def test_trial_figures_and_page(tmp_path, with_reference):
    tr, report = with_reference
    paths = write_all(tmp_path, tr, report)
    pngs = {k: check_png(paths.figures[k], k) for k in FIGURES}
    assert paths.figures["angles"].name == f"{report.trial}.tcpe-fig-angles.png"
    assert not list(tmp_path.glob(".*.part")), "a temporary file was left behind"

    page = paths.report_html.read_text(encoding="utf-8")
    # the 'combined' row of Table 1, cell by cell as table_markdown formats it
    row = next(
        line for line in table_markdown(report).splitlines() if line.startswith("| combined |")
    )
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert re.search(r"\(\d+\.\d%\)", cells[2])  # '1.18 (31.5%)': 2 decimals, (x.x%)
    assert (
        "<tr>"
        + "".join(
            f"<td>{html.escape(c)}</td>" if i == 0 else f'<td class="num">{html.escape(c)}</td>'
            for i, c in enumerate(cells)
        )
        + "</tr>"
        in page
    )
    assert embedded_pngs(page) == [pngs[k] for k in FIGURES]
    assert not re.search(r"https?:", page)
    assert "<script" not in page and "<link" not in page
    assert "Deformation" in page and f"{report.deformation['E_HD_max']:.3f}" in page


@pytest.mark.slow
def test_without_reference(tmp_path, without_reference):
    tr, report = without_reference
    assert "true" not in tr.result.angles
    paths = write_all(tmp_path, tr, report)
    for k in FIGURES:
        check_png(paths.figures[k], k)
    page = paths.report_html.read_text(encoding="utf-8")
    assert len(embedded_pngs(page)) == 4
    text = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "", page)
    assert "no error can be computed" in text
    assert "RMSE" not in text and "angle range [deg]" in text


def test_true_angle_only_with_reference(with_reference, without_reference):
    for (tr, report), has_true in ((with_reference, True), (without_reference, False)):
        fig = figures.draw_figure("angles", tr, report.trial)
        for ax in fig.axes:
            labels = [line.get_label() for line in ax.get_lines()]
            assert any(label.startswith("true") for label in labels) is has_true
            assert any(label.startswith("single TCPEs") for label in labels)
            red = [line for line in ax.get_lines() if line.get_color() == "red"]
            assert len(red) == int(has_true)
        assert fig.axes[0].get_title(loc="left").startswith(report.trial)


def test_selection_chart_top_40(with_reference, without_reference):
    tr, report = with_reference
    ax = figures.draw_figure("selection", tr, report.trial).axes[0]
    n_tcpes = len(tr.tcpe_labels)  # 35 from the simulator's 7 soft markers
    assert len(ax.patches) == n_tcpes <= 40
    assert f"all {n_tcpes} TCPEs" in ax.get_title(loc="left")
    assert "valid" in ax.get_xlabel()
    tr, report = without_reference  # every marker in the cluster: 165 TCPEs from 11 markers
    assert len(tr.tcpe_labels) > 40
    ax = figures.draw_figure("selection", tr, report.trial).axes[0]
    assert len(ax.patches) == figures.MAX_SELECTION_BARS == 40
    assert f"top 40 of {len(tr.tcpe_labels)} TCPEs" in ax.get_title(loc="left")
    share, order = figures.combined_shares(tr.result.in_combined, tr.result.valid)
    heights = [p.get_width() for p in ax.patches]
    assert heights == sorted(heights, reverse=True)
    np.testing.assert_allclose(heights, 100 * share[order[:40]])
    shown = [t.get_text() for t in ax.get_yticklabels()]
    assert shown == [tr.tcpe_labels[k] for k in order[:40]]


def test_long_marker_names_are_shortened_but_told_apart(with_reference):
    from tcpe_cli.pipeline.naming import tcpe_names

    tr, report = with_reference
    trial = dataclasses.replace(
        tr.trial, labels=[f"Subject01:{name}_with_a_long_marker_name" for name in tr.trial.labels]
    )
    tr = dataclasses.replace(tr, trial=trial, tcpe_labels=tcpe_names(trial, tr.selection))
    ax = figures.draw_figure("selection", tr, report.trial).axes[0]
    shown = [t.get_text() for t in ax.get_yticklabels()]
    assert len(set(shown)) == len(shown) == len(tr.tcpe_labels)
    assert all(len(s) <= 42 and "Subject01" not in s for s in shown)
    assert all(s.startswith("SOFT") and s.count("…") == 3 for s in shown)


def test_combined_shares_known_answer():
    valid = np.array([[1, 1, 0, 1], [1, 1, 0, 1], [1, 0, 0, 1], [1, 1, 0, 0]], bool)
    chosen = np.array([[1, 1, 0, 0], [0, 1, 0, 1], [0, 0, 1, 1], [1, 1, 1, 1]], bool)
    share, order = figures.combined_shares(chosen, valid)
    # TCPE 2 is never valid; chosen-but-invalid frames do not count
    np.testing.assert_allclose(share, [0.5, 1.0, np.nan, 2 / 3])
    assert order.tolist() == [1, 3, 0, 2]


def test_deformed_window_is_clipped():
    t = np.arange(100) / 10.0  # 10 Hz
    E = np.zeros(100)
    E[2] = 1.0
    assert figures.deformed_window(t, E) == (0, 8, 2)  # 0.5 s before would be negative
    E[:] = np.nan
    fallback = np.zeros(100)
    fallback[97] = 1.0
    assert figures.deformed_window(t, E, fallback) == (92, 100, 97)
    assert figures.deformed_window(t, E) == (45, 56, 50)  # nothing defined: the middle


@pytest.mark.slow
def test_single_frame_and_gaps(tmp_path):
    trial = small_trial()
    points = trial.points.copy()
    points[100:130, 5] = np.nan  # a soft marker missing: NaN gaps in the lines
    gappy = dataclasses.replace(trial, points=points)
    one = dataclasses.replace(trial, points=trial.points[:1].copy(), source=Path("one.c3d"))
    for t in (gappy, one):
        tr = analyse_trial(t, Settings(), keep_tcpes=True)
        report = table1([trial_errors(tr)], t.source.stem)
        paths = write_all(tmp_path, tr, report)
        for k in FIGURES:
            check_png(paths.figures[k], k)


def test_needs_the_per_tcpe_arrays(with_reference):
    tr, _ = with_reference
    thin = dataclasses.replace(tr, result=dataclasses.replace(tr.result, phi=None))
    with pytest.raises(ValueError, match="keep_tcpes=True"):
        figures.render_trial_figures(thin)


@pytest.mark.slow
def test_no_figure_left_open(tmp_path, with_reference):
    tr, report = with_reference
    before = _open_pyplot_figures()
    write_all(tmp_path, tr, report)
    assert _open_pyplot_figures() == before


def _open_pyplot_figures() -> list[int]:
    plt = sys.modules.get("matplotlib.pyplot")  # the module never imports pyplot itself
    return [] if plt is None else plt.get_fignums()


def test_text_is_escaped(with_reference):
    _, report = with_reference
    report = dataclasses.replace(
        report, trial='<img src="x" onerror=alert(1)>&', warnings=["<script>alert(1)</script>"]
    )
    page = trial_html(report, {})
    assert "<script>" not in page and "<img" not in page
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "&lt;img src=&quot;x&quot; onerror=alert(1)&gt;&amp;" in page


def test_batch_page(tmp_path, with_reference):
    tr, _ = with_reference
    te_a, te_b = trial_errors(tr, "trial A"), trial_errors(tr, "<b>")
    pooled = pooled_report([te_a, te_b], failures=[("bad.c3d", "not a C3D file <x>")])
    pages = [("trial A", "sub dir/trial A.tcpe-report.html"), ("<b>", None)]
    path = tmp_path / "tcpe-report.html"
    write_batch_html(pooled, pages, path)
    page = path.read_text(encoding="utf-8")
    assert page == batch_html(pooled, pages)
    assert '<a href="sub%20dir/trial%20A.tcpe-report.html">trial A</a>' in page
    assert "<td>&lt;b&gt;</td>" in page  # listed, escaped, without a link
    assert page.count("<a ") == 1
    assert "bad.c3d: not a C3D file &lt;x&gt;" in page
    rmse = f"{pooled.methods['combined']['rmse']:.2f}"
    assert ">combined</td>" in page and rmse in page
    assert not re.search(r"https?:", page) and "<script" not in page
    assert not list(tmp_path.glob(".*.part"))


def test_batch_page_without_reference(without_reference):
    tr, _ = without_reference
    pooled = pooled_report([trial_errors(tr, "x")])
    page = batch_html(pooled, [("x", "x.tcpe-report.html"), ("failed", None)])
    assert "no error can be computed" in page and "max ||E||_HD" in page
    assert '<a href="x.tcpe-report.html">x</a>' in page and "<td>failed</td>" in page


def test_batch_page_when_every_file_failed():
    pooled = pooled_report([], failures=[("a.c3d", "not a C3D file")])
    page = batch_html(pooled, [("a", None)])
    assert "no trial could be processed" in page and "a.c3d: not a C3D file" in page
    assert "<td>a</td>" in page and "Deformation" not in page


def _python(code: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=120,
        check=False,
    )


def test_command_line_does_not_import_matplotlib():
    proc = _python(
        "import sys, json, tcpe_cli, tcpe_cli.cli, tcpe_cli.batching.runner, tcpe_cli.output.html, "
        "tcpe_cli.output.report\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')))"
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []


@pytest.fixture(scope="module")
def trial_csv(tmp_path_factory) -> Path:
    from tcpe_cli.io import write_vicon_csv

    path = tmp_path_factory.mktemp("trial") / "pendulum.csv"
    write_vicon_csv(dataclasses.replace(small_trial(), source=None), path)
    return path


@pytest.mark.slow
def test_plots_off_does_not_import_matplotlib(tmp_path, trial_csv):
    proc = _python(
        "import sys, json\n"
        "from tcpe_cli.batching.work import RunOptions, process_file\n"
        "from tcpe_cli.pipeline import Settings\n"
        "process_file(sys.argv[1], sys.argv[2], Settings(), RunOptions(plots=False))\n"
        "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib')))",
        str(trial_csv),
        str(tmp_path),
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == []
    assert (tmp_path / "pendulum.tcpe-report.md").exists()
    assert not list(tmp_path.glob("*.png")) and not list(tmp_path.glob("*.html"))


@pytest.mark.slow
def test_process_file_with_plots(tmp_path, trial_csv):
    from tcpe_cli.batching.work import RunOptions, process_file

    report = process_file(trial_csv, tmp_path, Settings(), RunOptions(plots=True)).report
    assert report.trial == "pendulum"
    paths = output_paths(tmp_path, "pendulum")
    for k in FIGURES:
        check_png(paths.figures[k], k)
    page = paths.report_html.read_text(encoding="utf-8")
    assert "TCPE report: pendulum" in page and len(embedded_pngs(page)) == 4


def _chromium() -> str | None:
    for name in ("chromium", "chromium-browser"):
        found = shutil.which(name)
        if found:
            return found
    return "/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None


def test_page_renders_in_headless_chromium(tmp_path, with_reference):
    browser = _chromium()
    if browser is None:
        pytest.skip("chromium is not installed")
    tr, report = with_reference
    paths = write_all(tmp_path / "out", tr, report)
    proc = subprocess.run(
        [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            f"--user-data-dir={tmp_path / 'profile'}",
            "--dump-dom",
            paths.report_html.as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=90,
        check=False,
        env={**os.environ, "HOME": str(tmp_path)},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    assert "<table>" in dom
    assert re.search(r"<tr><td>combined</td>(<td[^>]*>[^<]*</td>){3}</tr>", dom), dom[:2000]
    assert dom.count('<img src="data:image/png;base64,') == 4


# ---------------------------------------------------------------------------------------------
# The figures are drawn from a bounded summary gathered chunk by chunk (issue #11)

PER_CHUNK = ("phi", "valid", "in_combined", "E_HD")


def chunks_of(result, sizes):
    """The whole-trial result cut into consecutive chunks of the given sizes (cycled), as the
    engine yields them: per-frame and per-TCPE arrays sliced, nothing else the summary reads."""
    start, k = 0, 0
    while start < result.n_frames:
        stop = min(start + sizes[k % len(sizes)], result.n_frames)
        sl = slice(start, stop)
        yield dataclasses.replace(
            result,
            start=start,
            stop=stop,
            E_max={g: v[sl] for g, v in result.E_max.items()},
            **{name: getattr(result, name)[sl] for name in PER_CHUNK},
        )
        start, k = stop, k + 1


def fed(tr, sizes, result=None, **kwargs):
    summary = FigureSummary(tr.trial.times, len(tr.tcpe_labels), **kwargs)
    for chunk in chunks_of(result if result is not None else tr.result, sizes):
        summary.add(chunk)
    return summary.result()


def assert_same_data(a, b):
    assert (a.n_frames, a.n_tcpes, a.window) == (b.n_frames, b.n_tcpes, b.window)
    np.testing.assert_array_equal(a.drawn, b.drawn)
    for lines_a, lines_b in ((a.trial_lines, b.trial_lines), (a.window_lines, b.window_lines)):
        np.testing.assert_array_equal(lines_a.times, lines_b.times)
        np.testing.assert_array_equal(lines_a.phi, lines_b.phi)
        assert (lines_a.band is None) == (lines_b.band is None)
        if lines_a.band is not None:
            np.testing.assert_array_equal(lines_a.band, lines_b.band)
    np.testing.assert_array_equal(a.n_valid, b.n_valid)
    np.testing.assert_array_equal(a.n_in_combined, b.n_in_combined)


@pytest.mark.parametrize("measure", ["E_HD", "fallback", "none"])
@pytest.mark.parametrize("options", [{}, {"max_points": 300, "max_lines": 12}])
def test_summary_of_chunks_is_the_summary_of_the_whole(with_reference, measure, options):
    """Chunks of 1 to 150 frames, so the 121-frame window around the peak crosses chunk borders
    (and starts in the rolling history); the window's measure as deformed_window chooses it."""
    tr, _ = with_reference
    r = tr.result
    nan = np.full(r.n_frames, np.nan)
    if measure != "E_HD":
        r = dataclasses.replace(r, E_HD=nan)
    if measure == "none":
        r = dataclasses.replace(r, E_max={**r.E_max, "all": nan})
    whole = summarise_trial(dataclasses.replace(tr, result=r), **options)
    start, stop, peak = figures.deformed_window(tr.trial.times, r.E_HD, r.E_max["all"])
    assert whole.window == (start, stop, peak) and stop - start == 121
    chosen = {"E_HD": r.E_HD, "fallback": r.E_max["all"]}
    assert peak == (np.nanargmax(chosen[measure]) if measure in chosen else r.n_frames // 2)
    np.testing.assert_array_equal(whole.window_lines.phi, r.phi[start:stop, whole.drawn])
    for sizes in ([1], [7, 150, 1, 33], [150]):
        assert_same_data(fed(tr, sizes, r, **options), whole)


def test_selection_counts(with_reference):
    tr, _ = with_reference
    data = fed(tr, [40, 3])
    r = tr.result
    np.testing.assert_array_equal(data.n_valid, r.valid.sum(0))
    np.testing.assert_array_equal(data.n_in_combined, (r.in_combined & r.valid).sum(0))
    share, order = data.combined_shares()
    expected = figures.combined_shares(r.in_combined, r.valid)
    np.testing.assert_array_equal(share, expected[0])
    np.testing.assert_array_equal(order, expected[1])


def test_binned_lines_pass_each_bins_extremes(with_reference):
    """A trial longer than max_points: two points a bin, the bin's lowest and highest angle (NaN
    ignored), the lowest first where the bin ends higher, at its first and last frames' times."""
    tr, _ = with_reference
    r, t = tr.result, tr.trial.times
    phi = r.phi.copy()
    phi[200:260, 3] = np.nan  # a TCPE invalid for a while: a bin of only NaN is a gap
    r = dataclasses.replace(r, phi=phi)
    data = fed(tr, [64, 5], r, max_points=200)
    assert data.binned and data.trial_lines.phi.shape == (200, phi.shape[1])
    edges = np.searchsorted(np.arange(r.n_frames) * 100 // r.n_frames, np.arange(101))
    for b in range(100):
        block = phi[edges[b] : edges[b + 1]]
        got = data.trial_lines.phi[2 * b : 2 * b + 2]
        assert data.trial_lines.times[2 * b] == t[edges[b]]
        assert data.trial_lines.times[2 * b + 1] == t[edges[b + 1] - 1]
        for k in range(phi.shape[1]):
            column = block[:, k]
            if np.isnan(column).all():
                assert np.isnan(got[:, k]).all()
                continue
            low, high = np.nanmin(column), np.nanmax(column)
            rising = column[0] <= column[-1]
            assert got[:, k].tolist() == ([low, high] if rising else [high, low])


def test_summary_memory_does_not_grow_with_the_trial():
    """The summary's arrays (all but the trial's own times) and its result have the same sizes
    after 20,000 and 400,000 frames of 35 TCPEs."""
    rng = np.random.default_rng(0)

    def footprint(n_frames):
        times = np.arange(n_frames) / 120.0
        summary = FigureSummary(times, 35)
        for start in range(0, n_frames, 10_000):
            n = min(10_000, n_frames - start)
            phi = rng.normal(size=(n, 35))
            summary.add(
                SimpleNamespace(
                    start=start,
                    stop=start + n,
                    phi=phi,
                    valid=phi > -2,
                    in_combined=phi < 1,
                    E_HD=rng.random(n),
                    E_max={"all": rng.random(n)},
                )
            )
        return _nbytes(vars(summary), skip=times), _nbytes(vars(summary.result()))

    short, long = footprint(20_000), footprint(400_000)
    assert short == long
    assert long[0] < 8 * 2**20, long  # MB, far from 400,000 x 35 float64 (112 MB)


def _nbytes(obj, skip=None, seen=None) -> int:
    """Bytes of the numpy arrays reachable from obj through dicts, lists and attributes."""
    seen = set() if seen is None else seen
    if id(obj) in seen or obj is skip:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return 0 if obj.base is not None and obj.base is skip else obj.nbytes
    if isinstance(obj, dict):
        return sum(_nbytes(v, skip, seen) for v in obj.values())
    if isinstance(obj, (list, tuple)):
        return sum(_nbytes(v, skip, seen) for v in obj)
    if hasattr(obj, "__dict__"):
        return _nbytes(vars(obj), skip, seen)
    return 0


def test_many_tcpes_draw_a_capped_number_of_lines_and_a_band(without_reference):
    tr, report = without_reference  # 165 TCPEs
    data = fed(tr, [500], max_lines=20)
    assert len(data.drawn) == 20 and data.trial_lines.band is not None
    fig = figures.draw_figure("angles", tr, report.trial, data)
    for ax in fig.axes:
        labels = ax.get_legend_handles_labels()[1]
        assert "single TCPEs (20 of 165, evenly spread)" in labels
        assert "range of all 165 TCPEs" in labels
        tcpe_points = sum(
            np.isfinite(line.get_ydata()).sum()
            for line in ax.get_lines()
            if line.get_color() == figures._TCPE_LINE
        )
        lines = data.trial_lines if ax is fig.axes[0] else data.window_lines
        assert tcpe_points == np.isfinite(lines.phi).sum()


@pytest.mark.slow
def test_figures_from_chunks_are_the_figures_of_the_whole(with_reference):
    tr, report = with_reference
    thin = dataclasses.replace(
        tr,
        result=dataclasses.replace(
            tr.result, **{name: None for name in ("phi", "valid", "in_combined")}
        ),
    )
    from_chunks = figures.render_trial_figures(thin, report.trial, fed(tr, [97]))
    assert from_chunks == figures.render_trial_figures(tr, report.trial)


def test_long_lines_are_drawn_in_pieces():
    """A line swinging across the panel at every point is cut into Line2D pieces that share their
    end points (Agg's memory grows with a path's crossed pixels)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure()
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    x = np.arange(4000.0)
    y = np.where(np.arange(4000) % 2, 1.0, -1.0)
    figures._plot(ax, x, y, label="zigzag")
    lines = ax.get_lines()
    assert len(lines) > 4000 * figures._PANEL_PX // figures._PATH_PIXELS
    assert [line.get_label() for line in lines[:2]] == ["zigzag", "_nolegend_"]
    joined = np.concatenate([lines[0].get_xdata()] + [line.get_xdata()[1:] for line in lines[1:]])
    np.testing.assert_array_equal(joined, x)
    figures._plot(ax, x[:50], y[:50], label="short")
    assert len(ax.get_lines()) == len(lines) + 1


@pytest.mark.slow
def test_process_file_keeps_no_per_tcpe_array(tmp_path, trial_csv, monkeypatch):
    from tcpe_cli.batching.work import RunOptions, process_file
    from tcpe_cli.pipeline.analysis import Analysis

    calls, run = [], Analysis.run

    def spy(self, **kwargs):
        calls.append(kwargs["keep_tcpes"])
        tr = run(self, **kwargs)
        assert tr.result.phi is None and tr.result.valid is None
        return tr

    monkeypatch.setattr(Analysis, "run", spy)
    process_file(trial_csv, tmp_path, Settings(), RunOptions(plots=True))
    assert calls == [False]
    for k in FIGURES:
        check_png(output_paths(tmp_path, "pendulum").figures[k], k)


def test_a_one_tcpe_cluster_says_why_its_rotation_figure_is_empty():
    trial = small_trial()
    tr = analyse_trial(trial, Settings(cluster="SOFT1,SOFT2,SOFT3", min_group=1), keep_tcpes=True)
    assert len(tr.tcpe_labels) == 1
    ax = figures.draw_figure("rotation", tr, "one").axes[0]
    assert any("a single TCPE has no other" in t.get_text() for t in ax.texts)
