"""What one trial's outputs are made of: its errors, reconstructed points, joints and metadata."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..kinematics.frames import JCS_SEQUENCE
from ..system.files import sha256_of
from ..trial import Trial
from .analysis import Analysis, TrialResult, prepare_segments
from .settings import Settings
from .table1 import TrialErrors, trial_errors

if TYPE_CHECKING:
    from .bodies import JointResult, SegmentPoints

__all__ = [
    "TrialPlan",
    "TrialProducts",
    "plan_trial",
    "pose_metadata",
    "poses_asked",
    "trial_metadata",
    "trial_products",
]


def trial_metadata(
    analyses: tuple[Analysis, ...],
    *,
    static: Trial | None,
    poses: bool,
    source_sha256: str | None,
    source_name: str | None,
) -> dict:
    """The settings and selections the outputs record: one segment's as before segments
    existed; several under 'segments'; the static (its file's name and checksum), the pose
    method and the joints where there are some."""
    first = analyses[0]
    settings = first.settings
    metadata = first.metadata(source_sha256=source_sha256, source_name=source_name)
    if settings.segments:
        for key in first.selection.describe(first.trial):
            metadata.pop(key, None)
        version = metadata.pop("tcpe_cli_version")
        metadata["segments"] = {
            a.selection.segment: a.selection.describe(a.trial) for a in analyses
        }
        metadata["tcpe_cli_version"] = version
    if static is not None:
        source = Path(static.source) if static.source is not None else None
        metadata["static"] = {
            "source": source.name if source is not None else None,
            "source_sha256": sha256_of(source) if source is not None and source.is_file() else None,
            "frames": settings.static_frames_text,
        }
    if poses:
        metadata.update(pose_metadata(settings))
    if settings.joints:
        metadata["joints"] = {
            j.name: {"proximal": j.proximal, "distal": j.distal, "sequence": j.sequence}
            for j in settings.joints
        }
    return metadata


def pose_metadata(settings: Settings) -> dict:
    """What a run that makes poses records about them: ``pose_method``, and ``pose_fallback``,
    what the pose is taken from besides the pose method (joint: its candidates, then the
    combined chain)."""
    from .bodies import fallback_chain

    chain = fallback_chain(settings.pose_method, settings.pose_fallback)
    return {
        "pose_method": settings.pose_method,
        "pose_fallback": [m for m in chain if m != settings.pose_method],
    }


def poses_asked(settings: Settings, *, static: bool, export: bool) -> bool:
    """Whether a run is about segments' poses, not only their rotations: it then writes the
    markers table (and the joints', with joints) and its report says how far each marker is
    from its reconstruction. So are runs with segments, landmarks, joints, a static trial or an
    export."""
    return bool(settings.segments or settings.landmarks or settings.joints or static or export)


@dataclass
class TrialProducts:
    """What one trial's outputs are made of, computed, not yet written: what ``tcpe run``
    writes and :func:`tcpe_cli.analyse` hands to Python.

    Attributes
    ----------
    results : each segment's TrialResult, in the settings' order (one without segments).
    errors : the TrialErrors of a pooled report (with segments, each segment's inside).
    points : each segment's markers and landmarks reconstructed by the pose method, where
        poses were asked for (:func:`poses_asked`); None otherwise.
    joints : the joints' rotations and angles.
    metadata : the settings and selections the tables record.
    """

    results: list[TrialResult]
    errors: TrialErrors
    points: list[SegmentPoints] | None
    joints: list[JointResult]
    metadata: dict

    @property
    def segmented(self) -> bool:
        return bool(self.results[0].settings.segments)


def trial_products(
    results: list[TrialResult], metadata: dict, stem: str, *, poses: bool
) -> TrialProducts:
    """A trial's errors, reconstructed points and joints from its segments' results.

    Parameters
    ----------
    results : each segment's TrialResult.
    metadata : the tables' metadata (:func:`trial_metadata`).
    stem : the trial's name in its report.
    poses : reconstruct the markers and landmarks (and the joints): :func:`poses_asked`.
    """
    trial, settings = results[0].trial, results[0].settings
    errors = [trial_errors(tr, stem) for tr in results]
    points, joints = None, []
    if poses:
        from .bodies import (
            joint_results,
            joint_summary,
            pose_summary,
            segment_points,
            segment_poses,
        )

        by_name = {tr.selection.segment: tr for tr in results}
        chosen, notes = segment_poses(
            by_name, settings.pose_method, settings.pose_fallback, settings.joints
        )
        for e, tr in zip(errors, results):  # a joint's notes in its distal segment's
            e.warnings += notes.get(tr.selection.segment, [])
        points = [
            segment_points(tr, settings.pose_method, pose=chosen[tr.selection.segment])
            for tr in results
        ]
        for e, tr, p in zip(errors, results, points):
            e.poses = pose_summary(tr, p)
            e.warnings += _pose_gaps(p, len(tr.selection.cluster))
        if settings.joints:
            joints = joint_results(by_name, settings.joints, chosen, settings.sides)
            for e, tr in zip(errors, results):  # a joint's notes in its distal segment's
                e.warnings += [
                    (
                        f"joint {j.joint.name} is between anatomical frames but neither "
                        f"{j.joint.distal} nor {j.joint.proximal} tells its side: give it "
                        f"(--side {j.joint.distal}=left|right; sides= in Python) for its "
                        "clinical angles (flexion, adduction, internal_rotation)"
                    )
                    for j in joints
                    if j.joint.distal == tr.selection.segment
                    and j.framed
                    and j.side is None
                    and j.joint.sequence == JCS_SEQUENCE
                ]
    if not settings.segments:
        return TrialProducts(results, errors[0], points, joints, metadata)
    for e, tr in zip(errors, results):  # a segment's own notes go in its section
        e.segment = tr.selection.segment
        e.warnings = [w for w in e.warnings if w not in trial.warnings]
        e.reader_warnings = 0
    container = TrialErrors(
        trial=stem,
        frames=trial.n_frames,
        errors={},
        deformable=errors[0].deformable[:0],
        angle_min={},
        angle_max={},
        deformation={},
        counts={},
        has_reference=False,
        deformable_rule=errors[0].deformable_rule,
        warnings=list(trial.warnings),
        reader_warnings=len(trial.warnings),
        segments=errors,
        joints=joint_summary(joints) if joints else None,
    )
    return TrialProducts(results, container, points, joints, metadata)


def _pose_gaps(points: SegmentPoints, n_markers: int) -> list[str]:
    """A note where the pose method leaves gaps in frames whose markers were measured: there
    the reconstruction (and an exported marker) is missing, never the measurement instead."""
    measured = np.isfinite(points.measured[:, :n_markers]).all(-1).any(-1)
    lost = int((measured & ~np.isfinite(points.reconstructed[:, 0]).all(-1)).sum())
    if not lost:
        return []
    return [
        (
            f"{lost} of {int(measured.sum())} frames with markers measured have no "
            f"{points.method} pose: the reconstructed markers and landmarks (and an exported "
            "marker) are gaps there; --pose-method RB or a smaller --min-group gives a pose in "
            "more frames"
        )
    ]


@dataclass(frozen=True)
class TrialPlan:
    """A trial resolved against the settings, before the engine runs: what both doors start
    from (``tcpe run``'s :func:`~tcpe_cli.batching.work.process_file` streams the engine over
    it, :func:`tcpe_cli.analyse` keeps every array), and :func:`trial_products` finishes.

    Attributes
    ----------
    analyses : each segment's Analysis, in the settings' order.
    poses : whether the run is about poses (:func:`poses_asked`).
    metadata : what the outputs record (:func:`trial_metadata`).
    stem : the trial's name in its report and outputs.
    """

    analyses: tuple[Analysis, ...]
    poses: bool
    metadata: dict
    stem: str

    def products(self, results: list[TrialResult]) -> TrialProducts:
        """The products of the segments' results (:func:`trial_products`)."""
        return trial_products(results, self.metadata, self.stem, poses=self.poses)


def plan_trial(
    trial: Trial,
    settings: Settings,
    *,
    stem: str,
    static: Trial | None = None,
    export: bool = False,
    source_sha256: str | None = None,
    source_name: str | None = None,
) -> TrialPlan:
    """Resolve a trial's segments against the settings and say what its outputs will record.

    Parameters
    ----------
    trial, settings : the trial and what it is analysed with.
    stem : the trial's name in its report.
    static : the static trial of the reference configurations, or None.
    export : an STA-compensated trial is to be written (poses are then asked for).
    source_sha256, source_name : the trial file's checksum and name, as the outputs record them.

    Raises
    ------
    SelectionError, SettingsError : as :func:`~.analysis.prepare_segments`.
    """
    analyses = prepare_segments(trial, settings, static=static)
    poses = poses_asked(settings, static=static is not None, export=export)
    metadata = trial_metadata(
        analyses, static=static, poses=poses, source_sha256=source_sha256, source_name=source_name
    )
    return TrialPlan(analyses, poses, metadata, stem)
