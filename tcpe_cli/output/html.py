"""Self-contained HTML reports: a trial's page (Table 1, deformation, warnings, figures embedded as
data: URIs) and a batch's page (the pooled Table 1 and a row per trial linking to its page).

No network, no external CSS or JavaScript: a page opens the same from a USB stick or an e-mail.
Every piece of text from a report (trial names, marker labels, warnings, errors) is escaped. The
numbers are formatted by the same helpers as :func:`tcpe_cli.output.report.table_markdown`.
"""

from __future__ import annotations

import base64
from html import escape
from pathlib import Path
from urllib.parse import quote

from ..pipeline.table1 import TABLE_METHODS, Report, ReportKind
from ..system.files import write_text_atomic
from .report import (
    NOT_AVAILABLE,
    WITHOUT_WORDS,
    clinical_rows,
    compared_words,
    conditioning_sentence,
    errors_3d_rows,
    format_number,
    format_range,
    format_with_pct,
    joint_error_rows,
    joint_range_rows,
    landmark_error_rows,
    method_label,
    missing_counts,
    partial_sentence,
    points_rows,
    pose_sources_line,
    rmse_cell,
    table_footnotes,
)

__all__ = ["FIGURE_CAPTIONS", "batch_html", "trial_html", "write_batch_html"]

#: The figures of a trial's page, in order, with their captions.
FIGURE_CAPTIONS = {
    "angles": (
        "Rotation angles about the axis (cf. Solav, Rubin & Wolf 2014, Fig. 4): every single "
        "TCPE (grey), the group of all TCPEs (dashed green), the combined group (dashed black), "
        "homogeneous deformation (dashed cyan), rigid body (dashed magenta) and the true angle "
        "from the rigid reference markers (red). (a) The whole trial; (b) the most deformed "
        "window, around the frame of largest ||E||_HD."
    ),
    "strain": (
        "Strain (cf. Fig. 5): the largest ||E|| of all TCPEs (red), the largest ||E|| in the "
        "combined group (blue) and ||E||_HD of the whole cluster (green)."
    ),
    "rotation": (
        "Relative rotation (cf. Fig. 6): the largest ||dphi|| of all TCPEs (red) and in the "
        "combined group (blue), degrees."
    ),
    "selection": (
        "How often each TCPE was in the combined group, as a share of the frames where it was "
        "valid, highest first."
    ),
}

_CSS = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 2em auto;
       max-width: 1500px; padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #ddd; }
