"""What a run is asked to do: :class:`Settings`, built once from Python values, and its defaults.

Both doors build their settings here and only here: the Python API passes its arguments as they
are, the command line first turns its options' text into the same values (``--segment
thigh=LF01,LF02`` into ``segments={"thigh": "LF01,LF02"}``). A marker selection is a list of
labels and 0-based indices, or the selection text the command line takes (``"markers5-11"``,
``"LTHI,LKNE"``), parsed here into :class:`Markers` before any trial is seen; what does not fit
a trial is found when the settings are resolved against it (:func:`~.selection.select`). Every
default is written once, in :mod:`.defaults`.
"""

from __future__ import annotations

import numbers
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..engine import EngineSettings
from ..engine.cluster import METHODS
from ..errors import Parameter, SelectionError, SettingsError, mention
from ..kinematics.frames import (
    JCS_SEQUENCE,
    FrameSpec,
    frame_from_table,
    parse_frame,
    parse_side,
)
from ..kinematics.joints import DEFAULT_SEQUENCE, check_sequence
from .defaults import (
    AXIS,
    DEFAULT_REFERENCE,
    DEFORMABLE_STRAIN,
    MIN_GROUP,
    POSE_FALLBACK,
    POSE_METHOD,
    SEGMENT_AXIS,
    THRESHOLD,
)

__all__ = [
    "CLUSTER_SEGMENT",
    "DEFAULTS",
    "DEFAULT_REFERENCE",
    "JOINT_POSE",
    "NAME",
    "PAPER_REFERENCE",
    "POSE_METHODS",
    "Axis",
    "Joint",
    "Markers",
    "Segment",
    "Settings",
    "check_name",
    "parse_frame_range",
]

#: The default cluster (every marker not in the reference) is refused above this many markers.
MAX_DEFAULT_CLUSTER = 20
#: The name of the one segment of a run without segments (its markers are ``cluster``'s).
CLUSTER_SEGMENT = "cluster"
#: The estimates a pose may be reconstructed with (``pose_method``): every one but the truth.
POSE_METHODS = tuple(m for m in METHODS if m != "true")
#: The pose method that takes, frame by frame, the pair of two adjacent segments' estimates
#: that agree best at their joint (beyond the paper: :func:`~.bodies.segment_poses`).
JOINT_POSE = "joint"
#: The lab axes by name.
LAB_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}

_RANGE = re.compile(r"^markers(\d+)(?:-(\d+))?$")  # not 'Marker1': that is a common label
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VECTOR = re.compile(rf"^\s*({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*$")
_NUMBERS = re.compile(rf"^\s*{_NUMBER}\s*(?:,\s*{_NUMBER}\s*)*$")
_FRAME_RANGE = re.compile(r"^\s*([-+]?\d+)?\s*:\s*([-+]?\d+)?\s*$")

#: What a selection may be given as: selection text, or a list of labels and 0-based indices.
MarkerSelection = str | Sequence[str | int]


