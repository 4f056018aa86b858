"""The paper's Table 1 for a trial or a pooled batch: error ranges, RMSE (eq. 24) over all
compared frames and over the deformable frames, and their % reduction relative to 'all'."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..pipeline import TrialResult
from .atomic import write_text_atomic

__all__ = [
    "TABLE_METHODS",
    "PAPER_TABLE1",
    "TrialErrors",
    "trial_errors",
    "table1",
    "pooled_report",
    "report_markdown",
    "write_report",
    "table_markdown",
    "paper_comparison_markdown",
    "format_number",
    "format_range",
    "format_with_pct",
]

#: The rows of Table 1, in the paper's order.
TABLE_METHODS = ("all", "combined", "E", "dphi", "HD", "RB")

#: Solav, Rubin & Wolf (2014), Table 1: 25 pendulum cycles of five trials (degrees).
PAPER_TABLE1 = {
    "all": {"error_min": -6.28, "error_max": 21.23, "rmse": 3.56, "rmse_deformable": 8.92,
            "improvement_pct": 0.0, "improvement_deformable_pct": 0.0},
    "combined": {"error_min": -4.19, "error_max": 15.31, "rmse": 2.70, "rmse_deformable": 6.42,
                 "improvement_pct": 24.2, "improvement_deformable_pct": 27.9},
    "E": {"error_min": -4.03, "error_max": 20.14, "rmse": 2.78, "rmse_deformable": 6.56,
          "improvement_pct": 21.8, "improvement_deformable_pct": 26.4},
    "dphi": {"error_min": -4.25, "error_max": 17.69, "rmse": 3.09, "rmse_deformable": 7.72,
             "improvement_pct": 13.2, "improvement_deformable_pct": 13.5},
    "HD": {"error_min": -5.09, "error_max": 19.74, "rmse": 3.34, "rmse_deformable": 8.38,
           "improvement_pct": 6.3, "improvement_deformable_pct": 6.1},
    "RB": {"error_min": -4.55, "error_max": 19.58, "rmse": 3.32, "rmse_deformable": 8.44,
           "improvement_pct": 6.7, "improvement_deformable_pct": 5.3},
}  # fmt: skip


@dataclass
class TrialErrors:
    """What a trial contributes to a report, small enough to send back from a batch worker.

    Attributes
    ----------
    trial : the trial's name.
    frames : frames in the trial.
    errors : method -> (n_compared,) phi_method - phi_true, deg, over the compared frames (those
        where the true angle and every method have an estimate); empty without reference.
    deformable : (n_compared,) bool, or over all frames when there is no reference.
    angle_min, angle_max : method -> angle range, deg (for reports without reference).
    deformation : the largest deformation measures of the trial.
    counts : frames lacking each estimate.
    has_reference : False for --reference none.
    deformable_rule : the rule, in words.
    warnings : notes for the report.
    """

    trial: str
    frames: int
    errors: dict[str, np.ndarray]
    deformable: np.ndarray
    angle_min: dict[str, float]
    angle_max: dict[str, float]
    deformation: dict[str, float]
    counts: dict[str, int]
    has_reference: bool
    deformable_rule: str
    warnings: list[str] = field(default_factory=list)


def _nanmax(a: np.ndarray) -> float:
    return float(np.nanmax(a)) if np.isfinite(a).any() else float("nan")


def _nanmin(a: np.ndarray) -> float:
    return float(np.nanmin(a)) if np.isfinite(a).any() else float("nan")


def trial_errors(tr: TrialResult, name: str | None = None) -> TrialErrors:
    """The errors and deformation measures of one analysed trial."""
    r = tr.result
    has_reference = "true" in r.angles
    deformable = tr.deformable
    errors: dict[str, np.ndarray] = {}
    if has_reference:
        stack = np.stack([r.angles["true"]] + [r.angles[m] for m in TABLE_METHODS])
        compared = np.isfinite(stack).all(0)
        for m in TABLE_METHODS:
            d = r.angles[m][compared] - r.angles["true"][compared]
            errors[m] = (d + 180.0) % 360.0 - 180.0  # the difference of two angles, in [-180, 180)
        deformable = deformable[compared]
    return TrialErrors(
        trial=name or (tr.trial.source.stem if tr.trial.source else "trial"),
        frames=r.n_frames,
        errors=errors,
        deformable=deformable,
        angle_min={m: _nanmin(r.angles[m]) for m in r.angles},
        angle_max={m: _nanmax(r.angles[m]) for m in r.angles},
        deformation={
            "E_max_all": _nanmax(r.E_max["all"]),
            "E_max_combined": _nanmax(r.E_max["combined"]),
            "E_HD_max": _nanmax(r.E_HD),
            "dphi_max_all": _nanmax(r.dphi_max["all"]),
            "dphi_max_combined": _nanmax(r.dphi_max["combined"]),
        },
        counts=dict(r.counts),
        has_reference=has_reference,
        deformable_rule=f"a frame is deformable where ||E||_HD > {tr.settings.deformable_strain:g}",
        warnings=list(tr.warnings),
    )


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")  # eq. 24


def _reduction(value: float, base: float) -> float:
    if not (np.isfinite(value) and np.isfinite(base)) or base == 0:
        return float("nan")
    return 100.0 * (base - value) / base


def table1(te: list[TrialErrors], name: str) -> dict:
    """Table 1 over the frames of one or several trials (pooled frame by frame).

    Returns the report's JSON structure (see the README for each key).
    """
    has_reference = all(t.has_reference for t in te)
    deformable = np.concatenate([t.deformable for t in te]) if te else np.zeros(0, bool)
    frames = sum(t.frames for t in te)
    report: dict = {
        "trial": name,
        "frames": frames,
        "frames_compared": int(deformable.size) if has_reference else 0,
        "deformable_frames": int(deformable.sum()),
        "deformable_rule": te[0].deformable_rule if te else "",
        "methods": {},
        "deformation": {
            k: _nanmax(np.array([t.deformation[k] for t in te])) for k in
            ("E_max_all", "E_max_combined", "E_HD_max", "dphi_max_all", "dphi_max_combined")
        },  # fmt: skip
        "frames_without": {
            k: sum(t.counts.get(k, 0) for t in te) for k in
            ("no_tcpe_estimate", "no_HD", "no_RB", "no_true", "not_converged")
        },  # fmt: skip
    }
    methods = report["methods"]
    if not te:
        report["no_trial"] = "no trial could be processed"
    elif has_reference:
        for m in TABLE_METHODS:
            e = np.concatenate([t.errors[m] for t in te])
            methods[m] = {
                "error_min": _nanmin(e),
                "error_max": _nanmax(e),
                "rmse": _rmse(e),
                "rmse_deformable": _rmse(e[deformable]),
            }
        for m in TABLE_METHODS:
            row = methods[m]
            row["improvement_pct"] = _reduction(row["rmse"], methods["all"]["rmse"])
            row["improvement_deformable_pct"] = _reduction(
                row["rmse_deformable"], methods["all"]["rmse_deformable"]
            )
    else:
        report["no_reference"] = (
            "no reference markers (--reference none): no error can be computed"
        )
        for m in TABLE_METHODS:
            methods[m] = {
                "angle_min": _nanmin(np.array([t.angle_min[m] for t in te])),
                "angle_max": _nanmax(np.array([t.angle_max[m] for t in te])),
            }
    return report


def pooled_report(te: list[TrialErrors], failures: list[tuple[str, str]] | None = None) -> dict:
    """A batch's report: Table 1 over all frames of all trials, and a row per trial."""
    report = table1(te, "pooled")
    report["trials"] = [table1([t], t.trial) for t in te]
    report["failures"] = [{"file": f, "error": msg} for f, msg in (failures or [])]
    return report


