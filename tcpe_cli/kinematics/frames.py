"""Anatomical frames from landmarks, the side of a segment, and clinical joint angles.

A segment's anatomical frame is defined as kineticstoolkit's ``create_transform_series`` [1]_
defines one, by an origin, one axis and one plane::

    origin=P;AXIS=P,Q[,R];PLANE=P,Q[,R]       the command line's --frame SEGMENT=...
    {origin = "P", y = "P,Q", yz = "P,Q"}      a segments TOML's [segment.<name>.frame]

- the axis (``x``, ``y`` or ``z``) is exact;
- the plane (``xy``, ``xz`` or ``yz``, containing the axis) gives a vector in that plane, made
  orthogonal to the axis: it is the plane's other axis (its positive direction);
- the third axis completes a right-handed frame.

A point is a landmark label, or ``A+B[+C...]`` for the mean of several; two points give the
direction from the first to the second, three the normal of their plane, (Q - P) x (R - P).
Parsing checks the text only: the caller checks the labels against the trial's landmarks, and
:func:`build_frame` computes the frame from their positions.

Joint angles between two anatomical frames follow the joint coordinate system of Grood & Suntay
[2]_ with the ISB's axes [3]_ (x anterior, y superior, z to the right, on both sides): the
relative rotation A_proximal^T A_distal in the intrinsic Cardan sequence ``ZXY`` (flexion about
the proximal z, ab/adduction about the floating axis, axial rotation about the distal y),
:func:`jcs_angles`, and the clinical signs of :func:`clinical_angles`.

References
----------
.. [1] F. Chénier, "Kinetics Toolkit: an open-source Python package to facilitate research in
       biomechanics", J. Open Source Softw. 6(66), 3714 (2021).
       https://doi.org/10.21105/joss.03714 (``ktk.geometry.create_transform_series``, and its
       predecessor ``create_frames``)
.. [2] E. S. Grood and W. J. Suntay, "A joint coordinate system for the clinical description of
       three-dimensional motions: application to the knee", J. Biomech. Eng. 105(2), 136-144
       (1983). https://doi.org/10.1115/1.3138397
.. [3] G. Wu et al., "ISB recommendation on definitions of joint coordinate system of various
       joints for the reporting of human joint motion - part I: ankle, hip, and spine",
       J. Biomech. 35(4), 543-548 (2002). https://doi.org/10.1016/S0021-9290(01)00222-6
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Literal, cast

import numpy as np

from ..engine.rotations import quat_from_matrix
from ..errors import Parameter, SettingsError
from .joints import CardanAngles, cardan_angles, joint_rotation

__all__ = [
    "CLINICAL_ANGLES",
    "DEGENERATE_TOLERANCE",
    "JCS_SEQUENCE",
    "FrameSpec",
    "build_frame",
    "clinical_angles",
    "frame_from_table",
    "jcs_angles",
    "parse_frame",
    "parse_side",
    "side_of",
]

#: The Cardan sequence of a joint between two anatomical frames: Grood & Suntay's joint
#: coordinate system with the ISB's axes (flexion about the proximal z, ab/adduction about the
#: floating axis, axial rotation about the distal y).
JCS_SEQUENCE = "ZXY"

#: The clinical angles :func:`clinical_angles` gives, in its columns' order (deg; flexion,
#: adduction and internal rotation positive on both sides).
CLINICAL_ANGLES = ("flexion", "adduction", "internal_rotation")

#: A frame is degenerate where two of its points coincide (closer than this times the frame's
#: size, the largest distance of its points from their centroid), three are collinear or the
#: plane's vector is parallel to the axis (the sine of the angle below this).
DEGENERATE_TOLERANCE = 1e-6

Side = Literal["left", "right"]

#: A point: the labels whose positions are averaged.
Point = tuple[str, ...]

_AXES = ("x", "y", "z")
_PLANES = ("xy", "xz", "yz")


def _default(parameter: Parameter | None) -> Parameter:
    return parameter if parameter is not None else Parameter("frames")


@dataclass(frozen=True)
class FrameSpec:
    """An anatomical frame defined by landmarks: an origin, an exact axis and a plane.

    Attributes
    ----------
    origin : the labels whose mean is the origin.
    axis : 'x', 'y' or 'z', the exact axis.
    axis_points : 2 points (the direction from the first to the second) or 3 (the normal of
        their plane, (Q - P) x (R - P)); each point the labels averaged.
    plane : 'xy', 'xz' or 'yz', containing ``axis``: ``plane_points`` give a vector in it whose
        component orthogonal to the axis is the plane's other axis.
    plane_points : 2 or 3 points, as ``axis_points``.

    Examples
    --------
    >>> from tcpe_cli.kinematics.frames import parse_frame
    >>> spec = parse_frame("origin=LE+ME;y=LE+ME,HJC;yz=ME,LE")
    >>> spec.axis, spec.axis_points, spec.plane
    ('y', (('LE', 'ME'), ('HJC',)), 'yz')
    >>> spec.labels, spec.text
    (('LE', 'ME', 'HJC'), 'origin=LE+ME;y=LE+ME,HJC;yz=ME,LE')
    """

    origin: Point
    axis: str
    axis_points: tuple[Point, ...]
    plane: str
    plane_points: tuple[Point, ...]

    @property
    def labels(self) -> tuple[str, ...]:
        """Every label the frame names, once each, in the order of :attr:`text`."""
        points = (self.origin, *self.axis_points, *self.plane_points)
        return tuple(dict.fromkeys(label for point in points for label in point))

    @property
    def text(self) -> str:
        """The frame as the command line writes it, ``origin=P;AXIS=P,Q;PLANE=P,Q``."""
        return ";".join(
            [
                f"origin={_point_text(self.origin)}",
                f"{self.axis}={_points_text(self.axis_points)}",
                f"{self.plane}={_points_text(self.plane_points)}",
            ]
        )


def _point_text(point: Point) -> str:
    return "+".join(point)


def _points_text(points: tuple[Point, ...]) -> str:
    return ",".join(_point_text(p) for p in points)


def _parse_point(text: str, part: str, parameter: Parameter) -> Point:
    labels = tuple(label.strip() for label in text.split("+"))
    if any(not label for label in labels):
        raise SettingsError(
            f"frame part '{part}': a point is a landmark label or labels joined by '+' "
            f"(A+B for their mean), got '{text.strip()}'",
            parameter,
        )
    return labels


def _parse_points(key: str, text: str, part: str, parameter: Parameter) -> tuple[Point, ...]:
    points = tuple(_parse_point(p, part, parameter) for p in text.split(","))
    if len(points) not in (2, 3):
        raise SettingsError(
            f"frame part '{part}': '{key}' takes 2 points (a direction, P,Q) or 3 (the normal "
            f"of their plane, P,Q,R), got {len(points)}",
            parameter,
        )
    same = {tuple(sorted(p)) for p in points}
    if len(same) < len(points):
        raise SettingsError(
            f"frame part '{part}': a point is named twice, so the "
            f"{'direction' if len(points) == 2 else 'normal'} is zero",
            parameter,
        )
    return points


def _spec_from_parts(parts: list[tuple[str, str, str]], parameter: Parameter) -> FrameSpec:
    """The FrameSpec of (key, value, part) triples, ``part`` the text naming it in errors."""
    origin: Point | None = None
    axis: tuple[str, tuple[Point, ...]] | None = None
    plane: tuple[str, tuple[Point, ...]] | None = None
    for key, value, part in parts:
        if key == "origin":
            if origin is not None:
                raise SettingsError(f"frame part '{part}': the origin is given twice", parameter)
            if "," in value:
                raise SettingsError(
                    f"frame part '{part}': the origin is one point (a label, or A+B for a "
                    f"mean), got '{value.strip()}'",
                    parameter,
                )
            origin = _parse_point(value, part, parameter)
        elif key in _AXES:
            if axis is not None:
                raise SettingsError(
                    f"frame part '{part}': one axis only, already given '{axis[0]}'", parameter
                )
            axis = (key, _parse_points(key, value, part, parameter))
        elif "".join(sorted(key)) in _PLANES:
            if plane is not None:
                raise SettingsError(
                    f"frame part '{part}': one plane only, already given '{plane[0]}'",
                    parameter,
                )
            key = "".join(sorted(key))
            plane = (key, _parse_points(key, value, part, parameter))
        else:
            raise SettingsError(
                f"frame part '{part}': the keys are origin, one axis (x, y or z) and one plane "
                f"(xy, xz or yz), got '{key}'",
                parameter,
            )
    missing = [
        name
        for name, given in (
            ("origin", origin),
            ("an axis (x, y or z)", axis),
            ("a plane (xy, xz or yz)", plane),
        )
        if given is None
    ]
    if missing:
        listed = ", ".join(missing[:-1]) + " and " + missing[-1] if missing[1:] else missing[0]
        raise SettingsError(f"a frame needs {listed}", parameter)
    assert origin is not None and axis is not None and plane is not None  # for mypy
    if axis[0] not in plane[0]:
        raise SettingsError(
            f"frame: the plane '{plane[0]}' does not contain the axis '{axis[0]}' (with "
            f"'{axis[0]}' use {' or '.join(p for p in _PLANES if axis[0] in p)})",
            parameter,
        )
    return FrameSpec(origin, axis[0], axis[1], plane[0], plane[1])


def parse_frame(text: str, parameter: Parameter | None = None) -> FrameSpec:
    """A frame definition from its command-line text, ``origin=P;AXIS=P,Q[,R];PLANE=P,Q[,R]``.

    Parameters
    ----------
    text : three parts joined by ';' in any order: ``origin=`` a point, one axis (``x=``,
        ``y=`` or ``z=``) and one plane containing it (``xy=``, ``xz=`` or ``yz=``; ``yx`` is
        read as ``xy``), each of 2 or 3 points joined by ','. A point is a landmark label or
        ``A+B[+C...]``, the mean of several. Keys are lower case; spaces around labels are
        ignored. The labels are not checked here (the caller knows the landmarks).
    parameter : the setting errors concern (default ``frames``); the caller names the segment,
        ``Parameter("frames", "R_thigh")``.

    Returns
    -------
    FrameSpec

    Raises
    ------
    SettingsError : a missing, repeated or unknown part, a plane without the axis, a point
        without a label, a wrong number of points, or a point named twice in one part; the
        message quotes the part.

    Examples
    --------
    >>> from tcpe_cli.kinematics.frames import parse_frame
    >>> spec = parse_frame("origin=LM+MM; x=HF,LM,MM; xy=LM+MM,TT")
    >>> spec.origin, spec.axis_points, spec.plane_points
    (('LM', 'MM'), (('HF',), ('LM',), ('MM',)), (('LM', 'MM'), ('TT',)))
    >>> parse_frame("origin=HJC;y=KJC,HJC;xz=ME,LE")
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SettingsError: frames=: frame: the plane 'xz' does not contain the axis 'y' (with 'y' use xy or yz)
    """
    parameter = _default(parameter)
    parts = []
    for part in text.split(";"):
        part = part.strip()
        if not part:
            continue
        key, equals, value = part.partition("=")
        if not equals:
            raise SettingsError(
                f"frame part '{part}': each part is KEY=POINTS (origin=, x=/y=/z=, xy=/xz=/yz=)",
                parameter,
            )
        parts.append((key.strip(), value, part))
    return _spec_from_parts(parts, parameter)


def frame_from_table(table: Mapping[str, object], parameter: Parameter | None = None) -> FrameSpec:
    """A frame definition from a TOML table, ``{origin = "P", y = "P,Q", yz = "P,Q"}``.

    Parameters
    ----------
    table : the keys ``origin``, one axis key (x, y, z) and one plane key (xy, xz, yz), each a
        text as in :func:`parse_frame` (``"LE+ME"``, ``"LE+ME,HJC"``).
    parameter : as in :func:`parse_frame`.

    Returns
    -------
    FrameSpec

    Raises
    ------
    SettingsError : as :func:`parse_frame`, and a value that is not a text.

    Examples
    --------
    >>> from tcpe_cli.kinematics.frames import frame_from_table, parse_frame
    >>> table = {"origin": "LE+ME", "y": "LE+ME,HJC", "yz": "ME,LE"}
    >>> frame_from_table(table) == parse_frame("origin=LE+ME;y=LE+ME,HJC;yz=ME,LE")
    True
    """
    parameter = _default(parameter)
    parts = []
    for key, value in table.items():
        if not isinstance(value, str):
            raise SettingsError(
                f"frame key '{key}': expected a text such as \"LE+ME,HJC\", got "
                f"{type(value).__name__} {value!r}",
                parameter,
            )
        parts.append((str(key).strip(), value, f"{key} = {value!r}"))
    return _spec_from_parts(parts, parameter)


def _position(
    label: str,
    position: Callable[[str], np.ndarray] | Mapping[str, np.ndarray],
    parameter: Parameter,
) -> np.ndarray:
    try:
        value = position[label] if isinstance(position, Mapping) else position(label)
    except KeyError:
        raise SettingsError(
            f"frame: landmark '{label}' is not among the landmarks", parameter
        ) from None
    return np.asarray(value, dtype=np.float64)


def _vector(
    points: tuple[Point, ...],
    where: Callable[[Point], np.ndarray],
    scale: np.ndarray,
    part: str,
    parameter: Parameter,
) -> np.ndarray:
    """The direction of 2 points or the normal of 3, refused where it is degenerate."""
    p = [where(point) for point in points]
    if len(p) == 2:
        v = p[1] - p[0]
        bad = np.linalg.norm(v, axis=-1) <= DEGENERATE_TOLERANCE * scale
        why = "its two points coincide"
    else:
        a, b = p[1] - p[0], p[2] - p[0]
        v = np.cross(a, b)
        size = np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
        bad = np.linalg.norm(v, axis=-1) <= DEGENERATE_TOLERANCE * np.maximum(size, scale**2)
        why = "its three points are collinear"
    with np.errstate(invalid="ignore"):
        if np.any(bad & np.isfinite(v).all(-1)):
            raise SettingsError(f"frame part '{part}': degenerate, {why}", parameter)
    return v


def build_frame(
    spec: FrameSpec,
    position: Callable[[str], np.ndarray] | Mapping[str, np.ndarray],
    parameter: Parameter | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The anatomical frame of ``spec`` at the landmarks' positions.

    Parameters
    ----------
    spec : the definition (:func:`parse_frame`, :func:`frame_from_table`).
    position : a label's position, (3,) or (..., 3) ndarray (mm, any frame: the lab's, or the
        segment's reference configuration); a mapping from labels, or a function of a label
        that raises KeyError for a label it does not know.
    parameter : as in :func:`parse_frame`.

    Returns
    -------
    R : (..., 3, 3) ndarray, a rotation whose columns are the frame's x, y and z axes in the
        coordinates of ``position``; a point p there is ``R.T @ (p - origin)`` in the frame.
    origin : (..., 3) ndarray, mm. Both NaN where a landmark is NaN.

    Raises
    ------
    SettingsError : a label ``position`` does not know; a frame degenerate where its landmarks
        are finite (two points of a direction coincide, three points are collinear, or the
        plane's vector is parallel to the axis), naming the part.

    Notes
    -----
    As kineticstoolkit's ``create_transform_series``: with the axis i (unit vector a) and the
    plane ij's vector v, the axis j is v - (v . a) a, normalised, and the third axis k
    completes a right-handed frame (z = x × y, x = y × z, y = z × x).

    Examples
    --------
    The ISB femur of a right leg [3]_ (origin at the hip centre, y from the epicondyles'
    midpoint to it, z in their plane towards the lateral, right, epicondyle), on a thigh
    flexed 90 degrees in a lab with x forward, y up and z to the right: the femur's x points
    up, its y backwards:

    >>> import numpy as np
    >>> from tcpe_cli.kinematics.frames import build_frame, parse_frame
    >>> spec = parse_frame("origin=HJC;y=LE+ME,HJC;yz=ME,LE")
    >>> landmarks = {"HJC": [0, 900, 0], "LE": [400, 900, 45], "ME": [400, 900, -45]}
    >>> R, origin = build_frame(spec, {k: np.array(v, float) for k, v in landmarks.items()})
    >>> print(R + 0.0, origin)  # + 0.0: no negative zeros
    [[ 0. -1.  0.]
     [ 1.  0.  0.]
     [ 0.  0.  1.]] [  0. 900.   0.]
    """
    parameter = _default(parameter)
    cache: dict[str, np.ndarray] = {}

    def where(point: Point) -> np.ndarray:
        for label in point:
            if label not in cache:
                cache[label] = _position(label, position, parameter)
        return np.mean([cache[label] for label in point], axis=0)

    origin = where(spec.origin)
    for point in (*spec.axis_points, *spec.plane_points):
        where(point)
    stacked = np.stack(list(cache.values()))
    centroid = stacked.mean(axis=0)
    scale = np.linalg.norm(stacked - centroid, axis=-1).max(axis=0)

    a = _vector(
        spec.axis_points, where, scale, f"{spec.axis}={_points_text(spec.axis_points)}", parameter
    )
    v = _vector(
        spec.plane_points,
        where,
        scale,
        f"{spec.plane}={_points_text(spec.plane_points)}",
        parameter,
    )
    with np.errstate(invalid="ignore", divide="ignore"):
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        w = v - np.sum(v * a, axis=-1, keepdims=True) * a
        parallel = np.linalg.norm(w, axis=-1) <= DEGENERATE_TOLERANCE * np.linalg.norm(v, axis=-1)
        if np.any(parallel & np.isfinite(w).all(-1)):
            raise SettingsError(
                f"frame part '{spec.plane}={_points_text(spec.plane_points)}': degenerate, "
                f"its vector is parallel to the axis '{spec.axis}="
                f"{_points_text(spec.axis_points)}'",
                parameter,
            )
        w = w / np.linalg.norm(w, axis=-1, keepdims=True)
    i = _AXES.index(spec.axis)
    j = _AXES.index(spec.plane.replace(spec.axis, ""))
    k = 3 - i - j
    axes: list[np.ndarray] = [a, a, a]
    axes[i], axes[j] = a, w
    # (i, j, k) a cyclic order of (x, y, z): e_k = e_i x e_j; otherwise e_k = e_j x e_i
    axes[k] = np.cross(a, w) if (j - i) % 3 == 1 else np.cross(w, a)
    R = np.stack(axes, axis=-1)
    nan = ~(np.isfinite(R).all((-2, -1)) & np.isfinite(origin).all(-1))
    R = np.where(nan[..., None, None], np.nan, R)
    origin = np.where(nan[..., None], np.nan, origin)
    return R, origin