table { border-collapse: collapse; margin: 0.6em 0; }
th, td { border: 1px solid #ccc; padding: 0.3em 0.7em; }
th { background: #f3f3f3; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
p.note { color: #555; }
.warnings li { color: #8a4b00; }
p.partial { background: #fff3cd; border: 1px solid #e0b000; padding: 0.5em 0.8em; }
figure { margin: 1.2em 0; }
figure img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { color: #444; font-size: 0.95em; margin-top: 0.3em; }
"""


def _page(title: str, body: list[str]) -> str:
    return "\n".join(
        [
            "<!DOCTYPE html>",
            '<html lang="en">',
            "<head>",
            '<meta charset="utf-8">',
            '<meta name="viewport" content="width=device-width, initial-scale=1">',
            f"<title>{escape(title)}</title>",
            f"<style>{_CSS}</style>",
            "</head>",
            "<body>",
            *body,
            "</body>",
            "</html>",
            "",
        ]
    )


def _table(
    header: list[str], rows: list[list[str]], numeric_from: int = 1, raw_first: bool = False
) -> str:
    """An HTML table; every cell escaped (the first column left as is when ``raw_first``)."""
    out = [
        "<table>",
        "<thead><tr>" + "".join(f"<th>{escape(h)}</th>" for h in header) + "</tr></thead>",
        "<tbody>",
    ]
    for row in rows:
        cells = []
        for i, cell in enumerate(row):
            text = cell if (raw_first and i == 0) else escape(cell)
            cells.append(
                f'<td class="num">{text}</td>' if i >= numeric_from else f"<td>{text}</td>"
            )
        out.append("<tr>" + "".join(cells) + "</tr>")
    out += ["</tbody>", "</table>"]
    return "\n".join(out)


def table1_html(report: Report) -> str:
    """Table 1 as an HTML table: the cells of ``table_markdown(report)``, formatted the same way."""
    methods = report.methods
    if report.kind is ReportKind.EMPTY:  # an empty batch, or one whose every file failed
        assert report.note is not None  # every report without errors has its note
        return f'<p class="note">{escape(report.note)}.</p>'
    na = NOT_AVAILABLE
    if report.kind is ReportKind.ANGLES:
        rows = [
            [m, na]
            if m in report.unavailable
            else [m, format_range(methods[m]["angle_min"], methods[m]["angle_max"])]
            for m in TABLE_METHODS
        ]
        return _table(["method", "angle range [deg]"], rows) + _footnotes_html(report)
    rows = []
    for m in TABLE_METHODS:
        row = methods[m]
        if m in report.unavailable:
            rows.append([m, na, na, na])
            continue
        rows.append(
            [
                method_label(report, m),
                format_range(row["error_min"], row["error_max"]),
                format_with_pct(row["rmse"], row["improvement_pct"], m),
                format_with_pct(row["rmse_deformable"], row["improvement_deformable_pct"], m),
            ]
        )
    unreliable = " (unreliable, see below)" if report.deformable_unreliable else ""
    header = [
        "method",
        "error range [deg]",
        "RMSE [deg] (% improvement), all frames",
        f"RMSE [deg] (% improvement), deformable frames{unreliable}",
    ]
    return _table(header, rows) + _footnotes_html(report)


def _footnotes_html(report: Report) -> str:
    notes = table_footnotes(report)
    return "".join(f'\n<p class="note">{escape(n)}</p>' for n in notes)


def _summary(report: Report) -> list[str]:
    if report.kind is ReportKind.EMPTY:
        return []
    if report.kind is ReportKind.ANGLES:
        text = f"{report.note}. {report.frames} frames."
        return [f'<p class="note">{escape(text)}</p>']
    return [
        "<p>"
        + escape(
            f"{report.frames_compared} of {report.frames} frames compared "
            f"({compared_words(report)}); {report.deformable_frames} "
            f"deformable ({report.deformable_rule}). Error = phi_method - phi_true."
        )
        + "</p>"
    ]


def _poses_html(poses: dict) -> list[str]:
    """A segment's poses: each point's distance from its reconstruction, the 3-D errors."""
    out = [
        f"<h3>Markers and landmarks reconstructed ({escape(poses['pose_method'])})</h3>",
        f"<p>{escape(pose_sources_line(poses))}</p>",
        _table(*points_rows(poses), numeric_from=2),
    ]
    errors = poses.get("errors_3d")
    if errors:
        out += [
            "<h3>3-D errors against the truth (truth markers, or the bone's pose)</h3>",
            _table(*errors_3d_rows(errors)),
        ]
    landmarks = poses.get("landmark_errors")
    if landmarks:
        out += [
            "<h3>Landmarks against the truth</h3>",
            (
                "<p>Distance between where each method's pose puts a landmark and where the "
                "truth puts it, RMS / max [mm].</p>"
            ),
            _table(*landmark_error_rows(landmarks)),
        ]
    return out


def _joints_html(joints: dict) -> list[str]:
    out = ["<h2>Joints</h2>"]
    for name, j in joints.items():
        out += [
            (
                f"<h3>{escape(name)} ({escape(j['proximal'])} -&gt; {escape(j['distal'])}, "
                f"{escape(j['sequence'])})</h3>"
            ),
            _table(*joint_range_rows(j)),
        ]
        clinical = clinical_rows(j)
        if clinical[1]:
            out += [
                "<p>Clinical angles (positive on both sides), range [deg]:</p>",
                _table(*clinical),
            ]
        if j.get("errors"):
            out += [
                "<p>Errors against the true angles (method - true), RMS / max [deg]:</p>",
                _table(*joint_error_rows(j)),
            ]
    return out


def _report_body(report: Report) -> list[str]:
    """Summary, Table 1, deformation and missing estimates: what trial and batch pages share;
    for a report of several segments, each segment's, and the joints."""
    if report.kind is ReportKind.SEGMENTS:
        out = []
        for name, segment in (report.segments or {}).items():
            out.append(f"<h2>Segment {escape(name)}</h2>")
            out += [
                line.replace("<h2>", "<h3>").replace("</h2>", "</h3>")
                for line in _report_body(segment)
            ]
        if report.joints:
            out += _joints_html(report.joints)
        return out
    out = _summary(report)
    out += ["<h2>Table 1</h2>", table1_html(report)]
    if report.kind is ReportKind.EMPTY:
        return out
    d = report.deformation
    out += [
        "<h2>Deformation</h2>",
        _table(
            ["measure", "max"],
            [
                ["max ||E|| of all TCPEs", format_number(d["E_max_all"], 3)],
                ["max ||E|| in the combined group", format_number(d["E_max_combined"], 3)],
                ["max ||E||_HD", format_number(d["E_HD_max"], 3)],
                ["max ||dphi|| of all TCPEs [deg]", format_number(d["dphi_max_all"])],
                ["max ||dphi|| in the combined group [deg]", format_number(d["dphi_max_combined"])],
            ],
        ),
    ]
    conditioning = conditioning_sentence(report)
    if conditioning:
        out.append(f'<p class="note">{escape(conditioning)}</p>')
    missing = missing_counts(report)
    if missing:
        out += ["<h2>Frames without an estimate</h2>", "<ul>"]
        frames = report.frames
        out += [
            f"<li>{escape(f'{v} of {frames} frames {WITHOUT_WORDS.get(k, k)}')}</li>"
            for k, v in missing.items()
        ]
        out += ["</ul>"]
    if report.poses is not None:
        out += _poses_html(report.poses)
    return out


def _warnings(
    report: Report, title: str = "Warnings", css_class: str | None = "warnings"
) -> list[str]:
    """A report's ``warnings`` as a list under ``title``: a trial's Warnings; a pooled report's
    Notes, as the Markdown report's '## Notes'."""
    warnings = report.warnings or []
    if not warnings:
        return []
    css = f' class="{css_class}"' if css_class else ""
    return [
        f"<h2>{title}</h2>",
        f"<ul{css}>",
        *(f"<li>{escape(str(w))}</li>" for w in warnings),
        "</ul>",
    ]


def trial_html(report: Report, figure_pngs: dict[str, bytes]) -> str:
    """One trial's self-contained page.

    Parameters
    ----------
    report : the trial's Report (``table1([trial_errors(tr)], name, warnings=...)``).
    figure_pngs : figure name -> PNG bytes, embedded as data: URIs; 'angles', 'strain',
        'rotation', 'selection' first, in that order, any other after them. May be empty.

    Returns
    -------
    str : the HTML document.
    """
    name = str(report.trial)
    body = [f"<h1>TCPE report: {escape(name)}</h1>"]
    body += _report_body(report)
    body += _warnings(report)
    keys = [k for k in FIGURE_CAPTIONS if k in figure_pngs]
    keys += [k for k in figure_pngs if k not in FIGURE_CAPTIONS]
    if keys:
        body.append("<h2>Figures</h2>")
    for key in keys:
        data = base64.b64encode(figure_pngs[key]).decode("ascii")
        caption = FIGURE_CAPTIONS.get(key, key)
        body += [
            f'<figure id="fig-{escape(key)}">',
            f'<img src="data:image/png;base64,{data}" alt="{escape(name)}: {escape(key)}">',
            f"<figcaption>{escape(caption)}</figcaption>",
            "</figure>",
        ]
    return _page(f"TCPE report: {name}", body)


def _trial_rows(pooled_report: Report, trial_pages: list[tuple[str, str | None]]):
    """(name, href, per-trial report or None) per trial: trial_pages' order first, each matched
    to the next unused per-trial report of the same name; reports not in trial_pages after."""
    reports = list(pooled_report.trials or [])
    used = [False] * len(reports)
    rows = []
    for name, href in trial_pages:
        match = None
        for i, t in enumerate(reports):
            if not used[i] and t.trial == name:
                used[i], match = True, t
                break
        rows.append((name, href, match))
    rows += [(t.trial, None, t) for i, t in enumerate(reports) if not used[i]]
    return rows


def batch_html(pooled_report: Report, trial_pages: list[tuple[str, str | None]]) -> str:
    """A batch's self-contained page: the pooled Table 1 and a row per trial.

    Parameters
    ----------
    pooled_report : from :func:`tcpe_cli.pipeline.table1.pooled_report`.
    trial_pages : (trial name, href of its page or None) per trial. The href is a relative path
        with '/' separators from the batch page's folder to the trial's page (not yet
        URL-encoded: it is percent-encoded here); a trial without a page is listed without a
        link. A trial of the pooled report missing from the list is listed after them, without
        a link; a name missing from the pooled report (a failed file) gets a row with no numbers.

    Returns
    -------
    str : the HTML document. A partial report (its batch was interrupted) says so in its title
    and first, with the trials it lacks, as the Markdown report does; the pooled report's notes
    (a trial pooled once from one of its two files...) follow the trials.
    """
    n = len(pooled_report.trials or [])
    partial = partial_sentence(pooled_report)
    title = "TCPE batch report" + (" (partial)" if partial is not None else "")
    body = [f"<h1>{title}: {n} trial{'s' if n != 1 else ''}</h1>"]
    if partial is not None:
        body.append(f'<p class="partial"><strong>Partial report</strong>: {escape(partial)}</p>')
    body += _report_body(pooled_report)
    rows = _trial_rows(pooled_report, trial_pages)
    if rows:
        body.append("<h2>Trials</h2>")
        no_ref = pooled_report.kind in (ReportKind.ANGLES, ReportKind.SEGMENTS)
        if pooled_report.kind is ReportKind.SEGMENTS:
            header = ["trial", "frames"]
        elif no_ref:
            header = ["trial", "frames", "max ||E||_HD"]
        else:
            header = ["trial", "frames", "compared"] + [f"RMSE {m} [deg]" for m in TABLE_METHODS]
        table_rows = []
        for name, href, t in rows:
            cell = escape(str(name))
            if href:
                cell = f'<a href="{escape(quote(href, safe="/"))}">{cell}</a>'
            if t is None:
                table_rows.append([cell] + ["-"] * (len(header) - 1))
            elif pooled_report.kind is ReportKind.SEGMENTS:
                table_rows.append([cell, str(t.frames)])
            elif no_ref:
                table_rows.append(
                    [cell, str(t.frames), format_number(t.deformation["E_HD_max"], 3)]
                )
            else:
                table_rows.append(
                    [cell, str(t.frames), str(t.frames_compared)]
                    + [rmse_cell(t, m) for m in TABLE_METHODS]
                )
        body.append(_table(header, table_rows, raw_first=True))
    failures = pooled_report.failures or []
    if failures:
        body += ["<h2>Files that failed</h2>", '<ul class="warnings">']
        body += [f"<li>{escape(str(f['file']))}: {escape(str(f['error']))}</li>" for f in failures]
        body += ["</ul>"]
    body += _warnings(pooled_report, "Notes", css_class=None)
    return _page(title, body)


def write_batch_html(
    pooled_report: Report, trial_pages: list[tuple[str, str | None]], path: str | Path
) -> None:
    """Write :func:`batch_html` to ``path`` atomically."""
    write_text_atomic(path, batch_html(pooled_report, trial_pages))
