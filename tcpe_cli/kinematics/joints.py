"""Joints: the rotation of one segment relative to another and its Cardan angles."""

from __future__ import annotations

import warnings
from typing import Literal, NamedTuple, cast

import numpy as np

from ..engine.rotations import quat_canonical, quat_multiply
from ..errors import Parameter, SettingsError

__all__ = [
    "DEFAULT_SEQUENCE",
    "GIMBAL_MARGIN_DEG",
    "TRAVEL_AXIS_DEG",
    "CardanAngles",
    "cardan_angles",
    "check_sequence",
    "joint_rotation",
    "sequence_for_travel",
]


#: The default Cardan sequence of a joint: flexion, ab/adduction, axial rotation in a lab with
#: X forward, Y medio-lateral and Z up (the Conventional Gait Model's order).
DEFAULT_SEQUENCE = "YXZ"


#: A frame is flagged near gimbal lock where the middle angle is within this many degrees of
#: its singular value (+-90 for Cardan, 0 or 180 for Euler sequences): there the first and
#: third angles magnify noise by 1 / cos(middle angle) (5.8 at 80 degrees).
GIMBAL_MARGIN_DEG = 10.0

#: A joint's first axis lies along the direction the segments travel where it is within this many
#: degrees of it. Flexion is about the medio-lateral axis, perpendicular to the travel; a first
#: axis at an angle a from the travel direction carries about sin(a) of it, the second angle
#: cos(a): within 30 degrees the second angle takes at least 87 % of the flexion and the first
#: at most half, and the sequence with the lab's X and Y swapped has its first axis within 30
#: degrees of the medio-lateral direction.
TRAVEL_AXIS_DEG = 30.0

# The sequences check_sequence accepts, as scipy's stubs spell Rotation.as_euler's.
_Sequence = Literal[
    "XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ"
]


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
    >>> from tcpe_cli.kinematics.joints import joint_rotation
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


def check_sequence(sequence: str, parameter: Parameter | None = None) -> None:
    """Refuse a sequence :func:`cardan_angles` does not take (SettingsError about
    ``parameter``, the joint's)."""
    if not (
        len(sequence) == 3
        and set(sequence) <= set("XYZ")
        and sequence[0] != sequence[1]
        and sequence[1] != sequence[2]
    ):
        raise SettingsError(
            "a joint's sequence is three of X, Y, Z in upper case (intrinsic "
            f"axes), no axis twice in a row, as 'YXZ' (Cardan) or 'YXY' (Euler), got '{sequence}'",
            parameter or Parameter("joints"),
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
    >>> from tcpe_cli.kinematics.joints import cardan_angles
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
            # check_sequence above has refused any sequence but the twelve of _Sequence
            angles[ok] = rotation.as_euler(cast(_Sequence, sequence), degrees=True)
    middle = angles[..., 1]
    with np.errstate(invalid="ignore"):
        if sequence[0] == sequence[2]:  # Euler: singular at 0 and 180
            near = (middle < margin) | (middle > 180.0 - margin)
        else:  # Cardan: singular at +-90
            near = np.abs(middle) > 90.0 - margin
    return CardanAngles(angles, near & np.isfinite(middle))


def sequence_for_travel(
    sequence: str, direction: np.ndarray, *, tolerance: float = TRAVEL_AXIS_DEG
) -> str | None:
    """The sequence that fits a lab whose subject travels along ``direction``, where the first
    axis of ``sequence`` lies along it; None where it does not.

    A joint's axes are the lab's at the reference posture (:func:`joint_rotation`), so a
    sequence made for a lab with X forward (``YXZ``: flexion about Y) measures flexion in its
    second angle in a lab where the subject walks along Y. The sequence that fits has the lab's
    X and Y swapped (``XYZ``), which puts the other horizontal axis first.

    Parameters
    ----------
    sequence : three upper-case axes (:func:`cardan_angles`).
    direction : (3,) unit ndarray, the horizontal direction the segments travel in
        (:func:`~tcpe_cli.kinematics.travel.travel`).
    tolerance : degrees; the first axis lies along the direction where it is within this of
        it, either way (:data:`TRAVEL_AXIS_DEG`).

    Returns
    -------
    The sequence with X and Y swapped, or None where the first axis is not along the direction
    (a vertical first axis never is).

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.kinematics.joints import sequence_for_travel
    >>> along_y = np.array([0.1, -0.99, 0.0]) / np.hypot(0.1, 0.99)  # 6 degrees off -Y
    >>> sequence_for_travel("YXZ", along_y), sequence_for_travel("YXY", along_y)
    ('XYZ', 'XYX')
    >>> print(sequence_for_travel("XYZ", along_y), sequence_for_travel("ZXY", along_y))
    None None
    """
    check_sequence(sequence)
    first = np.eye(3)["XYZ".index(sequence[0])]  # the sequence's first axis, in the lab
    cosine = abs(float(first @ np.asarray(direction, dtype=np.float64)))
    if cosine < np.cos(np.radians(tolerance)):
        return None
    return sequence.translate(str.maketrans("XY", "YX"))
