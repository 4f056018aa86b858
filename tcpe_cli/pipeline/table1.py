"""The paper's Table 1 as numbers: each trial's errors, and the RMSE (eq. 24) over all compared
frames and over the deformable frames, for a trial or a pooled batch.

This module computes; :mod:`tcpe_cli.output.report` and :mod:`tcpe_cli.output.html` render a
:class:`Report` as Markdown, JSON and HTML.

References
----------
Solav, D., Rubin, M. B. and Wolf, A. (2014). Soft tissue artifact compensation using triangular
Cosserat point elements (TCPEs). International Journal of Engineering Science 85, 1-9, sec. 3,
eq. 24 and Table 1. doi:10.1016/j.ijengsci.2014.07.001
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

import numpy as np

from ..kinematics.frames import CLINICAL_ANGLES
from .analysis import TrialResult

__all__ = [
    "DEFORMATION_KEYS",
    "PAPER_TABLE1",
    "TABLE_METHODS",
    "WITHOUT_KEYS",
    "Report",
    "ReportKind",
    "TrialErrors",
    "pooled_report",
    "segment_errors",
    "table1",
    "trial_errors",
    "trial_report",
]

#: The rows of Table 1, in the paper's order.
TABLE_METHODS = ("all", "combined", "E", "dphi", "HD", "RB", "soft", "wRB", "combined3")

#: Solav, Rubin & Wolf (2014), Table 1: 25 pendulum cycles of five trials (degrees).
PAPER_TABLE1 = {
    "all": {
        "error_min": -6.28,
        "error_max": 21.23,
        "rmse": 3.56,
        "rmse_deformable": 8.92,
        "improvement_pct": 0.0,
        "improvement_deformable_pct": 0.0,
    },
    "combined": {
        "error_min": -4.19,
        "error_max": 15.31,
        "rmse": 2.70,
        "rmse_deformable": 6.42,
        "improvement_pct": 24.2,
        "improvement_deformable_pct": 27.9,
    },
    "E": {
        "error_min": -4.03,
        "error_max": 20.14,
        "rmse": 2.78,
        "rmse_deformable": 6.56,
        "improvement_pct": 21.8,
        "improvement_deformable_pct": 26.4,
    },
    "dphi": {
        "error_min": -4.25,
        "error_max": 17.69,
        "rmse": 3.09,
        "rmse_deformable": 7.72,
        "improvement_pct": 13.2,
        "improvement_deformable_pct": 13.5,
    },
    "HD": {
        "error_min": -5.09,
        "error_max": 19.74,
        "rmse": 3.34,
        "rmse_deformable": 8.38,
        "improvement_pct": 6.3,
        "improvement_deformable_pct": 6.1,
    },
    "RB": {
        "error_min": -4.55,
        "error_max": 19.58,
        "rmse": 3.32,
        "rmse_deformable": 8.44,
        "improvement_pct": 6.7,
        "improvement_deformable_pct": 5.3,
    },
}

#: The deformation measures a report gives the maximum of.
DEFORMATION_KEYS = ("E_max_all", "E_max_combined", "E_HD_max", "dphi_max_all", "dphi_max_combined")
#: The kinds of frames without an estimate a report counts.
WITHOUT_KEYS = ("no_tcpe_estimate", "no_HD", "no_RB", "no_true", "not_converged")


class ReportKind(Enum):
    """What a report can say.

    ERRORS: Table 1 proper, errors against the reference markers' true angle. ANGLES: no reference
    markers, so only each method's angle range. EMPTY: no trial could be processed. SEGMENTS: a
    trial (or batch) of several segments: each segment's own report in ``segments``.
    """

    ERRORS = "errors"
    ANGLES = "angles"
    EMPTY = "empty"
    SEGMENTS = "segments"


#: The sentence each kind of report without errors says instead, and its key in the JSON report.
_NOTES = {
    ReportKind.ANGLES: (
        "no_reference",
        "no reference markers (--reference none): no error can be computed",
    ),
    ReportKind.EMPTY: ("no_trial", "no trial could be processed"),
}


@dataclass
class Report:
    """Table 1 of a trial or of a pooled batch, with what it was computed from.

    Attributes
    ----------
    kind : ReportKind.
    trial : the trial's name, or 'pooled'.
    frames : frames in the trial(s).
    frames_compared : frames where the true angle and every available method have an estimate
        (0 without reference).
    deformable_frames : compared frames (all frames, without reference) where ||E||_HD exceeds
        the deformable strain.
    deformable_rule : that rule, in words.
    methods : method -> its row: 'error_min', 'error_max', 'rmse', 'rmse_deformable',
        'improvement_pct', 'improvement_deformable_pct' (deg and %) for ERRORS; 'angle_min',
        'angle_max' for ANGLES; empty for EMPTY. Every method of TABLE_METHODS has a row; an
        unavailable one's is NaN.
    deformation : the largest deformation measures (:data:`DEFORMATION_KEYS`).
    frames_without : frames lacking each estimate (:data:`WITHOUT_KEYS`).
    warnings : a trial report's notes; None for a pooled report.
    trials : a pooled report's per-trial reports (without their warnings); None for a trial's.
    failures : a pooled report's failed files, each {'file', 'error'}; None for a trial's.
    path : a pooled report's per-trial report: the file's path relative to the batch's root.
    settings : a pooled report's settings as given (:class:`~tcpe_cli.pipeline.Settings`).
    interrupted : the signal that stopped a batch early ('SIGINT'), or None: the pooled report
        is then partial, of the trials finished before.
    unfinished : an interrupted batch's trials not processed (paths relative to its root).
    unavailable : method -> why it cannot be estimated (HD of a 3-marker cluster...); such a
        method is left out of the compared frames, and its row is NaN. A pooled report's method
        is unavailable where it is in any trial.
    hd_conditioning : the conditioning of the homogeneous fit (``TrialResult.hd_conditioning``;
        pooled: the least 'reference_frame' and 'min', the sums of the frame counts); empty
        where unknown.
    deformable_unreliable : why the deformable frames, and the RMSE over them, cannot be
        trusted (HD ill-conditioned or not available); None where they can.
    segments : a SEGMENTS report's segments: name -> that segment's report (ERRORS where it has
        truth markers, ANGLES where not); None otherwise.
    poses : a segment's poses (:func:`tcpe_cli.pipeline.bodies.pose_summary`: each marker's artefact,
        the 3-D errors against the truth); None where no pose was asked for.
    joints : a SEGMENTS trial report's joints: name -> {'proximal', 'distal', 'sequence',
        'methods': method -> {'angle_N_min', 'angle_N_max' (deg), 'frames_near_gimbal_lock'}}.
    """

    kind: ReportKind
    trial: str
    frames: int
    frames_compared: int
    deformable_frames: int
    deformable_rule: str
    methods: dict[str, dict[str, float]]
    deformation: dict[str, float]
    frames_without: dict[str, int]
    warnings: list[str] | None = None
    trials: list[Report] | None = None
    failures: list[dict[str, str]] | None = None
    path: str | None = None
    settings: dict | None = None
    interrupted: str | None = None
    unfinished: list[str] | None = None
    unavailable: dict[str, str] = field(default_factory=dict)
    hd_conditioning: dict[str, float] = field(default_factory=dict)
    deformable_unreliable: str | None = None
    segments: dict[str, Report] | None = None
    poses: dict | None = None
    joints: dict | None = None

    @property
    def available(self) -> tuple[str, ...]:
        """The methods of Table 1 that the report compares, in the table's order."""
        return tuple(m for m in TABLE_METHODS if m not in self.unavailable)

    @property
    def has_errors(self) -> bool:
        """True where the report holds errors against a reference (Table 1 proper)."""
        return self.kind is ReportKind.ERRORS

    @property
    def note(self) -> str | None:
        """Why the report has no errors ('no reference markers ...'), or None if it has."""
        return _NOTES[self.kind][1] if self.kind in _NOTES else None

    def to_dict(self) -> dict:
        """The JSON report's structure (see the README for each key); NaN stays NaN here."""
        out: dict[str, Any] = {
            "trial": self.trial,
            **({"path": self.path} if self.path is not None else {}),
            "frames": self.frames,
            "frames_compared": self.frames_compared,
            "deformable_frames": self.deformable_frames,
            "deformable_rule": self.deformable_rule,
            "methods": {m: dict(row) for m, row in self.methods.items()},
            "deformation": dict(self.deformation),
            "frames_without": dict(self.frames_without),
            "unavailable": dict(self.unavailable),
            "hd_conditioning": dict(self.hd_conditioning),
            "deformable_unreliable": self.deformable_unreliable,
        }
        if self.kind in _NOTES:
            key, text = _NOTES[self.kind]
            out[key] = text
        if self.warnings is not None:
            out["warnings"] = list(self.warnings)
        if self.trials is not None:
            out["trials"] = [t.to_dict() for t in self.trials]
        if self.failures is not None:
            out["failures"] = [dict(f) for f in self.failures]
        if self.settings is not None:
            out["settings"] = dict(self.settings)
        if self.trials is not None:  # a pooled report: partial where the batch was interrupted
            out["partial"] = self.interrupted is not None
        if self.interrupted is not None:
            out["interrupted"] = self.interrupted
            out["unfinished"] = list(self.unfinished or [])
        if self.poses is not None:
            out["poses"] = self.poses
        if self.segments is not None:
            out["segments"] = {name: r.to_dict() for name, r in self.segments.items()}
        if self.joints is not None:
            out["joints"] = self.joints
        return out


