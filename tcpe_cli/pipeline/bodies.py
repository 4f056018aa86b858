"""The segments of an analysed trial as bodies: each one's markers and landmarks reconstructed
from its pose, its joints with the others, and what a report says of them.

The pipeline (:mod:`tcpe_cli.pipeline`) gives each segment's :class:`TrialResult`, whose
engine result holds every estimate's pose x = R X + t (``quaternions`` and ``translations``);
the geometry is :mod:`tcpe_cli.kinematics`. Nothing here reads or writes files.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..engine import METHODS
from ..engine.rotations import quat_canonical, quat_from_matrix, quat_multiply
from ..errors import Parameter, SettingsError, mention
from ..kinematics.frames import CLINICAL_ANGLES, JCS_SEQUENCE, clinical_angles, side_of
from ..kinematics.joints import cardan_angles, joint_rotation
from ..kinematics.poses import artefact_distance, pose_errors, reconstruct, rms_and_max
from .analysis import TrialResult
from .labels import bare_label, subject_prefix
from .settings import JOINT_POSE, POSE_METHODS, Joint

__all__ = [
    "JOINT_CANDIDATES",
    "POSE_FALLBACK",
    "ExportedPoints",
    "JointResult",
    "SegmentPoints",
    "SegmentPose",
    "export_points",
    "fallback_chain",
    "joint_results",
    "joint_summary",
    "pose_summary",
    "segment_points",
    "segment_pose",
    "segment_poses",
    "shared_landmarks",
]

#: The order a segment's pose falls back in, frame by frame, where the pose method has no
#: estimate: the TCPE estimates from the most selective group to all triangles, then RB, which
#: needs only 3 markers seen. A pose method falls back to the estimates after it (HD, not in the
#: order, to RB): the homogeneous fit deforms with the skin and is ill-conditioned on the nearly
#: planar clusters skin carries, so it is never a fallback. The four TCPE estimates have an
#: estimate in the same frames (each group falls back to the min_group best TCPEs, sec. 2.3),
#: so the step that fills gaps is the one to RB: where a cluster has seen markers but fewer
#: than min_group whole triangles.
POSE_FALLBACK = ("combined", "E", "dphi", "all", "RB")

#: The candidates of the joint pose method (:data:`~.settings.JOINT_POSE`), in order of
#: preference (a tie goes to the first).
JOINT_CANDIDATES = ("combined", "soft", "wRB", "RB")

#: The joints' rows of the pose (each segment's pose with its fallback), beside the methods'.
POSE = "pose"


def fallback_chain(method: str, fallback: bool = True) -> tuple[str, ...]:
    """The estimates a segment's pose is taken from, in order: the pose method, then (with
    fallback) those after it in :data:`POSE_FALLBACK`; for :data:`~.settings.JOINT_POSE`, its
    candidates (:data:`JOINT_CANDIDATES`, chosen between at the joint), then combined's chain.

    Examples
    --------
    >>> fallback_chain("combined"), fallback_chain("HD"), fallback_chain("E", fallback=False)
    (('combined', 'E', 'dphi', 'all', 'RB'), ('HD', 'RB'), ('E',))
    >>> fallback_chain("joint")
    ('combined', 'soft', 'wRB', 'RB', 'E', 'dphi', 'all')
    """
    if method == JOINT_POSE:
        return tuple(dict.fromkeys((*JOINT_CANDIDATES, *fallback_chain("combined", fallback))))
    if not fallback:
        return (method,)
    if method in POSE_FALLBACK:
        return POSE_FALLBACK[POSE_FALLBACK.index(method) :]
    return (method, "RB")


@dataclass(frozen=True)
class SegmentPose:
    """A segment's pose x = R X + t in each frame, taken from the first estimate of its chain
    that has one there.

    Attributes
    ----------
    quaternions : (n_frames, 4) R (w, x, y, z); NaN in frames where no estimate has one.
    translations : (n_frames, 3) t, mm; NaN likewise.
    chain : the estimates, in the order they are tried (:func:`fallback_chain`).
    source : (n_frames,) int8, the index in ``chain`` of the estimate that gave the pose; -1
        where none did.
    """

    quaternions: np.ndarray
    translations: np.ndarray
    chain: tuple[str, ...]
    source: np.ndarray

    def counts(self) -> dict[str, int]:
        """Frames by the estimate that gave the pose, in the chain's order, then 'none'."""
        out = {m: int((self.source == k).sum()) for k, m in enumerate(self.chain)}
        out["none"] = int((self.source < 0).sum())
        return out