# ------------------------------------------------------------------------------------- sides

_PREFIX = re.compile(r"^([LR])_", re.IGNORECASE)
_SUFFIX = re.compile(r"_([LR])$", re.IGNORECASE)
_CAPITAL = re.compile(r"^([LR])[A-Z]")
_WORD = re.compile(r"left|right", re.IGNORECASE)
_LETTER: dict[str, Side] = {"l": "left", "r": "right"}


def side_of(name: str) -> Side | None:
    """The side of a segment, read from its name; None where the name does not say.

    The name says 'left' or 'right' by any of: a prefix ``L_`` / ``R_`` (``R_thigh``, as the
    STA data-sharing format names segments), a suffix ``_l`` / ``_r`` (``femur_r``, as OpenSim
    names bodies), the word ``left`` or ``right`` anywhere (``LeftThigh``, ``shank_right``) or a
    capital ``L`` / ``R`` before another capital (``LThigh``, ``RShank``, Plug-in Gait's
    style); letters and words in any case but the last rule's. A name whose clues disagree
    (``R_left``) has no side.

    Parameters
    ----------
    name : the segment's name.

    Returns
    -------
    'left', 'right' or None.

    Examples
    --------
    >>> from tcpe_cli.kinematics.frames import side_of
    >>> [side_of(n) for n in ["R_thigh", "L_shank", "femur_r", "LeftThigh", "RShank", "pelvis"]]
    ['right', 'left', 'right', 'left', 'right', None]
    """
    found: set[Side] = set()
    for pattern in (_PREFIX, _SUFFIX, _CAPITAL):
        match = pattern.search(name)
        if match:
            found.add(_LETTER[match.group(1).lower()])
    found.update(cast(Side, word.lower()) for word in _WORD.findall(name))
    return found.pop() if len(found) == 1 else None


