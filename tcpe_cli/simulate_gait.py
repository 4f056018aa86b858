"""The gait STA test bed: walking trials of a right leg with bone pins, skin clusters and a static.

``tcpe simulate --gait FOLDER`` writes, for each subject, a standing static and a few walking
trials as C3D, and a segments TOML that analyses them with bone-pin truth (issue 20). Unlike the
pendulum (:mod:`tcpe_cli.simulate`), the soft tissue here follows what the literature measured on
human thighs and shanks, so that a change to the filter can be judged on human-like artefact.

The leg
-------
Two bones, ``R_thigh`` (femur, origin at the hip joint centre HJC) and ``R_shank`` (tibia, origin
at the knee joint centre KJC), in a lab with Z up, walking along +X (Y is the subject's left, so
a right leg's lateral side is -Y). Bone-fixed coordinates equal the lab's in the standing
posture. The thigh's lab rotation is ``R_y(-hip flexion) R_x(hip adduction) R_z(hip internal
rotation)`` and the shank's is the thigh's times ``R_y(knee flexion) R_x(knee adduction)
R_z(knee internal rotation)``: flexion first, about the medio-lateral axis, as in Grood &
Suntay's joint coordinate system. Hip and knee flexion of a normal gait cycle are five-harmonic
Fourier series of the cycle's phase, fitted here (:func:`gait_angles`) to the key events of the
normative curves of Winter [1]_ and Perry & Burnfield [2]_ (``HIP_FLEXION_EVENTS``,
``KNEE_FLEXION_EVENTS``); the hip's ab/adduction and rotation and the knee's are small
first-harmonic curves of a few degrees. The hip joint centre travels along +X at the trial's
speed, with the pelvis' vertical and lateral oscillation.

Markers (labels)
----------------
- Skin clusters ``THIGH1..THIGHn`` and ``SHANK1..SHANKm``, 4 to 12 a segment (they vary by
  subject, so that 4-marker clusters are in every set of three or more subjects): on the
  soft-tissue surface, a cone around the bone, over its lateral and anterior aspect, at least
  30 mm apart.
- Bone pins ``THIGH_PIN1..`` and ``SHANK_PIN1..`` (3 or 4 a segment): the marker triads of
  intracortical pins, rigid on the bone, no noise: their rigid-body fit is the bone's pose.
- Landmarks (static only): HJC, LE, ME, KJC on the thigh; KJC, LM, MM, TT, HF on the shank.

The soft-tissue artefact
------------------------
Each skin marker's displacement from its static position, in its bone's frame, is the sum of

1. **a rigid component**: the whole cluster translated by ``d(t)`` and turned by a small rotation
   ``w(t)`` about its centroid over the bone; ``d`` and ``w`` are linear in the hip flexion, hip
   adduction and knee flexion since the static posture (the model of Bonci et al. [3]_: the
   thigh's artefact mostly due to skin sliding, linear in the hip and knee angles; Barré et al.
   [4]_: the cluster's translation and rotation about the medio-lateral axis are the main modes,
   highly correlated with knee flexion at the thigh);
2. **a deformation**: each marker's own linear function of the same angles, with the part a
   rigid motion of the cluster could explain projected out, larger proximally and laterally on
   the thigh; it makes ``1 - rigid_share`` of the artefact's energy, where ``rigid_share`` is
   drawn per subject in ``rigid_share`` (Andersen et al. [5]_ and Barré et al. [4]_ in vivo: the
   artefact is governed by the cluster's rigid translations and rotations rather than its
   deformation; Grimpampi et al. [6]_ ex vivo: rigid and non-rigid of similar magnitude, the
   lower end of the range);
3. **a skin-impact wobble** after each heel strike: a damped oscillation (a modelling choice of
   this test bed, small, not a published magnitude).

Since the joint angles are smooth curves of the gait cycle, so is the artefact: its content lies
in the first harmonics of the stride frequency, where a low-pass filter cannot remove it (its
frequency is that of the movement, as the reviews [7]_, [8]_ note). The amplitudes are scaled
per subject so that the RMS of the displacement over the thigh's markers and frames and over
the shank's fall in ``thigh_rms_mm`` and ``shank_rms_mm`` (thigh larger than shank [7]_, [8]_);
:func:`artefact_magnitudes` measures a written set against :data:`CITED_RANGES`.

Everything random comes from ``numpy.random.default_rng`` generators seeded by the set's seed,
the subject and the trial: the same call writes the same bytes.

References
----------
.. [1] D. A. Winter, "The Biomechanics and Motor Control of Human Gait: Normal, Elderly and
       Pathological", 2nd ed., University of Waterloo Press (1991).
.. [2] J. Perry and J. M. Burnfield, "Gait Analysis: Normal and Pathological Function", 2nd
       ed., SLACK (2010).
.. [3] T. Bonci, V. Camomilla, R. Dumas, L. Chèze and A. Cappozzo, "A soft tissue artefact
       model driven by proximal and distal joint kinematics", J. Biomech. 47(10), 2354-2361
       (2014). https://doi.org/10.1016/j.jbiomech.2014.04.029
.. [4] A. Barré, R. Aissaoui, K. Aminian and R. Dumas, "Assessment of the lower limb soft
       tissue artefact at marker-cluster level with a high-density marker set during walking",
       J. Biomech. 62, 21-26 (2017). https://doi.org/10.1016/j.jbiomech.2017.04.036
.. [5] M. S. Andersen, M. Damsgaard, J. Rasmussen, D. K. Ramsey and D. L. Benoit, "A linear
       soft tissue artefact model for human movement analysis: proof of concept using in vivo
       data", Gait Posture 35(4), 606-611 (2012). https://doi.org/10.1016/j.gaitpost.2011.11.032
.. [6] E. Grimpampi, V. Camomilla, A. Cereatti, P. de Leva and A. Cappozzo, "Metrics for
       describing soft-tissue artefact and its effect on pose, size, and shape of marker
       clusters", IEEE Trans. Biomed. Eng. 61(2), 362-367 (2014).
       https://doi.org/10.1109/TBME.2013.2279636
.. [7] A. Peters, B. Galna, M. Sangeux, M. Morris and R. Baker, "Quantification of soft tissue
       artifact in lower limb human motion analysis: a systematic review", Gait Posture 31(1),
       1-8 (2010). https://doi.org/10.1016/j.gaitpost.2009.09.004
.. [8] A. Leardini, L. Chiari, U. Della Croce and A. Cappozzo, "Human movement analysis using
       stereophotogrammetry. Part 3. Soft tissue artifact assessment and compensation", Gait
       Posture 21(2), 212-225 (2005). https://doi.org/10.1016/j.gaitpost.2004.05.002
.. [9] V. Camomilla, R. Dumas and A. Cappozzo, "Human movement analysis: the soft tissue
       artefact issue", J. Biomech. 62, 1-4 (2017).
       https://doi.org/10.1016/j.jbiomech.2017.09.001
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

from .engine.lsq import rigid_body
from .errors import OutputError
from .system.files import write_text_atomic
from .trial import Trial

__all__ = [
    "CITED_RANGES",
    "HIP_FLEXION_EVENTS",
    "KNEE_FLEXION_EVENTS",
    "LANDMARKS",
    "SEGMENTS",
    "ArtefactModel",
    "GaitSet",
    "GaitSubject",
    "GaitTrial",
    "artefact_in_bone_frame",
    "artefact_magnitudes",
    "gait_angles",
    "simulate_gait_set",
    "write_gait_set",
]

#: The two segments, proximal first, named as the STA data-sharing format names a right leg's.
SEGMENTS: tuple[str, str] = ("R_thigh", "R_shank")
#: The prefix of each segment's skin and pin labels.
_PREFIX = {"R_thigh": "THIGH", "R_shank": "SHANK"}
#: Each segment's landmarks (the static trial's markers).
LANDMARKS: dict[str, tuple[str, ...]] = {
    "R_thigh": ("HJC", "LE", "ME", "KJC"),
    "R_shank": ("KJC", "LM", "MM", "TT", "HF"),
}
#: The frames of Cappozzo et al. (1995) for a right leg, as issue 19's --frame reads them.
_FRAMES = {
    "R_thigh": {"origin": "LE+ME", "y": "LE+ME,HJC", "yz": "ME,LE"},
    "R_shank": {"origin": "LM+MM", "x": "HF,LM,MM", "xy": "LM+MM,TT"},
}
#: Cluster sizes (thigh, shank) of subjects 1, 2, 3, ... (cycled): both segments have a
#: 4-marker cluster in the first three subjects.
_CLUSTER_SIZES: tuple[tuple[int, int], ...] = ((4, 6), (8, 4), (12, 5), (6, 8), (10, 12), (5, 7))

#: Key events of normal hip flexion over the gait cycle (% of the cycle from heel strike, deg):
#: about 30 at heel strike, peak extension about -10 near 50 %, peak flexion about 35 in late
#: swing (Winter 1991; Perry & Burnfield 2010).
HIP_FLEXION_EVENTS: tuple[tuple[float, float], ...] = (
    (0, 30), (10, 26), (30, 8), (50, -10), (60, -4), (75, 21), (87, 34), (95, 31),
)  # fmt: skip
#: Key events of normal knee flexion (% of the cycle, deg): about 5 at heel strike, the loading
#: response's 20 near 15 %, near extension at 40 %, about 40 at toe-off (60 %), peak 60-65 in
#: early swing (73 %), extension before the next heel strike (Winter 1991; Perry & Burnfield).
KNEE_FLEXION_EVENTS: tuple[tuple[float, float], ...] = (
    (0, 5), (6, 13), (15, 20), (30, 10), (40, 5), (50, 12), (60, 40), (73, 62), (85, 35),
    (95, 6),
)  # fmt: skip
_HARMONICS = 5

#: What the literature reports, as (low, high) ranges a generated set's
#: :func:`artefact_magnitudes` must fall in, each with where it comes from.
CITED_RANGES: dict[str, tuple[float, float, str]] = {
    "R_thigh.peak_mm": (
        10.0,
        30.0,
        (
            "largest thigh marker STA in walking 27.0 mm (Andersen et al. 2012, bone pins); "
            "rigid-motion STA ~18 mm at the thigh (fluoroscopy, TKA, PMC8631460)"
        ),
    ),
    "R_shank.peak_mm": (
        5.0,
        24.2,
        (
            "largest shank marker STA in walking 24.2 mm (Andersen et al. 2012); rigid-motion "
            "STA ~17 mm at the shank, mostly in swing (PMC8631460)"
        ),
    ),
    "R_thigh.rotation_peak_deg": (
        2.0,
        12.0,
        "thigh cluster's rigid rotation over the bone ~10 deg (PMC8631460)",
    ),
    "R_shank.rotation_peak_deg": (
        1.0,
        10.0,
        "shank cluster's rigid rotation ~7 deg, a typical value (PMC8631460)",
    ),
    "rigid_share": (
        0.5,
        0.9,
        (
            "rigid translation and rotation dominate the cluster's STA (Andersen et al. 2012, "
            "Barré et al. 2017, Camomilla et al. 2017); similar to deformation ex vivo "
            "(Grimpampi et al. 2014)"
        ),
    ),
    "dominant_harmonic": (
        0.5,
        3.0,
        (
            "the STA's frequency is that of the movement (Leardini et al. 2005; Peters et al. "
            "2010): its dominant frequency within the first harmonics of the stride"
        ),
    ),
}


def _fourier_fit(events: Sequence[tuple[float, float]], n_harmonics: int) -> np.ndarray:
    """(1 + 2 n,) coefficients a0, a1, b1, ... of the periodic cubic spline through the events."""
    from scipy.interpolate import CubicSpline

    pct = np.array([e[0] for e in events] + [100.0])
    deg = np.array([e[1] for e in events] + [events[0][1]])
    phase = np.arange(200) / 200.0
    curve = CubicSpline(pct / 100.0, deg, bc_type="periodic")(phase)
    spectrum = np.fft.rfft(curve) / len(curve)
    coefs = [spectrum[0].real]
    for k in range(1, n_harmonics + 1):
        coefs += [2 * spectrum[k].real, -2 * spectrum[k].imag]
    return np.array(coefs)


@cache
def _coefficients() -> tuple[np.ndarray, np.ndarray]:
    """The hip's and the knee's Fourier coefficients, fitted once, when first needed (the
    spline is scipy's: importing this module does not load it)."""
    return (
        _fourier_fit(HIP_FLEXION_EVENTS, _HARMONICS),
        _fourier_fit(KNEE_FLEXION_EVENTS, _HARMONICS),
    )


def _fourier(coefs: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """The series a0 + sum_k a_k cos(2 pi k phase) + b_k sin(2 pi k phase)."""
    out = np.full(np.shape(phase), coefs[0])
    for k in range(1, (len(coefs) - 1) // 2 + 1):
        w = 2 * np.pi * k * phase
        out = out + coefs[2 * k - 1] * np.cos(w) + coefs[2 * k] * np.sin(w)
    return out


def gait_angles(phase: np.ndarray) -> dict[str, np.ndarray]:
    """Hip and knee angles of a normal gait cycle, degrees.

    Parameters
    ----------
    phase : ndarray, the gait cycle's phase (0 at heel strike, 1 at the next; any real: periodic).

    Returns
    -------
    dict of ndarray (the shape of ``phase``), degrees: ``hip_flexion`` and ``knee_flexion``
    (five-harmonic Fourier series fitted to :data:`HIP_FLEXION_EVENTS` and
    :data:`KNEE_FLEXION_EVENTS`), ``hip_adduction`` (about 5 in loading response, abducted in
    swing), ``hip_rotation``, ``knee_adduction`` and ``knee_rotation`` (a few degrees, the knee's
    rotation following its flexion).

    Examples
    --------
    >>> import numpy as np
    >>> a = gait_angles(np.array([0.0, 0.5, 0.73]))
    >>> np.round(a["hip_flexion"]).tolist(), np.round(a["knee_flexion"]).tolist()
    ([30.0, -10.0, 17.0], [5.0, 12.0, 62.0])
    """
    phase = np.asarray(phase, dtype=np.float64)
    hip_coefs, knee_coefs = _coefficients()
    knee = _fourier(knee_coefs, phase)
    w = 2 * np.pi * phase
    return {
        "hip_flexion": _fourier(hip_coefs, phase),
        "knee_flexion": knee,
        "hip_adduction": 4.0 * np.sin(w + 0.3) + 1.5 * np.sin(2 * w),
        "hip_rotation": 3.0 * np.sin(w - 0.8),
        "knee_adduction": 1.5 * np.sin(w + 1.0),
        "knee_rotation": 0.12 * (knee - 5.0) - 2.0 * np.cos(w),
    }


def _rot(axis: int, deg: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations by ``deg`` degrees about lab axis 0 (x), 1 (y) or 2 (z)."""
    t = np.radians(np.asarray(deg, dtype=np.float64))
    c, s = np.cos(t), np.sin(t)
    R = np.zeros(t.shape + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R[..., axis, axis] = 1.0
    R[..., i, i] = c
    R[..., j, j] = c
    R[..., i, j] = -s
    R[..., j, i] = s
    return R


def _rotvec_matrix(v: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotations of rotation vectors ``v`` (..., 3), rad (Rodrigues)."""
    theta = np.linalg.norm(v, axis=-1, keepdims=True)
    k = np.divide(v, theta, out=np.zeros_like(v), where=theta > 0)
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K = K - np.swapaxes(K, -1, -2)
    t = theta[..., None]
    return np.eye(3) + np.sin(t) * K + (1 - np.cos(t)) * (K @ K)


@dataclass(frozen=True)
class ArtefactModel:
    """The artefact's magnitudes, drawn per subject from these ranges (see the module's notes).

    Attributes
    ----------
    thigh_rms_mm, shank_rms_mm : ranges of the RMS displacement over a cluster's markers and a
        gait cycle's frames, mm, before the wobble and the noise.
    rigid_share : range of the rigid component's share of the artefact's energy.
    wobble_mm : amplitude of the skin-impact wobble after heel strike, mm.
    wobble_hz : range of its frequency, Hz; ``wobble_decay_s`` its time constant, s.
    noise_mm : RMS length of the skin markers' measurement noise, mm (pins and landmarks are
        exact).
    scale : a factor on everything of the artefact (0 gives rigid clusters).
    """

    thigh_rms_mm: tuple[float, float] = (5.0, 8.0)
    shank_rms_mm: tuple[float, float] = (3.0, 5.0)
    rigid_share: tuple[float, float] = (0.65, 0.85)
    wobble_mm: float = 0.8
    wobble_hz: tuple[float, float] = (10.0, 16.0)
    wobble_decay_s: float = 0.04
    noise_mm: float = 0.2
    scale: float = 1.0


@dataclass(frozen=True)
class _Segment:
    """One bone of one subject: its points in bone coordinates (mm) and its artefact's model."""

    skin: np.ndarray  # (n_markers, 3)
    pins: np.ndarray  # (n_pins, 3)
    landmarks: dict[str, np.ndarray]
    rigid_d: np.ndarray  # (3, 3): mm per rad of (hip flexion, hip adduction, knee flexion)
    rigid_w: np.ndarray  # (3, 3): rad per rad
    deform: np.ndarray  # (n_markers, 3, 3): mm per rad
    wobble: np.ndarray  # (n_markers, 3): mm
    pivot: np.ndarray  # (3,): the point the cluster's rigid rotation turns about


@dataclass(frozen=True)
class GaitSubject:
    """One simulated subject: anthropometry, clusters and the artefact's coefficients.

    Attributes
    ----------
    name : ``subj01``...
    femur_mm, tibia_mm : the bones' lengths (HJC to KJC, KJC to the malleoli), mm.
    speed_mm_s, stride_s : walking speed, mm/s, and stride time, s (each trial varies them).
    wobble_hz : the skin-impact wobble's frequency, Hz.
    """

    name: str
    femur_mm: float
    tibia_mm: float
    speed_mm_s: float
    stride_s: float
    wobble_hz: float
    segments: dict[str, _Segment] = field(repr=False)

    def labels(self, segment: str) -> tuple[list[str], list[str]]:
        """The segment's skin-marker and pin labels."""
        p, seg = _PREFIX[segment], self.segments[segment]
        return (
            [f"{p}{k + 1}" for k in range(len(seg.skin))],
            [f"{p}_PIN{k + 1}" for k in range(len(seg.pins))],
        )


@dataclass(frozen=True)
class GaitTrial:
    """A simulated trial and what it was made from (the truth a test compares against).

    Attributes
    ----------
    name : ``static``, ``walk01``...
    trial : the Trial as written (labels: skin markers, pins, and for the static the landmarks).
    poses : segment -> (R (n_frames, 3, 3), t (n_frames, 3)): bone coordinates -> lab, mm.
    angles : gait_angles-like dict of the trial's joint angles, degrees, (n_frames,) each.
    stride_s : the trial's stride time, s.
    """

    name: str
    trial: Trial
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = field(repr=False)
    angles: dict[str, np.ndarray] = field(repr=False)
    stride_s: float


@dataclass(frozen=True)
class GaitSet:
    """Subjects, each with a static and walking trials (:func:`simulate_gait_set`)."""

    subjects: list[GaitSubject]
    trials: dict[str, list[GaitTrial]]  # subject name -> [static, walk01, ...]
    seed: int
    model: ArtefactModel


def _surface(rng: np.random.Generator, n: int, segment: str, length: float) -> np.ndarray:
    """(n, 3) skin points on a cone around the bone, lateral and anterior, 30 mm apart."""
    if segment == "R_thigh":  # proximal radius larger; the soft tissue's axis lateral of the HJC
        heights, azimuth, radii = (0.25, 0.85), (-150.0, 10.0), (85.0, 55.0)
        axis_top, axis_bottom = np.array([0.0, -35.0, 0.0]), np.array([0.0, 0.0, -length])
    else:
        heights, azimuth, radii = (0.15, 0.75), (-120.0, 25.0), (55.0, 35.0)
        axis_top, axis_bottom = np.array([-10.0, 0.0, 0.0]), np.array([0.0, 0.0, -length])
    for _ in range(10000):
        s = rng.uniform(*heights, size=n)
        a = np.radians(rng.uniform(*azimuth, size=n))
        r = radii[0] + (radii[1] - radii[0]) * s
        p = axis_top + s[:, None] * (axis_bottom - axis_top)
        p = p + np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n)], axis=-1)
        gaps = np.linalg.norm(p[:, None] - p[None], axis=-1)[np.triu_indices(n, 1)]
        if n < 2 or gaps.min() >= 30.0:
            return p
    raise AssertionError("no cluster layout found")  # pragma: no cover (30 mm always fits)


def _without_rigid(v: np.ndarray, r: np.ndarray) -> np.ndarray:
    """v (n, 3) less its least-squares small rigid motion d + w x r (r about the centroid)."""
    v = v - v.mean(axis=0)
    # w minimises sum |v_i - w x r_i|^2: (sum [r_i]x^T [r_i]x) w = sum r_i x v_i
    A = np.sum(np.einsum("ij,ik->ijk", r, r), axis=0)
    A = np.trace(A) * np.eye(3) - A
    w = np.linalg.lstsq(A, np.cross(r, v).sum(axis=0), rcond=None)[0]
    return v - np.cross(w, r)


def _segment(
    rng: np.random.Generator,
    segment: str,
    n_markers: int,
    n_pins: int,
    length: float,
    rms_mm: float,
    rigid_share: float,
    wobble_mm: float,
) -> _Segment:
    """Draw one segment's cluster, pins and artefact coefficients, scaled to ``rms_mm``."""
    skin = _surface(rng, n_markers, segment, length)
    if segment == "R_thigh":
        knee = np.array([0.0, 0.0, -length])
        landmarks = {
            "HJC": np.zeros(3),
            "LE": knee + [0.0, -45.0, 0.0],
            "ME": knee + [0.0, 45.0, 0.0],
            "KJC": knee,
        }
        base = np.array([40.0, -140.0, -0.55 * length])  # the pins' triad, lateral
        region = 1.0 + 0.8 * (skin[:, 2] / -length < 0.5) + 0.5 * (skin[:, 1] < -40.0)
    else:
        landmarks = {
            "KJC": np.zeros(3),
            "LM": np.array([-15.0, -38.0, -length - 10.0]),
            "MM": np.array([5.0, 35.0, -length + 5.0]),
            "TT": np.array([38.0, 0.0, -50.0]),
            "HF": np.array([-15.0, -42.0, -25.0]),
        }
        base = np.array([90.0, -60.0, -0.5 * length])  # antero-lateral, on the tibia
        region = np.ones(n_markers)
    triad = np.array([[0.0, 0, 0], [55, 5, 8], [5, -10, 60], [50, -25, 55]])
    pins = base + triad[:n_pins]
    # The cluster turns about its distal end on the thigh (its proximal markers move most) and
    # about its centroid on the shank.
    pivot = skin[np.argmin(skin[:, 2])] if segment == "R_thigh" else skin.mean(axis=0)
    r = skin - pivot
    # Rigid: translation mostly proximo-distal and antero-posterior, rotation mostly about the
    # medio-lateral (y) axis (Barré et al. 2017), linear in (hip flexion, hip adduction, knee
    # flexion) (Bonci et al. 2014): knee flexion the main driver.
    drivers = np.array([0.6, 0.3, 1.0])
    rigid_d = rng.normal(size=(3, 3)) * np.array([[1.0], [0.5], [1.0]]) * drivers
    axes = [[0.1], [0.25], [0.05]] if segment == "R_thigh" else [[0.03], [0.06], [0.01]]
    rigid_w = rng.normal(size=(3, 3)) * np.array(axes) * drivers
    deform = rng.normal(size=(n_markers, 3, 3)) * drivers * region[:, None, None]
    for j in range(3):
        deform[:, :, j] = _without_rigid(deform[:, :, j], r)
    # Scale on a typical joint-angle excursion (one gait cycle's angles since standing).
    q = _drivers(gait_angles(np.linspace(0.0, 1.0, 100, endpoint=False)))
    rigid = np.einsum("ij,fj->fi", rigid_d, q)[:, None, :] + np.cross(
        np.einsum("ij,fj->fi", rigid_w, q)[:, None, :], r[None]
    )
    rigid_rms = math.sqrt(np.mean(np.sum(rigid**2, axis=-1)))
    deformation = np.einsum("nij,fj->fni", deform, q)
    deform_rms = math.sqrt(np.mean(np.sum(deformation**2, axis=-1)))
    k_rigid = rms_mm * math.sqrt(rigid_share) / rigid_rms
    wobble = rng.normal(size=(n_markers, 3)) * region[:, None]
    wobble *= wobble_mm / math.sqrt(np.mean(np.sum(wobble**2, axis=-1)))
    return _Segment(
        skin=skin,
        pins=pins,
        landmarks=landmarks,
        rigid_d=rigid_d * k_rigid,
        rigid_w=rigid_w * k_rigid,
        deform=deform * (rms_mm * math.sqrt(1.0 - rigid_share) / deform_rms),
        wobble=wobble,
        pivot=pivot,
    )


def _drivers(angles: Mapping[str, np.ndarray]) -> np.ndarray:
    """(n_frames, 3) hip flexion, hip adduction and knee flexion since standing, rad."""
    return np.radians(
        np.stack([angles["hip_flexion"], angles["hip_adduction"], angles["knee_flexion"]], axis=-1)
    )


def _subject(seed: int, index: int, model: ArtefactModel) -> GaitSubject:
    rng = np.random.default_rng([seed, index, 0])
    femur = float(rng.uniform(400.0, 460.0))
    n_thigh, n_shank = _CLUSTER_SIZES[index % len(_CLUSTER_SIZES)]
    n_pins = (4, 3) if index % 2 == 0 else (3, 4)
    segments = {}
    for k, (segment, n, rms) in enumerate(
        [("R_thigh", n_thigh, model.thigh_rms_mm), ("R_shank", n_shank, model.shank_rms_mm)]
    ):
        seg_rng = np.random.default_rng([seed, index, 1 + k])
        segments[segment] = _segment(
            seg_rng,
            segment,
            n,
            n_pins[k],
            femur if segment == "R_thigh" else 0.93 * femur,
            float(seg_rng.uniform(*rms)),
            float(rng.uniform(*model.rigid_share)),
            model.wobble_mm,
        )
    return GaitSubject(
        name=f"subj{index + 1:02d}",
        femur_mm=femur,
        tibia_mm=0.93 * femur,
        speed_mm_s=float(rng.uniform(1150.0, 1450.0)),
        stride_s=float(rng.uniform(1.0, 1.15)),
        wobble_hz=float(rng.uniform(*model.wobble_hz)),
        segments=segments,
    )


def _bone_poses(
    subject: GaitSubject, angles: Mapping[str, np.ndarray], hip: np.ndarray
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each bone's (R, t), bone coordinates -> lab, from the joint angles and the HJC's path."""
    R_thigh = (_rot(1, -angles["hip_flexion"]) @ _rot(0, angles["hip_adduction"])) @ _rot(
        2, angles["hip_rotation"]
    )
    R_knee = (_rot(1, angles["knee_flexion"]) @ _rot(0, angles["knee_adduction"])) @ _rot(
        2, angles["knee_rotation"]
    )
    R_shank = R_thigh @ R_knee
    knee = hip + np.einsum("fij,j->fi", R_thigh, subject.segments["R_thigh"].landmarks["KJC"])
    return {"R_thigh": (R_thigh, hip), "R_shank": (R_shank, knee)}


def _record(
    subject: GaitSubject,
    name: str,
    angles: dict[str, np.ndarray],
    hip: np.ndarray,
    rate: float,
    stride_s: float,
    model: ArtefactModel,
    rng: np.random.Generator,
    heel_strikes: np.ndarray,
    landmarks: bool,
) -> GaitTrial:
    """Place every marker in the lab; the artefact at the trial's angles since standing."""
    poses = _bone_poses(subject, angles, hip)
    n_frames = len(hip)
    q = _drivers(angles)
    t = np.arange(n_frames) / rate
    since = t[:, None] - heel_strikes[None, :]  # (n_frames, n_strikes)
    ring = np.where(
        since >= 0.0,
        np.exp(-np.clip(since, 0.0, None) / model.wobble_decay_s)
        * np.sin(2 * np.pi * subject.wobble_hz * since),
        0.0,
    ).sum(axis=1)
    labels: list[str] = []
    columns: list[np.ndarray] = []
    for segment in SEGMENTS:
        seg = subject.segments[segment]
        R, origin = poses[segment]
        d = np.einsum("ij,fj->fi", seg.rigid_d, q)
        w = np.einsum("ij,fj->fi", seg.rigid_w, q)
        moved = np.einsum("fij,nj->fni", _rotvec_matrix(w), seg.skin - seg.pivot) + seg.pivot
        u = moved + d[:, None, :] - seg.skin  # the rigid component (exact rotation)
        u = u + np.einsum("nij,fj->fni", seg.deform, q) + ring[:, None, None] * seg.wobble
        local = seg.skin + model.scale * u
        skin = origin[:, None, :] + np.einsum("fij,fnj->fni", R, local)
        if model.noise_mm > 0:
            skin = skin + rng.normal(0.0, model.noise_mm / math.sqrt(3.0), size=skin.shape)
        pins = origin[:, None, :] + np.einsum("fij,nj->fni", R, seg.pins)
        skin_labels, pin_labels = subject.labels(segment)
        labels += skin_labels + pin_labels
        columns += [skin, pins]
    if landmarks:
        seen: set[str] = set()
        for segment in SEGMENTS:
            R, origin = poses[segment]
            for label, p in subject.segments[segment].landmarks.items():
                if label not in seen:
                    seen.add(label)
                    labels.append(label)
                    columns.append((origin + R @ p)[:, None, :])
    trial = Trial(labels=tuple(labels), points=np.concatenate(columns, axis=1), rate=rate)
    return GaitTrial(name=name, trial=trial, poses=poses, angles=angles, stride_s=stride_s)


def _walk(
    subject: GaitSubject, seed: int, k: int, duration_s: float, rate: float, model: ArtefactModel
) -> GaitTrial:
    """Walking trial k (1-based) of a subject: a few strides along +X from a random phase."""
    rng = np.random.default_rng([seed, int(subject.name[4:]), 100 + k])
    stride = subject.stride_s * float(rng.uniform(0.97, 1.03))
    speed = subject.speed_mm_s * float(rng.uniform(0.97, 1.03))
    t = np.arange(round(duration_s * rate)) / rate
    phase0 = float(rng.uniform(0.0, 1.0))
    phase = phase0 + t / stride
    angles = gait_angles(phase)
    angles["hip_flexion"] = angles["hip_flexion"] + float(rng.normal(0.0, 1.5))
    angles["knee_flexion"] = angles["knee_flexion"] * float(rng.uniform(0.95, 1.05))
    height = subject.femur_mm + subject.tibia_mm + 80.0
    w = 2 * np.pi * phase
    hip = np.stack(
        [
            -1500.0 + speed * t + 15.0 * np.sin(2 * w),
            -85.0 + 20.0 * np.sin(w - 0.5),
            height - 25.0 + 18.0 * np.cos(2 * w - 0.6),
        ],
        axis=-1,
    )
    strikes = (np.arange(math.ceil(phase[-1]) + 1) - phase0) * stride
    return _record(subject, f"walk{k:02d}", angles, hip, rate, stride, model, rng, strikes, False)


def _static(subject: GaitSubject, seed: int, rate: float, model: ArtefactModel) -> GaitTrial:
    """The standing static: 1 s, hip and knee at 0 (the bone frames' posture), still."""
    rng = np.random.default_rng([seed, int(subject.name[4:]), 99])
    n = round(rate)
    angles = {k: np.zeros(n) for k in gait_angles(np.zeros(1))}
    height = subject.femur_mm + subject.tibia_mm + 80.0
    hip = np.broadcast_to(np.array([0.0, -85.0, height]), (n, 3)).copy()
    no_wobble = np.array([-1.0e9])  # no heel strike
    return _record(subject, "static", angles, hip, rate, 0.0, model, rng, no_wobble, True)


def simulate_gait_set(
    *,
    n_subjects: int = 3,
    n_trials: int = 2,
    duration_s: float = 3.0,
    rate: float = 100.0,
    seed: int = 20,
    model: ArtefactModel | None = None,
) -> GaitSet:
    """Simulate a set of walking trials of a right leg with bone pins (nothing is written).

    Parameters
    ----------
    n_subjects : how many subjects; their cluster sizes (thigh, shank) cycle through (4, 6),
        (8, 4), (12, 5), (6, 8), (10, 12), (5, 7).
    n_trials : walking trials per subject (each also has a static).
    duration_s : each walking trial's duration, s (about 2.7 strides in 3 s).
    rate : frame rate, Hz.
    seed : the set's seed.
    model : the artefact's magnitudes; None is ``ArtefactModel()``, ``ArtefactModel(scale=0,
        noise_mm=0)`` gives rigid clusters.

    Returns
    -------
    GaitSet

    Examples
    --------
    >>> gait = simulate_gait_set(n_subjects=1, n_trials=1, duration_s=1.0)
    >>> static, walk = gait.trials["subj01"]
    >>> walk.trial.labels[:5], walk.trial.n_frames, static.trial.labels[-3:]
    (('THIGH1', 'THIGH2', 'THIGH3', 'THIGH4', 'THIGH_PIN1'), 100, ('MM', 'TT', 'HF'))
    """
    if n_subjects < 1 or n_trials < 1 or duration_s <= 0 or rate <= 0:
        raise ValueError(
            "expected n_subjects >= 1, n_trials >= 1, duration_s > 0 and rate > 0, found "
            f"{n_subjects}, {n_trials}, {duration_s} and {rate}"
        )
    model = ArtefactModel() if model is None else model
    subjects = [_subject(seed, k, model) for k in range(n_subjects)]
    trials = {
        s.name: [_static(s, seed, rate, model)]
        + [_walk(s, seed, k, duration_s, rate, model) for k in range(1, n_trials + 1)]
        for s in subjects
    }
    return GaitSet(subjects=subjects, trials=trials, seed=seed, model=model)


def _segments_toml(subject: GaitSubject) -> str:
    """The segments TOML of one subject's trials: clusters, landmarks, pins, frames, the knee."""

    def names(labels: Sequence[str]) -> str:
        return "[" + ", ".join(f'"{x}"' for x in labels) + "]"

    lines = [
        f"# {subject.name} of the gait STA test bed (tcpe simulate --gait): a right leg.",
        "# in its folder: tcpe batch . --segments segments.toml --static static.c3d",
    ]
    for segment in SEGMENTS:
        skin, pins = subject.labels(segment)
        lines += [
            "",
            f"[segment.{segment}]",
            f"markers = {names(skin)}",
            f"landmarks = {names(LANDMARKS[segment])}",
            f"reference = {names(pins)}  # the bone pins: the truth",
            "",
            f"[segment.{segment}.frame]  # Cappozzo et al. 1995",
        ]
        lines += [f'{key} = "{value}"' for key, value in _FRAMES[segment].items()]
    lines += ["", "[joint.knee]", 'proximal = "R_thigh"', 'distal = "R_shank"', ""]
    return "\n".join(lines)


def write_gait_set(folder: str | Path, gait: GaitSet | None = None, **options) -> list[Path]:
    """Write a gait set: per subject a folder of C3D trials, its static and its segments TOML.

    Parameters
    ----------
    folder : where to write (made if missing); files of the same names are replaced.
    gait : the set; None simulates one with ``options`` (:func:`simulate_gait_set`'s).

    Returns
    -------
    list of Path
        ``FOLDER/subjNN/static.c3d``, ``walkNN.c3d`` and ``segments.toml`` of each subject, and
        ``FOLDER/gait-set.json`` (the set's seed, subjects, clusters and the artefact's model).

    Raises
    ------
    OutputError
        ``folder`` is a file or cannot be made, or a file cannot be written.

    Examples
    --------
    >>> import tempfile
    >>> out = tempfile.TemporaryDirectory()
    >>> paths = write_gait_set(out.name, n_subjects=1, n_trials=1, duration_s=1.0)
    >>> [p.relative_to(out.name).as_posix() for p in paths]
    ['subj01/static.c3d', 'subj01/walk01.c3d', 'subj01/segments.toml', 'gait-set.json']
    >>> out.cleanup()
    """
    from .io import write_c3d

    gait = simulate_gait_set(**options) if gait is None else gait
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise OutputError(f"{folder}: expected a folder for the gait trials, found a file")
    paths: list[Path] = []
    manifest: dict = {
        "about": "tcpe simulate --gait: walking trials of a right leg with bone pins",
        "seed": gait.seed,
        "model": {k: v for k, v in vars(gait.model).items()},
        "subjects": {},
    }
    for subject in gait.subjects:
        where = folder / subject.name
        try:
            where.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{where}: cannot make the folder: {exc.strerror or exc}") from exc
        for item in gait.trials[subject.name]:
            path = where / f"{item.name}.c3d"
            write_c3d(item.trial, path)
            paths.append(path)
        toml = where / "segments.toml"
        write_text_atomic(toml, _segments_toml(subject))
        paths.append(toml)
        manifest["subjects"][subject.name] = {
            "clusters": {s: len(subject.segments[s].skin) for s in SEGMENTS},
            "pins": {s: len(subject.segments[s].pins) for s in SEGMENTS},
            "femur_mm": round(subject.femur_mm, 3),
            "tibia_mm": round(subject.tibia_mm, 3),
            "trials": {
                t.name: {"frames": t.trial.n_frames, "stride_s": round(t.stride_s, 4)}
                for t in gait.trials[subject.name]
            },
        }
    path = folder / "gait-set.json"
    write_text_atomic(path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    paths.append(path)
    return paths


def artefact_in_bone_frame(
    trial: Trial, static: Trial, markers: Sequence[str], pins: Sequence[str]
) -> np.ndarray:
    """Each skin marker's displacement from its static position in the bone's frame, mm.

    The bone's pose in each frame is the rigid-body fit of its pins to their static mean (the
    truth of ``tcpe run``); the displacement is ``R^T (x - t) - X``, with ``X`` the marker's
    static mean, as Cereatti et al.'s STA definition reads it in the bone's frame.

    Parameters
    ----------
    trial, static : a motion trial and the subject's static (labels as written).
    markers, pins : the cluster's and the pins' labels.

    Returns
    -------
    (n_frames, n_markers, 3) ndarray, mm, bone (static) coordinates.
    """

    def cols(t: Trial, labels: Sequence[str]) -> np.ndarray:
        return t.points[:, [t.labels.index(x) for x in labels]]

    X_pins = np.nanmean(cols(static, pins), axis=0)
    X = np.nanmean(cols(static, markers), axis=0)
    x_pins = cols(trial, pins)
    R = rigid_body(x_pins, X_pins)["R"]
    t = x_pins.mean(axis=1) - np.einsum("fij,j->fi", R, X_pins.mean(axis=0))
    x = cols(trial, markers)
    return np.einsum("fji,fnj->fni", R, x - t[:, None, :]) - X


def artefact_magnitudes(gait: GaitSet) -> dict[str, dict[str, float]]:
    """The artefact of a set as the pins see it, per segment and pooled: what CITED_RANGES bound.

    Measured from the trials' markers alone (the pins' rigid fit is the bone), over every
    walking trial of every subject.

    Returns
    -------
    dict: segment -> ``rms_mm`` (RMS of the displacement's length over markers and frames),
    ``peak_mm`` (its largest), ``rotation_peak_deg`` (the cluster's largest rigid rotation over
    the bone: the rigid-body fit of the displaced cluster to its static shape),
    ``rigid_share`` (the energy of the cluster's rigid motion, the Procrustes fit's
    displacement, over the artefact's: Grimpampi et al. 2014's split), ``dominant_hz`` (the
    peak of the displacement's power spectrum, DC left out), ``dominant_harmonic`` (it over
    the stride frequency), ``low_share`` (the power below 6 Hz), ``proximal_rms_mm`` and
    ``distal_rms_mm`` (markers above and below the segment's middle); and ``"pooled"`` ->
    ``rigid_share`` over both.

    Examples
    --------
    >>> gait = simulate_gait_set(n_subjects=1, n_trials=1, duration_s=2.0)
    >>> m = artefact_magnitudes(gait)
    >>> m["R_thigh"]["rms_mm"] > m["R_shank"]["rms_mm"]
    True
    """
    out: dict[str, dict[str, float]] = {}
    energy = {"rigid": 0.0, "all": 0.0}
    for segment in SEGMENTS:
        sq, rigid_sq, peak, rot_peak = [], 0.0, 0.0, 0.0
        power: list[tuple[np.ndarray, np.ndarray, float]] = []
        proximal, distal = [], []
        for subject in gait.subjects:
            static, *walks = gait.trials[subject.name]
            markers, pins = subject.labels(segment)
            X = np.nanmean(
                static.trial.points[:, [static.trial.labels.index(m) for m in markers]], 0
            )
            upper = X[:, 2] > np.median(X[:, 2]) if len(X) > 1 else np.ones(len(X), bool)
            for walk in walks:
                u = artefact_in_bone_frame(walk.trial, static.trial, markers, pins)
                fit = rigid_body(X + u, X)["R"]
                c = X.mean(axis=0)
                moved = np.einsum("fij,nj->fni", fit, X - c) + (X + u).mean(axis=1)[:, None]
                rigid = moved - X
                length2 = np.sum(u**2, axis=-1)
                sq.append(length2.ravel())
                rigid_sq += float(np.sum(rigid**2))
                peak = max(peak, float(np.sqrt(length2.max())))
                cos = np.clip((np.trace(fit, axis1=1, axis2=2) - 1) / 2, -1.0, 1.0)
                rot_peak = max(rot_peak, float(np.degrees(np.arccos(cos)).max()))
                spec = np.abs(np.fft.rfft(u - u.mean(axis=0), axis=0)) ** 2
                freqs = np.fft.rfftfreq(len(u), 1.0 / walk.trial.rate)
                power.append((freqs, spec.sum(axis=(1, 2)), 1.0 / walk.stride_s))
                proximal.append(length2[:, upper].ravel())
                distal.append(length2[:, ~upper].ravel())
        all_sq = np.concatenate(sq)
        energy["rigid"] += rigid_sq
        energy["all"] += float(all_sq.sum())
        dominant = [f[1:][np.argmax(p[1:])] for f, p, _ in power]
        low = sum(float(p[f < 6.0].sum()) for f, p, _ in power)
        total = sum(float(p.sum()) for _, p, _ in power)
        out[segment] = {
            "rms_mm": float(np.sqrt(all_sq.mean())),
            "peak_mm": peak,
            "rotation_peak_deg": rot_peak,
            "rigid_share": rigid_sq / float(all_sq.sum()),
            "dominant_hz": float(np.median(dominant)),
            "dominant_harmonic": float(
                np.median([d / fs for d, (_, _, fs) in zip(dominant, power, strict=True)])
            ),
            "low_share": low / total,
            "proximal_rms_mm": float(np.sqrt(np.concatenate(proximal).mean())),
            "distal_rms_mm": float(np.sqrt(np.concatenate(distal).mean())),
        }
    out["pooled"] = {"rigid_share": energy["rigid"] / energy["all"]}
    return out