@dataclass(frozen=True)
class Markers:
    """A marker selection as given, before any trial is seen.

    Attributes
    ----------
    tokens : what was given, in order: a label (str), or the 0-based indices of a position
        range with how it was written (``('markers5-7', (4, 5, 6))``; ``''`` for an index of a
        list), for messages in the form the caller used.
    text : the selection as selection text, as the outputs record it.

    Examples
    --------
    >>> from tcpe_cli.pipeline.settings import Markers
    >>> Markers.of("markers2-3,RTOE").items
    (1, 2, 'RTOE')
    >>> Markers.of([4, "LKNE"]).text
    'markers5,LKNE'
    """

    tokens: tuple[str | tuple[str, tuple[int, ...]], ...]
    text: str

    @property
    def items(self) -> tuple[str | int, ...]:
        """Labels (str) and 0-based marker indices (int), in the order given."""
        out: list[str | int] = []
        for token in self.tokens:
            out.extend([token] if isinstance(token, str) else token[1])
        return tuple(out)

    @classmethod
    def of(cls, value: MarkerSelection | Markers, parameter: Parameter | None = None) -> Markers:
        """A selection from its text or from a list of labels and 0-based indices.

        Raises
        ------
        SelectionError : an empty name, a range that runs backwards, a negative index.
        TypeError : an item that is neither a label nor an index.
        """
        if isinstance(value, Markers):
            return value
        if isinstance(value, str):
            return cls._parse(value, parameter)
        if isinstance(value, np.ndarray):
            value = value.tolist()
        tokens: list[str | tuple[str, tuple[int, ...]]] = []
        for item in value:
            if isinstance(item, numbers.Integral) and not isinstance(item, bool):
                if int(item) < 0:
                    raise SelectionError(
                        f"index {int(item)} is negative: indices are 0-based", parameter
                    )
                tokens.append(("", (int(item),)))
            elif isinstance(item, str):
                tokens.append(item)
            else:
                where = "" if parameter is None else f"{parameter.render()}: "
                raise TypeError(
                    f"{where}a selection is a string or a list of labels or 0-based "
                    f"indices, got an item {item!r}"
                )
        text = ",".join(t if isinstance(t, str) else f"markers{t[1][0] + 1}" for t in tokens)
        return cls(tuple(tokens), text)

    @classmethod
    def _parse(cls, text: str, parameter: Parameter | None) -> Markers:
        words = [t.strip() for t in text.split(",")]
        if not text.strip() or any(not t for t in words):
            raise SelectionError(f"empty marker name in '{text}'", parameter)
        tokens: list[str | tuple[str, tuple[int, ...]]] = []
        for word in words:
            m = _RANGE.match(word)
            if m is None:
                tokens.append(word)
                continue
            first = int(m.group(1))
            last = int(m.group(2)) if m.group(2) else first
            if first > last:
                raise SelectionError(
                    f"'{word}' runs backwards: write markers{last}-{first}", parameter
                )
            tokens.append((word, tuple(range(first - 1, last))))
        return cls(tuple(tokens), text)

    def __add__(self, other: Markers) -> Markers:
        return Markers(self.tokens + other.tokens, f"{self.text},{other.text}")


#: The paper's rigid reference, markers 1-4: the default ``reference``, used only where it is
#: rigid. A reference passed, even ``"markers1-4"``, is the caller's choice (a new object).
PAPER_REFERENCE = Markers.of(DEFAULT_REFERENCE)