def segment_pose(tr: TrialResult, method: str, fallback: bool = True) -> SegmentPose:
    """A segment's pose by ``method``, falling back frame by frame along :func:`fallback_chain`
    where it has none (a pose needs both R and t).

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.pipeline import Settings, prepare
    >>> from tcpe_cli.simulate import simulate_trial
    >>> trial = simulate_trial(1, n_cycles=1)
    >>> trial.points[:50, 4:7] = np.nan  # 4 of the 7 cluster markers seen: 4 whole triangles
    >>> tr = prepare(trial, Settings(min_group=5)).run()  # fewer than 5: no TCPE estimate
    >>> segment_pose(tr, "combined").counts()  # RB fits 4 markers
    {'combined': 388, 'E': 0, 'dphi': 0, 'all': 0, 'RB': 50, 'none': 0}
    """
    r = tr.result
    chain = tuple(m for m in fallback_chain(method, fallback) if m in r.quaternions)
    n = r.n_frames
    q = np.full((n, 4), np.nan)
    t = np.full((n, 3), np.nan)
    source = np.full(n, -1, dtype=np.int8)
    for k, m in enumerate(chain):
        fill = (source < 0) & np.isfinite(r.quaternions[m]).all(-1)
        fill &= np.isfinite(r.translations[m]).all(-1)
        q[fill], t[fill], source[fill] = r.quaternions[m][fill], r.translations[m][fill], k
    return SegmentPose(q, t, chain, source)


@dataclass(frozen=True)
class SegmentPoints:
    """A segment's cluster markers and landmarks, reconstructed by one estimate's pose.

    Attributes
    ----------
    segment : the segment's name.
    method : the estimate whose pose reconstructs them (``--pose-method``).
    pose : the segment's pose that reconstructs them: ``method``'s, and where it has none
        (with fallback) the next estimate's that has one (:func:`segment_pose`).
    labels : the points' labels: the cluster's markers (the trial's labels), then the
        landmarks (the static's, or the trial's without a static).
    kinds : 'marker' or 'landmark', one a point.
    reconstructed : (n_frames, n_points, 3) mm, x = R X + t; NaN in frames without a pose.
    measured : (n_frames, n_points, 3) mm, the trial's own trajectory; NaN where missing and for
        a landmark the trial does not hold.
    distance : (n_frames, n_points) mm, |measured - reconstructed|: a marker's soft-tissue
        artefact as the estimate sees it, or a worn landmark's reconstruction error.
    """

    segment: str
    method: str
    pose: SegmentPose
    labels: tuple[str, ...]
    kinds: tuple[str, ...]
    reconstructed: np.ndarray
    measured: np.ndarray
    distance: np.ndarray


