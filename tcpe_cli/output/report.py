"""Table 1 rendered: Markdown and JSON reports of a trial or a pooled batch, and the paper's
Table 1 beside a pooled one. The numbers come from :mod:`tcpe_cli.pipeline.table1`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..kinematics.frames import CLINICAL_ANGLES
from ..pipeline.table1 import PAPER_TABLE1, TABLE_METHODS, Report, ReportKind
from ..system.files import write_text_atomic

__all__ = [
    "NOT_AVAILABLE",
    "compared_words",
    "conditioning_sentence",
    "format_number",
    "format_range",
    "format_with_pct",
    "joints_markdown",
    "method_label",
    "missing_counts",
    "paper_comparison_markdown",
    "poses_markdown",
    "report_json",
    "report_markdown",
    "rmse_cell",
    "summary_line",
    "table_footnotes",
    "table_markdown",
    "write_report",
]

#: The method each count of frames without an estimate is about (not listed where the method is
#: not available at all).
WITHOUT_METHODS = {"no_tcpe_estimate": "all", "no_HD": "HD", "no_RB": "RB"}

#: How each count of frames without an estimate is said.
WITHOUT_WORDS = {
    "no_tcpe_estimate": "had no TCPE estimate",
    "no_HD": "had no HD estimate",
    "no_RB": "had no RB estimate",
    "no_true": "had no true angle",
    "not_converged": "had a Karcher mean that did not converge",
}


#: The cells of a method that cannot be estimated for the cluster (``Report.unavailable``).
NOT_AVAILABLE = "n/a"


def format_number(x: float, digits: int = 2) -> str:
    """``x`` with ``digits`` decimals, '-' for NaN; a value that rounds to zero has no sign.

    Examples
    --------
    >>> format_number(-0.001), format_number(-0.5), format_number(float("nan"))
    ('0.00', '-0.50', '-')
    """
    if x is None or not np.isfinite(x):
        return "-"
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def format_range(lo: float, hi: float) -> str:
    """The range lo – hi, a negative end in parentheses as in the paper's Table 1.

    Examples
    --------
    >>> format_range(-1.234, 5.0), format_range(-0.004, 0.5)
    ('(-1.23) – 5.00', '0.00 – 0.50')
    """

    def fmt(v: float) -> str:
        text = format_number(v)
        return f"({text})" if text.startswith("-") and text != "-" else text

    return f"{fmt(lo)} – {fmt(hi)}"


def format_with_pct(value: float, pct: float, method: str) -> str:
    if method == "all" or not np.isfinite(pct):
        return format_number(value)
    return f"{format_number(value)} ({format_number(pct, 1)}%)"


def method_label(report: Report, m: str) -> str:
    """The row's name: HD is marked where its fit is ill-conditioned."""
    ill = m == "HD" and report.deformable_unreliable is not None and "HD" not in report.unavailable
    return f"{m} (ill-conditioned)" if ill else m


def table_footnotes(report: Report) -> list[str]:
    """What the table cannot say, one sentence each: the methods not available for the cluster
    and why, and why the deformable frames are unreliable."""
    notes = [f"{m} not available: {why}." for m, why in report.unavailable.items()]
    if report.deformable_unreliable is not None and report.kind is ReportKind.ERRORS:
        notes.append(f"Deformable frames unreliable: {report.deformable_unreliable}.")
    return notes


def table_markdown(report: Report) -> str:
    """Table 1 alone, as a Markdown table, with its footnotes (:func:`table_footnotes`)."""
    methods = report.methods
    if report.kind is ReportKind.EMPTY:
        return f"{report.note}."
    na = NOT_AVAILABLE
    if report.kind is ReportKind.ANGLES:
        lines = ["| method | angle range [deg] |", "|---|---|"]
        lines += [
            f"| {m} | {na} |"
            if m in report.unavailable
            else f"| {m} | {format_range(methods[m]['angle_min'], methods[m]['angle_max'])} |"
            for m in TABLE_METHODS
        ]
    else:
        unreliable = " (unreliable, see below)" if report.deformable_unreliable else ""
        lines = [
            (
                "| method | error range [deg] | RMSE [deg] (% improvement), all frames "
                f"| RMSE [deg] (% improvement), deformable frames{unreliable} |"
            ),
            "|---|---|---|---|",
        ]
        for m in TABLE_METHODS:
            row = methods[m]
            if m in report.unavailable:
                lines.append(f"| {m} | {na} | {na} | {na} |")
                continue
            lines.append(
                f"| {method_label(report, m)} "
                f"| {format_range(row['error_min'], row['error_max'])} "
                f"| {format_with_pct(row['rmse'], row['improvement_pct'], m)} "
                f"| {format_with_pct(row['rmse_deformable'], row['improvement_deformable_pct'], m)} |"
            )
    notes = table_footnotes(report)
    return "\n".join(lines + ([""] + notes if notes else []))


