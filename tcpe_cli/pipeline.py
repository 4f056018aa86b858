"""Trial + settings -> results: marker selections, reference frame, axis, and the engine.

No printing and no paths are chosen here; :mod:`tcpe_cli.output` writes what this returns.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from . import __version__
from .engine import ClusterResult, EngineSettings, iter_chunks
from .engine.cluster import METHODS, PER_TCPE_FIELDS
from .engine.lsq import COLLINEAR_TOL, COPLANAR_TOL, HD_CONDITIONING_LIMIT, cluster_fits
from .engine.tcpe import triangle_indices
from .errors import SelectionError, SettingsError
from .segments import (
    DEFAULT_SEQUENCE,
    check_sequence,
    parse_frame_range,
    static_posture,
    static_reference,
)
from .selection import label_matches, parse_axis, parse_selection
from .trial import Trial

#: The default cluster (every marker not in the reference) is refused above this many markers.
MAX_DEFAULT_CLUSTER = 20
#: The default rigid reference (the paper's layout), used only where it is rigid.
DEFAULT_REFERENCE = "markers1-4"
#: The reference markers are rigid where no pair's distance varies over the trial (1st to 99th
#: percentile) by more than the larger of RIGID_SPREAD_MM and RIGID_SPREAD_SHARE of it; see
#: :func:`reference_rigidity` and the README for the measurements behind them.
RIGID_SPREAD_MM = 1.0
RIGID_SPREAD_SHARE = 0.01
#: A warning is given where more than this share of the frames lack an estimate.
SHARE_WARNING = 0.1
#: The name of the one segment of a run without --segment (its markers are --cluster's).
CLUSTER_SEGMENT = "cluster"
#: The estimates a pose may be reconstructed with (--pose-method): every one but the truth.
POSE_METHODS = tuple(m for m in METHODS if m != "true")
#: The lab axis about which angles are measured where segments are given and --axis is not: Y,
#: the medio-lateral axis of a lab with X forward and Z up (the flexion axis of 'YXZ').
SEGMENT_AXIS = "y"

__all__ = [
    "CLUSTER_SEGMENT",
    "DEFAULT_REFERENCE",
    "POSE_METHODS",
    "Analysis",
    "Joint",
    "Rigidity",
    "Segment",
    "Selection",
    "Settings",
    "TrialResult",
    "analyse_trial",
    "prepare",
    "prepare_segments",
    "reference_rigidity",
    "select",
    "split_tcpe_name",
    "tcpe_name",
    "tcpe_names",
]


@dataclass(frozen=True)
class Segment:
    """One body segment: its cluster, its landmarks and its rigid truth markers.

    Attributes
    ----------
    name : the segment's name ('thigh'); the one segment of a run without segments is
        :data:`CLUSTER_SEGMENT`.
    markers : its cluster's markers, a selection as for --cluster; None (the one-segment form
        only) means every marker not in the reference.
    landmarks : points rigidly attached to the bone (epicondyles, malleoli), a selection of the
        static's labels (of the trial's without a static); they need not be in the motion trial.
    reference : the segment's rigid truth markers (bone pins), a selection; None for none.
    """

    name: str
    markers: str | None
    landmarks: str | None = None
    reference: str | None = None


@dataclass(frozen=True)
class Joint:
    """A joint: the rotation of the distal segment relative to the proximal one,
    R_joint = R_proximal^T R_distal, and its angles in ``sequence`` (intrinsic, as scipy names
    them; :func:`~tcpe_cli.segments.cardan_angles`)."""

    name: str
    proximal: str
    distal: str
    sequence: str = DEFAULT_SEQUENCE


@dataclass(frozen=True)
class Settings:
    """What a run is asked to do; the same for every trial of a batch.

    Attributes
    ----------
    axis : '--axis': two markers, a lab axis 'x', 'y', 'z' or a vector '0,1,0'.
    reference : '--reference': the rigid reference markers, or None for no ground truth.
    reference_given : True where the user chose ``reference`` (the command line sets it when
        --reference is on it). Left out (None), it is True for any reference but
        :data:`DEFAULT_REFERENCE`. A default reference that is not rigid is refused; a chosen
        one is only warned about (:func:`reference_rigidity`). ``dataclasses.replace`` keeps
        it: pass it again with a new reference.
    cluster : '--cluster': the cluster markers; None means every marker not in the reference.
    ref_frame : '--ref-frame': a file frame number; None means the first frame in which every
        selected marker is visible.
    threshold, min_group : the filter's settings (sec. 2.3).
    deformable_strain : a frame is deformable where ||E||_HD exceeds this.
    segments : '--segment': the body segments, each analysed alone with these settings; empty
        means the one segment :data:`CLUSTER_SEGMENT` of ``cluster`` and ``reference``. With
        segments, ``cluster`` is None and ``reference`` is each segment's own (the top-level one
        defaults to none), and ``axis`` defaults to :data:`SEGMENT_AXIS`.
    landmarks : the landmarks of the one-segment form (``--landmark cluster=...``).
    joints : '--joint': rotations of one segment relative to another.
    pose_method : '--pose-method': the estimate that reconstructs landmarks and markers.
    static_frames : '--static-frames A:B': the static's frames to average (file frame
        numbers, both included); None for all. Used only where a static trial is given.
    """

    axis: str | None = None
    reference: str | None = "markers1-4"
    cluster: str | None = None
    ref_frame: int | None = None
    threshold: float = 0.1
    min_group: int = 3
    deformable_strain: float = 0.1
    reference_given: bool | None = None
    segments: tuple[Segment, ...] = ()
    landmarks: str | None = None
    joints: tuple[Joint, ...] = ()
    pose_method: str = "combined"
    static_frames: str | None = None

    def __post_init__(self) -> None:
        if self.reference_given is None:
            object.__setattr__(self, "reference_given", self.reference != DEFAULT_REFERENCE)
        if self.axis is None:
            object.__setattr__(self, "axis", SEGMENT_AXIS if self.segments else "markers1-2")
        object.__setattr__(self, "segments", tuple(self.segments))
        object.__setattr__(self, "joints", tuple(self.joints))
        self._check_segments()
        if not 0 <= self.threshold <= 1:
            raise SettingsError(f"--threshold must be between 0 and 1, got {self.threshold}")
        if self.min_group < 1:
            raise SettingsError(f"--min-group must be at least 1, got {self.min_group}")
        if not self.deformable_strain >= 0:
            raise SettingsError(
                f"--deformable-strain must be 0 or more, got {self.deformable_strain}"
            )

    def engine(self) -> EngineSettings:
        return EngineSettings(threshold=self.threshold, min_group=self.min_group)

    def _check_segments(self) -> None:
        if self.pose_method not in POSE_METHODS:
            raise SettingsError(
                f"--pose-method: one of {', '.join(POSE_METHODS)}, got '{self.pose_method}'"
            )
        if self.static_frames is not None:
            parse_frame_range(self.static_frames)
        if self.segments:
            if self.cluster is not None:
                raise SettingsError(
                    "--cluster is the one-segment form of --segment: give either, not both"
                )
            if self.reference is not None and self.reference_given:
                raise SettingsError(
                    "with --segment, --reference takes SEGMENT=SELECTION (each segment's own "
                    f"rigid truth markers) or none, got '{self.reference}'"
                )
            object.__setattr__(self, "reference", None)  # the pendulum's default is not theirs
            if self.landmarks is not None:
                raise SettingsError(
                    "with --segment, a landmark names its segment: --landmark SEGMENT=SELECTION"
                )
        names = [segment.name for segment in self.segment_list()]
        for segment in self.segments:
            if (
                not segment.name
                or any(c in segment.name for c in "=:,")
                or segment.name != segment.name.strip()
            ):
                raise SettingsError(
                    f"--segment: a segment's name is a word without '=', ':' "
                    f"or ',', got '{segment.name}'"
                )
            if segment.markers is None:
                raise SettingsError(f"--segment {segment.name}: name its markers")
            if names.count(segment.name) > 1:
                raise SettingsError(f"--segment {segment.name} is given twice")
        for joint in self.joints:
            for end in (joint.proximal, joint.distal):
                if end not in names:
                    raise SettingsError(
                        f"--joint {joint.name}: no segment '{end}' (segments: "
                        f"{', '.join(names)}); a joint is PROXIMAL:DISTAL of two --segment"
                    )
            if joint.proximal == joint.distal:
                raise SettingsError(
                    f"--joint {joint.name}: a joint is between two segments, "
                    f"got {joint.proximal} twice"
                )
            check_sequence(joint.sequence, f"--joint {joint.name}")
            if [j.name for j in self.joints].count(joint.name) > 1:
                raise SettingsError(f"--joint {joint.name} is given twice")

    @classmethod
    def assemble(
        cls,
        *,
        segments: Mapping[str, Mapping[str, str | None]] | None = None,
        landmarks: Mapping[str, Sequence[str]] | None = None,
        joints: Sequence[tuple[str, str, str, str | None]] = (),
        **fields: Any,
    ) -> Settings:
        """Settings from what the command line's and the Python API's options are made into.

        Parameters
        ----------
        segments : name -> {'markers': selection, 'landmarks': selection or None, 'reference':
            selection or None}, in order; none for the one segment of ``fields['cluster']``.
        landmarks : segment -> more landmark selections, added to the segment's own ('cluster'
            without segments).
        joints : (name, proximal, distal, sequence or None for the default), in order.
        fields : the other fields of Settings.

        Raises
        ------
        SettingsError : a landmark of no segment, and what :class:`Settings` refuses.
        """
        segments = {name: dict(spec) for name, spec in (segments or {}).items()}
        names = list(segments) or [CLUSTER_SEGMENT]
        cluster_landmarks = None
        for name, values in (landmarks or {}).items():
            if name not in names:
                hint = (
                    ""
                    if segments
                    else f": without segments the one segment is named '{CLUSTER_SEGMENT}'"
                )
                raise SettingsError(
                    f"--landmark {name}=...: no segment '{name}' (segments: "
                    f"{', '.join(names)}){hint}"
                )
            if not segments:
                cluster_landmarks = ",".join(values)
                continue
            earlier = [segments[name]["landmarks"]] if segments[name].get("landmarks") else []
            segments[name]["landmarks"] = ",".join(earlier + list(values))
        return cls(
            **fields,
            landmarks=cluster_landmarks,
            segments=tuple(
                Segment(name, spec.get("markers"), spec.get("landmarks"), spec.get("reference"))
                for name, spec in segments.items()
            ),
            joints=tuple(
                Joint(name, proximal, distal, *([seq] if seq else []))
                for name, proximal, distal, seq in joints
            ),
        )

    def segment_list(self) -> tuple[Segment, ...]:
        """The segments to analyse: ``segments``, or the one segment of ``cluster``."""
        if self.segments:
            return self.segments
        return (Segment(CLUSTER_SEGMENT, self.cluster, self.landmarks, self.reference),)


@dataclass(frozen=True)
class Selection:
    """The markers and reference configuration a segment of a trial is analysed with (0-based
    indices into the trial).

    Attributes
    ----------
    cluster, reference, axis_markers : marker indices: the cluster, its rigid truth markers
        (empty for none) and the axis' two markers (empty for a lab axis or a vector).
    axis : (3,) unit vector, the axis angles are measured about.
    ref_index, ref_frame : the reference frame's index and file frame number; None where the
        reference configuration is a static trial's.
    segment : the segment's name (:data:`CLUSTER_SEGMENT` without segments).
    configuration : (n_cluster, 3) mm, the cluster's reference configuration X.
    true_configuration : (n_reference, 3) mm, the truth markers' reference configuration.
    landmarks : the landmarks' labels (the static's, or the trial's without a static).
    landmark_configuration : (n_landmarks, 3) mm, where they are in the reference configuration.
    landmark_measured : each landmark's index in the trial where it is measured there, or None.
    static_frames : the static's file frame numbers averaged for the cluster and landmarks;
        None without a static.
    """

    cluster: list[int]
    reference: list[int]
    axis_markers: list[int]
    axis: np.ndarray
    ref_index: int | None
    ref_frame: int | None
    segment: str = CLUSTER_SEGMENT
    configuration: np.ndarray | None = None
    true_configuration: np.ndarray | None = None
    landmarks: tuple[str, ...] = ()
    landmark_configuration: np.ndarray | None = None
    landmark_measured: tuple[int | None, ...] = ()
    static_frames: np.ndarray | None = None

    def describe(self, trial: Trial) -> dict:
        """Labels and numbers, for metadata and reports (the landmarks and the static's frames
        only where there are some)."""
        out = {
            "cluster": [trial.labels[i] for i in self.cluster],
            "reference": [trial.labels[i] for i in self.reference],
            "axis_markers": [trial.labels[i] for i in self.axis_markers],
            "axis_vector": [float(v) for v in self.axis],
            "reference_frame": None if self.ref_frame is None else int(self.ref_frame),
        }
        if self.landmarks:
            out["landmarks"] = list(self.landmarks)
        if self.static_frames is not None:
            f = self.static_frames
            out["static_frames"] = {"first": int(f[0]), "last": int(f[-1]), "count": int(f.size)}
        return out


def _options(segment: Segment) -> dict[str, str]:
    """How the options of a segment are named in messages."""
    if segment.name == CLUSTER_SEGMENT:
        return {"cluster": "--cluster", "reference": "--reference", "landmark": "--landmark"}
    return {
        "cluster": f"--segment {segment.name}",
        "reference": f"--reference {segment.name}",
        "landmark": f"--landmark {segment.name}",
    }


def _match(labels: Sequence[str], label: str) -> int | None:
    """The index of a label in a trial, as a selection finds it; None where it is not there
    (or is ambiguous)."""
    found, _ = label_matches(label, labels)
    return found[0] if len(found) == 1 else None


def select(
    trial: Trial, settings: Settings, segment: Segment | None = None, static: Trial | None = None
) -> Selection:
    """Resolve a segment's selections, the axis and the reference configuration against a trial.

    Parameters
    ----------
    trial : the motion trial.
    settings : Settings.
    segment : one of ``settings.segment_list()``; None is the first.
    static : the static trial the reference configuration is taken from (the mean of each
        marker over its frames in which every marker of the segment and its landmarks, or every
        truth marker, is visible; ``settings.static_frames`` restricts them); None takes it from
        the reference frame of the trial itself.

    Raises
    ------
    SelectionError : a selection does not fit the trial (unknown marker, overlap...) or the
        static (a marker it lacks).
    SettingsError : no usable reference frame or static frames, coinciding axis markers, a
        degenerate cluster.
    """
    segment = segment or settings.segment_list()[0]
    opt = _options(segment)
    labels, others = trial.labels, trial.other_points  # others: named only to be refused
    reference = (
        []
        if segment.reference is None
        else parse_selection(segment.reference, labels, opt["reference"], others=others)
    )
    if segment.markers is None:
        cluster = [i for i in range(trial.n_markers) if i not in set(reference)]
    else:
        cluster = parse_selection(segment.markers, labels, opt["cluster"], others=others)
        both = [labels[i] for i in cluster if i in set(reference)]
        if both:
            raise SelectionError(
                f"{opt['cluster']} and {opt['reference']} share {', '.join(both)}: a marker is "
                "either on the soft tissue or on the rigid reference"
            )
    if len(cluster) > MAX_DEFAULT_CLUSTER and (segment.markers is None or settings.segments):
        n = len(cluster)
        what = (
            "by default the cluster is every marker not in the reference, here"
            if segment.markers is None
            else "the segment has"
        )
        raise SelectionError(
            f"{opt['cluster']}: {what} {n} markers ({n * (n - 1) * (n - 2) // 6:,} TCPEs), more "
            f"than {MAX_DEFAULT_CLUSTER}; a TCPE cluster is the markers of one body segment: "
            f"name them with {opt['cluster'].split()[0]}"
        )
    if len(cluster) < 3:
        raise SelectionError(
            f"{opt['cluster']}: a cluster needs at least 3 markers, got {len(cluster)}"
            + (f" ({', '.join(labels[i] for i in cluster)})" if cluster else "")
        )
    if segment.reference is not None and len(reference) < 3:
        raise SelectionError(
            f"{opt['reference']}: the rigid reference needs at least 3 markers, got "
            f"{len(reference)}; use --reference none to run without ground truth"
        )
    n_tcpes = len(cluster) * (len(cluster) - 1) * (len(cluster) - 2) // 6
    if n_tcpes < settings.min_group:
        raise SettingsError(
            ("" if segment.name == CLUSTER_SEGMENT else f"{opt['cluster']}: ")
            + f"a {len(cluster)}-marker cluster has {n_tcpes} TCPE{'s' * (n_tcpes != 1)}, fewer "
            f"than --min-group {settings.min_group}: no group can be formed; use "
            + (
                "--min-group 1 (the one TCPE is then every group, and HD, which needs 4 markers, "
                "is not available)"
                if n_tcpes == 1
                else f"--min-group {n_tcpes} or less"
            )
        )
    if segment.landmarks is not None:
        landmark_source = static if static is not None else trial
        landmark_indices = parse_selection(
            segment.landmarks,
            landmark_source.labels,
            opt["landmark"],
            others=landmark_source.other_points,
        )
        landmarks = tuple(landmark_source.labels[i] for i in landmark_indices)
        clash = [
            name for name in landmarks if _match([labels[i] for i in cluster], name) is not None
        ]
        if clash:
            raise SelectionError(
                f"{opt['landmark']}: {', '.join(clash)} "
                f"{'is' if len(clash) == 1 else 'are'} a marker of the "
                "segment's cluster, not a landmark"
            )
    else:
        landmarks = ()
    measured = tuple(_match(labels, name) for name in landmarks)
    vector, axis_markers = parse_axis(settings.axis, labels, others=others)
    if static is not None:
        selection = _static_selection(
            trial,
            settings,
            segment,
            static,
            cluster,
            reference,
            axis_markers,
            vector,
            landmarks,
            measured,
        )
    else:
        selection = _frame_selection(
            trial, settings, segment, cluster, reference, axis_markers, vector, landmarks, measured
        )
    X = selection.configuration
    sv = np.linalg.svd(X - X.mean(0), compute_uv=False)
    where = (
        "the static trial" if static is not None else f"the reference frame {selection.ref_frame}"
    )
    if not sv[1] > 1e-6 * sv[0]:
        raise SettingsError(
            f"the cluster's markers ({opt['cluster']}) are collinear in {where}: no triangle has "
            "an area"
        )
    if reference:
        Y = selection.true_configuration
        sv = np.linalg.svd(Y - Y.mean(0), compute_uv=False)
        if not sv[1] > COLLINEAR_TOL * sv[0]:  # no true rotation in any frame (eq. 23)
            raise SettingsError(
                f"{opt['reference']}: {', '.join(labels[i] for i in reference)} are collinear in "
                f"{where}: they define no rotation; add a marker off their line, or run without "
                "ground truth with --reference none"
            )
    return selection


def _static_selection(
    trial, settings, segment, static, cluster, reference, axis_markers, vector, landmarks, measured
) -> Selection:
    """The selection of a segment whose reference configuration is the static's."""
    labels = trial.labels
    frames = None if settings.static_frames is None else parse_frame_range(settings.static_frames)
    names = [labels[i] for i in cluster] + list(landmarks)
    X, used = static_posture(static, names, frames=frames, name=segment.name)
    Y = None
    if reference:
        Y = static_reference(
            static,
            [labels[i] for i in reference],
            frames=frames,
            name=f"{segment.name}, its truth markers",
        )
    if vector is None:
        vector = _axis_from_markers(trial, axis_markers)
    n = len(cluster)
    return Selection(
        cluster,
        reference,
        axis_markers,
        vector,
        None,
        None,
        segment.name,
        X[:n],
        Y,
        landmarks,
        X[n:],
        measured,
        used,
    )


