"""A segment's selections resolved against a trial: marker indices, the axis and the reference
configuration (a frame of the trial or a static's mean posture)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..engine.lsq import COLLINEAR_TOL
from ..errors import Parameter, SelectionError, SettingsError, mention
from ..kinematics.frames import FrameSpec, build_frame
from ..trial import Trial
from .labels import label_matches, parse_axis, parse_selection
from .settings import CLUSTER_SEGMENT, MAX_DEFAULT_CLUSTER, Segment, Settings
from .static import static_landmarks, static_posture, static_reference

__all__ = ["Selection", "select"]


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
    frame : the segment's anatomical frame in the reference configuration, built from its
        landmarks there: (A, o), A (3, 3) whose columns are its x, y, z axes in the lab and o
        (3,) mm its origin; None without a frame.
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
    frame: tuple[np.ndarray, np.ndarray] | None = None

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
        if self.frame is not None:
            A, o = self.frame
            out["frame"] = {"axes": A.T.tolist(), "origin": o.tolist()}  # rows: x, y, z
        return out


def _options(segment: Segment) -> dict[str, Parameter]:
    """The parameters a segment's selections were given as, for messages."""
    return {
        "cluster": segment.parameter("markers"),
        "reference": segment.parameter("reference"),
        "landmark": segment.parameter("landmarks"),
    }