def segment_points(
    tr: TrialResult, method: str, fallback: bool = True, pose: SegmentPose | None = None
) -> SegmentPoints:
    """Reconstruct a segment's markers and landmarks with its pose by ``method`` (falling back
    frame by frame, where it has none, to the next estimate that has one: :func:`segment_pose`).

    Examples
    --------
    >>> from tcpe_cli.pipeline import Settings, prepare
    >>> from tcpe_cli.simulate import simulate_trial
    >>> trial = simulate_trial(1, n_cycles=1)
    >>> tr = prepare(trial, Settings(landmarks="markers3")).run()
    >>> points = segment_points(tr, "combined")
    >>> points.kinds[-1], points.reconstructed.shape == (trial.n_frames, 8, 3)
    ('landmark', True)
    """
    sel, trial = tr.selection, tr.trial
    pose = pose if pose is not None else segment_pose(tr, method, fallback)
    # a Selection always has both configurations (see select)
    assert sel.configuration is not None and sel.landmark_configuration is not None
    local = np.concatenate([sel.configuration, sel.landmark_configuration.reshape(-1, 3)])
    reconstructed = reconstruct(pose.quaternions, pose.translations, local)
    measured = np.full_like(reconstructed, np.nan)
    measured[:, : len(sel.cluster)] = trial.points[:, sel.cluster]
    for k, index in enumerate(sel.landmark_measured):
        if index is not None:
            measured[:, len(sel.cluster) + k] = trial.points[:, index]
    labels = tuple(trial.labels[i] for i in sel.cluster) + tuple(sel.landmarks)
    kinds = ("marker",) * len(sel.cluster) + ("landmark",) * len(sel.landmarks)
    return SegmentPoints(
        sel.segment,
        method,
        pose,
        labels,
        kinds,
        reconstructed,
        measured,
        artefact_distance(measured, reconstructed),
    )


def shared_landmarks(joint: Joint, results: Mapping[str, TrialResult]) -> list[tuple[int, int]]:
    """The landmarks both segments of a joint have: pairs of indices into each one's
    landmarks, matched by label, or by the label after the segment's own name and a dot
    (``R_thigh.KJC`` and ``R_shank.KJC`` of an STA file)."""

    def name(label: str, segment: str) -> str:
        return label.removeprefix(f"{segment}.")

    proximal = [name(x, joint.proximal) for x in results[joint.proximal].selection.landmarks]
    distal = [name(x, joint.distal) for x in results[joint.distal].selection.landmarks]
    return [(i, distal.index(x)) for i, x in enumerate(proximal) if x in distal]


def segment_poses(
    results: Mapping[str, TrialResult],
    method: str,
    fallback: bool = True,
    joints: Sequence[Joint] = (),
) -> tuple[dict[str, SegmentPose], dict[str, list[str]]]:
    """Every segment's pose by ``method`` (:func:`segment_pose`), and the notes to give:
    segment -> notes, a joint's in its distal segment's.

    With :data:`~.settings.JOINT_POSE`, each joint's two segments take, frame by frame, the pair of their
    candidates (:data:`JOINT_CANDIDATES`) whose poses put the landmarks they share (the knee
    centre from the thigh and from the shank) nearest each other
    (:func:`~tcpe_cli.engine.extended.joint_consistent_poses`); a segment already chosen at an
    earlier joint keeps its choice there. Where no pair has both poses, and for a segment of no
    joint with shared landmarks, the pose is the combined chain's (:func:`fallback_chain`).
    """
    if method != JOINT_POSE:
        return {name: segment_pose(tr, method, fallback) for name, tr in results.items()}, {}
    from ..engine.extended import joint_consistent_poses

    chain = fallback_chain(JOINT_POSE, fallback)
    chosen: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}  # q, t, source
    notes: dict[str, list[str]] = {}  # segment -> notes, each joint's in its distal segment's
    for joint in joints:
        shared = shared_landmarks(joint, results)
        if not shared:
            notes.setdefault(joint.distal, []).append(
                f"joint {joint.name}: its segments share no landmark (the joint centre from "
                "both, by one name): no joint-consistent choice there"
            )
            continue
        sides = []
        for name, k in ((joint.proximal, 0), (joint.distal, 1)):
            tr = results[name]
            assert tr.selection.landmark_configuration is not None  # always set
            local = tr.selection.landmark_configuration[[pair[k] for pair in shared]]
            if name in chosen:  # its choice at an earlier joint stands
                q, t, _ = chosen[name]
                sides.append((q[:, None], t[:, None], local))
            else:
                r = tr.result
                q = np.stack([r.quaternions[m] for m in JOINT_CANDIDATES], axis=1)
                t = np.stack([r.translations[m] for m in JOINT_CANDIDATES], axis=1)
                sides.append((q, t, local))
        (qp, tp, lp), (qd, td, ld) = sides
        pick = joint_consistent_poses(qp, tp, lp, qd, td, ld)
        for name, end in ((joint.proximal, "proximal"), (joint.distal, "distal")):
            if name not in chosen:
                chosen[name] = (pick[f"q_{end}"], pick[f"t_{end}"], pick[end].astype(np.int8))
    out = {}
    for name, tr in results.items():
        rest = segment_pose(tr, "combined", fallback)  # where no pair was chosen
        if name not in chosen:
            q, t, source = rest.quaternions, rest.translations, np.full(len(rest.source), -1)
        else:
            q, t, source = (a.copy() for a in chosen[name])
        gap = source < 0
        q[gap], t[gap] = rest.quaternions[gap], rest.translations[gap]
        index = np.array([chain.index(m) for m in rest.chain] + [-1], dtype=np.int8)
        source = np.where(gap, index[rest.source], source).astype(np.int8)
        out[name] = SegmentPose(q, t, chain, source)
    return out, notes