def _frame_selection(
    trial, settings, segment, cluster, reference, axis_markers, vector, landmarks, measured
) -> Selection:
    """The selection of a segment whose reference configuration is a frame of the trial."""
    labels = trial.labels
    opt = _options(segment)
    landmark_indices = list(measured)  # landmarks are the trial's own markers here
    selected = sorted(set(cluster) | set(reference) | set(axis_markers) | set(landmark_indices))
    visible = ~trial.missing[:, selected]
    options = ", ".join(
        [
            opt["cluster"],
            *([opt["reference"]] if reference else []),
            "--axis",
            *([opt["landmark"]] if landmarks else []),
        ]
    )
    no_truth = ", or run without ground truth with --reference none" if reference else ""
    if settings.ref_frame is None:
        complete = np.flatnonzero(visible.all(-1))
        if complete.size == 0:
            never = [labels[i] for i, seen in zip(selected, visible.any(0)) if not seen]
            if never:
                raise SettingsError(
                    f"{', '.join(never)} {'is' if len(never) == 1 else 'are'} missing in every "
                    f"frame: select other markers ({options}){no_truth}"
                )
            if axis_markers and not (~trial.missing[:, axis_markers]).all(-1).any():
                a, b = (labels[i] for i in axis_markers)
                raise SettingsError(
                    f"--axis: {a} and {b} are never visible in the same frame: choose two "
                    "markers seen together, a lab axis (x, y, z) or a vector such as '0,1,0'"
                )
            best = int(np.argmax(visible.sum(-1)))
            lacking = [labels[i] for i, ok in zip(selected, visible[best]) if not ok]
            raise SettingsError(
                "no frame has every selected marker visible (the most complete, frame "
                f"{trial.first_frame + best}, lacks {', '.join(lacking)}): select markers that "
                f"are visible together ({options}){no_truth}, or take the reference "
                "configuration from a static trial (--static)"
            )
        ref_index = int(complete[0])
    else:
        ref_index = settings.ref_frame - trial.first_frame
        if not 0 <= ref_index < trial.n_frames:
            raise SettingsError(
                f"--ref-frame {settings.ref_frame} is outside the trial's frames "
                f"{trial.first_frame}-{trial.first_frame + trial.n_frames - 1}"
            )
        gone = [labels[i] for i, ok in zip(selected, visible[ref_index]) if not ok]
        if gone:
            raise SettingsError(
                f"--ref-frame {settings.ref_frame}: {', '.join(gone)} missing in that frame"
            )
    if vector is None:
        vector = _axis_from_markers(trial, axis_markers)
    frame = trial.points[ref_index]
    Y = frame[reference] if reference else None
    return Selection(
        cluster,
        reference,
        axis_markers,
        vector,
        ref_index,
        trial.first_frame + ref_index,
        segment.name,
        frame[cluster],
        Y,
        landmarks,
        frame[landmark_indices],
        measured,
    )


