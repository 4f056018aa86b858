"""A trial of the STA data-sharing format (Cereatti et al. 2017) as an analysis: its segments,
their clusters, landmarks and truth, from the file.

Every segment of the trial with skin markers and a pose is a segment of the analysis, named as
in the file: its skin markers (``R_thigh.M01``...) are its cluster, its anatomical landmarks
(``R_thigh.HJC``...) its landmarks, and its truth is the bone's pose. The reader
(:mod:`tcpe_cli.io.sta`) gives the bone's pose as 4 points fixed in the segment's anatomical
frame (``R_thigh.bone_o``, ``_x``, ``_y``, ``_z``); they are the segment's truth markers, whose
rigid-body fit (eq. 23) is the bone's pose to rounding: R_true = gR_i gR_ref^T and
t_true = gt_i - R_true gt_ref, in every frame where the file defines the pose. The landmarks'
reference positions are the bone's landmarks in the reference frame, so where a method's pose
puts a landmark is compared with where the bone has it.
"""

from __future__ import annotations

from ..io.sta import StaTrial
from . import defaults
from .settings import JOINT_POSE, Markers, Segment, Settings

__all__ = ["MAX_STA_MARKERS", "sta_settings"]

#: A segment of the file with more skin markers than this is analysed with its first ones (with
#: a note) unless the segment's markers are chosen (``--segment``): 20 markers make 1140 TCPEs.
MAX_STA_MARKERS = 20


def sta_settings(settings: Settings, sta: StaTrial) -> tuple[Settings, list[str]]:
    """The settings of a trial of the format: the file's segments (with the caller's own
    choice of markers where ``settings`` names a segment), and what to note.

    Parameters
    ----------
    settings : the caller's settings: its segments, where given, must be segments of the file
        and choose their markers (their landmarks and truth markers, where not given, are the
        file's); its frames, sides, joints and the rest apply as they are.
    sta : the trial, as :func:`tcpe_cli.io.sta.read_sta_trial` reads it.

    Returns
    -------
    (Settings, notes): the notes say which segments are left out (fewer than 3 markers), which
    are cut to their first :data:`MAX_STA_MARKERS` markers, and which joints, frames and sides
    name a segment the trial lacks (they are left out: a batch's files may hold a left leg and
    a right one).

    Raises
    ------
    SettingsError : a segment of the settings that is not one of the file's.
    """
    from ..errors import Parameter, SettingsError

    file_segments = {s.name: s for s in sta.segments}
    chosen = {s.name: s for s in settings.segments}
    for name in chosen:
        if name not in file_segments:
            raise SettingsError(
                f"no segment '{name}' in {sta.key} (its segments: "
                f"{', '.join(file_segments) or 'none'})",
                Parameter("segments", name),
            )
    segments: list[Segment] = []
    notes: list[str] = []
    for s in sta.segments:
        own = chosen.get(s.name)
        if own is not None:  # the caller's markers; its landmarks and truth, or the file's
            segments.append(
                Segment(
                    s.name,
                    own.markers,
                    own.landmarks if own.landmarks is not None else _markers(s.landmarks),
                    own.reference if own.reference is not None else _markers(s.bone),
                )
            )
            continue
        if len(s.markers) < 3:
            notes.append(
                f"segment {s.name} of {sta.key} has {len(s.markers)} skin marker"
                f"{'s' * (len(s.markers) != 1)}: it has no cluster to analyse and is left out"
            )
            continue
        markers = list(s.markers)
        if len(markers) > MAX_STA_MARKERS:
            notes.append(
                f"segment {s.name} has {len(markers)} skin markers: analysed with its first "
                f"{MAX_STA_MARKERS} (choose them with --segment {s.name}=...)"
            )
            markers = markers[:MAX_STA_MARKERS]
        segments.append(Segment(s.name, _markers(markers), _markers(s.landmarks), _markers(s.bone)))
    if not segments:
        raise SettingsError(
            f"{sta.key} has no segment with 3 or more skin markers and a pose: nothing to analyse",
            Parameter("segments"),
        )
    # a batch's files hold other segments (a left leg, a right one): what names a segment this
    # trial lacks is left out here, with a note, rather than failing the trial
    names = {s.name for s in segments}
    joints = tuple(j for j in settings.joints if {j.proximal, j.distal} <= names)
    for j in settings.joints:
        if j not in joints:
            notes.append(
                f"joint {j.name} ({j.proximal}:{j.distal}) is left out: {sta.key} has no "
                f"analysed segment {j.proximal if j.proximal not in names else j.distal}"
            )
    frames = {k: v for k, v in settings.frames.items() if k in names}
    sides = {k: v for k, v in settings.sides.items() if k in names}
    unused = sorted((set(settings.frames) | set(settings.sides)) - names)
    if unused:
        notes.append(
            f"the frames and sides of {', '.join(unused)} are not used: {sta.key} has no such "
            "analysed segment"
        )
    changes: dict = {"joints": joints, "frames": frames, "sides": sides}
    if settings.pose_method == JOINT_POSE and not joints:  # nothing to choose the poses by
        changes["pose_method"] = defaults.POSE_METHOD
        notes.append(
            f"the joint-consistent pose needs a joint: {sta.key} keeps none, so its poses are "
            f"the {defaults.POSE_METHOD} estimate's"
        )
    return settings.with_segments(segments, **changes), notes


def _markers(labels) -> Markers | None:
    """Labels of the trial as a selection (None for none)."""
    return Markers.of(list(labels)) if labels else None