@dataclass(frozen=True)
class Axis:
    """The axis angles are measured about, as given: a lab vector or two markers.

    Attributes
    ----------
    vector : (3,) unit vector, or None for two markers.
    markers : the two markers (first -> second), or None for a vector.
    text : the axis as the outputs record it ('markers1-2', 'y', '0,1,0').
    numbers : the text is a list of numbers that is no vector ('1,2'): unless both are labels of
        the trial, it is refused when resolved.
    """

    vector: tuple[float, float, float] | None
    markers: Markers | None
    text: str
    numbers: bool = False

    @classmethod
    def of(cls, value: str | Sequence[Any] | Axis, parameter: Parameter | None = None) -> Axis:
        """An axis from a lab axis name, a vector (text or three numbers) or two markers.

        Examples
        --------
        >>> from tcpe_cli.pipeline.settings import Axis
        >>> Axis.of("0, 3, 4").vector, Axis.of([0.0, 1.0, 0.0]).text
        ((0.0, 0.6, 0.8), '0.0,1.0,0.0')
        >>> Axis.of(["AXIS1", "AXIS2"]).markers.items
        ('AXIS1', 'AXIS2')
        """
        parameter = parameter or Parameter("axis")
        if isinstance(value, Axis):
            return value
        if isinstance(value, str):
            key = value.strip().lower()
            if key in LAB_AXES:
                return cls(LAB_AXES[key], None, value)
            m = _VECTOR.match(value)
            if m:
                return cls(_unit([float(g) for g in m.groups()], value, parameter), None, value)
            return cls(None, Markers.of(value, parameter), value, bool(_NUMBERS.match(value)))
        items = list(np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
        reals = [isinstance(v, numbers.Real) and not isinstance(v, bool) for v in items]
        if len(items) == 3 and all(reals) and any(isinstance(v, float) for v in items):
            text = ",".join(repr(float(v)) for v in items)
            return cls(_unit([float(v) for v in items], text, parameter), None, text)
        markers = Markers.of(items, parameter)
        return cls(None, markers, markers.text)


def _unit(v: list[float], text: str, parameter: Parameter) -> tuple[float, float, float]:
    vector = np.array(v)
    norm = np.linalg.norm(vector)
    if not np.isfinite(norm) or norm == 0:
        raise SelectionError(f"the vector '{text}' has no direction", parameter)
    x, y, z = (float(c) for c in vector / norm)
    return x, y, z


@dataclass(frozen=True)
class Segment:
    """One body segment: its cluster, its landmarks and its rigid truth markers.

    Attributes
    ----------
    name : the segment's name ('thigh'); the one segment of a run without segments is
        :data:`CLUSTER_SEGMENT`.
    markers : its cluster's markers; None (the one-segment form only) means every marker not in
        the reference.
    landmarks : points rigidly attached to the bone (epicondyles, malleoli), of the static's
        labels (of the trial's without a static); they need not be in the motion trial.
    reference : the segment's rigid truth markers (bone pins); None for none.
    """

    name: str
    markers: Markers | None
    landmarks: Markers | None = None
    reference: Markers | None = None

    def parameter(self, what: str) -> Parameter:
        """How the Python API names this segment's 'markers', 'landmarks' or 'reference'."""
        if self.name == CLUSTER_SEGMENT:
            return Parameter({"markers": "cluster", "landmarks": "landmarks"}.get(what, what))
        return Parameter("segments", self.name, what)


@dataclass(frozen=True)
class Joint:
    """A joint: the rotation of the distal segment relative to the proximal one,
    R_joint = R_proximal^T R_distal, and its angles in ``sequence`` (intrinsic, as scipy names
    them; :func:`~tcpe_cli.kinematics.joints.cardan_angles`)."""

    name: str
    proximal: str
    distal: str
    sequence: str = DEFAULT_SEQUENCE


#: A segment's or a joint's name: ASCII letters, digits, '_' and '-' (what TOML writes as a bare
#: key). A name is part of file names (``<stem>-fig-<segment>-angles.png``) and of the tables'
#: and the exported C3D's and TRC's labels, so no path ('../x', 'a/b'), space or dot gets in.
NAME = re.compile(r"[A-Za-z0-9_-]+")


def check_name(name: object, kind: str, parameter: str) -> str:
    """A segment's or a joint's name, checked against :data:`NAME`.

    Parameters
    ----------
    name : the name given.
    kind : 'segment' or 'joint', for the message.
    parameter : the Python parameter it was given in ('segments', 'joints').

    Raises
    ------
    SettingsError : a name that is not a string of :data:`NAME`'s characters, naming the
        characters it holds that are not.

    Examples
    --------
    >>> from tcpe_cli.pipeline.settings import check_name
    >>> check_name("left_thigh-2", "segment", "segments")
    'left_thigh-2'
    >>> check_name("../../evil", "segment", "segments")
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SettingsError: segments['../../evil']: a segment's name is ASCII letters, digits, '_' and '-' only (it names files and columns), not '.', '/'
    """
    if isinstance(name, str) and NAME.fullmatch(name):
        return name
    allowed = "ASCII letters, digits, '_' and '-' only (it names files and columns)"
    if not isinstance(name, str):
        raise SettingsError(f"a {kind}'s name is a string of {allowed}, got {name!r}", parameter)
    if not name:
        raise SettingsError(f"a {kind}'s name is {allowed}, got ''", parameter)
    others = ", ".join(repr(c) for c in sorted(set(name)) if not NAME.fullmatch(c))
    raise SettingsError(f"a {kind}'s name is {allowed}, not {others}", Parameter(parameter, name))


@dataclass(frozen=True)
class Settings:
    """What a run is asked to do; the same for every trial of a batch.

    Built from Python values (the Python API passes its arguments, the command line what it
    parsed from its options); each field takes what the Python API's parameter of the same name
    takes, and holds it normalized.

    Attributes
    ----------
    axis : :class:`Axis`: two markers, a lab axis 'x', 'y', 'z' or a vector; None (given) means
        markers 1-2, or :data:`SEGMENT_AXIS` with segments.
    reference : :class:`Markers`, the rigid reference markers, or None for no ground truth
        (``"none"`` too). The default, :data:`PAPER_REFERENCE`, is used only where it is rigid
        (a reference passed is only warned about: :func:`~.diagnostics.reference_rigidity`).
        With segments, each segment's own (the top-level one must be left out or None).
    cluster : :class:`Markers`, the cluster; None means every marker not in the reference.
    ref_frame : a file frame number; None means the first frame in which every selected marker
        is visible.
    threshold, min_group : the filter's settings (sec. 2.3).
    deformable_strain : a frame is deformable where ||E||_HD exceeds this.
    segments : the body segments, each analysed alone with these settings: given as a mapping
        name -> markers, or name -> {'markers', 'landmarks', 'reference'}; empty means the one
        segment :data:`CLUSTER_SEGMENT` of ``cluster`` and ``reference``. A segment's or a
        joint's name is ASCII letters, digits, '_' and '-' (:data:`NAME`): it names files.
    landmarks : given as segment -> markers (``'cluster'`` without segments), added to each
        segment's own; held as the landmarks of the one-segment form (None with segments, whose
        landmarks are in ``segments``).
    joints : given as name -> 'PROXIMAL:DISTAL[:SEQUENCE]' or (proximal, distal[, sequence]).
    pose_method : the estimate that reconstructs landmarks and markers.
    frames : segment -> its anatomical frame, built from its landmarks in the reference
        configuration (:class:`~tcpe_cli.kinematics.frames.FrameSpec`, or its text
        ``'origin=P;y=P,Q;yz=P,Q'``, or its TOML table); it moves with each method's pose.
    sides : segment -> 'left' or 'right' (otherwise read from its name, ``L_``, ``R_``...), for
        the clinical signs of the angles of a joint between two frames.
    pose_fallback : where the pose method has no estimate, take a segment's pose frame by
        frame from the next estimate that has one (the TCPE estimates, then RB: see
        :func:`~tcpe_cli.pipeline.bodies.fallback_chain`); False keeps the gaps.
    static_frames : the static's frames to average, (first, last) file frame numbers, both
        included, either None where open (``"A:B"`` too); None for all.

    Examples
    --------
    >>> from tcpe_cli.pipeline.settings import Settings
    >>> s = Settings(segments={"thigh": ["LF01", "LF02", "LF03"]}, joints={}, min_group=1)
    >>> s.segments[0].markers.items, s.axis.text, s.reference
    (('LF01', 'LF02', 'LF03'), 'y', None)
    """

    axis: Axis = None  # type: ignore[assignment]  # None: the default, set in __post_init__
    reference: Markers | None = PAPER_REFERENCE
    cluster: Markers | None = None
    ref_frame: int | None = None
    threshold: float = THRESHOLD
    min_group: int = MIN_GROUP
    deformable_strain: float = DEFORMABLE_STRAIN
    segments: tuple[Segment, ...] = ()
    landmarks: Markers | None = None
    joints: tuple[Joint, ...] = ()
    pose_method: str = POSE_METHOD
    static_frames: tuple[int | None, int | None] | None = None
    pose_fallback: bool = POSE_FALLBACK
    frames: Mapping[str, FrameSpec] = field(default_factory=dict)
    sides: Mapping[str, str] = field(default_factory=dict)
    #: Whether the caller chose the reference (:attr:`reference_given`), set in __post_init__.
    _given_reference: bool = field(default=False, init=False, repr=False, compare=False)
    #: Whether the caller chose the axis (else it is the default of the segments' form).
    _given_axis: bool = field(default=False, init=False, repr=False, compare=False)

    if TYPE_CHECKING:
        # What the generated __init__ takes: the values as given, before __post_init__
        # normalizes them into the fields' types (the defaults are the fields').
        def __init__(
            self,
            axis: str | Sequence[Any] | Axis | None = ...,
            reference: MarkerSelection | Markers | None = ...,
            cluster: MarkerSelection | Markers | None = ...,
            ref_frame: int | None = ...,
            threshold: float = ...,
            min_group: int = ...,
            deformable_strain: float = ...,
            segments: Mapping[str, Any] | Sequence[Segment] | None = ...,
            landmarks: Mapping[str, MarkerSelection | Markers]
            | MarkerSelection
            | Markers
            | None = ...,
            joints: Mapping[str, str | Sequence[str]] | Sequence[Joint] | None = ...,
            pose_method: str = ...,
            static_frames: str | Sequence[int | None] | None = ...,
            pose_fallback: bool = ...,
            frames: Mapping[str, str | Mapping[str, str] | FrameSpec] | None = ...,
            sides: Mapping[str, str] | None = ...,
        ) -> None: ...

    def __post_init__(self) -> None:
        put = object.__setattr__
        segments = _segments(self.segments)
        reference: Any = self.reference
        if isinstance(reference, str) and reference.strip().lower() == "none":
            reference = None
        given = reference is not PAPER_REFERENCE
        if segments:
            if reference is not None and given:
                raise SettingsError(
                    "with segments, each segment's truth markers are its own: give them as "
                    "segments[NAME]['reference']",
                    Parameter("reference"),
                )
            reference, given = None, False
        elif reference is not None:
            reference = Markers.of(reference, Parameter("reference"))
        put(self, "reference", reference)
        put(self, "_given_reference", given)
        if self.cluster is not None:
            put(self, "cluster", Markers.of(self.cluster, Parameter("cluster")))
        segments, landmarks = _landmarks(segments, self.landmarks)
        put(self, "segments", segments)
        put(self, "landmarks", landmarks)
        frames = {name: _frame(spec, name) for name, spec in dict(self.frames or {}).items()}
        put(self, "frames", frames)
        put(self, "sides", {name: _side(v, name) for name, v in dict(self.sides or {}).items()})
        put(self, "joints", _joints(self.joints, frames))
        put(self, "_given_axis", self.axis is not None)
        axis = self.axis if self.axis is not None else (SEGMENT_AXIS if segments else AXIS)
        put(self, "axis", Axis.of(axis))
        if self.static_frames is not None:
            put(self, "static_frames", _frames(self.static_frames))
        self._check()

    @property
    def reference_given(self) -> bool:
        """Whether the caller chose the reference (not the default; with segments, False)."""
        return self._given_reference

    def engine(self) -> EngineSettings:
        return EngineSettings(threshold=self.threshold, min_group=self.min_group)

    def _check(self) -> None:
        if not 0 <= self.threshold <= 1:
            raise SettingsError(
                f"must be between 0 and 1, got {self.threshold}", Parameter("threshold")
            )
        if self.min_group < 1:
            raise SettingsError(f"must be at least 1, got {self.min_group}", Parameter("min_group"))
        if not self.deformable_strain >= 0:
            raise SettingsError(
                f"must be 0 or more, got {self.deformable_strain}", Parameter("deformable_strain")
            )
        if self.pose_method not in (*POSE_METHODS, JOINT_POSE):
            raise SettingsError(
                f"one of {', '.join(POSE_METHODS)} or {JOINT_POSE}, got '{self.pose_method}'",
                Parameter("pose_method"),
            )
        if self.pose_method == JOINT_POSE and not self.joints:
            raise SettingsError(
                f"joint chooses between two segments' estimates at their joint: give "
                f"{mention('joints')}",
                Parameter("pose_method"),
            )
        if self.segments and self.cluster is not None:
            raise SettingsError(
                "the cluster is the one-segment form of segments: give either, not both",
                Parameter("cluster"),
            )
        for k, joint in enumerate(self.joints):
            where = Parameter("joints", joint.name)
            if any(j.name == joint.name for j in self.joints[:k]):
                raise SettingsError("is given twice", where)
            if joint.proximal == joint.distal:
                raise SettingsError(
                    f"a joint is between two segments, got {joint.proximal} twice", where
                )
            check_sequence(joint.sequence, where)

    def with_segments(self, segments: Sequence[Segment], **changes: Any) -> Settings:
        """These settings with other segments (a file's: the STA data-sharing format), and
        other fields given as ``changes`` (joints, frames, sides); an axis the caller did not
        choose is the default of segments (:data:`SEGMENT_AXIS`)."""
        axis: Any = self.axis if self._given_axis else None  # None: the default, again
        # the default reference is known by identity, which an unpickled copy (a batch
        # worker's) has lost: say it again
        reference: Any = self.reference if self._given_reference else PAPER_REFERENCE
        return replace(self, segments=tuple(segments), axis=axis, reference=reference, **changes)

    def check_joint_segments(self) -> None:
        """Every joint's two segments are segments of these settings. Checked once the
        segments are a trial's (:func:`~tcpe_cli.pipeline.analysis.prepare_segments`: an STA
        file's trial adds its own to those given) and, for a batch of files that add none,
        before the batch.

        Raises
        ------
        SettingsError : naming the joint and the segments there are.
        """
        names = [segment.name for segment in self.segment_list()]
        for joint in self.joints:
            for end in (joint.proximal, joint.distal):
                if end not in names:
                    raise SettingsError(
                        f"no segment '{end}' (segments: {', '.join(names)}); a joint is "
                        "PROXIMAL:DISTAL of two segments",
                        Parameter("joints", joint.name),
                    )

    def segment_list(self) -> tuple[Segment, ...]:
        """The segments to analyse: ``segments``, or the one segment of ``cluster``."""
        if self.segments:
            return self.segments
        return (Segment(CLUSTER_SEGMENT, self.cluster, self.landmarks, self.reference),)

    @property
    def static_frames_text(self) -> str | None:
        """The static's frames as the outputs record them ('A:B'), or None for all."""
        if self.static_frames is None:
            return None
        first, last = self.static_frames
        return f"{'' if first is None else first}:{'' if last is None else last}"

    def record(self) -> dict[str, Any]:
        """The settings as a pooled report records them: selections as selection text."""

        def text(markers: Markers | None) -> str | None:
            return None if markers is None else markers.text

        return {
            "axis": self.axis.text,
            "reference": text(self.reference),
            "cluster": text(self.cluster),
            "ref_frame": self.ref_frame,
            "threshold": self.threshold,
            "min_group": self.min_group,
            "deformable_strain": self.deformable_strain,
            "reference_given": self.reference_given,
            "segments": [
                {
                    "name": s.name,
                    "markers": text(s.markers),
                    "landmarks": text(s.landmarks),
                    "reference": text(s.reference),
                }
                for s in self.segments
            ],
            "landmarks": text(self.landmarks),
            "joints": [
                {"name": j.name, "proximal": j.proximal, "distal": j.distal, "sequence": j.sequence}
                for j in self.joints
            ],
            "pose_method": self.pose_method,
            "pose_fallback": self.pose_fallback,
            "static_frames": self.static_frames_text,
            **({"frames": {k: f.text for k, f in self.frames.items()}} if self.frames else {}),
            **({"sides": dict(self.sides)} if self.sides else {}),
        }


def _segments(value: Any) -> tuple[Segment, ...]:
    """Segments from a mapping name -> markers or -> {'markers', 'landmarks', 'reference'}, or
    from Segment objects."""
    if not value:
        return ()
    if isinstance(value, Mapping):
        entries = list(value.items())
    else:
        entries = [(s.name, s) for s in value]
    out: list[Segment] = []
    for name, spec in entries:
        check_name(name, "segment", "segments")
        if any(s.name == name for s in out):
            raise SettingsError("is given twice", Parameter("segments", name))
        if isinstance(spec, Segment):
            markers, landmarks, reference = spec.markers, spec.landmarks, spec.reference
        elif isinstance(spec, Mapping):
            unknown = set(spec) - {"markers", "landmarks", "reference"}
            if unknown or spec.get("markers") is None:
                raise SettingsError(
                    "a selection of markers, or a mapping of 'markers' (required), 'landmarks' "
                    "and 'reference'" + (f", not {', '.join(sorted(unknown))}" if unknown else ""),
                    Parameter("segments", name),
                )
            markers, landmarks, reference = (
                spec.get(k) for k in ("markers", "landmarks", "reference")
            )
        else:
            markers, landmarks, reference = spec, None, None
        if markers is None:
            raise SettingsError("name its markers", Parameter("segments", name))

        given = {"markers": markers, "landmarks": landmarks, "reference": reference}
        out.append(
            Segment(
                name,
                *(
                    None if v is None else Markers.of(v, Parameter("segments", name, what))
                    for what, v in given.items()
                ),
            )
        )
    return tuple(out)


def _landmarks(
    segments: tuple[Segment, ...], value: Any
) -> tuple[tuple[Segment, ...], Markers | None]:
    """Landmarks given as segment -> markers added to each segment's own; the one-segment
    form's landmarks (given for 'cluster', or as markers alone) apart."""
    if value is None:
        return segments, None
    if isinstance(value, Markers):
        return segments, value
    if not isinstance(value, Mapping):
        if segments:
            raise SettingsError(
                "with segments, a landmark names its segment: {SEGMENT: markers}",
                Parameter("landmarks"),
            )
        return segments, Markers.of(value, Parameter("landmarks"))
    names = [s.name for s in segments] or [CLUSTER_SEGMENT]
    extra: dict[str, Markers] = {}
    for name, markers in value.items():
        if name not in names:
            hint = (
                ""
                if segments
                else (f": without segments the one segment is named '{CLUSTER_SEGMENT}'")
            )
            raise SettingsError(
                f"no segment '{name}' (segments: {', '.join(names)}){hint}",
                Parameter("landmarks", name),
            )
        extra[name] = Markers.of(markers, Parameter("landmarks", name))
    if not segments:
        return segments, extra.get(CLUSTER_SEGMENT)
    out = []
    for s in segments:
        if s.name in extra:
            own = s.landmarks
            s = Segment(
                s.name,
                s.markers,
                extra[s.name] if own is None else own + extra[s.name],
                s.reference,
            )
        out.append(s)
    return tuple(out), None


def _frame(spec: Any, segment: str) -> FrameSpec:
    """A segment's frame from its text, its TOML table or a FrameSpec."""
    if isinstance(spec, FrameSpec):
        return spec
    parameter = Parameter("frames", segment)
    if isinstance(spec, str):
        return parse_frame(spec, parameter)
    return frame_from_table(spec, parameter)


def _side(value: Any, segment: str) -> str:
    return parse_side(value, Parameter("sides", segment))


def _joints(value: Any, frames: Mapping[str, FrameSpec] | None = None) -> tuple[Joint, ...]:
    """Joints from a mapping name -> 'PROXIMAL:DISTAL[:SEQUENCE]' or (proximal, distal[,
    sequence]), or from Joint objects. Without a sequence, a joint between two segments with
    anatomical frames takes ZXY (:data:`~tcpe_cli.kinematics.frames.JCS_SEQUENCE`, Grood &
    Suntay's joint coordinate system with ISB axes), any other :data:`DEFAULT_SEQUENCE`."""
    if not value:
        return ()
    framed = set(frames or {})
    if not isinstance(value, Mapping):
        joints = tuple(value)
        for joint in joints:
            check_name(joint.name, "joint", "joints")
        return joints
    out = []
    for name, spec in value.items():
        check_name(name, "joint", "joints")
        parts = spec.split(":") if isinstance(spec, str) else list(spec)
        if len(parts) not in (2, 3) or not all(parts[:2]):
            raise SettingsError(
                f"'PROXIMAL:DISTAL[:SEQUENCE]' or (proximal, distal[, sequence]), got {spec!r}",
                Parameter("joints", name),
            )
        if len(parts) == 3 and parts[2]:
            sequence = parts[2]
        elif {parts[0], parts[1]} <= framed:
            sequence = JCS_SEQUENCE
        else:
            sequence = DEFAULT_SEQUENCE
        out.append(Joint(name, parts[0], parts[1], sequence))
    return tuple(out)


def _frames(value: Any) -> tuple[int | None, int | None]:
    """The static's frames from 'A:B' or (A, B)."""
    if isinstance(value, str):
        frames = parse_frame_range(value)
        return frames.start, frames.stop
    first, last = value
    if first is not None and last is not None and first > last:
        raise SettingsError(
            f"({first}, {last}) runs backwards: write ({last}, {first})", Parameter("static_frames")
        )
    return first, last


def parse_frame_range(text: str, parameter: Parameter | None = None) -> slice:
    """A frame range 'A:B' of file frame numbers, both ends included ('A:' and ':B' open).

    Returns
    -------
    slice(A, B) of file frame numbers, either end None where open; B is included, as a lab's
    frame ranges are (not a Python slice's half-open one).

    Raises
    ------
    SettingsError : not two integers around a colon, or B before A.

    Examples
    --------
    >>> from tcpe_cli.pipeline.settings import parse_frame_range
    >>> parse_frame_range("100:250"), parse_frame_range("100:"), parse_frame_range(":250")
    (slice(100, 250, None), slice(100, None, None), slice(None, 250, None))
    >>> parse_frame_range("250:100")
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SettingsError: static_frames=: '250:100' runs backwards: write 100:250
    """
    parameter = parameter or Parameter("static_frames")
    m = _FRAME_RANGE.match(text)
    if m is None:
        raise SettingsError(
            f"expected a range of file frame numbers A:B (A: or :B open), got '{text}'", parameter
        )
    first, last = (int(g) if g is not None else None for g in m.groups())
    if first is not None and last is not None and first > last:
        raise SettingsError(f"'{text}' runs backwards: write {last}:{first}", parameter)
    return slice(first, last)


#: The default settings.
DEFAULTS = Settings()
