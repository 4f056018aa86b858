"""Segment kinematics: a static reference, 6-DoF poses, landmarks, joints and 3-D errors.

The engine (:mod:`tcpe_cli.engine`) estimates each cluster's rotation R from its reference
configuration X to every frame; this module completes the pose x = R X + t and uses it as the
calibrated anatomical systems technique of Cappozzo et al. [2]_ does:

- :func:`static_reference`: the reference configuration X of a cluster (and of its landmarks,
  and of rigid truth markers) from a static trial, the mean over its frames in which they are
  all visible;
- :func:`translation` (from :mod:`tcpe_cli.engine.poses`; the engine gives every estimate's
  in ``ClusterResult.translations``): the least-squares translation t = c(x) - R c(X) for a
  rotation (eq. 20 of [1]_);
- :func:`reconstruct`: x = R X + t for any point given in the reference configuration: the
  cluster's markers and landmarks (epicondyles, malleoli), which need not exist in the motion
  trial; :func:`artefact_distance`, how far each measured marker is from its reconstruction;
- :func:`joint_rotation` and :func:`cardan_angles`: R_joint = R_proximal^T R_distal since the
  reference posture, and its Cardan angles;
- :func:`pose_errors`: the 3-D errors of an estimate against the truth (rigid markers such as
  bone pins): the geodesic angle between the rotations and the distance between the poses.

Shapes follow the engine: frames first, core dimensions last; quaternions are scalar first,
``(w, x, y, z)``; positions in mm, angles in degrees. Nothing loops over frames; NaN means
missing and propagates (a frame without an estimate has no pose), never an exception.

References
----------
.. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
       triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
       eqs. 1, 20-23. https://doi.org/10.1016/j.ijengsci.2014.07.001
.. [2] A. Cappozzo, F. Catani, U. Della Croce and A. Leardini, "Position and orientation in
       space of bones during movement: anatomical frame definition and determination",
       Clin. Biomech. 10(4), 171-178 (1995). https://doi.org/10.1016/0268-0033(95)91394-T
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .engine.poses import translation
from .engine.rotations import matrix_from_quat, quat_canonical, quat_multiply
from .errors import SelectionError, SettingsError
from .selection import bare_label, parse_selection
from .trial import Trial

__all__ = [
    "DEFAULT_SEQUENCE",
    "GIMBAL_MARGIN_DEG",
    "CardanAngles",
    "PoseErrors",
    "artefact_distance",
    "cardan_angles",
    "check_sequence",
    "geodesic_angle",
    "joint_rotation",
    "parse_frame_range",
    "pose_errors",
    "reconstruct",
    "rms_and_max",
    "static_frames",
    "static_posture",
    "static_reference",
    "translation",
]

#: The default Cardan sequence of a joint: flexion, ab/adduction, axial rotation in a lab with
#: X forward, Y medio-lateral and Z up (the Conventional Gait Model's order).
DEFAULT_SEQUENCE = "YXZ"
#: A frame is flagged near gimbal lock where the middle angle is within this many degrees of
#: its singular value (+-90 for Cardan, 0 or 180 for Euler sequences): there the first and
#: third angles magnify noise by 1 / cos(middle angle) (5.8 at 80 degrees).
GIMBAL_MARGIN_DEG = 10.0

_RANGE_LABEL = re.compile(r"^markers\d+(?:-\d+)?$")  # parse_selection's positional ranges
_FRAME_RANGE = re.compile(r"^\s*([-+]?\d+)?\s*:\s*([-+]?\d+)?\s*$")


def _where(static: Trial, option: str) -> str:
    """'--static FILE' for messages ('--static' alone for a trial read from no file)."""
    return f"{option} {static.source.name}" if static.source is not None else option


# --------------------------------------------------------------------------- static reference


def parse_frame_range(text: str, option: str = "--static-frames") -> slice:
    """A frame range 'A:B' of file frame numbers, both ends included ('A:' and ':B' open).

    Parameters
    ----------
    text : the option's value.
    option : the option's name, for messages.

    Returns
    -------
    slice(A, B) of file frame numbers, either end None where open; B is included, as a lab's
    frame ranges are (not a Python slice's half-open one).

    Raises
    ------
    SettingsError : not two integers around a colon, or B before A.

    Examples
    --------
    >>> from tcpe_cli.segments import parse_frame_range
    >>> parse_frame_range("100:250"), parse_frame_range("100:"), parse_frame_range(":250")
    (slice(100, 250, None), slice(100, None, None), slice(None, 250, None))
    >>> parse_frame_range("250:100")
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SettingsError: --static-frames: '250:100' runs backwards: write 100:250
    """
    m = _FRAME_RANGE.match(text)
    if m is None:
        raise SettingsError(
            f"{option}: expected a range of file frame numbers A:B (A: or :B open), got '{text}'"
        )
    first, last = (int(g) if g is not None else None for g in m.groups())
    if first is not None and last is not None and first > last:
        raise SettingsError(f"{option}: '{text}' runs backwards: write {last}:{first}")
    return slice(first, last)


def _static_indices(static: Trial, markers: Sequence[str], option: str) -> list[int]:
    """The static's marker indices of the labels, matched as :func:`parse_selection` does
    (exactly, else by the bare name without a 'Subject:' prefix, whatever the static's prefix:
    a motion trial's 'Ann:LKNE' is a static's 'LKNE' or 'Ann_static:LKNE'), one label at a
    time."""
    where = _where(static, option)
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
    option: str = "--static",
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
    option : the option's name, for messages.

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
    >>> from tcpe_cli.segments import static_frames
    >>> from tcpe_cli.trial import Trial
    >>> points = np.zeros((4, 3, 3))
    >>> points[1, 2] = np.nan  # C missing in file frame 11
    >>> static = Trial(("S:A", "S:B", "S:C"), points, 100.0, first_frame=10)
    >>> static_frames(static, ["A", "B", "C"]).tolist()
    [10, 12, 13]
    >>> static_frames(static, ["A", "B"], frames=slice(11, 12)).tolist()
    [11, 12]
    """
    indices = _static_indices(static, markers, option)
    what = _where(static, option)
    segment = f" (segment {name})" if name else ""
    start, stop = 0, static.n_frames
    span = f"frames {static.first_frame}-{static.first_frame + static.n_frames - 1}"
    if frames is not None:
        if frames.step is not None:
            raise SettingsError(f"{option}-frames: a frame range has no step, got {frames}")
        if frames.start is not None:
            start = max(start, frames.start - static.first_frame)
        if frames.stop is not None:
            stop = min(stop, frames.stop - static.first_frame + 1)
        if start >= stop:
            a = "" if frames.start is None else frames.start
            b = "" if frames.stop is None else frames.stop
            file = static.source.name if static.source is not None else "the static trial"
            raise SettingsError(
                f"{option}-frames {a}:{b}: {file} has {span}, none of them in that range"
            )
        span = f"frames {static.first_frame + start}-{static.first_frame + stop - 1}"
    visible = ~static.missing[start:stop][:, indices]
    whole = visible.all(-1)
    if not whole.any():
        labels = [static.labels[i] for i in indices]
        never = [label for label, seen in zip(labels, visible.any(0)) if not seen]
        if never:
            verb = "is" if len(never) == 1 else "are"
            raise SettingsError(
                f"{what}{segment}: {', '.join(never)} {verb} missing in every one of its "
                f"{span}: choose other static frames ({option}-frames) or other markers"
            )
        best = int(np.argmax(visible.sum(-1)))
        lacking = [label for label, ok in zip(labels, visible[best]) if not ok]
        raise SettingsError(
            f"{what}{segment}: no frame of its {span} shows {', '.join(labels)} all visible "
            f"(the most complete, frame {static.first_frame + start + best}, lacks "
            f"{', '.join(lacking)}): choose other static frames ({option}-frames) or markers "
            "seen together"
        )
    return static.first_frame + start + np.flatnonzero(whole)


def static_reference(
    static: Trial,
    markers: Sequence[str],
    *,
    frames: slice | None = None,
    name: str | None = None,
    option: str = "--static",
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
    option : the option's name, for messages.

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
    >>> from tcpe_cli.segments import static_reference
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
    tcpe_cli.errors.SelectionError: --static: no marker 'HIP' in this trial...
    """
    return static_posture(static, markers, frames=frames, name=name, option=option)[0]


def static_posture(
    static: Trial,
    markers: Sequence[str],
    *,
    frames: slice | None = None,
    name: str | None = None,
    option: str = "--static",
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`static_reference` and the frames it is the mean of (:func:`static_frames`).

    Returns
    -------
    (n_markers, 3) ndarray, mm, and (n,) int ndarray of file frame numbers.
    """
    used = static_frames(static, markers, frames=frames, name=name, option=option)
    indices = _static_indices(static, markers, option)
    return static.points[used - static.first_frame][:, indices].mean(0), used


# --------------------------------------------------------------------------- poses


# --------------------------------------------------------------------------- reconstruction


def _matrices(rotation: np.ndarray) -> np.ndarray:
    rotation = np.asarray(rotation, dtype=np.float64)
    if rotation.shape[-1] == 4:
        return matrix_from_quat(rotation)
    if rotation.shape[-2:] == (3, 3):
        return rotation
    raise ValueError(f"expected quaternions (..., 4) or matrices (..., 3, 3), got {rotation.shape}")


def reconstruct(rotation: np.ndarray, t: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Points of a segment in every frame from its pose: x = R X + t (eq. 1 of [1]_).

    Parameters
    ----------
    rotation : (n_frames, 4) quaternions (w, x, y, z) or (n_frames, 3, 3) matrices, R.
    t : (n_frames, 3) ndarray, mm, the translations (:func:`translation`).
    local : (n_points, 3) ndarray, mm: the points in the reference configuration, X: the
        cluster's markers, or landmarks measured in the static (or the reference frame),
        rigidly attached to the bone; they need not exist in the motion trial.

    Returns
    -------
    (n_frames, n_points, 3) ndarray, mm; NaN in frames without a pose.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eq. 1. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A quarter turn about z and a shift of 100 mm along x carry a landmark at (10, 0, 0) to
    (100, 10, 0):

    >>> import numpy as np
    >>> from tcpe_cli.segments import reconstruct
    >>> q = np.array([[np.sqrt(0.5), 0, 0, np.sqrt(0.5)], [np.nan] * 4])
    >>> t = np.array([[100.0, 0, 0], [100, 0, 0]])
    >>> print(np.round(reconstruct(q, t, np.array([[10.0, 0, 0]])), 9) + 0.0)
    [[[100.  10.   0.]]
    <BLANKLINE>
     [[ nan  nan  nan]]]
    """
    R = _matrices(rotation)
    t = np.asarray(t, dtype=np.float64)
    local = np.asarray(local, dtype=np.float64)
    return np.einsum("...ij,pj->...pi", R, local) + t[..., None, :]


def artefact_distance(measured: np.ndarray, reconstructed: np.ndarray) -> np.ndarray:
    """|x_measured - x_reconstructed| of each point and frame: a marker's soft-tissue artefact
    as the pose estimate sees it (or a landmark's reconstruction error, where it was worn).

    Parameters
    ----------
    measured, reconstructed : (n_frames, n_points, 3) ndarrays, mm; NaN where missing.

    Returns
    -------
    (n_frames, n_points) ndarray, mm; NaN where either is missing.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.segments import artefact_distance
    >>> measured = np.array([[[3.0, 4, 0], [np.nan, 0, 0]]])
    >>> print(artefact_distance(measured, np.zeros((1, 2, 3))))
    [[ 5. nan]]
    """
    d = np.asarray(measured, dtype=np.float64) - np.asarray(reconstructed, dtype=np.float64)
    return np.sqrt((d * d).sum(-1))


def rms_and_max(values: np.ndarray, axis: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """The root mean square and the largest of values over an axis, NaN left out (NaN where
    all are NaN), without numpy's all-NaN warnings: a report's artefact summary.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.segments import rms_and_max
    >>> rms, largest = rms_and_max(np.array([[3.0, np.nan], [4.0, np.nan]]))
    >>> print(np.round(rms, 6), largest)
    [3.535534      nan] [ 4. nan]
    """
    values = np.asarray(values, dtype=np.float64)
    ok = np.isfinite(values)
    n = ok.sum(axis)
    squares = np.where(ok, values * values, 0.0).sum(axis)
    largest = np.where(ok, values, -np.inf).max(axis)
    rms = np.where(n > 0, np.sqrt(squares / np.maximum(n, 1)), np.nan)
    return rms, np.where(n > 0, largest, np.nan)


# --------------------------------------------------------------------------- joints


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def joint_rotation(q_proximal: np.ndarray, q_distal: np.ndarray) -> np.ndarray:
    """The rotation of the distal segment relative to the proximal one since the reference
    posture: R_joint = R_proximal^T R_distal.

    Parameters
    ----------
    q_proximal, q_distal : (..., 4) quaternions (w, x, y, z): each segment's rotation from its
        reference configuration (the static posture) to the frame; NaN where none.

    Returns
    -------
    (..., 4) unit quaternions with w >= 0; NaN where either is NaN.

    Notes
    -----
    At the reference posture both rotations are the identity, so the joint's is too: its
    angles are counted from the static posture, about axes fixed in the proximal segment that
    are the lab's axes at that posture.

    Examples
    --------
    A thigh turned 30 degrees about z and a shank turned 30 degrees about z then flexed 40
    degrees about y: the knee is flexed 40 degrees about y.

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from tcpe_cli.segments import joint_rotation
    >>> thigh = Rotation.from_euler("Z", 30, degrees=True)
    >>> shank = thigh * Rotation.from_euler("Y", 40, degrees=True)
    >>> wxyz = lambda r: np.roll(r.as_quat(), 1)  # scipy is scalar last
    >>> knee = joint_rotation(wxyz(thigh), wxyz(shank))
    >>> print(np.round(knee, 6), np.round(np.degrees(2 * np.arccos(knee[0])), 6))
    [0.939693 0.       0.34202  0.      ] 40.0
    """
    return quat_canonical(quat_multiply(_conjugate(q_proximal), q_distal))


class CardanAngles(NamedTuple):
    """A joint's Cardan angles and the frames near gimbal lock.

    Attributes
    ----------
    angles : (n_frames, 3) ndarray, degrees, in the sequence's order; NaN without a rotation.
    near_gimbal_lock : (n_frames,) bool ndarray, True where the middle angle is within the
        margin of its singular value (see :func:`cardan_angles`).
    """

    angles: np.ndarray
    near_gimbal_lock: np.ndarray


def check_sequence(sequence: str, option: str = "--joint") -> None:
    """Refuse a sequence :func:`cardan_angles` does not take (SettingsError naming ``option``)."""
    if not (
        len(sequence) == 3
        and set(sequence) <= set("XYZ")
        and sequence[0] != sequence[1]
        and sequence[1] != sequence[2]
    ):
        raise SettingsError(
            f"{option}: a joint's sequence is three of X, Y, Z in upper case (intrinsic "
            f"axes), no axis twice in a row, as 'YXZ' (Cardan) or 'YXY' (Euler), got '{sequence}'"
        )


def cardan_angles(
    q: np.ndarray, sequence: str = DEFAULT_SEQUENCE, *, margin: float = GIMBAL_MARGIN_DEG
) -> CardanAngles:
    """Cardan (or Euler) angles of rotations about intrinsic axes, in degrees.

    Parameters
    ----------
    q : (n_frames, 4) quaternions (w, x, y, z), e.g. of :func:`joint_rotation`; NaN where none.
    sequence : three upper-case axes, intrinsic, as scipy's ``Rotation.as_euler`` names them:
        'YXZ' means R = R_Y(angle_1) R_X(angle_2) R_Z(angle_3), each axis the one moved by the
        rotations before it. Cardan sequences have three axes ('YXZ', 'ZXY'...); Euler ones
        repeat the first ('YXY', the ISB's shoulder sequence).
    margin : degrees; frames whose middle angle is within it of its singular value are
        flagged in ``near_gimbal_lock``.

    Returns
    -------
    CardanAngles: ``angles`` (n_frames, 3) degrees, angle_1 and angle_3 in [-180, 180] and the
    middle angle in [-90, 90] (Cardan) or [0, 180] (Euler); NaN where q is NaN.
    ``near_gimbal_lock`` (n_frames,) bool.

    Raises
    ------
    SettingsError : a sequence that is not three upper-case axes with none twice in a row.

    Notes
    -----
    Gimbal lock: where the middle angle of a Cardan sequence is +-90 degrees (0 or 180 for an
    Euler sequence) the first and third axes coincide and only their sum (or difference) is
    defined; scipy then sets the third angle to 0 and gives the first the whole of it (its
    warning is not passed on). Near it, the first and third angles magnify noise by
    1 / cos(middle angle). The angles of every frame are returned, and such frames are flagged
    rather than warned about, so that a caller can count them or leave them out. For the knee
    in 'YXZ' (flexion, ab/adduction, axial rotation) the middle angle is ab/adduction, far
    from 90 degrees; choose the sequence so that the angle that never nears 90 degrees is in
    the middle (for the shoulder, the ISB uses 'YXY' [1]_, singular where elevation is 0).

    References
    ----------
    .. [1] G. Wu et al., "ISB recommendation on definitions of joint coordinate systems of
           various joints for the reporting of human joint motion. Part II: shoulder, elbow,
           wrist and hand", J. Biomech. 38(5), 981-992 (2005).
           https://doi.org/10.1016/j.jbiomech.2004.05.042

    Examples
    --------
    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from tcpe_cli.segments import cardan_angles
    >>> r = Rotation.from_euler("YXZ", [[40, 5, -10], [20, 89, 0]], degrees=True)
    >>> q = np.vstack([np.roll(r.as_quat(), 1, axis=-1), [np.nan] * 4])
    >>> angles, near_lock = cardan_angles(q, "YXZ")
    >>> print(np.round(angles[[0, 2]], 6))
    [[ 40.   5. -10.]
     [ nan  nan  nan]]
    >>> near_lock.tolist()
    [False, True, False]
    """
    check_sequence(sequence)
    q = np.asarray(q, dtype=np.float64)
    angles = np.full(q.shape[:-1] + (3,), np.nan)
    ok = np.isfinite(q).all(-1) & (np.abs(q).sum(-1) > 0)
    if ok.any():
        from scipy.spatial.transform import Rotation  # 0.3 s to import: only runs with joints

        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Gimbal lock detected", category=UserWarning)
            rotation = Rotation.from_quat(q[ok][:, [1, 2, 3, 0]])  # scipy is scalar last
            angles[ok] = rotation.as_euler(sequence, degrees=True)
    middle = angles[..., 1]
    with np.errstate(invalid="ignore"):
        if sequence[0] == sequence[2]:  # Euler: singular at 0 and 180
            near = (middle < margin) | (middle > 180.0 - margin)
        else:  # Cardan: singular at +-90
            near = np.abs(middle) > 90.0 - margin
    return CardanAngles(angles, near & np.isfinite(middle))


# --------------------------------------------------------------------------- errors


def geodesic_angle(q: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """The angle of the rotation between two rotations, R_true^T R (the geodesic distance on
    SO(3)), in degrees.

    Parameters
    ----------
    q, q_true : (..., 4) quaternions (w, x, y, z); NaN where none.

    Returns
    -------
    (...,) ndarray, degrees in [0, 180]; NaN where either is NaN.

    Notes
    -----
    2 atan2(|v|, |w|) of the relative quaternion (w, v) = q_true* q: exact for small angles,
    where 2 arccos(|w|) loses half the digits; the sign of a quaternion does not matter.

    References
    ----------
    .. [1] D. Q. Huynh, "Metrics for 3D rotations: comparison and analysis", J. Math.
           Imaging Vis. 35(2), 155-164 (2009). https://doi.org/10.1007/s10851-009-0161-2

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.segments import geodesic_angle
    >>> half = np.radians(10) / 2  # 10 degrees about x; and -q is the same rotation
    >>> q = np.array([np.cos(half), np.sin(half), 0, 0])
    >>> print(np.round(geodesic_angle(np.stack([q, -q]), np.array([1.0, 0, 0, 0])), 9))
    [10. 10.]
    """
    r = quat_multiply(_conjugate(q_true), np.asarray(q, dtype=np.float64))
    return np.degrees(2 * np.arctan2(np.linalg.norm(r[..., 1:], axis=-1), np.abs(r[..., 0])))


class PoseErrors(NamedTuple):
    """The 3-D errors of a pose estimate against the truth, per frame.

    Attributes
    ----------
    angle : (n_frames,) ndarray, degrees, the geodesic angle between R and R_true.
    distance : (n_frames,) ndarray, mm, the distance between where the two poses put a point.
    """

    angle: np.ndarray
    distance: np.ndarray


def pose_errors(
    q: np.ndarray,
    t: np.ndarray,
    q_true: np.ndarray,
    t_true: np.ndarray,
    *,
    point: np.ndarray | None = None,
) -> PoseErrors:
    """The 3-D errors of a pose (R, t) against the true pose (R_true, t_true), per frame.

    Parameters
    ----------
    q, q_true : (n_frames, 4) quaternions (w, x, y, z).
    t, t_true : (n_frames, 3) ndarrays, mm (``ClusterResult.translations``).
    point : (3,) ndarray, mm, optional: a point in the reference configuration at which the
        poses are compared, |(R p + t) - (R_true p + t_true)|. None compares the translations
        themselves, |t - t_true| (p = 0, the lab's origin).

    Returns
    -------
    PoseErrors: ``angle`` (n_frames,) degrees (:func:`geodesic_angle`), ``distance``
    (n_frames,) mm; NaN where either pose is missing.

    Notes
    -----
    The translation of x = R X + t is where the pose puts the lab's origin, so a rotation error
    dR moves it by about |dR| times the origin's distance from the segment: 1 degree at 1 m
    is 17 mm. Comparing the poses at a point of the segment (its cluster's centroid in the
    reference configuration, or a joint centre) measures the translation error where it
    matters.

    Examples
    --------
    The same rotation, shifted by 3 mm; then 1 degree off about z, compared at the origin and
    1 m away from it:

    >>> import numpy as np
    >>> from tcpe_cli.segments import pose_errors
    >>> identity = np.array([[1.0, 0, 0, 0]])
    >>> errors = pose_errors(identity, [[3.0, 0, 0]], identity, [[0.0, 0, 0]])
    >>> print(np.round(errors.angle, 9), np.round(errors.distance, 9))
    [0.] [3.]
    >>> half = np.radians(0.5)
    >>> q = np.array([[np.cos(half), 0, 0, np.sin(half)]])
    >>> far = pose_errors(q, [[0.0, 0, 0]], identity, [[0.0, 0, 0]], point=[1000.0, 0, 0])
    >>> print(np.round(far.angle, 9), np.round(far.distance, 3))
    [1.] [17.453]
    """
    t = np.asarray(t, dtype=np.float64)
    t_true = np.asarray(t_true, dtype=np.float64)
    if point is None:
        d = t - t_true
    else:
        p = np.asarray(point, dtype=np.float64)[None]
        d = reconstruct(q, t, p)[..., 0, :] - reconstruct(q_true, t_true, p)[..., 0, :]
    return PoseErrors(geodesic_angle(q, q_true), np.sqrt((d * d).sum(-1)))