def _axis_from_markers(trial: Trial, markers: list[int]) -> np.ndarray:
    """The unit vector first -> second marker, averaged over the frames where both are visible."""
    d = trial.points[:, markers[1]] - trial.points[:, markers[0]]
    length = np.linalg.norm(d, axis=-1)
    names = f"{trial.labels[markers[0]]} and {trial.labels[markers[1]]}"
    ok = np.isfinite(length)
    if not ok.any():
        raise SettingsError(f"--axis: {names} are never visible in the same frame")
    scale = np.median(np.linalg.norm(trial.points[ok][:, markers], axis=-1)) + 1.0
    ok &= length > 1e-9 * scale
    if not ok.any():
        raise SettingsError(f"--axis: {names} coincide: they define no direction")
    mean = (d[ok] / length[ok, None]).mean(0)
    norm = np.linalg.norm(mean)
    if not norm > 1e-6:
        raise SettingsError(f"--axis: the direction {names} is not consistent over the trial")
    return mean / norm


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
    notes : what preparing the trial noticed (a chosen reference that is not rigid), for the
        result's warnings.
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
        is the default one (``settings.reference_given`` False) and is not rigid
        (:func:`reference_rigidity`).
    """
    segment = segment or settings.segment_list()[0]
    selection = select(trial, settings, segment, static)
    notes: list[str] = []
    rigidity = reference_rigidity(trial, selection.reference) if selection.reference else None
    # a segment's own truth markers are always named by the user; the one segment's may be
    # the pendulum's default
    given = settings.reference_given if not settings.segments else True
    if rigidity is not None and not rigidity.rigid:
        if not given:
            names = ", ".join(trial.labels[i] for i in selection.reference)
            raise SelectionError(
                f"--reference: the default rigid reference, {settings.reference} ({names}), is "
                f"not rigid in this trial: {rigidity.describe()}. Name the markers of a rigid "
                "body with --reference LABELS, or run without ground truth with --reference none"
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
    return notes


def prepare_segments(
    trial: Trial, settings: Settings, *, static: Trial | None = None
) -> tuple[Analysis, ...]:
    """Every segment of the settings resolved against a trial (:func:`prepare`), in order;
    each names its segment in its errors (they carry no path)."""
    if static is None and settings.static_frames is not None:
        raise SettingsError(
            "--static-frames chooses the frames of a static trial: give the static with --static"
        )
    return tuple(
        prepare(trial, settings, segment=segment, static=static)
        for segment in settings.segment_list()
    )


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


def tcpe_names(trial: Trial, selection: Selection) -> list[str]:
    """One name per TCPE, in the engine's order (:func:`tcpe_name`)."""
    labels = [trial.labels[i] for i in selection.cluster]
    return [tcpe_name([labels[k] for k in tri]) for tri in triangle_indices(len(labels))]