@dataclass(frozen=True)
class JointResult:
    """A joint's rotation and angles by every estimate both of its segments have.

    Attributes
    ----------
    joint : the Joint (its name, segments and sequence).
    quaternions : method -> (n_frames, 4), R_joint = R_proximal^T R_distal (w, x, y, z); between
        anatomical frames A_proximal^T A_distal.
    angles : method -> (n_frames, 3) degrees, in the sequence's order.
    near_gimbal_lock : method -> (n_frames,) bool, the middle angle near its singular value.
    framed : whether both segments have anatomical frames (the joint is between them).
    side : 'left' or 'right', the side its clinical angles are signed for; None if unknown.
    clinical : method -> (n_frames, 3) degrees, flexion, adduction and internal rotation
        (:func:`~tcpe_cli.kinematics.frames.clinical_angles`), where the joint is between
        frames, in the sequence ZXY, of a known side; None otherwise.
    """

    joint: Joint
    quaternions: dict[str, np.ndarray]
    angles: dict[str, np.ndarray]
    near_gimbal_lock: dict[str, np.ndarray]
    framed: bool = False
    side: str | None = None
    clinical: dict[str, np.ndarray] | None = None


def frame_poses(tr: TrialResult) -> dict[str, tuple[np.ndarray, np.ndarray]] | None:
    """A segment's anatomical frame in every frame, by method: it moves with the method's pose,
    A = R A_ref and o = R o_ref + t (A_ref, o_ref: the frame built in the reference
    configuration). Method -> ((n_frames, 4) quaternions of A (w, x, y, z, w >= 0), (n_frames,
    3) origins, mm); None for a segment without a frame."""
    if tr.selection.frame is None:
        return None
    A_ref, o_ref = tr.selection.frame
    a_ref = quat_from_matrix(A_ref)
    r = tr.result
    return {
        m: (
            quat_canonical(quat_multiply(q, a_ref)),
            reconstruct(q, r.translations[m], o_ref[None])[:, 0],
        )
        for m, q in r.quaternions.items()
    }