def parse_side(text: str, parameter: Parameter | None = None) -> Side:
    """A side given as a setting (``--side SEGMENT=left``, TOML ``side = "left"``).

    Parameters
    ----------
    text : 'left' or 'right', in any case, spaces around ignored.
    parameter : the setting errors concern (default ``sides``).

    Returns
    -------
    'left' or 'right'.

    Raises
    ------
    SettingsError : any other text.

    Examples
    --------
    >>> from tcpe_cli.kinematics.frames import parse_side
    >>> parse_side(" Left ")
    'left'
    >>> parse_side("l")
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SettingsError: sides=: a side is 'left' or 'right', got 'l'
    """
    side = text.strip().lower()
    if side not in ("left", "right"):
        raise SettingsError(
            f"a side is 'left' or 'right', got {text.strip()!r}",
            parameter if parameter is not None else Parameter("sides"),
        )
    return cast(Side, side)


# ------------------------------------------------------------------------------------ angles


def jcs_angles(
    a_proximal: np.ndarray, a_distal: np.ndarray, sequence: str = JCS_SEQUENCE
) -> CardanAngles:
    """The Cardan angles of the rotation between two anatomical frames, R = A_p^T A_d.

    Parameters
    ----------
    a_proximal, a_distal : (n_frames, 3, 3) ndarray, the frames' axes (columns) in the lab,
        as :func:`build_frame` gives them; NaN where none.
    sequence : intrinsic axes as :func:`~tcpe_cli.kinematics.joints.cardan_angles` takes
        them; :data:`JCS_SEQUENCE` by default (Grood & Suntay's joint coordinate system).

    Returns
    -------
    CardanAngles: angles (n_frames, 3), degrees, angle_1..3 in the sequence's order, and the
    frames near gimbal lock.

    Examples
    --------
    A shank flexed 30 degrees (a rotation of -30 about the thigh's z: its lower end moves
    posteriorly) and rotated 5 degrees about its own y:

    >>> import numpy as np
    >>> from scipy.spatial.transform import Rotation
    >>> from tcpe_cli.kinematics.frames import jcs_angles
    >>> thigh = Rotation.from_euler("Y", 20, degrees=True).as_matrix()[None]
    >>> shank = thigh @ Rotation.from_euler("ZXY", [-30, 0, 5], degrees=True).as_matrix()
    >>> print(np.round(jcs_angles(thigh, shank).angles, 6) + 0.0)
    [[-30.   0.   5.]]
    """
    # the steps of a run's joints between frames (pipeline.bodies.joint_results), on matrices
    q_proximal = quat_from_matrix(np.asarray(a_proximal, dtype=np.float64))
    q_distal = quat_from_matrix(np.asarray(a_distal, dtype=np.float64))
    return cardan_angles(joint_rotation(q_proximal, q_distal), sequence)


