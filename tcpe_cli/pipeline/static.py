"""A static trial as the reference configuration: the frames used and each marker's mean there."""

from __future__ import annotations

import re
from collections.abc import Sequence

import numpy as np

from ..errors import SelectionError, SettingsError, mention
from ..trial import Trial
from .labels import bare_label, parse_selection

__all__ = ["static_frames", "static_posture", "static_reference"]


_RANGE_LABEL = re.compile(r"^markers\d+(?:-\d+)?$")  # parse_selection's positional ranges


def _where(static: Trial) -> str:
    """'--static FILE' (``static FILE`` from Python) for messages; the option alone for a trial
    read from no file."""
    named = mention("static")
    return f"{named} {static.source.name}" if static.source is not None else named


def _static_indices(static: Trial, markers: Sequence[str]) -> list[int]:
    """The static's marker indices of the labels, matched as :func:`parse_selection` does
    (exactly, else by the bare name without a 'Subject:' prefix, whatever the static's prefix:
    a motion trial's 'Ann:LKNE' is a static's 'LKNE' or 'Ann_static:LKNE'), one label at a
    time."""
    where = _where(static)
    indices = []
    for label in markers:
        if _RANGE_LABEL.match(label) and label not in static.labels:
            # a label, never a position: 'markers3' of one file is not the third of another
            raise SelectionError(f"{where}: no marker '{label}' in this trial")
        if "," in label:  # parse_selection would split it
            if label not in static.labels:
                raise SelectionError(f"{where}: no marker '{label}' in this trial")
            indices.append(static.labels.index(label))
            continue
        token = label if label in static.labels else bare_label(label)
        indices.extend(parse_selection(token, static.labels, where, others=static.other_points))
    return indices


def static_frames(
    static: Trial,
    markers: Sequence[str],
    *,
    frames: slice | None = None,
    name: str | None = None,
) -> np.ndarray:
    """The file frame numbers of the static's frames in which every named marker is visible.

    Parameters
    ----------
    static : Trial, the static (or any) trial.
    markers : labels of the markers (a segment's cluster and its landmarks, or its truth
        markers), matched with or without a 'Subject:' prefix.
    frames : slice of file frame numbers, both ends included (:func:`parse_frame_range`), or
        None for every frame.
    name : the segment's name, for messages.

    Returns
    -------
    (n,) int ndarray, file frame numbers, n >= 1.

    Raises
    ------
    SelectionError : a marker the static lacks, or that it stores as another kind of point.
    SettingsError : a frame range outside the static's frames, or no frame in it with every
        marker visible (naming the markers never seen, or what the most complete frame lacks).

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.pipeline.static import static_frames
    >>> from tcpe_cli.trial import Trial
    >>> points = np.zeros((4, 3, 3))
    >>> points[1, 2] = np.nan  # C missing in file frame 11
    >>> static = Trial(("S:A", "S:B", "S:C"), points, 100.0, first_frame=10)
    >>> static_frames(static, ["A", "B", "C"]).tolist()
    [10, 12, 13]
    >>> static_frames(static, ["A", "B"], frames=slice(11, 12)).tolist()
    [11, 12]
    """
    indices = _static_indices(static, markers)
    what = _where(static)
    segment = f" (segment {name})" if name else ""
    start, stop = 0, static.n_frames
    span = f"frames {static.first_frame}-{static.first_frame + static.n_frames - 1}"
    if frames is not None:
        if frames.step is not None:
            raise SettingsError(
                f"{mention('static_frames')}: a frame range has no step, got {frames}"
            )
        if frames.start is not None:
            start = max(start, frames.start - static.first_frame)
        if frames.stop is not None:
            stop = min(stop, frames.stop - static.first_frame + 1)
        if start >= stop:
            a = "" if frames.start is None else frames.start
            b = "" if frames.stop is None else frames.stop
            file = static.source.name if static.source is not None else "the static trial"
            raise SettingsError(
                f"{mention('static_frames', f'{a}:{b}')}: {file} has {span}, none of them in that range"
            )
        span = f"frames {static.first_frame + start}-{static.first_frame + stop - 1}"
    visible = ~static.missing[start:stop][:, indices]
    whole = visible.all(-1)
    if not whole.any():
        labels = [static.labels[i] for i in indices]
        never = [label for label, seen in zip(labels, np.any(visible, axis=0)) if not seen]
        if never:
            verb = "is" if len(never) == 1 else "are"
            raise SettingsError(
                f"{what}{segment}: {', '.join(never)} {verb} missing in every one of its "
                f"{span}: choose other static frames ({mention('static_frames')}) or other markers"
            )
        best = int(np.argmax(visible.sum(-1)))
        lacking = [label for label, ok in zip(labels, visible[best]) if not ok]
        raise SettingsError(
            f"{what}{segment}: no frame of its {span} shows {', '.join(labels)} all visible "
            f"(the most complete, frame {static.first_frame + start + best}, lacks "
            f"{', '.join(lacking)}): choose other static frames ({mention('static_frames')}) or markers "
            "seen together"
        )
    return static.first_frame + start + np.flatnonzero(whole)