@dataclass
class TrialErrors:
    """What a trial contributes to a report, small enough to send back from a batch worker.

    Attributes
    ----------
    trial : the trial's name.
    frames : frames in the trial.
    errors : method -> (n_true,) phi_method - phi_true, deg, over the frames where the true angle
        exists, NaN where the method has no estimate (a report compares the frames where every
        method it compares has one); empty without reference.
    deformable : (n_true,) bool over the same frames, or over all frames without reference.
    angle_min, angle_max : method -> angle range, deg (for reports without reference).
    deformation : the largest deformation measures of the trial.
    counts : frames lacking each estimate.
    has_reference : False for --reference none.
    deformable_rule : the rule, in words.
    warnings : notes for the report.
    reader_warnings : how many of ``warnings``, the first ones, are the reader's (its
        ``Trial.warnings``, an :class:`~tcpe_cli.errors.InputFileWarning` each in Python).
    unavailable : method -> why it cannot be estimated for this trial's cluster.
    hd_conditioning : the conditioning of the homogeneous fit (``TrialResult.hd_conditioning``).
    deformable_unreliable : why the deformable frames cannot be trusted, or None.
    segment : the segment's name, where the trial has segments.
    poses : the segment's pose summary (:func:`tcpe_cli.pipeline.bodies.pose_summary`), or None.
    segments : a trial of several segments: each one's TrialErrors (the fields above are then
        the trial's: its name, frames and warnings); None otherwise.
    joints : such a trial's joint summary (:attr:`Report.joints`), or None.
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
    unavailable: dict[str, str] = field(default_factory=dict)
    hd_conditioning: dict[str, float] = field(default_factory=dict)
    deformable_unreliable: str | None = None
    reader_warnings: int = 0
    segment: str | None = None
    poses: dict | None = None
    segments: list[TrialErrors] | None = None
    joints: dict | None = None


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
        true = np.isfinite(r.angles["true"])
        for m in TABLE_METHODS:
            d = r.angles[m][true] - r.angles["true"][true]
            errors[m] = (d + 180.0) % 360.0 - 180.0  # the difference of two angles, in [-180, 180)
        deformable = deformable[true]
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
        unavailable=dict(tr.unavailable),
        hd_conditioning=dict(tr.hd_conditioning),
        deformable_unreliable=tr.deformable_unreliable,
        reader_warnings=len(tr.trial.warnings),
    )


def _rmse(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e * e))) if e.size else float("nan")  # eq. 24


def _reduction(value: float, base: float) -> float:
    if not (np.isfinite(value) and np.isfinite(base)) or base == 0:
        return float("nan")
    return 100.0 * (base - value) / base


def table1(te: list[TrialErrors], name: str, *, warnings: list[str] | None = None) -> Report:
    """Table 1 over the frames of one or several trials (pooled frame by frame).

    Parameters
    ----------
    te : the trials' errors.
    name : the report's name (the trial's, or 'pooled').
    warnings : notes to keep in the report (a trial's); None for none.

    Returns
    -------
    Report : of kind ERRORS where every trial has reference markers, ANGLES where one has not,
        EMPTY for no trial. A method unavailable in any trial is unavailable in the report (its
        row NaN); the others are compared over the frames of each trial where the true angle
        and each of them have an estimate.

    Examples
    --------
    >>> report = table1([], "pooled")
    >>> report.kind, report.note
    (<ReportKind.EMPTY: 'empty'>, 'no trial could be processed')
    """
    has_reference = all(t.has_reference for t in te)
    unavailable = _pooled_reasons(te, lambda t: t.unavailable)
    available = [m for m in TABLE_METHODS if m not in unavailable]
    compared = [_compared(t, available) if has_reference else None for t in te]
    deformable = (
        np.concatenate(
            [t.deformable if c is None else t.deformable[c] for t, c in zip(te, compared)]
        )
        if te
        else np.zeros(0, bool)
    )
    methods: dict[str, dict[str, float]] = {}
    if not te:
        kind = ReportKind.EMPTY
    elif has_reference:
        kind = ReportKind.ERRORS
        for m in TABLE_METHODS:
            if m in unavailable:  # a row of NaN
                e = np.full(deformable.size, np.nan)
            else:
                e = np.concatenate([t.errors[m][c] for t, c in zip(te, compared)])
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
        kind = ReportKind.ANGLES
        for m in TABLE_METHODS:
            methods[m] = {
                "angle_min": _nanmin(np.array([t.angle_min[m] for t in te])),
                "angle_max": _nanmax(np.array([t.angle_max[m] for t in te])),
            }
            if m in unavailable:
                methods[m] = dict.fromkeys(methods[m], float("nan"))
    return Report(
        kind=kind,
        trial=name,
        frames=sum(t.frames for t in te),
        frames_compared=int(deformable.size) if has_reference else 0,
        deformable_frames=int(deformable.sum()),
        deformable_rule=te[0].deformable_rule if te else "",
        methods=methods,
        deformation={
            k: _nanmax(np.array([t.deformation[k] for t in te])) for k in DEFORMATION_KEYS
        },
        frames_without={k: sum(t.counts.get(k, 0) for t in te) for k in WITHOUT_KEYS},
        warnings=None if warnings is None else list(warnings),
        unavailable=unavailable,
        hd_conditioning=_pooled_conditioning(te),
        deformable_unreliable=_pooled_reasons(
            te, lambda t: {"": t.deformable_unreliable} if t.deformable_unreliable else {}
        ).get(""),
    )


def _compared(t: TrialErrors, methods: list[str]) -> np.ndarray:
    """(n_true,) bool: the frames of a trial where every one of ``methods`` has an estimate."""
    if not methods:
        return np.ones(len(t.deformable), bool)
    return np.isfinite(np.stack([t.errors[m] for m in methods])).all(0)


def _pooled_reasons(
    te: list[TrialErrors], reasons: Callable[[TrialErrors], dict[str, str]]
) -> dict[str, str]:
    """key -> why, pooled over trials: the trial's own reason where one trial has it, or every
    trial the same; otherwise in how many trials, and theirs."""
    out: dict[str, str] = {}
    for key in dict.fromkeys(k for t in te for k in reasons(t)):
        have = [(t.trial, reasons(t)[key]) for t in te if key in reasons(t)]
        distinct = list(dict.fromkeys(why for _, why in have))
        if len(te) == 1 or (len(have) == len(te) and len(distinct) == 1):
            out[key] = distinct[0]
        else:
            listed = "; ".join(f"{name}: {why}" for name, why in have[:3])
            more = f"; and {len(have) - 3} more" if len(have) > 3 else ""
            out[key] = f"in {len(have)} of {len(te)} trials ({listed}{more})"
    return out


def _pooled_conditioning(te: list[TrialErrors]) -> dict[str, float]:
    """The conditioning of the homogeneous fit over trials: the least ratios, the frame sums."""
    known = [t.hd_conditioning for t in te if t.hd_conditioning]
    if len(known) <= 1:
        return dict(known[0]) if known else {}
    return {
        "limit": known[0]["limit"],
        "reference_frame": _nanmin(np.array([c["reference_frame"] for c in known])),
        "min": _nanmin(np.array([c["min"] for c in known])),
        "frames_ill_conditioned": sum(c["frames_ill_conditioned"] for c in known),
        "frames_with_HD": sum(c["frames_with_HD"] for c in known),
    }


def trial_report(
    te: TrialErrors, name: str | None = None, *, warnings: list[str] | None = None
) -> Report:
    """A trial's report: its Table 1 (:func:`table1`), or, for a trial of several segments,
    a SEGMENTS report of each segment's Table 1 and poses, and the joints."""
    name = name or te.trial
    if te.segments is None:
        report = table1([te], name, warnings=warnings)
        report.poses = te.poses
        return report
    segments: dict[str, Report] = {}
    for segment, seg in segment_errors(te):
        segments[segment] = table1([seg], name, warnings=seg.warnings or None)
        segments[segment].poses = seg.poses
    return _segments_report(name, te.frames, segments, warnings, te.joints)


def segment_errors(te: TrialErrors) -> list[tuple[str, TrialErrors]]:
    """Each segment's name and TrialErrors; a trial analysed without segments is one, 'cluster'
    (a batch's STA files give their own segments, its C3D files may have none)."""
    if te.segments is None:
        return [("cluster", te)]
    out = []
    for seg in te.segments:
        assert seg.segment is not None  # trial_products names each segment's TrialErrors
        out.append((seg.segment, seg))
    return out


def _segments_report(
    name: str,
    frames: int,
    segments: dict[str, Report],
    warnings: list[str] | None,
    joints: dict | None = None,
) -> Report:
    return Report(
        kind=ReportKind.SEGMENTS,
        trial=name,
        frames=frames,
        frames_compared=0,
        deformable_frames=0,
        deformable_rule="",
        methods={},
        deformation={},
        frames_without={},
        warnings=None if warnings is None else list(warnings),
        segments=segments,
        joints=joints,
    )


def pooled_report(te: list[TrialErrors], failures: list[tuple[str, str]] | None = None) -> Report:
    """A batch's report: Table 1 over all frames of all trials, and a report per trial; for
    trials of several segments, such a report for each segment (its frames pooled over the
    trials) and each trial's own (:func:`trial_report`)."""
    if any(t.segments is not None for t in te):  # every segment of every trial, by name
        parts = [segment_errors(t) for t in te]
        names = dict.fromkeys(name for part in parts for name, _ in part)
        segments = {
            name: pooled_report([s for part in parts for segment, s in part if segment == name])
            for name in names
        }
        joints = [t.joints for t in te if t.joints]
        report = _segments_report(
            "pooled",
            sum(t.frames for t in te),
            segments,
            None,
            _pooled_joints(joints) if joints else None,
        )
    else:
        report = table1(te, "pooled")
        poses = [t.poses for t in te if t.poses is not None]
        report.poses = _pooled_poses(poses) if poses else None
    report.trials = [trial_report(t) for t in te]
    report.failures = [{"file": f, "error": msg} for f, msg in (failures or [])]
    return report


def _pool_rms(rows: list[dict], rms: str, largest: str, frames: str = "frames") -> dict:
    """RMS and largest values pooled over trials: sqrt(sum n rms^2 / sum n), the largest."""
    n = np.array([r[frames] for r in rows], dtype=float)
    values = np.array([r[rms] for r in rows], dtype=float)
    ok = (n > 0) & np.isfinite(values)
    total = n[ok].sum()
    return {
        rms: float(np.sqrt((n[ok] * values[ok] ** 2).sum() / total)) if total else float("nan"),
        largest: _nanmax(np.array([r[largest] for r in rows], dtype=float)),
    }


def _pooled_poses(poses: list[dict]) -> dict:
    """A segment's poses pooled over trials (each point's and each method's frames)."""
    sources = {m: sum(p["pose_sources"][m] for p in poses) for m in poses[0]["pose_sources"]}
    out: dict = {"pose_method": poses[0]["pose_method"], "pose_sources": sources, "points": {}}
    for label in dict.fromkeys(label for p in poses for label in p["points"]):
        rows = [p["points"][label] for p in poses if label in p["points"]]
        out["points"][label] = {
            "kind": rows[0]["kind"],
            "frames": sum(r["frames"] for r in rows),
            **_pool_rms(rows, "rms_mm", "max_mm"),
        }
    with_truth = [p["errors_3d"] for p in poses if "errors_3d" in p]
    if with_truth:
        out["errors_3d"] = {}
        for m in with_truth[0]:
            rows = [e[m] for e in with_truth]
            row = {"frames": sum(r["frames"] for r in rows)}
            for kind, unit in (("angle", "deg"), ("translation", "mm"), ("centroid", "mm")):
                row.update(_pool_rms(rows, f"{kind}_rms_{unit}", f"{kind}_max_{unit}"))
            out["errors_3d"][m] = row
    with_landmarks = [p["landmark_errors"] for p in poses if "landmark_errors" in p]
    if with_landmarks:
        out["landmark_errors"] = {}
        for label in dict.fromkeys(k for e in with_landmarks for k in e):
            rows_of = [e[label] for e in with_landmarks if label in e]
            out["landmark_errors"][label] = {
                m: {
                    "frames": sum(r[m]["frames"] for r in rows_of),
                    **_pool_rms([r[m] for r in rows_of], "rms_mm", "max_mm"),
                }
                for m in rows_of[0]
            }
    return out


def _pooled_joints(joints: list[dict]) -> dict:
    """The joints' angle ranges pooled over trials: the least minimum, the largest maximum."""
    out = {}
    for name in dict.fromkeys(n for j in joints for n in j):  # every trial's joints
        having = [j[name] for j in joints if name in j]
        first = having[0]
        methods = {}
        for m in first["methods"]:
            rows = [h["methods"][m] for h in having if m in h["methods"]]
            row = {"frames": sum(r["frames"] for r in rows)}
            ranges = [f"angle_{k}" for k in (1, 2, 3)]
            ranges += [a for a in CLINICAL_ANGLES if f"{a}_min" in rows[0]]
            for angle in ranges:
                row[f"{angle}_min"] = _nanmin(np.array([r[f"{angle}_min"] for r in rows]))
                row[f"{angle}_max"] = _nanmax(np.array([r[f"{angle}_max"] for r in rows]))
            row["frames_near_gimbal_lock"] = sum(r["frames_near_gimbal_lock"] for r in rows)
            methods[m] = row
        out[name] = {
            **{k: first[k] for k in ("proximal", "distal", "sequence")},
            "methods": methods,
        }
        with_truth = [h["errors"] for h in having if "errors" in h]
        if with_truth:
            out[name]["errors"] = {
                m: _pooled_angle_errors([e[m] for e in with_truth if m in e]) for m in with_truth[0]
            }
    return out


def _pooled_angle_errors(rows: list[dict]) -> dict:
    """A joint's angle errors pooled over trials: per angle sqrt(sum n rms^2 / sum n), the
    largest."""
    pooled = [
        _pool_rms(
            [{"frames": r["frames"], "rms": r["rms_deg"][k], "max": r["max_deg"][k]} for r in rows],
            "rms",
            "max",
        )
        for k in range(3)
    ]
    return {
        "frames": sum(r["frames"] for r in rows),
        "rms_deg": [p["rms"] for p in pooled],
        "max_deg": [p["max"] for p in pooled],
    }