def format_number(x: float, digits: int = 2) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def format_range(lo: float, hi: float) -> str:
    fmt = lambda v: f"({format_number(v)})" if np.isfinite(v) and v < 0 else format_number(v)  # noqa: E731
    return f"{fmt(lo)} – {fmt(hi)}"


def format_with_pct(value: float, pct: float, method: str) -> str:
    if method == "all" or not np.isfinite(pct):
        return format_number(value)
    return f"{format_number(value)} ({pct:.1f}%)"


def table_markdown(report: dict) -> str:
    """Table 1 alone, as a Markdown table."""
    methods = report["methods"]
    if "no_trial" in report:
        return report["no_trial"] + "."
    if "no_reference" in report:
        lines = ["| method | angle range [deg] |", "|---|---|"]
        lines += [f"| {m} | {format_range(methods[m]['angle_min'], methods[m]['angle_max'])} |"
                  for m in TABLE_METHODS]  # fmt: skip
        return "\n".join(lines)
    lines = [
        "| method | error range [deg] | RMSE [deg] (% improvement), all frames "
        "| RMSE [deg] (% improvement), deformable frames |",
        "|---|---|---|---|",
    ]
    for m in TABLE_METHODS:
        row = methods[m]
        lines.append(
            f"| {m} | {format_range(row['error_min'], row['error_max'])} "
            f"| {format_with_pct(row['rmse'], row['improvement_pct'], m)} "
            f"| {format_with_pct(row['rmse_deformable'], row['improvement_deformable_pct'], m)} |"
        )
    return "\n".join(lines)