def _named(p: Parameter) -> str:
    """A parameter named inside a message (rendered for the door that shows it)."""
    return mention(p.name, key=p.key, field=p.field)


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
                f"{_named(opt['cluster'])} and {_named(opt['reference'])} share "
                f"{', '.join(both)}: a marker is either on the soft tissue or on the rigid "
                "reference"
            )
    if len(cluster) > MAX_DEFAULT_CLUSTER and (segment.markers is None or settings.segments):
        n = len(cluster)
        what = (
            "by default the cluster is every marker not in the reference, here"
            if segment.markers is None
            else "the segment has"
        )
        raise SelectionError(
            f"{what} {n} markers ({n * (n - 1) * (n - 2) // 6:,} TCPEs), more "
            f"than {MAX_DEFAULT_CLUSTER}; a TCPE cluster is the markers of one body segment: "
            f"name them with {_named(opt['cluster'])}",
            opt["cluster"],
        )
    if len(cluster) < 3:
        raise SelectionError(
            f"a cluster needs at least 3 markers, got {len(cluster)}"
            + (f" ({', '.join(labels[i] for i in cluster)})" if cluster else ""),
            opt["cluster"],
        )
    if segment.reference is not None and len(reference) < 3:
        raise SelectionError(
            f"the rigid reference needs at least 3 markers, got "
            f"{len(reference)}; use {mention('reference', 'none')} to run without ground truth",
            opt["reference"],
        )
    n_tcpes = len(cluster) * (len(cluster) - 1) * (len(cluster) - 2) // 6
    if n_tcpes < settings.min_group:
        raise SettingsError(
            f"a {len(cluster)}-marker cluster has {n_tcpes} TCPE{'s' * (n_tcpes != 1)}, fewer "
            f"than {mention('min_group', settings.min_group)}: no group can be formed; use "
            + (
                f"{mention('min_group', 1)} (the one TCPE is then every group, and HD, which "
                "needs 4 markers, is not available)"
                if n_tcpes == 1
                else f"{mention('min_group', n_tcpes)} or less"
            ),
            None if segment.name == CLUSTER_SEGMENT else opt["cluster"],
        )
    if segment.landmarks is not None:
        landmark_source = static if static is not None else trial
        if static is not None:  # a label the static lacks is said to be missing in the static
            landmark_indices = static_landmarks(static, segment.landmarks, opt["landmark"])
        else:
            landmark_indices = parse_selection(
                segment.landmarks, trial.labels, opt["landmark"], others=trial.other_points
            )
        landmarks = tuple(landmark_source.labels[i] for i in landmark_indices)
        clash = [
            name for name in landmarks if _match([labels[i] for i in cluster], name) is not None
        ]
        if clash:
            raise SelectionError(
                f"{', '.join(clash)} "
                f"{'is' if len(clash) == 1 else 'are'} a marker of the "
                "segment's cluster, not a landmark",
                opt["landmark"],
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
    assert X is not None  # both selections hold the cluster's reference configuration
    sv = np.linalg.svd(X - X.mean(0), compute_uv=False)
    where = (
        "the static trial" if static is not None else f"the reference frame {selection.ref_frame}"
    )
    if not sv[1] > 1e-6 * sv[0]:
        raise SettingsError(
            f"the cluster's markers ({_named(opt['cluster'])}) are collinear in {where}: no "
            "triangle has an area"
        )
    if reference:
        Y = selection.true_configuration
        assert Y is not None  # held wherever there are truth markers
        sv = np.linalg.svd(Y - Y.mean(0), compute_uv=False)
        if not sv[1] > COLLINEAR_TOL * sv[0]:  # no true rotation in any frame (eq. 23)
            raise SettingsError(
                f"{', '.join(labels[i] for i in reference)} are collinear in "
                f"{where}: they define no rotation; add a marker off their line, or run without "
                f"ground truth with {mention('reference', 'none')}",
                opt["reference"],
            )
    spec = settings.frames.get(segment.name)
    if spec is not None:
        selection = replace(selection, frame=_reference_frame(selection, spec, where))
    return selection


def _reference_frame(selection: Selection, spec: FrameSpec, where: str):
    """A segment's anatomical frame built from its landmarks in the reference configuration."""
    parameter = Parameter("frames", selection.segment)
    assert selection.landmark_configuration is not None  # always set (see select)
    at = {}
    for label in spec.labels:  # matched as a selection matches ('LE' is a file's 'Ann:LE')
        found, _ = label_matches(label, selection.landmarks)
        if len(found) != 1:
            known = ", ".join(selection.landmarks) or "none"
            raise SettingsError(
                f"{label} is not a landmark of segment {selection.segment} (its landmarks: "
                f"{known}); a frame is built from the segment's landmarks",
                parameter,
            )
        at[label] = selection.landmark_configuration[found[0]]
        if not np.isfinite(at[label]).all():
            raise SelectionError(
                f"{label} is missing in {where}: no frame is built there", parameter
            )
    return build_frame(spec, at, parameter)


def _static_selection(
    trial, settings, segment, static, cluster, reference, axis_markers, vector, landmarks, measured
) -> Selection:
    """The selection of a segment whose reference configuration is the static's."""
    labels = trial.labels
    frames = None if settings.static_frames is None else slice(*settings.static_frames)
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
        _named(p)
        for p in [
            opt["cluster"],
            *([opt["reference"]] if reference else []),
            Parameter("axis"),
            *([opt["landmark"]] if landmarks else []),
        ]
    )
    no_truth = (
        f", or run without ground truth with {mention('reference', 'none')}" if reference else ""
    )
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
                    f"{a} and {b} are never visible in the same frame: choose two "
                    "markers seen together, a lab axis (x, y, z) or a vector such as '0,1,0'",
                    Parameter("axis"),
                )
            best = int(np.argmax(visible.sum(-1)))
            lacking = [labels[i] for i, ok in zip(selected, visible[best]) if not ok]
            raise SettingsError(
                "no frame has every selected marker visible (the most complete, frame "
                f"{trial.first_frame + best}, lacks {', '.join(lacking)}): select markers that "
                f"are visible together ({options}){no_truth}, or take the reference "
                f"configuration from a static trial ({mention('static')})"
            )
        ref_index = int(complete[0])
    else:
        ref_index = settings.ref_frame - trial.first_frame
        if not 0 <= ref_index < trial.n_frames:
            raise SettingsError(
                f"outside the trial's frames "
                f"{trial.first_frame}-{trial.first_frame + trial.n_frames - 1}",
                Parameter("ref_frame", value=str(settings.ref_frame)),
            )
        gone = [labels[i] for i, ok in zip(selected, visible[ref_index]) if not ok]
        if gone:
            raise SettingsError(
                f"{', '.join(gone)} missing in that frame",
                Parameter("ref_frame", value=str(settings.ref_frame)),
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
        raise SettingsError(f"{names} are never visible in the same frame", Parameter("axis"))
    scale = np.median(np.linalg.norm(trial.points[ok][:, markers], axis=-1)) + 1.0
    ok &= length > 1e-9 * scale
    if not ok.any():
        raise SettingsError(f"{names} coincide: they define no direction", Parameter("axis"))
    mean = (d[ok] / length[ok, None]).mean(0)
    norm = np.linalg.norm(mean)
    if not norm > 1e-6:
        raise SettingsError(
            f"the direction {names} is not consistent over the trial", Parameter("axis")
        )
    return mean / norm
