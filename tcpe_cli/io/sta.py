"""Read the soft-tissue-artefact (STA) data-sharing format: skin markers with their bone's pose.

The format is the one proposed by Cereatti et al. (2017) for sharing recordings with a bone
truth (bone pins, intracortical pins, fluoroscopy or CT registration): a MATLAB v5 file, or the
same tree as XML, holding one struct::

    <struct>                       MAT: the variable named after the file's stem
                                   XML: the root element (``<data>`` in the published files)
      info.<field>                 free text: sampling_frequency ("120 Hz", "240",
                                   "60 Hz downsample to 30Hz"), the reference data's source...
      subjNN.info.<field>          the subject (ref_code, mass, stature, sex...)
      subjNN.trialNN.<segment>     one struct per segment (pelvis, R_thigh, L_shank...):
        mrk.<name>                 N x 3, mm, a skin marker IN THE SEGMENT'S ANATOMICAL FRAME,
                                   NaN where missing (a segment may have none: often the pelvis)
        gRa                        N x 9, the anatomical frame's orientation in the lab, one
                                   ROW-MAJOR rotation matrix a frame: R = gRa[i].reshape(3, 3)
        gta                        N x 3, mm, the frame's origin in the lab:
                                   lab = R @ local + gta[i]
        ALs.<name>                 (3,), mm, an anatomical landmark in the anatomical frame
        warning                    optional free text from the data's provider ("none": none)

:func:`read_sta` gives every trial, :func:`read_sta_trial` one, as lab-frame trajectories in a
:class:`~tcpe_cli.trial.Trial`: each segment's markers, its landmarks (the bone's own,
``R @ AL + t`` in every frame) and four points fixed in its anatomical frame (the bone's pose as
points), all NaN in the frames where the pose is missing. :func:`read_sta_layout` gives what the
file holds (subjects, trials, segments, names, frames, the rate as written) without a rate.

The XML files published by the format's authors (the STAOpenData ``dataSample_*.xml``) are read
as they are laid out: one element per struct field, subjects before the top ``<info>``, every
numeric array as a MATLAB matrix literal, ``[a b c;d e f]`` (columns apart by spaces or commas,
rows by semicolons, ``NaN`` for a missing value; an AL as the column ``[x;y;z]``), every other
leaf as text. No schema of the tree was found published beyond these sample files: the reader
takes an element with children as a struct and a leaf as text, read as numbers only where the
layout above expects numbers. Nothing else of the file is assumed.

The rate is the caller's, or the first number of ``info.sampling_frequency`` (the top
``info``, then the subject's) with a warning quoting the text: it is free text, and
"60 Hz downsample to 30Hz" reads 60 (:func:`sta_rate`).

References
----------
.. [1] Cereatti A, Bonci T, Akbarshahi M, et al. Standardization proposal of soft tissue
   artefact description for data sharing in human motion measurements. J Biomech 62 (2017)
   5-13. doi:10.1016/j.jbiomech.2017.02.004
.. [2] scipy.io.loadmat (``squeeze_me=True, struct_as_record=False``: a 1 x 1 struct as an
   object with its fields in the file's order), SciPy reference guide.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TypeAlias
from xml.etree import ElementTree

import numpy as np

from ..errors import InputFileError, Parameter, SettingsError
from ..trial import Trial
from .common import STA_SUFFIXES, check_input_file, notice, unique_labels

__all__ = [
    "BONE_POINTS",
    "STA_SUFFIXES",
    "StaLayout",
    "StaSegment",
    "StaSegmentLayout",
    "StaTrial",
    "StaTrialLayout",
    "read_sta",
    "read_sta_layout",
    "read_sta_trial",
    "sta_rate",
]


#: The four points fixed in every segment's anatomical frame that stand for the bone's pose,
#: by the suffix of their label (``R_thigh.bone_o``), mm, local coordinates.
BONE_POINTS: dict[str, tuple[float, float, float]] = {
    "bone_o": (0.0, 0.0, 0.0),
    "bone_x": (100.0, 0.0, 0.0),
    "bone_y": (0.0, 100.0, 0.0),
    "bone_z": (0.0, 0.0, 100.0),
}

#: How far a frame's R may be from a rotation, max |R R^T - I|, before the file is refused:
#: the published poses are orthonormal to 1e-12; a transposed or scaled matrix is far beyond.
_ROTATION_TOLERANCE = 1e-2

_SUBJECT = re.compile(r"subj\d+$", re.IGNORECASE)
_TRIAL = re.compile(r"trial\d+$", re.IGNORECASE)
# A number in free text, and an optional unit after it ("120 Hz", "1.2 kHz", "240").
_NUMBER = re.compile(r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)(?:\s*(kHz|Hz))?", re.IGNORECASE)

# The tree of the file: a struct is a dict (fields in the file's order); a leaf is text (XML,
# MAT char arrays) or an ndarray (MAT numbers).
Node: TypeAlias = "dict[str, Node] | str | np.ndarray"


@dataclass(frozen=True, eq=False)
class _Keyed:
    """A trial of a subject: ``key``, 'subj01.trial01', is how the readers and ``--trial``
    name it."""

    subject: str
    name: str

    @property
    def key(self) -> str:
        """'subj01.trial01', as :func:`read_sta_trial` and ``--trial`` take it."""
        return f"{self.subject}.{self.name}"


@dataclass(frozen=True)
class StaSegment:
    """One segment of a trial read from the format: what its labels in the Trial are.

    Attributes
    ----------
    name : str, the segment as the file names it ('R_thigh').
    markers : tuple of str, the labels of its skin markers in the trial, '<segment>.<marker>'
        ('R_thigh.M01'), in the file's order; empty for a segment with a pose but no markers.
    landmarks : tuple of str, the labels of its anatomical landmarks, '<segment>.<landmark>'
        ('R_thigh.HJC'): the bone's own landmark in every frame.
    bone : tuple of str, the labels of the 4 points fixed in its anatomical frame at local
        (0, 0, 0), (100, 0, 0), (0, 100, 0), (0, 0, 100) mm (:data:`BONE_POINTS`):
        '<segment>.bone_o', '.bone_x', '.bone_y', '.bone_z'.
    warning : str or None, the file's own ``warning`` text for the segment ("none" is None).
    """

    name: str
    markers: tuple[str, ...]
    landmarks: tuple[str, ...]
    bone: tuple[str, ...]
    warning: str | None = None


@dataclass(frozen=True, eq=False)
class StaTrial(_Keyed):
    """One trial of a file in the format.

    Attributes
    ----------
    subject : str, the subject's field ('subj01').
    name : str, the trial's field ('trial01').
    trial : Trial, lab-frame trajectories, mm, of each segment's markers, then its landmarks,
        then its 4 bone points (:class:`StaSegment` gives the labels), segment after segment;
        NaN where the pose or the marker is missing. ``first_frame`` is 1, ``source`` the file,
        ``warnings`` what the reader noticed (the rate read from free text, skipped segments).
    segments : tuple of StaSegment, the segments with a pose (gRa, gta), in the file's order.
    """

    trial: Trial
    segments: tuple[StaSegment, ...]


@dataclass(frozen=True)
class StaSegmentLayout:
    """One segment of a trial as the file holds it (:func:`read_sta_layout`).

    Attributes
    ----------
    name : str, the segment's field ('R_thigh').
    markers : tuple of str, its markers' names in the file ('M01'), in the file's order.
    landmarks : tuple of str, its landmarks' names in the file ('HJC').
    has_pose : bool, whether it has gRa and gta (a segment without is skipped by the readers).
    warning : str or None, the file's own ``warning`` text ("none" is None).
    """

    name: str
    markers: tuple[str, ...]
    landmarks: tuple[str, ...]
    has_pose: bool
    warning: str | None = None


@dataclass(frozen=True)
class StaTrialLayout(_Keyed):
    """One trial as the file holds it: its subject, name, frames and segments."""

    n_frames: int
    segments: tuple[StaSegmentLayout, ...]


@dataclass(frozen=True)
class StaLayout:
    """What a file in the format holds, read without a rate (``tcpe info``).

    Attributes
    ----------
    path : Path, the file.
    form : str, 'MAT' or 'XML'.
    struct : str, the struct's name (the MAT variable, the XML root element).
    info : dict, the top ``info`` fields as text, in the file's order.
    subject_info : dict, subject -> its ``info`` fields as text.
    trials : tuple of StaTrialLayout, every trial, subject by subject, in the file's order.
    rate_text : str or None, the ``sampling_frequency`` field as written (top info, then the
        first subject's), None if the file has none.
    rate_field : str or None, where it is: 'info.sampling_frequency',
        'subj01.info.sampling_frequency'.
    """

    path: Path
    form: str
    struct: str
    info: dict[str, str]
    subject_info: dict[str, dict[str, str]]
    trials: tuple[StaTrialLayout, ...]
    rate_text: str | None
    rate_field: str | None = None

    @property
    def keys(self) -> tuple[str, ...]:
        """Every trial's key, 'subj01.trial01', in the file's order."""
        return tuple(trial.key for trial in self.trials)


# ----------------------------------------------------------------------------------------- rate


def sta_rate(text: object) -> float | None:
    """The rate, Hz, that a ``sampling_frequency`` field gives: its first number.

    The field is free text. Its first number is taken (times 1000 if written in kHz), as the
    issue that added the format asks; "60 Hz downsample to 30Hz" reads 60, so the readers warn
    with the text quoted (and the other numbers it names). A number stored as a number is
    itself.

    Parameters
    ----------
    text : the field: text, or a number.

    Returns
    -------
    float or None
        The rate, Hz; None if the field holds no positive number.

    Examples
    --------
    >>> from tcpe_cli.io.sta import sta_rate
    >>> sta_rate("120 Hz"), sta_rate("240"), sta_rate("60 Hz downsample to 30Hz")
    (120.0, 240.0, 60.0)
    >>> sta_rate("1.2 kHz"), sta_rate(100.0), sta_rate("unknown"), sta_rate("0 Hz")
    (1200.0, 100.0, None, None)
    """
    if isinstance(text, np.ndarray) and text.dtype.kind in "iuf" and text.size == 1:
        text = float(text.reshape(()))
    if isinstance(text, int | float | np.integer | np.floating):
        value = float(text)
        return value if math.isfinite(value) and value > 0 else None
    if not isinstance(text, str):
        return None
    match = _NUMBER.search(text)
    if match is None:
        return None
    number = float(match.group(1))
    if (match.group(2) or "").lower() == "khz":
        number *= 1000.0
    return number if math.isfinite(number) and number > 0 else None


def _rate_note(text: str, field: str, rate: float) -> str:
    """The warning for a rate read from free text, quoting it and the other numbers it names."""
    numbers = [m.group(0).strip() for m in _NUMBER.finditer(text)]
    others = f" (its first number; it also names {', '.join(numbers[1:])})" if numbers[1:] else ""
    return (
        f"rate {rate:g} Hz read from the free text of {field}, {text!r}{others}: "
        "give the rate (--rate, or rate= in Python) if that is not the trial's"
    )


# ----------------------------------------------------------------------------------- file trees


def _load_mat(path: Path) -> tuple[str, dict[str, Node]]:
    """The MAT file's struct (its name, its tree): the variable named after the stem, or the
    file's only struct variable."""
    import scipy.io
    from scipy.io.matlab import MatReadError

    try:
        contents = scipy.io.loadmat(
            str(path), squeeze_me=True, struct_as_record=False, chars_as_strings=True
        )
    except NotImplementedError as exc:  # scipy's word for v7.3 files
        raise InputFileError(
            "a MATLAB v7.3 (HDF5) file: expected a MATLAB v5 file (save it with -v7)", path
        ) from exc
    except (MatReadError, ValueError, TypeError, OSError) as exc:  # a truncated file, text...
        raise InputFileError(
            f"expected a MATLAB v5 file, found what scipy reads as: {exc}", path
        ) from None
    variables = {name: value for name, value in contents.items() if not name.startswith("__")}
    if path.stem in variables:
        name = path.stem
    else:
        structs = [n for n, v in variables.items() if _is_mat_struct(v)]
        if len(structs) != 1:
            found = ", ".join(variables) or "no variables"
            raise InputFileError(
                f"expected one struct named after the file, {path.stem!r}, found {found}", path
            )
        name = structs[0]
    value = variables[name]
    if not _is_mat_struct(value):
        raise InputFileError(
            f"expected the variable {name!r} to be a struct, found {_kind(value)}", path
        )
    tree = _mat_node(value, name, path)
    assert isinstance(tree, dict)
    return name, tree


def _is_mat_struct(value: object) -> bool:
    return hasattr(value, "_fieldnames")


def _kind(value: object) -> str:
    """What a value is, for messages: 'text', 'a struct', 'a 4 x 3 float64 array'..."""
    if isinstance(value, str):
        return f"text {value[:40]!r}"
    if isinstance(value, dict):
        return "a struct"
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            return f"a {' x '.join(map(str, value.shape))} cell or struct array"
        return f"a {' x '.join(map(str, value.shape)) or 'scalar'} {value.dtype} array"
    return type(value).__name__


def _mat_node(value: object, where: str, path: Path) -> Node:
    """loadmat's value as the tree: a struct as a dict, text as str, numbers as an ndarray."""
    if _is_mat_struct(value):
        return {
            field: _mat_node(getattr(value, field), f"{where}.{field}", path)
            for field in value._fieldnames  # type: ignore[attr-defined]
        }
    if isinstance(value, str):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "US":
            return " ".join(str(v) for v in value.ravel())
        if value.dtype == object:
            raise InputFileError(
                f"{where}: expected a 1 x 1 struct, text or numbers, found {_kind(value)}", path
            )
        return value
    if isinstance(value, int | float | bool | np.number | np.bool_):
        return np.asarray(value, dtype=np.float64)
    raise InputFileError(f"{where}: expected a struct, text or numbers, found {_kind(value)}", path)


def _load_xml(path: Path) -> tuple[str, dict[str, Node]]:
    """The XML file's tree: the root element, an element with children a struct, a leaf text."""
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        raise InputFileError(f"expected XML, found: {exc}", path, line) from None
    except OSError as exc:
        raise InputFileError(f"cannot read the file: {exc.strerror or exc}", path) from exc
    if len(root) == 0:
        raise InputFileError(
            f"expected a root element holding subjNN elements, found an empty <{root.tag}>", path
        )
    tree = _xml_node(root, root.tag, path)
    assert isinstance(tree, dict)
    return root.tag, tree


def _xml_node(element: ElementTree.Element, where: str, path: Path) -> Node:
    if len(element) == 0:
        return (element.text or "").strip()
    node: dict[str, Node] = {}
    for child in element:
        if child.tag in node:
            raise InputFileError(f"{where}: the field <{child.tag}> appears twice", path)
        node[child.tag] = _xml_node(child, f"{where}.{child.tag}", path)
    return node


def _numbers(node: Node, where: str, path: Path) -> np.ndarray:
    """A leaf as a float64 array: an ndarray as it is, text as a MATLAB matrix literal
    (``[a b c;d e f]``: rows apart by semicolons or line breaks, columns by spaces or commas)."""
    if isinstance(node, dict):
        raise InputFileError(f"{where}: expected numbers, found a struct", path)
    if isinstance(node, np.ndarray):
        if node.dtype.kind not in "iufb":
            raise InputFileError(f"{where}: expected numbers, found {_kind(node)}", path)
        return node.astype(np.float64)
    body = node.strip().removeprefix("[").removesuffix("]").strip()
    if not body:
        return np.zeros((0,))
    rows = [row for row in re.split(r"[;\n]", body) if row.strip()]
    cells = body.replace(";", " ").replace(",", " ").split()
    try:
        values = np.array(cells, dtype=np.float64)
    except ValueError:
        shown = node if len(node) <= 40 else node[:37] + "..."
        raise InputFileError(f"{where}: expected numbers, found {shown!r}", path) from None
    if values.size % len(rows):
        raise InputFileError(
            f"{where}: expected rows of equal length, found {values.size} numbers in "
            f"{len(rows)} rows",
            path,
        )
    return values.reshape(len(rows), -1)


def _text(node: Node) -> str:
    """A leaf as the text a person reads: text as written, a number as ``%g``."""
    if isinstance(node, str):
        return node
    if isinstance(node, dict):
        return "{" + ", ".join(node) + "}"
    if node.size == 1:
        return f"{float(node.reshape(())):g}"
    return " ".join(f"{v:g}" for v in node.ravel())


def _fields(node: Node | None) -> dict[str, str]:
    return {k: _text(v) for k, v in node.items()} if isinstance(node, dict) else {}


# ----------------------------------------------------------------------------- the file, checked


@dataclass(frozen=True, eq=False)
class _Segment:
    name: str
    markers: dict[str, np.ndarray]  # (n_frames, 3), local mm
    landmarks: dict[str, np.ndarray]  # (3,), local mm
    R: np.ndarray | None  # (n_frames, 3, 3); None: no pose
    t: np.ndarray | None  # (n_frames, 3), mm
    warning: str | None


@dataclass(frozen=True, eq=False)
class _Trial(_Keyed):
    n_frames: int
    segments: tuple[_Segment, ...]


@dataclass(frozen=True, eq=False)
class _File:
    path: Path
    form: str
    struct: str
    info: Node | None
    subjects: dict[str, dict[str, Node]]
    trials: tuple[_Trial, ...]


def _read(path: str | os.PathLike[str]) -> _File:
    """The file, parsed and checked; once for the trials of it a process reads one after the
    other (a batch item a trial: :func:`read_sta_layout`, then each :func:`read_sta_trial`),
    again where it changed."""
    path = check_input_file(path)
    try:
        stat = path.stat()
    except OSError:  # the parse says what is wrong with it
        return _parse(path)
    return _parse_once(str(path), stat.st_mtime_ns, stat.st_size)


@lru_cache(maxsize=2)
def _parse_once(path: str, mtime_ns: int, size: int) -> _File:
    return _parse(Path(path))


def _parse(path: Path) -> _File:
    suffix = path.suffix.lower()
    if suffix == ".mat":
        struct, tree = _load_mat(path)
        form = "MAT"
    elif suffix == ".xml":
        struct, tree = _load_xml(path)
        form = "XML"
    else:
        raise InputFileError(
            f"expected a file ending in {' or '.join(STA_SUFFIXES)} (any case), found "
            f"{path.suffix or 'no suffix'!r}",
            path,
        )
    subjects: dict[str, dict[str, Node]] = {}
    for key, node in tree.items():
        if _SUBJECT.match(key):
            if not isinstance(node, dict):
                raise InputFileError(f"{key}: expected a struct, found {_kind(node)}", path)
            subjects[key] = node
    if not subjects:
        raise InputFileError(
            "expected the STA data-sharing layout (Cereatti et al. 2017): subjNN structs in "
            f"{struct}, found {', '.join(tree) or 'no fields'}",
            path,
        )
    trials = []
    for subject, node in subjects.items():
        names = [k for k in node if _TRIAL.match(k)]
        if not names:
            raise InputFileError(
                f"{subject}: expected trialNN structs, found {', '.join(node) or 'no fields'}",
                path,
            )
        trials += [_trial(subject, name, node[name], path) for name in names]
    return _File(path, form, struct, tree.get("info"), subjects, tuple(trials))


def _trial(subject: str, name: str, node: Node, path: Path) -> _Trial:
    where = f"{subject}.{name}"
    if not isinstance(node, dict):
        raise InputFileError(f"{where}: expected a struct of segments, found {_kind(node)}", path)
    segments = [
        _segment(f"{where}.{seg}", seg, value, path)
        for seg, value in node.items()
        if isinstance(value, dict)
    ]
    frames = {s.name: len(s.t) for s in segments if s.t is not None}
    if not frames:
        raise InputFileError(f"{where}: expected segments with a pose (gRa, gta), found none", path)
    if len(set(frames.values())) > 1:
        lengths = ", ".join(f"{seg} {n}" for seg, n in frames.items())
        raise InputFileError(
            f"{where}: expected segments of one length, found {lengths} frames", path
        )
    return _Trial(subject, name, next(iter(frames.values())), tuple(segments))


def _segment(where: str, name: str, node: dict[str, Node], path: Path) -> _Segment:
    R = t = None
    if "gRa" in node or "gta" in node:
        if "gRa" not in node or "gta" not in node:
            lacking = "gRa" if "gRa" not in node else "gta"
            raise InputFileError(f"{where}: expected gRa and gta, found no {lacking}", path)
        gRa = _frames_of(_numbers(node["gRa"], f"{where}.gRa", path), 9)
        gta = _frames_of(_numbers(node["gta"], f"{where}.gta", path), 3)
        if gRa.ndim != 2 or gRa.shape[1] != 9:
            raise InputFileError(
                f"{where}.gRa: expected N x 9 (a row-major rotation matrix a frame), found "
                f"{' x '.join(map(str, gRa.shape))}",
                path,
            )
        if gta.ndim != 2 or gta.shape != (len(gRa), 3):
            raise InputFileError(
                f"{where}.gta: expected {len(gRa)} x 3 (gRa's frames), found "
                f"{' x '.join(map(str, gta.shape))}",
                path,
            )
        R = gRa.reshape(-1, 3, 3)  # row-major: R[i] = gRa[i].reshape(3, 3), C order
        _check_rotations(R, f"{where}.gRa", path)
        t = gta
    markers = {}
    for marker, value in _group(node, "mrk", where, path).items():
        xyz = _frames_of(_numbers(value, f"{where}.mrk.{marker}", path), 3)
        expected = (len(R), 3) if R is not None else (xyz.shape[0], 3)
        if xyz.ndim != 2 or xyz.shape != expected:
            raise InputFileError(
                f"{where}.mrk.{marker}: expected {expected[0]} x 3 (the pose's frames), "
                f"found {' x '.join(map(str, xyz.shape))}",
                path,
            )
        markers[marker] = xyz
    landmarks = {}
    for landmark, value in _group(node, "ALs", where, path).items():
        xyz = _numbers(value, f"{where}.ALs.{landmark}", path).ravel()
        if xyz.size != 3:
            raise InputFileError(
                f"{where}.ALs.{landmark}: expected 3 coordinates, found {xyz.size}", path
            )
        landmarks[landmark] = xyz
    warning = node.get("warning")
    text = _text(warning).strip() if warning is not None else ""
    return _Segment(name, markers, landmarks, R, t, None if text.lower() in ("", "none") else text)


def _group(node: dict[str, Node], field: str, where: str, path: Path) -> dict[str, Node]:
    """A segment's ``mrk`` or ``ALs`` struct; {} if it is absent or empty (``<mrk/>``, ``[]``)."""
    value = node.get(field)
    if value is None or isinstance(value, dict):
        return value or {}
    if (isinstance(value, str) and not value.strip()) or (
        isinstance(value, np.ndarray) and value.size == 0
    ):
        return {}
    raise InputFileError(f"{where}.{field}: expected a struct, found {_kind(value)}", path)


def _frames_of(values: np.ndarray, width: int) -> np.ndarray:
    """One frame's row, squeezed by loadmat to a vector, back to a 1 x width matrix."""
    return values.reshape(1, width) if values.ndim == 1 and values.size == width else values


def _check_rotations(R: np.ndarray, where: str, path: Path) -> None:
    """Refuse a frame whose matrix is no rotation (transposed data stays a rotation: the row
    order is fixed by the format, not checked here)."""
    known = np.isfinite(R).all(axis=(-2, -1))
    if not known.any():
        return
    off = np.abs(R[known] @ np.swapaxes(R[known], -1, -2) - np.eye(3)).max(axis=(-2, -1))
    det = np.linalg.det(R[known])
    bad = (off > _ROTATION_TOLERANCE) | (det < 0)
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        frame = int(np.flatnonzero(known)[k]) + 1
        raise InputFileError(
            f"{where}: expected a rotation matrix in every frame, found frame {frame} with "
            f"max |R R^T - I| = {off[k]:.3g}, det R = {det[k]:.3g}",
            path,
        )


# ------------------------------------------------------------------------------------ the readers


def read_sta_layout(path: str | os.PathLike[str]) -> StaLayout:
    """What a file in the format holds: subjects, trials, segments, names, frames, the rate
    as written. No rate is needed; the file is checked as the readers check it.

    Parameters
    ----------
    path : a ``.mat`` (MATLAB v5) or ``.xml`` file in the layout of the module docstring.

    Returns
    -------
    StaLayout

    Raises
    ------
    InputFileError
        A file that is not in the format (see :func:`read_sta`).

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import scipy.io
    >>> from tcpe_cli.io.sta import read_sta_layout
    >>> thigh = {"mrk": {"M01": np.zeros((2, 3))}, "gRa": np.tile(np.eye(3).ravel(), (2, 1)),
    ...          "gta": np.zeros((2, 3)), "ALs": {"HJC": np.zeros(3)}}
    >>> path = Path(tempfile.mkdtemp()) / "knee.mat"
    >>> scipy.io.savemat(path, {"knee": {"info": {"sampling_frequency": "100 Hz"},
    ...                                  "subj01": {"trial01": {"R_thigh": thigh}}}})
    >>> layout = read_sta_layout(path)
    >>> layout.keys, layout.rate_text, layout.trials[0].n_frames
    (('subj01.trial01',), '100 Hz', 2)
    >>> layout.trials[0].segments[0].landmarks
    ('HJC',)
    """
    sta = _read(path)
    rate_field = _rate_field(sta, next(iter(sta.subjects)))
    return StaLayout(
        path=sta.path,
        form=sta.form,
        struct=sta.struct,
        info=_fields(sta.info),
        subject_info={s: _fields(node.get("info")) for s, node in sta.subjects.items()},
        trials=tuple(
            StaTrialLayout(
                trial.subject,
                trial.name,
                trial.n_frames,
                tuple(
                    StaSegmentLayout(
                        s.name, tuple(s.markers), tuple(s.landmarks), s.R is not None, s.warning
                    )
                    for s in trial.segments
                ),
            )
            for trial in sta.trials
        ),
        rate_text=None if rate_field is None else _text(rate_field[1]),
        rate_field=None if rate_field is None else rate_field[0],
    )


def read_sta(path: str | os.PathLike[str], *, rate: float | None = None) -> list[StaTrial]:
    """Read every trial of a file in the STA data-sharing format, in the file's order.

    Parameters
    ----------
    path : a ``.mat`` (MATLAB v5) or ``.xml`` file in the layout of the module docstring.
    rate : float, Hz, or None: the first number of ``info.sampling_frequency`` (the top info,
        then the subject's), with a warning quoting the text.

    Returns
    -------
    list of StaTrial
        One a trial; see :class:`StaTrial` for its Trial's labels and points.

    Raises
    ------
    InputFileError
        Not a MATLAB v5 or XML file; no struct named after the file (MAT); no subjNN, a subject
        without trialNN, a trial without a segment with a pose; gRa and gta that are not N x 9
        and N x 3, or one without the other; a frame's gRa that is no rotation; markers or
        segments of other lengths than the pose's; an AL that is not 3 numbers; text where
        numbers are expected; no ``rate`` given and no number in ``sampling_frequency``.
    SettingsError
        A ``rate`` that is not a positive number.

    Warns
    -----
    InputFileWarning
        The rate read from free text; a segment without a pose skipped; labels renamed (a
        marker and a landmark of one name). The same sentences are kept in ``Trial.warnings``.

    Examples
    --------
    A thigh turned 90 deg about z and moved 10 mm along x: its marker at local (1, 0, 0) mm is
    at lab (10, 1, 0); its landmark HJC at local (0, 0, 0) at the origin's place:

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import scipy.io
    >>> from tcpe_cli.io.sta import read_sta
    >>> Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> thigh = {"mrk": {"M01": [[1.0, 0, 0]]}, "gRa": Rz.reshape(1, 9),
    ...          "gta": [[10.0, 0, 0]], "ALs": {"HJC": [0.0, 0, 0]}}
    >>> path = Path(tempfile.mkdtemp()) / "knee.mat"
    >>> scipy.io.savemat(path, {"knee": {"subj01": {"trial01": {"R_thigh": thigh}}}})
    >>> (sta,) = read_sta(path, rate=100.0)
    >>> sta.key, sta.trial.labels[:2]
    ('subj01.trial01', ('R_thigh.M01', 'R_thigh.HJC'))
    >>> sta.trial.points[0, :2].tolist()
    [[10.0, 1.0, 0.0], [10.0, 0.0, 0.0]]
    """
    sta = _read(path)
    rate = _given_rate(rate)
    return [_sta_trial(sta, trial, rate) for trial in sta.trials]


def read_sta_trial(
    path: str | os.PathLike[str], key: str | None = None, *, rate: float | None = None
) -> StaTrial:
    """Read one trial of a file in the STA data-sharing format.

    Parameters
    ----------
    path : a ``.mat`` or ``.xml`` file in the layout of the module docstring.
    key : 'subj01.trial01', or None: the first subject's first trial.
    rate : float, Hz, or None (see :func:`read_sta`).

    Returns
    -------
    StaTrial

    Raises
    ------
    InputFileError
        A trial the file does not hold (the message names those it does), or what
        :func:`read_sta` raises.
    SettingsError
        A ``rate`` that is not a positive number.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import scipy.io
    >>> from tcpe_cli.io.sta import read_sta_trial
    >>> pose = {"gRa": np.eye(3).reshape(1, 9), "gta": [[0.0, 0, 0]]}
    >>> path = Path(tempfile.mkdtemp()) / "two.mat"
    >>> scipy.io.savemat(path, {"two": {"subj01": {"trial01": {"pelvis": pose}},
    ...                                 "subj02": {"trial01": {"pelvis": pose}}}})
    >>> read_sta_trial(path, "subj02.trial01", rate=100.0).key
    'subj02.trial01'
    >>> read_sta_trial(path, rate=100.0).trial.labels  # a pelvis: no markers, its bone points
    ('pelvis.bone_o', 'pelvis.bone_x', 'pelvis.bone_y', 'pelvis.bone_z')
    >>> read_sta_trial(path, "subj03.trial01", rate=100.0)
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.InputFileError: ...: no trial 'subj03.trial01': the file holds subj01.trial01, subj02.trial01
    """
    sta = _read(path)
    rate = _given_rate(rate)
    if key is None:
        return _sta_trial(sta, sta.trials[0], rate)
    for trial in sta.trials:
        if trial.key == key:
            return _sta_trial(sta, trial, rate)
    keys = ", ".join(t.key for t in sta.trials)
    raise InputFileError(f"no trial {key!r}: the file holds {keys}", sta.path)


def _given_rate(rate: float | None) -> float | None:
    if rate is None:
        return None
    try:
        value = float(rate)
    except (TypeError, ValueError):
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise SettingsError(
            f"must be a positive frame rate in Hz, got {rate!r}", Parameter("rate", value=str(rate))
        )
    return value


def _rate_field(sta: _File, subject: str) -> tuple[str, Node] | None:
    """(where, value) of the ``sampling_frequency`` field: the top info's, else the subject's."""
    for where, info in (("info", sta.info), (f"{subject}.info", sta.subjects[subject].get("info"))):
        if isinstance(info, dict):
            for field, value in info.items():
                if field.lower() == "sampling_frequency":
                    return f"{where}.{field}", value
    return None


def _sta_trial(sta: _File, trial: _Trial, rate: float | None) -> StaTrial:
    notes: list[str] = []
    path = sta.path
    if rate is None:
        found = _rate_field(sta, trial.subject)
        if found is None:
            raise InputFileError(
                "no rate: the file has no info.sampling_frequency; give it with --rate "
                "(rate= in Python)",
                path,
            )
        where, value = found
        rate = sta_rate(value)
        if rate is None:
            raise InputFileError(
                f"no rate: {where} holds no positive number, {_text(value)!r}; give it with "
                "--rate (rate= in Python)",
                path,
            )
        if isinstance(value, str):
            notice(_rate_note(value, where, rate), notes, path)
    raw: list[str] = []
    blocks: list[np.ndarray] = []
    kinds: list[tuple[str, int, int, int]] = []  # segment, markers, landmarks, bone points
    for seg in trial.segments:
        if seg.R is None or seg.t is None:
            notice(
                f"{trial.key}.{seg.name} has no pose (gRa, gta): skipped",
                notes,
                path,
            )
            continue
        known = np.isfinite(seg.R).all(axis=(-2, -1)) & np.isfinite(seg.t).all(axis=-1)
        R = np.where(known[:, None, None], seg.R, np.nan)  # a frame's pose whole or not at all
        t = np.where(known[:, None], seg.t, np.nan)
        local_markers = (
            np.stack(list(seg.markers.values()), axis=1)
            if seg.markers
            else np.zeros((trial.n_frames, 0, 3))
        )
        fixed = np.array(
            [*seg.landmarks.values(), *BONE_POINTS.values()], dtype=np.float64
        ).reshape(-1, 3)
        blocks.append(np.einsum("fij,fmj->fmi", R, local_markers) + t[:, None])  # lab = R p + t
        blocks.append(np.einsum("fij,kj->fki", R, fixed) + t[:, None])
        raw += [f"{seg.name}.{m}" for m in seg.markers]
        raw += [f"{seg.name}.{a}" for a in seg.landmarks]
        raw += [f"{seg.name}.{b}" for b in BONE_POINTS]
        kinds.append((seg.name, len(seg.markers), len(seg.landmarks), len(BONE_POINTS)))
    labels, renamed = unique_labels(raw)
    for note in renamed:
        notice(note, notes, path)
    segments = []
    start = 0
    for (name, n_markers, n_landmarks, n_bone), seg in zip(
        kinds, (s for s in trial.segments if s.R is not None), strict=True
    ):
        cut = np.cumsum([start, n_markers, n_landmarks, n_bone])
        segments.append(
            StaSegment(
                name,
                tuple(labels[cut[0] : cut[1]]),
                tuple(labels[cut[1] : cut[2]]),
                tuple(labels[cut[2] : cut[3]]),
                seg.warning,
            )
        )
        start = int(cut[3])
    points = np.concatenate(blocks, axis=1)
    return StaTrial(
        trial.subject,
        trial.name,
        Trial(tuple(labels), points, rate, 1, path, "mm", tuple(notes)),
        tuple(segments),
    )