_QUOTED = re.compile(r'"((?:[^"]|"")*)"')  # a quoted label of a TCPE's name


def _quote(label: str) -> str:
    return f'"{label.replace(chr(34), chr(34) * 2)}"' if ("-" in label or '"' in label) else label


def tcpe_name(labels: Sequence[str]) -> str:
    """A TCPE's name: its markers' labels joined by '-', each label that holds a '-' or a '"'
    written in double quotes with its '"' doubled, so that a name splits back into its labels
    (:func:`split_tcpe_name`). Names of labels without either are the labels joined by '-'.

    Examples
    --------
    >>> tcpe_name(["LTH1", "LTH2", "LTH3"])
    'LTH1-LTH2-LTH3'
    >>> print(tcpe_name(["L-TH1", "LTH2", 'T"3']))
    "L-TH1"-LTH2-"T""3"
    """
    return "-".join(_quote(label) for label in labels)


def split_tcpe_name(name: str) -> list[str]:
    """The labels of a TCPE's name (:func:`tcpe_name`).

    Raises
    ------
    ValueError : a name that :func:`tcpe_name` does not write.

    Examples
    --------
    >>> split_tcpe_name('"L-TH1"-LTH2-"T""3"')
    ['L-TH1', 'LTH2', 'T"3']
    """
    labels, i = [], 0
    while True:
        if name.startswith('"', i):
            m = _QUOTED.match(name, i)
            if m is None:
                raise ValueError(f"unbalanced quotes in the TCPE name {name!r}")
            labels.append(m.group(1).replace('""', '"'))
            i = m.end()
        else:
            end = name.find("-", i)
            end = len(name) if end < 0 else end
            if '"' in name[i:end]:
                raise ValueError(f"a quote inside an unquoted label in the TCPE name {name!r}")
            labels.append(name[i:end])
            i = end
        if i == len(name):
            return labels
        if name[i] != "-":
            raise ValueError(f"expected '-' after a quoted label in the TCPE name {name!r}")
        i += 1