def clinical_angles(
    angles: np.ndarray,
    side: str,
    joint_name: str = "",
    *,
    flexion_sign: int | None = None,
) -> np.ndarray:
    """Flexion, adduction and internal rotation, positive on both sides, from ZXY angles.

    Parameters
    ----------
    angles : (n_frames, 3) ndarray, degrees: angle_1..3 of :data:`JCS_SEQUENCE` between two
        ISB frames (x anterior, y superior, z to the right on both sides), :func:`jcs_angles`.
    side : 'left' or 'right', the joint's (its distal segment's) side.
    joint_name : the joint's name: one containing 'knee' (any case) is a knee, whose flexion
        is -angle_1 (see Notes); ignored where ``flexion_sign`` is given.
    flexion_sign : +1 or -1, flexion = flexion_sign * angle_1, for a joint whose name does not
        tell (a knee named 'tibiofemoral').

    Returns
    -------
    (n_frames, 3) ndarray, degrees: flexion, adduction, internal rotation (columns
    ``flexion``, ``adduction``, ``internal_rotation``); for the ankle, dorsiflexion, inversion
    and internal rotation.

    Raises
    ------
    SettingsError : a side that is not 'left' or 'right', a flexion_sign not +1 or -1.

    Notes
    -----
    With z to the right on both sides, and a segment hanging down its -y:

    - a positive angle_1, about the proximal z, moves the distal segment's lower end anteriorly
      (z x -y = x): hip flexion, ankle dorsiflexion (the toes, along x, go up: z x x = y),
      but knee *extension*. Flexion is +angle_1, and -angle_1 for a knee, on both sides.
    - a positive angle_2, about the floating axis (anterior), moves the lower end towards -z
      (x x -y = -z): medially on the right, laterally on the left. Adduction (for the ankle,
      inversion) is +angle_2 on the right, -angle_2 on the left.
    - a positive angle_3, about the distal y, turns the anterior axis towards -z
      (y x x = -z): internal on the right, external on the left. Internal rotation is +angle_3
      on the right, -angle_3 on the left.

    Visual3D's default leg frames (x to the right on both sides) give the same signs: hip
    flexion, knee extension and ankle dorsiflexion positive on both sides, adduction and
    internal rotation positive on the right and negative on the left [4]_; pyCGM2 turns its
    (y to the left) angles clinical the same way (hip -angle_1, knee +angle_1; adduction and
    internal rotation negated on the left) [5]_.

    References
    ----------
    .. [4] C-Motion, "Joint Angle", Visual3D Wiki Documentation (Visual3D default joint angle
           conventions; right hand rule).
    .. [5] F. Leboeuf et al., pyCGM2, ``pyCGM2/Model/CGM2/cgm.py``, ``CGM.finalizeJCS``.
           https://github.com/pyCGM2/pyCGM2

    Examples
    --------
    A left knee flexed 40 degrees, abducted 3 and turned 10 degrees internally: about the
    axes pointing right, the flexion is -40, the abduction +3 (the lower end towards -z,
    laterally on the left) and the internal rotation -10 (the anterior axis towards +z,
    medially on the left):

    >>> import numpy as np
    >>> from tcpe_cli.kinematics.frames import clinical_angles
    >>> print(clinical_angles(np.array([[-40.0, 3.0, -10.0]]), "left", "L_knee"))
    [[40. -3. 10.]]
    """
    side = parse_side(side, Parameter("sides", joint_name or None))
    if flexion_sign is None:
        flexion_sign = -1 if "knee" in joint_name.lower() else 1
    elif flexion_sign not in (1, -1):
        raise SettingsError(
            f"flexion_sign is +1 or -1, got {flexion_sign!r}",
            Parameter("joints", joint_name or None),
        )
    mirror = 1.0 if side == "right" else -1.0
    signs = np.array([float(flexion_sign), mirror, mirror])
    return np.asarray(angles, dtype=np.float64) * signs