def joint_results(
    results: Mapping[str, TrialResult],
    joints: Sequence[Joint],
    poses: Mapping[str, SegmentPose] | None = None,
    sides: Mapping[str, str] | None = None,
) -> list[JointResult]:
    """Every joint's rotation and angles, for each method both segments have (the truth only
    where both have truth markers), in the order of :data:`~tcpe_cli.engine.METHODS`; then,
    given the segments' poses, :data:`POSE`: the joint of the two poses the reconstructed
    markers are made of (each segment's own fallback, frame by frame).

    Between two segments with anatomical frames the joint is the rotation between the frames,
    A_proximal^T A_distal (each A = R A_ref); with the sequence ZXY (Grood & Suntay's joint
    coordinate system with ISB axes) it has clinical angles too, signed by the distal
    segment's side (``sides``, else its name, else the proximal's)."""
    out = []
    for joint in joints:
        ends = (results[joint.proximal], results[joint.distal])
        proximal, distal = (dict(tr.result.quaternions) for tr in ends)
        if poses is not None:
            proximal[POSE] = poses[joint.proximal].quaternions
            distal[POSE] = poses[joint.distal].quaternions
        framed = all(tr.selection.frame is not None for tr in ends)
        if framed:  # each segment's rotation carried onto its anatomical axes: R A_ref
            for q, tr in zip((proximal, distal), ends):
                assert tr.selection.frame is not None
                a_ref = quat_from_matrix(tr.selection.frame[0])
                for m in q:
                    q[m] = quat_multiply(q[m], a_ref)
        quaternions, angles, near = {}, {}, {}
        for m in (*METHODS, POSE):
            if m in proximal and m in distal:
                quaternions[m] = joint_rotation(proximal[m], distal[m])
                angles[m], near[m] = cardan_angles(quaternions[m], joint.sequence)
        side = joint_side(joint, sides or {})
        clinical = None
        if framed and joint.sequence == JCS_SEQUENCE and side is not None:
            clinical = {m: clinical_angles(a, side, joint.name) for m, a in angles.items()}
        out.append(JointResult(joint, quaternions, angles, near, framed, side, clinical))
    return out


def joint_side(joint: Joint, sides: Mapping[str, str]) -> str | None:
    """A joint's side: its distal segment's (given, or read from its name), else its
    proximal's; None where neither tells."""
    for name in (joint.distal, joint.proximal):
        side = sides.get(name) or side_of(name)
        if side is not None:
            return side
    return None


def pose_summary(tr: TrialResult, points: SegmentPoints) -> dict:
    """What a report says of a segment's poses.

    Returns
    -------
    dict with 'pose_method'; 'pose_sources': estimate -> the frames whose pose it gave (the
    pose method, then those it falls back to, in order, and 'none'); 'points': label -> {'kind', 'frames' (frames measured and
    reconstructed), 'rms_mm', 'max_mm'} of the distance between each point's measurement and
    its reconstruction (landmarks only where the trial holds them); and, where the segment has
    truth markers, 'errors_3d': method -> {'frames', 'angle_rms_deg', 'angle_max_deg' (the
    geodesic angle between R_method and R_true), 'translation_rms_mm', 'translation_max_mm'
    (|t_method - t_true|), 'centroid_rms_mm', 'centroid_max_mm' (the distance between where
    the two poses put the cluster's centroid: the translation error at the segment rather than
    at the lab's origin)}.
    """
    rms, largest = rms_and_max(points.distance)
    seen = np.isfinite(points.distance).sum(0)
    summary: dict = {
        "pose_method": points.method,
        "pose_sources": points.pose.counts(),
        "points": {},
    }
    for k, label in enumerate(points.labels):
        if (
            points.kinds[k] == "landmark"
            and tr.selection.landmark_measured[k - len(tr.selection.cluster)] is None
        ):
            continue
        summary["points"][label] = {
            "kind": points.kinds[k],
            "frames": int(seen[k]),
            "rms_mm": float(rms[k]),
            "max_mm": float(largest[k]),
        }
    r = tr.result
    if "true" in r.quaternions:
        assert tr.selection.configuration is not None  # always set (see select)
        centroid = tr.selection.configuration.mean(0)
        q_true, t_true = r.quaternions["true"], r.translations["true"]
        errors = {
            m: _errors_3d(r.quaternions[m], r.translations[m], q_true, t_true, centroid)
            for m in POSE_METHODS  # every estimate but the truth
        }
        if points.method == JOINT_POSE:  # the pose itself is an estimate of its own
            pose = points.pose
            errors[JOINT_POSE] = _errors_3d(
                pose.quaternions, pose.translations, q_true, t_true, centroid
            )
        summary["errors_3d"] = errors
        if tr.selection.landmarks:
            summary["landmark_errors"] = _landmark_errors(tr)
    return summary