def summary_line(report: Report) -> str:
    """One line saying what a report covers: frames compared and deformable, or why not."""
    if report.kind is ReportKind.EMPTY:
        return f"{report.trial}: {report.note}"
    if report.kind is ReportKind.ANGLES:
        return f"{report.trial}: {report.frames} frames; {report.note}"
    without = f" ({', '.join(report.unavailable)} not available)" if report.unavailable else ""
    unreliable = " (unreliable)" if report.deformable_unreliable else ""
    compared = f"{report.frames_compared} of {report.frames} frames compared{without}"
    return f"{report.trial}: {compared}, {report.deformable_frames} deformable{unreliable}"


def missing_counts(report: Report) -> dict[str, int]:
    """The nonzero counts of frames without an estimate, but those of methods not available."""
    return {
        k: v
        for k, v in report.frames_without.items()
        if v and WITHOUT_METHODS.get(k) not in report.unavailable
    }


def rmse_cell(report: Report, m: str) -> str:
    """A method's RMSE over all compared frames, or n/a where it is not available."""
    return NOT_AVAILABLE if m in report.unavailable else format_number(report.methods[m]["rmse"])


def compared_words(report: Report) -> str:
    """Which frames are compared, in words."""
    every = "every available method" if report.unavailable else "every method"
    return f"frames where the true angle and {every} have an estimate"


def conditioning_sentence(report: Report) -> str | None:
    """The conditioning of the homogeneous fit in a sentence, or None where it is not known."""
    c = report.hd_conditioning
    if not c or not (np.isfinite(c["reference_frame"]) or c["frames_with_HD"]):
        return None
    pooled = report.trials is not None
    where = (
        "the least of the trials' reference configurations"
        if pooled
        else "the reference configuration"
    )
    ratio = lambda x: f"{x:.2e}" if np.isfinite(x) else "-"
    return (
        "Conditioning of the homogeneous fit (smallest / largest eigenvalue of sum dX (x) dX, "
        f"ill-conditioned below {c['limit']:g}): {ratio(c['reference_frame'])} in {where}, "
        f"{ratio(c['min'])} at least over the frames with an HD estimate; "
        f"{c['frames_ill_conditioned']} of {c['frames_with_HD']} of those frames ill-conditioned."
    )


def pose_sources_line(poses: dict) -> str:
    """Which estimate gave the pose in how many frames: the pose method's, then the fallback's.

    Examples
    --------
    >>> print(pose_sources_line({"pose_method": "combined",
    ...     "pose_sources": {"combined": 326, "E": 0, "dphi": 0, "all": 0, "RB": 96, "none": 3}}))
    Pose by frame: combined 326, RB 96 (where combined has no estimate), none 3.
    """
    sources = dict(poses["pose_sources"])
    none = sources.pop("none")
    method = poses["pose_method"]
    if method not in sources:  # 'joint': its candidates chosen frame by frame, then the chain
        chosen = ", ".join(f"{m} {n}" for m, n in sources.items() if n)
        return (
            f"Pose by frame ({method}: the pair that agrees at the joint): {chosen}, none {none}."
        )
    parts = [f"{method} {sources.pop(method)}"]
    fell = [f"{m} {n}" for m, n in sources.items() if n]
    if fell:
        parts.append(f"{', '.join(fell)} (where {method} has no estimate)")
    elif not sources:
        parts[0] += " (no fallback)"
    return f"Pose by frame: {', '.join(parts + [f'none {none}'])}."


Rows = tuple[list[str], list[list[str]]]


def markdown_table(rows: Rows) -> list[str]:
    """A table of a header and rows of text cells (:func:`points_rows`...) as Markdown lines."""
    header, body = rows
    return [
        "| " + " | ".join(header) + " |",
        "|---|" + "---|" * (len(header) - 1),
        *("| " + " | ".join(row) + " |" for row in body),
    ]