@dataclass(frozen=True)
class Rigidity:
    """How near the reference markers are to a rigid body: the pair of them whose distance
    varies the most over the trial, against what a rigid body's may.

    Attributes
    ----------
    pair : the two markers' labels.
    spread : mm, the span of their distance between its 1st and 99th percentiles over the frames
        where both are visible.
    distance : mm, the median of their distance.
    limit : mm, the most a rigid body's pair may vary: the larger of :data:`RIGID_SPREAD_MM` and
        :data:`RIGID_SPREAD_SHARE` of the distance.
    """

    pair: tuple[str, str]
    spread: float
    distance: float
    limit: float

    @property
    def rigid(self) -> bool:
        return bool(self.spread <= self.limit)

    def describe(self) -> str:
        a, b = self.pair
        return (
            f"the distance between {a} and {b} (median {self.distance:.1f} mm) varies by "
            f"{self.spread:.1f} mm over the trial (1st to 99th percentile), where a rigid body's "
            "may vary by "
            f"{self.limit:.1f} mm ({RIGID_SPREAD_MM:g} mm or {RIGID_SPREAD_SHARE:.0%} of the "
            "distance, the larger)"
        )


def reference_rigidity(trial: Trial, markers: Sequence[int]) -> Rigidity | None:
    """How rigid a set of markers is over a trial: of every pair, the span of its distance
    between the 1st and the 99th percentile, against the larger of RIGID_SPREAD_MM and
    RIGID_SPREAD_SHARE of its median; the pair furthest beyond (or nearest to) that limit.

    Parameters
    ----------
    trial : Trial.
    markers : marker indices (0-based), at least 2.

    Returns
    -------
    Rigidity, or None where no pair is visible together in any frame.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.trial import Trial
    >>> X = np.array([[0.0, 0, 0], [100, 0, 0], [0, 100, 0]])
    >>> stretch = np.linspace(0, 5, 50)[:, None, None] * [[0, 0, 0], [1, 0, 0], [0, 0, 0]]
    >>> rigidity = reference_rigidity(Trial(("A", "B", "C"), X + stretch, 100.0), [0, 1, 2])
    >>> rigidity.pair, round(rigidity.spread, 2), rigidity.rigid
    (('A', 'B'), 4.9, False)
    """
    points = trial.points[:, list(markers)]
    i, j = np.triu_indices(len(markers), 1)
    d = np.linalg.norm(points[:, i] - points[:, j], axis=-1)  # (n_frames, n_pairs), mm
    seen = np.flatnonzero(np.isfinite(d).any(0))
    if seen.size == 0:
        return None
    lo, mid, hi = np.nanpercentile(d[:, seen], [1, 50, 99], axis=0)
    spread = hi - lo
    limit = np.maximum(RIGID_SPREAD_MM, RIGID_SPREAD_SHARE * mid)
    k = int(np.argmax(spread / limit))
    pair = (trial.labels[markers[i[seen[k]]]], trial.labels[markers[j[seen[k]]]])
    return Rigidity(pair, float(spread[k]), float(mid[k]), float(limit[k]))


