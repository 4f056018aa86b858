"""Trial + settings -> results: the pipeline's entry points, one segment at a time.

No printing and no paths are chosen here; :mod:`tcpe_cli.output` writes what this returns."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .. import __version__
from ..engine import ClusterResult, iter_chunks
from ..engine.cluster import PER_TCPE_FIELDS
from ..engine.lsq import HD_CONDITIONING_LIMIT
from ..errors import (
    LabAxesWarning,
    Parameter,
    SelectionError,
    SettingsError,
    StaticMotionWarning,
    mention,
)
from ..kinematics.joints import sequence_for_travel
from ..kinematics.travel import travel
from ..trial import Trial
from .diagnostics import (
    SHARE_WARNING,
    _hd_conditioning,
    _share_warnings,
    _unavailable_methods,
    reference_rigidity,
)
from .naming import tcpe_names
from .notes import Note
from .selection import Selection, select
from .settings import DEFAULT_REFERENCE, Segment, Settings
from .static import STATIC_STILL_DEG, STATIC_STILL_MM, static_stillness

__all__ = ["Analysis", "TrialResult", "analyse_trial", "prepare", "prepare_segments"]


@dataclass
class TrialResult:
    """Everything one trial's outputs are made of.

    Attributes
    ----------
    trial : the Trial analysed.
    settings : the Settings.
    selection : the resolved Selection.
    result : ClusterResult with per-frame estimates (per-TCPE arrays only if asked for).
    tcpe_labels : one name per TCPE (:func:`tcpe_name`).
    warnings : what the reader and the analysis noticed (large shares of NaN frames...).
    unavailable : method -> why it cannot be estimated for this cluster (HD with fewer than 4
        markers...); a report compares the other methods without it.
    hd_conditioning : how far from planar the homogeneous fit's reference configuration is:
        'limit' (:data:`~tcpe_cli.engine.lsq.HD_CONDITIONING_LIMIT`), 'reference_frame' (the
        smallest over the largest eigenvalue of sum dX (x) dX of the whole cluster), 'min' (its
        least over the frames with an HD estimate, each with its visible markers),
        'frames_ill_conditioned' (frames with an HD estimate below the limit) and
        'frames_with_HD'; NaN and 0 where unknown.
    deformable_unreliable : why ||E||_HD, so the deformable frames, cannot be trusted (HD not
        available, or ill-conditioned in more than :data:`SHARE_WARNING` of its frames); None
        where they can. The paper's rule is applied all the same.
    """

    trial: Trial
    settings: Settings
    selection: Selection
    result: ClusterResult
    tcpe_labels: list[str]
    warnings: list[str] = field(default_factory=list)
    unavailable: dict[str, str] = field(default_factory=dict)
    hd_conditioning: dict[str, float] = field(default_factory=dict)
    deformable_unreliable: str | None = None

    def __repr__(self) -> str:
        return (
            f"<TrialResult {self.selection.segment!r}: {self.trial.n_frames} frames, "
            f"{len(self.tcpe_labels)} TCPEs, {len(self.warnings)} warnings>"
        )

    @property
    def deformable(self) -> np.ndarray:
        """(n_frames,) bool: ||E||_HD > deformable_strain (NaN counts as not deformable)."""
        with np.errstate(invalid="ignore"):
            return np.nan_to_num(self.result.E_HD, nan=-np.inf) > self.settings.deformable_strain


@dataclass(frozen=True)
class Analysis:
    """A trial resolved against the settings, ready for the engine: what its outputs are named
    and described with is known before a frame is computed.

    Attributes
    ----------
    trial : the Trial.
    settings : the Settings.
    selection : the resolved Selection.
    tcpe_labels : one name per TCPE, in the engine's order (:func:`tcpe_names`).
    notes : what preparing the trial noticed (a chosen reference that is not rigid, a static
        of another shape or that is not still, a joint's sequence whose first axis lies along
        the direction the segments travel), for the result's warnings; a
        :class:`~.notes.Note` names the TcpeWarning subclass Python warns it as.
    """

    trial: Trial
    settings: Settings
    selection: Selection
    tcpe_labels: list[str]
    notes: tuple[str, ...] = ()

    def metadata(self, *, source_sha256: str | None = None, source_name: str | None = None) -> dict:
        """The settings and selection the outputs record (the Parquet files' key-value metadata).

        Parameters
        ----------
        source_sha256 : the trial file's checksum, when the caller has read the file.
        source_name : how the trial file is named there; None is its file name (a batch gives
            its path relative to the batch's root, so that two trials of one name differ).
        """
        source = self.trial.source
        if source_name is None and source is not None:
            source_name = source.name
        return {
            "source": source_name,
            "source_sha256": source_sha256,
            "rate_hz": self.trial.rate,
            **self.selection.describe(self.trial),
            "threshold": self.settings.threshold,
            "min_group": self.settings.min_group,
            "deformable_strain": self.settings.deformable_strain,
            "tcpe_cli_version": __version__,
        }

    def run(
        self,
        *,
        keep_tcpes: bool = False,
        on_chunk: Callable[[ClusterResult], None] | None = None,
        threads: int | None = None,
        chunk_tcpes: bool | None = None,
    ) -> TrialResult:
        """Run the engine over the trial, streaming its chunks to ``on_chunk``.

        Parameters
        ----------
        keep_tcpes : keep the per-TCPE arrays of the whole trial in the result (memory grows
            with the trial's length times the number of TCPEs; prefer ``on_chunk`` for long
            trials).
        on_chunk : called with each chunk's ClusterResult, in frame order: how the per-TCPE
            table is streamed to disk and the figures' summaries made.
        threads : the engine's threads (``EngineSettings.threads``); None means one per core.
        chunk_tcpes : give the chunks passed to ``on_chunk`` their per-TCPE arrays; None means
            whenever there is an ``on_chunk`` (False for a listener that only counts frames).

        Returns
        -------
        TrialResult. Frames that lack an estimate are NaN and counted, never an exception.
        """
        trial, selection = self.trial, self.selection
        points = trial.points[:, selection.cluster]
        reference = selection.configuration
        true_points = true_reference = None
        if selection.reference:
            true_points = trial.points[:, selection.reference]
            true_reference = selection.true_configuration
        if chunk_tcpes is None:
            chunk_tcpes = on_chunk is not None
        want_tcpes = keep_tcpes or chunk_tcpes

        def kept():
            for chunk in iter_chunks(
                points,
                reference,
                selection.axis,
                true_points=true_points,
                true_reference=true_reference,
                settings=replace(self.settings.engine(), threads=threads),
                keep_tcpes=want_tcpes,
            ):
                if on_chunk is not None:
                    on_chunk(chunk)
                if want_tcpes and not keep_tcpes:  # keep only the per-frame results
                    chunk = replace(chunk, **{name: None for name in PER_TCPE_FIELDS})
                yield chunk

        result = ClusterResult.gather(kept(), len(points))
        unavailable = _unavailable_methods(selection, result)
        conditioning = _hd_conditioning(selection, result)
        notes = list(trial.warnings) + list(self.notes)
        notes += [f"{m} is not available: {why}" for m, why in unavailable.items()]
        few = None
        if selection.reference:
            few = int(((~trial.missing[:, selection.reference]).sum(-1) < 3).sum())
        notes += _share_warnings(result, unavailable, few)
        if trial.n_frames == 1 and selection.ref_index is not None:
            notes.append(
                "the trial has a single frame, which is its own reference frame: "
                "every rotation is the identity"
            )
        unreliable = None
        if "HD" in unavailable:
            unreliable = "HD is not available, nor ||E||_HD: no frame can be called deformable"
        elif conditioning["frames_ill_conditioned"]:
            k, n = conditioning["frames_ill_conditioned"], conditioning["frames_with_HD"]
            flagged = k > SHARE_WARNING * n
            ref, least = conditioning["reference_frame"], conditioning["min"]
            notes.append(
                f"the homogeneous fit (HD, eq. 22) is ill-conditioned in {k} of {n} frames with "
                "an HD estimate: the cluster is nearly planar (smallest/largest eigenvalue of "
                f"sum dX (x) dX {ref:.1e} in the reference "
                + ("frame" if selection.ref_index is not None else "configuration (the static)")
                + (f", {least:.1e} at least" if least < ref else "")
                + f", below {HD_CONDITIONING_LIMIT:g}), so "
                "||E||_HD and the HD rotation magnify marker noise and soft-tissue motion"
                + (
                    f": HD and the deformable frames (||E||_HD > "
                    f"{self.settings.deformable_strain:g}) are unreliable"
                    if flagged
                    else " in those frames"
                )
            )
            if flagged:
                unreliable = (
                    f"the homogeneous fit is ill-conditioned in {k} of {n} frames with an HD "
                    "estimate (the cluster is nearly planar): there ||E||_HD measures magnified "
                    "noise and soft-tissue motion more than the cluster's deformation"
                )
        return TrialResult(
            trial,
            self.settings,
            selection,
            result,
            self.tcpe_labels,
            notes,
            unavailable,
            conditioning,
            unreliable,
        )


def prepare(
    trial: Trial, settings: Settings, *, segment: Segment | None = None, static: Trial | None = None
) -> Analysis:
    """Resolve the settings against a trial: the pipeline's entry point, one segment at a time
    (:func:`prepare_segments` for all).

    Parameters
    ----------
    trial : the motion trial.
    settings : Settings.
    segment : one of ``settings.segment_list()``; None is the first (the only one without
        segments).
    static : the static trial of the reference configuration, or None (:func:`select`).

    Raises
    ------
    SelectionError, SettingsError : as :func:`select`; and SelectionError where the reference
        is the default one (:data:`~.settings.PAPER_REFERENCE`) and is not rigid
        (:func:`reference_rigidity`).
    """
    segment = segment or settings.segment_list()[0]
    selection = select(trial, settings, segment, static)
    notes: list[str] = []
    rigidity = reference_rigidity(trial, selection.reference) if selection.reference else None
    # a segment's own truth markers are always named by the user; the one segment's may be
    # the pendulum's default, which must prove rigid
    default = not settings.reference_given and not settings.segments
    if rigidity is not None and not rigidity.rigid:
        if default:
            names = ", ".join(trial.labels[i] for i in selection.reference)
            raise SelectionError(
                f"the default rigid reference, {DEFAULT_REFERENCE} ({names}), is not rigid in "
                f"this trial: {rigidity.describe()}. Name the markers of a rigid body with "
                f"{mention('reference', 'LABELS')}, or run without ground truth with "
                f"{mention('reference', 'none')}",
                Parameter("reference"),
            )
        notes.append(
            f"the reference markers are not rigid: {rigidity.describe()}; the true angle, and "
            "every error against it, carries their deformation"
        )
    if static is not None:
        notes += _static_notes(trial, static, selection)
    return Analysis(trial, settings, selection, tcpe_names(trial, selection), tuple(notes))


#: A static's cluster is taken for another posture of the same markers where no pair of them is
#: further than this (mm), or this share of its length, from its median distance in the trial.
#: Measured: 5.5 mm (4 %) at most on BTK's FunctionalLHip thigh against its own static, under
#: 1 mm on its shank and on kineticstoolkit's static + propulsion pair; pyCGM's static of
#: another subject, with the same labels, differs by 59 mm.
STATIC_MISMATCH_MM = 20.0


STATIC_MISMATCH_SHARE = 0.15


def _static_notes(trial: Trial, static: Trial, selection: Selection) -> list[str]:
    """What a static trial that may not be this trial's says: another rate, or a cluster whose
    shape differs from the trial's more than soft tissue moves it."""
    notes = []
    if not np.isclose(static.rate, trial.rate, rtol=1e-6):
        notes.append(
            f"the static trial is recorded at {static.rate:g} Hz and the trial at "
            f"{trial.rate:g} Hz: is the static of this session?"
        )
    X = selection.configuration
    assert X is not None, "a Selection always has its configuration (see select)"
    i, j = np.triu_indices(len(X), 1)
    in_static = np.linalg.norm(X[i] - X[j], axis=-1)
    points = trial.points[:, selection.cluster]
    d = np.linalg.norm(points[:, i] - points[:, j], axis=-1)
    seen = np.isfinite(d).any(0)
    if seen.any():
        with np.errstate(all="ignore"):
            in_trial = np.nanmedian(d[:, seen], axis=0)
        gap = np.abs(in_static[seen] - in_trial)
        limit = np.maximum(STATIC_MISMATCH_MM, STATIC_MISMATCH_SHARE * in_trial)
        k = int(np.argmax(gap / limit))
        if gap[k] > limit[k]:
            a = trial.labels[selection.cluster[i[seen][k]]]
            b = trial.labels[selection.cluster[j[seen][k]]]
            notes.append(
                f"the static's cluster is not this trial's shape: {a} to {b} is "
                f"{in_static[seen][k]:.1f} mm in the static and {in_trial[k]:.1f} mm in the trial "
                f"(median), more than soft tissue moves markers ({limit[k]:.0f} mm): is the "
                "static of this subject and session, with the same marker placement?"
            )
    note = _stillness_note(trial, static, selection)
    return notes + ([note] if note else [])


def _stillness_note(trial: Trial, static: Trial, selection: Selection) -> Note | None:
    """A note where the static is not still over the frames used (:func:`static_stillness`):
    its cluster turns or moves more than a standing subject's does, as a motion trial given as
    the static (static and motion swapped) does."""
    assert selection.static_frames is not None, "a static's Selection holds its frames"
    used = selection.static_frames
    motion = static_stillness(static, [trial.labels[i] for i in selection.cluster], used)
    if motion.still:
        return None
    name = f" {static.source.name}" if static.source is not None else ""
    span = f"frame {used[0]}" if used.size == 1 else f"frames {used[0]}-{used[-1]}"
    return Note(
        f"the static trial{name} is not still: over the {used.size} frames averaged ({span}), the "
        f"cluster turns up to {motion.angle:.1f} deg from its mean posture (frame "
        f"{motion.frame}) and its centroid moves over {motion.path:.0f} mm, where a standing "
        f"subject's static stays within {STATIC_STILL_DEG:g} deg and {STATIC_STILL_MM:g} mm: "
        "is it a motion trial (static and motion swapped)? The reference configuration is the "
        "mean of these postures; choose still frames with --static-frames",
        StaticMotionWarning,
    )


def prepare_segments(
    trial: Trial, settings: Settings, *, static: Trial | None = None
) -> tuple[Analysis, ...]:
    """Every segment of the settings resolved against a trial (:func:`prepare`), in order;
    each names its segment in its errors (they carry no path). A joint whose sequence's first
    axis lies along the direction the segments travel in this lab is noted in its distal
    segment's notes (:func:`_joint_axes_notes`)."""
    if static is None and settings.static_frames is not None:
        raise SettingsError(
            f"chooses the frames of a static trial: give the static with {mention('static')}",
            Parameter("static_frames"),
        )
    settings.check_joint_segments()
    names = [s.name for s in settings.segment_list()]
    for what, given in (("frames", settings.frames), ("sides", settings.sides)):
        for name in given:
            if name not in names:
                raise SettingsError(
                    f"no segment '{name}' (segments: {', '.join(names)})", Parameter(what, name)
                )
    analyses = tuple(
        prepare(trial, settings, segment=segment, static=static)
        for segment in settings.segment_list()
    )
    if not settings.joints:
        return analyses
    notes = _joint_axes_notes(trial, settings, analyses)
    return tuple(
        replace(a, notes=a.notes + tuple(notes.get(a.selection.segment, ()))) for a in analyses
    )


def _joint_axes_notes(
    trial: Trial, settings: Settings, analyses: tuple[Analysis, ...]
) -> dict[str, list[str]]:
    """Segment -> notes of the joints (each noted in its distal segment's) whose sequence's
    first axis lies along the direction the segments travel over the trial: in such a lab the
    sequence measures flexion in its second angle. Nothing is said where the segments do not
    travel (:data:`~tcpe_cli.kinematics.travel.TRAVEL_MIN_MM`)."""
    centroids = []
    for a in analyses:
        points = trial.points[:, a.selection.cluster]
        seen = np.isfinite(points).all((-2, -1))  # every marker: a centroid of a subset jumps
        centroids.append(np.where(seen[:, None], points.mean(1), np.nan))
    moving = travel(centroids)
    if moving is None or not moving.travels:
        return {}
    notes: dict[str, list[str]] = {}
    for joint in settings.joints:
        if {joint.proximal, joint.distal} <= set(settings.frames):
            continue  # between anatomical frames: the sequence is about the bones' axes
        fits = sequence_for_travel(joint.sequence, moving.direction)
        if fits is None:
            continue
        first = joint.sequence[0]
        off = np.degrees(np.arccos(min(1.0, abs(float(moving.direction["XYZ".index(first)])))))
        notes.setdefault(joint.distal, []).append(
            Note(
                f"joint {joint.name} ({joint.proximal}:{joint.distal}, {joint.sequence}): its "
                f"first axis, the lab's {first}, lies along the direction the segments travel "
                f"in this trial ({off:.0f} deg from it; every segment goes "
                f"{moving.distance / 1000:.1f} m or more, the lab's Z taken as up), so "
                f"{joint.sequence}'s first angle is about the forward axis and flexion lands in "
                f"its second angle; in a lab where the subject walks along {first}, {fits} "
                f"fits (--joint {joint.name}={joint.proximal}:{joint.distal}:{fits})",
                LabAxesWarning,
            )
        )
    return notes


def analyse_trial(
    trial: Trial,
    settings: Settings,
    *,
    keep_tcpes: bool = False,
    on_chunk: Callable[[ClusterResult], None] | None = None,
    threads: int | None = None,
) -> TrialResult:
    """Run the engine over a trial with the settings' selections: ``prepare(...).run(...)``.

    Parameters
    ----------
    trial : Trial.
    settings : Settings.
    keep_tcpes, on_chunk, threads : as :meth:`Analysis.run`.

    Returns
    -------
    TrialResult. Frames that lack an estimate are NaN and counted, never an exception.

    Examples
    --------
    >>> from tcpe_cli.simulate import simulate_trial
    >>> tr = analyse_trial(simulate_trial(1, n_cycles=1), Settings())
    >>> len(tr.tcpe_labels), tr.result.n_frames == tr.trial.n_frames
    (35, True)
    """
    return prepare(trial, settings).run(keep_tcpes=keep_tcpes, on_chunk=on_chunk, threads=threads)