def _rms_max(rms: float, max_: float) -> str:
    return f"{format_number(rms)} / {format_number(max_)}"


def points_rows(poses: dict) -> Rows:
    """Each point's distance from its reconstruction: the Markdown's and the HTML's table."""
    header = ["point", "kind", "frames", "RMS [mm]", "max [mm]"]
    body = [
        [
            label,
            row["kind"],
            str(row["frames"]),
            format_number(row["rms_mm"]),
            format_number(row["max_mm"]),
        ]
        for label, row in poses["points"].items()
    ]
    return header, body


#: The 3-D errors' columns, in their tables' order.
_ERRORS_3D = (
    "angle_rms_deg",
    "angle_max_deg",
    "translation_rms_mm",
    "translation_max_mm",
    "centroid_rms_mm",
    "centroid_max_mm",
)


def errors_3d_rows(errors: dict) -> Rows:
    """Each method's 3-D errors against the truth."""
    header = [
        "method",
        "frames",
        "angle RMS [deg]",
        "angle max [deg]",
        "translation RMS [mm]",
        "translation max [mm]",
        "at the centroid RMS [mm]",
        "at the centroid max [mm]",
    ]
    body = [
        [m, str(row["frames"]), *(format_number(row[k]) for k in _ERRORS_3D)]
        for m, row in errors.items()
    ]
    return header, body


def landmark_error_rows(landmarks: dict) -> Rows:
    """Each landmark's distance from where the truth puts it, by method, RMS / max."""
    methods = list(next(iter(landmarks.values())))
    body = [
        [label, *(_rms_max(e[m]["rms_mm"], e[m]["max_mm"]) for m in methods)]
        for label, e in landmarks.items()
    ]
    return ["landmark", *methods], body


def joint_range_rows(joint: dict) -> Rows:
    """A joint's angle ranges by method, in its sequence."""
    seq = joint["sequence"]
    header = [
        "method",
        "frames",
        *(f"{seq[k]} angle {k + 1} range [deg]" for k in range(3)),
        "near gimbal lock",
    ]
    body = [
        [
            m,
            str(row["frames"]),
            *(format_range(row[f"angle_{k}_min"], row[f"angle_{k}_max"]) for k in (1, 2, 3)),
            str(row["frames_near_gimbal_lock"]),
        ]
        for m, row in joint["methods"].items()
    ]
    return header, body


def clinical_rows(joint: dict) -> Rows:
    """A joint's clinical angle ranges by method; no rows where it has none."""
    body = [
        [m, *(format_range(row[f"{a}_min"], row[f"{a}_max"]) for a in CLINICAL_ANGLES)]
        for m, row in joint["methods"].items()
        if "flexion_min" in row
    ]
    return ["method", "flexion", "adduction", "internal rotation"], body


def joint_error_rows(joint: dict) -> Rows:
    """A joint's angle errors against the true angles by method, RMS / max."""
    seq = joint["sequence"]
    body = [
        [m, str(row["frames"]), *(_rms_max(row["rms_deg"][k], row["max_deg"][k]) for k in range(3))]
        for m, row in (joint.get("errors") or {}).items()
    ]
    return ["method", "frames", *(f"{seq[k]} angle {k + 1}" for k in range(3))], body


def poses_markdown(poses: dict, level: str = "##") -> list[str]:
    """A segment's poses as Markdown lines: each point's distance from its reconstruction and,
    with truth markers, the 3-D errors of each method."""
    out = [
        f"{level} Markers and landmarks reconstructed ({poses['pose_method']})",
        "",
        pose_sources_line(poses),
        "",
        (
            "Distance between each measured point and its reconstruction by the pose: the "
            "soft-tissue artefact of a cluster marker as the method sees it, the reconstruction "
            "error of a landmark worn in the trial."
        ),
        "",
        *markdown_table(points_rows(poses)),
        "",
    ]
    errors = poses.get("errors_3d")
    if errors:
        out += [
            f"{level} 3-D errors against the truth (truth markers, or the bone's pose)",
            "",
            (
                "Angle: the geodesic angle between R_method and R_true. Translation: "
                "|t_method - t_true|. At the centroid: the distance between where the two poses "
                "put the cluster's centroid."
            ),
            "",
            *markdown_table(errors_3d_rows(errors)),
            "",
        ]
    landmarks = poses.get("landmark_errors")
    if landmarks:
        out += [
            f"{level} Landmarks against the truth",
            "",
            (
                "Distance between where each method's pose puts a landmark and where the truth "
                "puts it (the bone's own landmark, against a bone pose), RMS / max [mm]."
            ),
            "",
            *markdown_table(landmark_error_rows(landmarks)),
            "",
        ]
    return out