#: The frame counts of a method's missing estimates, and the method they belong to.
_COUNT_METHODS = {"no_tcpe_estimate": "all", "no_HD": "HD", "no_RB": "RB"}


def _unavailable_methods(selection: Selection, result: ClusterResult) -> dict[str, str]:
    """Each method that cannot be estimated for this cluster, with why."""
    out: dict[str, str] = {}
    n_markers = len(selection.cluster)
    if n_markers < 4:
        out["HD"] = (
            f"the homogeneous fit (eq. 22) needs at least 4 cluster markers; this "
            f"cluster has {n_markers}"
        )
    elif result.HD_conditioning is not None:
        ratio = _reference_conditioning(selection, result)
        if not ratio > COPLANAR_TOL:
            where = "frame" if selection.ref_index is not None else "configuration (the static)"
            out["HD"] = (
                f"the cluster's markers are coplanar in the reference {where} (smallest/largest "
                f"eigenvalue of sum dX (x) dX {ratio:.1e}, not above {COPLANAR_TOL:g}): the "
                "homogeneous fit (eq. 22) has no solution"
            )
    for m in METHODS:
        if m != "true" and m not in out and not np.isfinite(result.angles[m]).any():
            out[m] = "it has an estimate in no frame of the trial"
    return out


def _reference_conditioning(selection: Selection, result: ClusterResult) -> float:
    """The homogeneous fit's conditioning in the reference configuration (NaN where unknown)."""
    if selection.ref_index is not None:
        if result.HD_conditioning is None:
            return float("nan")
        return float(result.HD_conditioning[selection.ref_index])
    X = selection.configuration
    return float(cluster_fits(X[None], X)["HD_conditioning"][0])