def static_reference(
    static: Trial,
    markers: Sequence[str],
    *,
    frames: slice | None = None,
    name: str | None = None,
) -> np.ndarray:
    """The reference configuration of markers from a static trial: the mean position of each
    over the static's frames in which every one of them is visible.

    Parameters
    ----------
    static : Trial. Its points are in mm whatever the file's units (the readers convert).
    markers : labels, matched with or without a 'Subject:' prefix (as :func:`parse_selection`
        matches them); give a segment's cluster markers and its landmarks together, so that
        all are averaged over the same frames.
    frames : slice of file frame numbers, both ends included (``--static-frames A:B``,
        :func:`parse_frame_range`), or None for every frame.
    name : the segment's name, for messages.

    Returns
    -------
    (n_markers, 3) ndarray, mm, in the order of ``markers``.

    Raises
    ------
    SelectionError, SettingsError : as :func:`static_frames`.

    Notes
    -----
    The mean over frames of a static posture averages out the markers' noise; the frames in
    which a marker of the set is missing are left out for all of them, so that the set is one
    rigid configuration, not a patchwork of postures. A static that is one frame of the motion
    trial (``frames=slice(k, k)``) gives that frame's points: the reference frame of
    ``--ref-frame k``.

    Examples
    --------
    A marker missing in one frame removes that frame for every marker; labels match without
    the 'Subject:' prefix:

    >>> import numpy as np
    >>> from tcpe_cli.pipeline.static import static_reference
    >>> from tcpe_cli.trial import Trial
    >>> points = np.array([[[0.0, 0, 0], [10, 0, 0]], [[2, 0, 0], [np.nan] * 3],
    ...                    [[4, 0, 0], [14, 0, 0]]])
    >>> static = Trial(("Ann:KNE", "Ann:ANK"), points, 100.0, first_frame=1)
    >>> print(static_reference(static, ["KNE", "ANK"]))
    [[ 2.  0.  0.]
     [12.  0.  0.]]
    >>> static_reference(static, ["KNE", "HIP"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SelectionError: static: no marker 'HIP' in this trial...
    """
    return static_posture(static, markers, frames=frames, name=name)[0]


def static_posture(
    static: Trial,
    markers: Sequence[str],
    *,
    frames: slice | None = None,
    name: str | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`static_reference` and the frames it is the mean of (:func:`static_frames`).

    Returns
    -------
    (n_markers, 3) ndarray, mm, and (n,) int ndarray of file frame numbers.
    """
    used = static_frames(static, markers, frames=frames, name=name)
    indices = _static_indices(static, markers)
    return static.points[used - static.first_frame][:, indices].mean(0), used