def _errors_3d(q, t, q_true, t_true, centroid) -> dict:
    """An estimate's 3-D errors against the truth, over the frames both have."""
    at_origin = pose_errors(q, t, q_true, t_true)
    at_centroid = pose_errors(q, t, q_true, t_true, point=centroid)
    both = np.isfinite(at_origin.angle) & np.isfinite(at_origin.distance)
    angle = rms_and_max(at_origin.angle[both])
    translation = rms_and_max(at_origin.distance[both])
    at_segment = rms_and_max(at_centroid.distance[both])
    return {
        "frames": int(both.sum()),
        "angle_rms_deg": float(angle[0]),
        "angle_max_deg": float(angle[1]),
        "translation_rms_mm": float(translation[0]),
        "translation_max_mm": float(translation[1]),
        "centroid_rms_mm": float(at_segment[0]),
        "centroid_max_mm": float(at_segment[1]),
    }


def _landmark_errors(tr: TrialResult) -> dict:
    """Each landmark's distance from where the truth puts it (the bone's own landmark, where
    the truth is the bone's pose), by method: label -> method -> {'frames', 'rms_mm',
    'max_mm'}."""
    r, sel = tr.result, tr.selection
    assert sel.landmark_configuration is not None  # always set (see select)
    local = sel.landmark_configuration.reshape(-1, 3)
    truth = reconstruct(r.quaternions["true"], r.translations["true"], local)
    out: dict = {label: {} for label in sel.landmarks}
    for m in POSE_METHODS:
        distance = artefact_distance(reconstruct(r.quaternions[m], r.translations[m], local), truth)
        rms, largest = rms_and_max(distance)
        frames = np.isfinite(distance).sum(0)
        for k, label in enumerate(sel.landmarks):
            out[label][m] = {
                "frames": int(frames[k]),
                "rms_mm": float(rms[k]),
                "max_mm": float(largest[k]),
            }
    return out


def joint_summary(joints: Sequence[JointResult]) -> dict:
    """What a report says of the joints: each one's segments and sequence, by method the range
    of each angle (deg) and the frames near gimbal lock, and where the truth is known (both
    segments' truth markers or bone poses) each method's angle errors against it: 'errors':
    method -> {'frames', 'rms_deg', 'max_deg'}, three numbers each in the sequence's order
    (the error wrapped into [-180, 180) deg)."""
    out = {}
    for j in joints:
        methods = {}
        for m, angles in j.angles.items():
            ok = np.isfinite(angles).all(-1)
            row: dict = {"frames": int(ok.sum())}
            for k in range(3):
                values = angles[ok, k]
                row[f"angle_{k + 1}_min"] = float(values.min()) if values.size else float("nan")
                row[f"angle_{k + 1}_max"] = float(values.max()) if values.size else float("nan")
            row["frames_near_gimbal_lock"] = int(j.near_gimbal_lock[m].sum())
            if j.clinical is not None:  # between frames: the clinical angles' ranges too
                for k, name in enumerate(CLINICAL_ANGLES):
                    values = j.clinical[m][ok, k]
                    row[f"{name}_min"] = float(values.min()) if values.size else float("nan")
                    row[f"{name}_max"] = float(values.max()) if values.size else float("nan")
            methods[m] = row
        out[j.joint.name] = {
            "proximal": j.joint.proximal,
            "distal": j.joint.distal,
            "sequence": j.joint.sequence,
            "methods": methods,
        }
        if "true" in j.angles:
            out[j.joint.name]["errors"] = _joint_errors(j)
    return out