def _hd_conditioning(selection: Selection, result: ClusterResult) -> dict[str, float]:
    """The conditioning of the homogeneous fit (see :attr:`TrialResult.hd_conditioning`)."""
    cond = result.HD_conditioning
    if cond is None:
        cond = np.full(result.n_frames, np.nan)
    with_hd = np.isfinite(result.angles["HD"]) & np.isfinite(cond)
    return {
        "limit": HD_CONDITIONING_LIMIT,
        "reference_frame": _reference_conditioning(selection, result),
        "min": float(cond[with_hd].min()) if with_hd.any() else float("nan"),
        "frames_ill_conditioned": int((cond[with_hd] < HD_CONDITIONING_LIMIT).sum()),
        "frames_with_HD": int(with_hd.sum()),
    }


def _share_warnings(
    result: ClusterResult,
    unavailable: dict[str, str] | None = None,
    few_reference: int | None = None,
) -> list[str]:
    """Warnings for estimates missing in a large share of the frames (methods not available
    are said so elsewhere); ``few_reference``: frames with fewer than 3 reference markers."""
    counts, n = result.counts, result.n_frames
    unavailable = unavailable or {}
    no_true = "had no true angle"
    if counts.get("no_true", 0):
        few = counts["no_true"] if few_reference is None else min(few_reference, counts["no_true"])
        rest = counts["no_true"] - few
        parts = [f"{few} with fewer than 3 reference markers visible"] if few else []
        parts += [f"{rest} with the visible reference markers collinear"] if rest else []
        no_true += (
            f" ({', '.join(parts)})"
            if len(parts) > 1
            else (
                " (fewer than 3 reference markers visible)"
                if few
                else " (the visible reference markers collinear)"
            )
        )
    what = {
        "no_tcpe_estimate": "had no TCPE estimate (fewer than min_group valid TCPEs)",
        "no_HD": "had no homogeneous-deformation estimate",
        "no_RB": "had no rigid-body estimate",
        "no_true": no_true,
        "not_converged": "had a Karcher mean that did not converge",
    }
    return [
        f"{counts[k]} of {n} frames {text}"
        for k, text in what.items()
        if _COUNT_METHODS.get(k) not in unavailable
        and (counts.get(k, 0) > SHARE_WARNING * n or (k == "not_converged" and counts.get(k, 0)))
    ]