def report_markdown(report: dict) -> str:
    """The whole report as Markdown: Table 1, the deformation, counts, per-trial rows, failures."""
    out = [f"# TCPE report: {report['trial']}", ""]
    if "no_reference" in report:
        out += [report["no_reference"] + ".", ""]
    elif "no_trial" not in report:
        out += [
            f"{report['frames_compared']} of {report['frames']} frames compared "
            f"(frames where the true angle and every method have an estimate); "
            f"{report['deformable_frames']} deformable ({report['deformable_rule']}). "
            "Error = phi_method - phi_true.",
            "",
        ]
    out += [table_markdown(report), "", "## Deformation", ""]
    d = report["deformation"]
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
    missing = {k: v for k, v in report["frames_without"].items() if v}
    if missing:
        words = {
            "no_tcpe_estimate": "had no TCPE estimate", "no_HD": "had no HD estimate",
            "no_RB": "had no RB estimate", "no_true": "had no true angle",
            "not_converged": "had a Karcher mean that did not converge",
        }  # fmt: skip
        out += ["## Frames without an estimate", ""]
        out += [f"- {v} of {report['frames']} frames {words[k]}" for k, v in missing.items()]
        out += [""]
    if report.get("warnings"):
        out += ["## Notes", ""] + [f"- {w}" for w in report["warnings"]] + [""]
    if report.get("trials"):
        out += ["## Trials", ""]
        if "no_reference" in report:
            out += ["| trial | frames | max ‖E‖_HD |", "|---|---|---|"]
            out += [f"| {t['trial']} | {t['frames']} | {format_number(t['deformation']['E_HD_max'], 3)} |"
                    for t in report["trials"]]  # fmt: skip
        else:
            out += ["| trial | frames | compared | RMSE all | RMSE combined | RMSE E | RMSE dphi "
                    "| RMSE HD | RMSE RB |", "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
            for t in report["trials"]:
                rm = " | ".join(format_number(t["methods"][m]["rmse"]) for m in TABLE_METHODS)
                out.append(f"| {t['trial']} | {t['frames']} | {t['frames_compared']} | {rm} |")
        out += [""]
    if report.get("failures"):
        out += ["## Files that failed", ""]
        out += [f"- {f['error']}" if str(f["file"]) in f["error"] else f"- {f['file']}: {f['error']}"
                for f in report["failures"]]  # fmt: skip
        out += [""]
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


def write_report(report: dict, md_path: str | Path, json_path: str | Path) -> None:
    """Write the Markdown and the JSON report (NaN becomes null), each atomically."""
    write_text_atomic(md_path, report_markdown(report))
    write_text_atomic(json_path, json.dumps(_jsonable(report), indent=2) + "\n")


def paper_comparison_markdown(report: dict) -> str:
    """The pooled Table 1 beside the paper's (Solav, Rubin & Wolf 2014, Table 1)."""
    lines = [
        "| method | error range, here | error range, paper | RMSE all frames, here | paper "
        "| RMSE deformable frames, here | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in TABLE_METHODS:
        row, paper = report["methods"][m], PAPER_TABLE1[m]
        p_all, p_def = paper["improvement_pct"], paper["improvement_deformable_pct"]
        lines.append(
            f"| {m} | {format_range(row['error_min'], row['error_max'])} "
            f"| {format_range(paper['error_min'], paper['error_max'])} "
            f"| {format_with_pct(row['rmse'], row['improvement_pct'], m)} "
            f"| {format_with_pct(paper['rmse'], p_all, m)} "
            f"| {format_with_pct(row['rmse_deformable'], row['improvement_deformable_pct'], m)} "
            f"| {format_with_pct(paper['rmse_deformable'], p_def, m)} |"
        )
    return "\n".join(lines)