def joints_markdown(joints: dict) -> list[str]:
    """The joints' angle ranges by method, as Markdown lines."""
    out = [
        "## Joints",
        "",
        (
            "Angles since the reference posture (R_joint = R_proximal^T R_distal), intrinsic, in "
            "each joint's sequence."
        ),
        "",
    ]
    for name, j in joints.items():
        seq = j["sequence"]
        out += [
            f"### {name} ({j['proximal']} -> {j['distal']}, {seq})",
            "",
            *markdown_table(joint_range_rows(j)),
            "",
        ]
        clinical = clinical_rows(j)
        if clinical[1]:
            out += [
                (
                    "Clinical angles (flexion, adduction, internal rotation positive on both "
                    "sides), range [deg]:"
                ),
                "",
                *markdown_table(clinical),
                "",
            ]
        if j.get("errors"):
            out += [
                "Errors against the true angles (method - true), RMS / max [deg]:",
                "",
                *markdown_table(joint_error_rows(j)),
                "",
            ]
    return out


def partial_sentence(report: Report) -> str | None:
    """Why a pooled report is partial (its batch was interrupted), with the trials it lacks;
    None for a whole one. The Markdown, JSON-reading and HTML reports say it alike.

    Examples
    --------
    >>> from tcpe_cli.pipeline.table1 import pooled_report
    >>> report = pooled_report([])
    >>> report.interrupted, report.unfinished = "SIGINT", ["t2.c3d", "t3.c3d"]
    >>> print(partial_sentence(report))
    the batch was interrupted (SIGINT); 2 trials were not processed: t2.c3d, t3.c3d.
    """
    if report.interrupted is None:
        return None
    unfinished = report.unfinished or []
    return (
        f"the batch was interrupted ({report.interrupted}); {len(unfinished)} trials were not "
        f"processed: {', '.join(unfinished)}."
    )


def _head_markdown(report: Report) -> list[str]:
    """A report's title, whether it is partial, and a pooled report's settings."""
    out = [f"# TCPE report: {report.trial}", ""]
    partial = partial_sentence(report)
    if partial is not None:  # a batch stopped early
        out += [f"**Partial report**: {partial}", ""]
    if report.settings is not None:
        out += [
            "Settings: " + "; ".join(f"{k} = {json.dumps(v)}" for k, v in report.settings.items()),
            "",
        ]
    return out


def _failures_markdown(report: Report) -> list[str]:
    """A pooled report's files that failed."""
    if not report.failures:
        return []
    return [
        "## Files that failed",
        "",
        *(
            f"- {f['error']}" if str(f["file"]) in f["error"] else f"- {f['file']}: {f['error']}"
            for f in report.failures
        ),
        "",
    ]


def _segments_markdown(report: Report) -> str:
    """A report of several segments: each segment's report under its heading, the joints."""
    out = _head_markdown(report)
    out += [f"{report.frames} frames; segments: {', '.join(report.segments or {})}.", ""]
    for name, segment in (report.segments or {}).items():
        body = report_markdown(segment).split("\n")[2:]  # without its title
        out += [f"## Segment {name}", ""]
        out += [f"#{line}" if line.startswith("#") else line for line in body]
    if report.joints:
        out += joints_markdown(report.joints)
    if report.warnings:
        out += ["## Notes", ""] + [f"- {w}" for w in report.warnings] + [""]
    out += _failures_markdown(report)
    return "\n".join(out)