def _joint_errors(j: JointResult) -> dict:
    """A joint's angle errors against its true angles, by every other method (the pose's too),
    over the frames both have."""
    true = j.angles["true"]
    out = {}
    for m, angles in j.angles.items():
        if m == "true":
            continue
        error = (angles - true + 180.0) % 360.0 - 180.0
        both = np.isfinite(error).all(-1)
        rms, largest = rms_and_max(np.abs(error[both]))
        out[m] = {
            "frames": int(both.sum()),
            "rms_deg": [float(v) for v in rms],
            "max_deg": [float(v) for v in largest],
        }
    return out


@dataclass(frozen=True)
class ExportedPoints:
    """What an STA-compensated trial holds besides the trial's own points.

    Attributes
    ----------
    replaced : the trial's label -> (n_frames, 3) mm, each segment marker's reconstruction (a
        gap, NaN, where its segment has no pose).
    added : label -> (n_frames, 3) mm, the landmarks: the 'Subject:' prefix of their segment's
        markers and the landmark's name, with '_<segment>' where the landmark is given for two
        segments or the trial already has a point of that name.
    """

    replaced: dict[str, np.ndarray]
    added: dict[str, np.ndarray]

    def trc_points(self, trial) -> tuple[list[str], np.ndarray]:
        """Every marker of the trial (segment markers reconstructed, the others as measured),
        then the landmarks: the labels and (n_frames, n, 3) mm of a TRC file."""
        points = trial.points.copy()
        for label, xyz in self.replaced.items():
            points[:, trial.labels.index(label)] = xyz
        labels = list(trial.labels) + list(self.added)
        added = [xyz[:, None] for xyz in self.added.values()]
        return labels, np.concatenate([points, *added], axis=1)


def _shared_prefix(labels: Sequence[str]) -> str:
    """The 'Subject:' prefix (with its colon) every label shares, or ''."""
    prefixes = {subject_prefix(label) for label in labels}
    prefix = prefixes.pop() if len(prefixes) == 1 else ""
    return f"{prefix}:" if prefix else ""


def export_points(trial, points: Sequence[SegmentPoints]) -> ExportedPoints:
    """The reconstructed markers and the landmarks of an STA-compensated export.

    Raises
    ------
    SettingsError : a marker in the clusters of two segments: its exported trajectory would be
        one of its two reconstructions, chosen silently.
    """
    replaced: dict[str, np.ndarray] = {}
    landmarks: list[tuple[str, str, str, np.ndarray]] = []  # prefix, name, segment, (n_frames, 3)
    owner: dict[str, str] = {}  # marker label -> its segment
    for p in points:
        for k, label in enumerate(p.labels):
            if p.kinds[k] == "marker":
                if label in owner:
                    raise SettingsError(
                        f"{label} is a marker of segments {owner[label]} and "
                        f"{p.segment}, whose reconstructions of it differ; an exported "
                        "trajectory has one: give each marker to one segment's cluster (and "
                        f"make it a landmark of the other: {mention('landmarks')})",
                        Parameter("export"),
                    )
                owner[label] = p.segment
                replaced[label] = p.reconstructed[:, k]
            else:
                # a landmark takes its segment's markers' subject ('Daphnee:'), whatever the
                # static called it: a file may hold several subjects (or a subject and a rig)
                prefix = _shared_prefix(
                    [m for m, kind in zip(p.labels, p.kinds) if kind == "marker"]
                )
                landmarks.append((prefix, bare_label(label), p.segment, p.reconstructed[:, k]))
    taken = set(trial.labels)
    names = [prefix + name for prefix, name, _, _ in landmarks]
    added = {}
    for prefix, name, segment, xyz in landmarks:
        twice = names.count(prefix + name) > 1 or prefix + name in taken
        added[f"{prefix}{name}_{segment}" if twice else f"{prefix}{name}"] = xyz
    return ExportedPoints(replaced, added)