def report_markdown(report: Report) -> str:
    """The whole report as Markdown: Table 1, the deformation, counts, per-trial rows, failures;
    a report of several segments, each segment's."""
    if report.kind is ReportKind.SEGMENTS:
        return _segments_markdown(report)
    out = _head_markdown(report)
    if report.kind is ReportKind.ANGLES:
        out += [f"{report.note}.", ""]
    elif report.kind is ReportKind.ERRORS:
        out += [
            (
                f"{report.frames_compared} of {report.frames} frames compared "
                f"({compared_words(report)}); "
                f"{report.deformable_frames} deformable ({report.deformable_rule}). "
                "Error = phi_method - phi_true."
            ),
            "",
        ]
    out += [table_markdown(report), "", "## Deformation", ""]
    d = report.deformation
    out += [
        "| measure | max |",
        "|---|---|",
        f"| max ‖E‖ of all TCPEs | {format_number(d['E_max_all'], 3)} |",
        f"| max ‖E‖ in the combined group | {format_number(d['E_max_combined'], 3)} |",
        f"| max ‖E‖_HD | {format_number(d['E_HD_max'], 3)} |",
        f"| max ‖dphi‖ of all TCPEs [deg] | {format_number(d['dphi_max_all'])} |",
        f"| max ‖dphi‖ in the combined group [deg] | {format_number(d['dphi_max_combined'])} |",
        "",
    ]
    conditioning = conditioning_sentence(report)
    if conditioning:
        out += [conditioning, ""]
    missing = missing_counts(report)
    if missing:
        out += ["## Frames without an estimate", ""]
        out += [f"- {v} of {report.frames} frames {WITHOUT_WORDS[k]}" for k, v in missing.items()]
        out += [""]
    if report.poses is not None:
        out += poses_markdown(report.poses)
    if report.warnings:
        out += ["## Notes", ""] + [f"- {w}" for w in report.warnings] + [""]
    if report.trials:
        out += ["## Trials", ""]
        if report.kind is ReportKind.ANGLES:
            out += ["| trial | frames | max ‖E‖_HD |", "|---|---|---|"]
            out += [
                f"| {t.path or t.trial} | {t.frames} | "
                f"{format_number(t.deformation['E_HD_max'], 3)} |"
                for t in report.trials
            ]
        else:
            out += [
                (
                    "| trial | frames | compared | RMSE all | RMSE combined | RMSE E | RMSE dphi "
                    "| RMSE HD | RMSE RB |"
                ),
            ]
            out += ["|---|---|---|---|---|---|---|---|---|"]
            for t in report.trials:
                rm = " | ".join(rmse_cell(t, m) for m in TABLE_METHODS)
                out.append(f"| {t.path or t.trial} | {t.frames} | {t.frames_compared} | {rm} |")
        out += [""]
    out += _failures_markdown(report)
    return "\n".join(out)


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float | np.floating):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def report_json(report: Report) -> str:
    """The JSON report: :meth:`Report.to_dict` with NaN as null, indented, one final newline."""
    return json.dumps(_jsonable(report.to_dict()), indent=2) + "\n"


def write_report(report: Report, md_path: str | Path, json_path: str | Path) -> None:
    """Write the Markdown and the JSON report, each atomically."""
    write_text_atomic(md_path, report_markdown(report))
    write_text_atomic(json_path, report_json(report))


def paper_comparison_markdown(report: Report) -> str:
    """The pooled Table 1 beside the paper's (Solav, Rubin & Wolf 2014, Table 1)."""
    lines = [
        (
            "| method | error range, here | error range, paper | RMSE all frames, here | paper "
            "| RMSE deformable frames, here | paper |"
        ),
        "|---|---|---|---|---|---|---|",
    ]
    for m in TABLE_METHODS:
        row = report.methods[m]
        paper = PAPER_TABLE1.get(m)  # the estimates beyond the paper have no paper cells
        here = (
            format_range(row["error_min"], row["error_max"]),
            format_with_pct(row["rmse"], row["improvement_pct"], m),
            format_with_pct(row["rmse_deformable"], row["improvement_deformable_pct"], m),
        )
        there = ("not in the paper", "-", "-")
        if paper is not None:
            p_all, p_def = paper["improvement_pct"], paper["improvement_deformable_pct"]
            there = (
                format_range(paper["error_min"], paper["error_max"]),
                format_with_pct(paper["rmse"], p_all, m),
                format_with_pct(paper["rmse_deformable"], p_def, m),
            )
        lines.append(
            f"| {m} | {here[0]} | {there[0]} | {here[1]} | {there[1]} | {here[2]} | {there[2]} |"
        )
    return "\n".join(lines)
