"""The STA-compensated C3D (``--export c3d``): the input file with its markers reconstructed.

What the export holds, from a C3D input:

- every point of the input, in the input's order and with its label as the file spells it
  (``Subject:`` prefixes, model outputs, virtual markers), its coordinates, residuals and camera
  masks unchanged, except the markers named in ``replaced``: their trajectory is the given
  reconstruction (residual 0, which the C3D guide reserves for computed points; camera masks
  cleared), a frame without an estimate a gap (coordinates 0, residual -1), never the measured
  value. A pipeline that reads the original labels runs unchanged on compensated data;
- after them, ``<label>_measured`` for each replaced marker: its measured trajectory exactly as
  the input stored it (coordinates, residuals, camera masks);
- then the landmarks (``added``) under the labels given, coded like the reconstructions;
- the analog channels, the parameters (EVENT, FORCE_PLATFORM, TRIAL, SUBJECTS...), the events
  of the header and the first frame number of the input;
- a ``TCPE`` parameter group: the settings given, ``RECONSTRUCTED`` (the labels replaced) and
  ``LANDMARKS`` (the labels added).

Units: the points are written in the input's POINT:UNITS (the given arrays are converted from
mm), so the points kept, the force platforms' CORNERS and ORIGIN (which the C3D guide gives in
POINT:UNITS) and every downstream tool's reading stay as they were. A CSV input (no source)
gets a C3D built from scratch: its markers, in mm (POINT:UNITS 'mm'), with the same
reconstructions, measured copies, landmarks and TCPE group.

The file is written by ezc3d in this process from a fresh ``ezc3d.c3d`` object (ezc3d's
``write`` extends POINT:LABELS in place by LABELS2..., so an object written twice gets its
labels twice; and a C3D input here has already been read safely by
:func:`tcpe_cli.io.read_c3d`, which parses with ezc3d in a child process). What ezc3d 1.7 gets
wrong when it rewrites a file, and what this module does about it:

- labels: more than 255 points need POINT:LABELS2 (C3D guide, "POINT:LABELS2"). ezc3d makes
  LABELS2, DESCRIPTIONS2 (and a UNITS2) itself from the full list, but writes a DESCRIPTIONS
  parameter of more than 255 entries as given, which makes a file no reader opens. Here
  LABELS holds the full list (LABELS2... removed), and DESCRIPTIONS is kept only up to 255
  points; beyond, ezc3d's blank DESCRIPTIONS and DESCRIPTIONS2 stand in for the input's.
- POINT:LABELS or ANALOG:LABELS, SCALE, OFFSET, UNITS, DESCRIPTIONS with more or fewer entries
  than there are points or channels (c3d.org's sample02 lists 75 labels for 36 points): ezc3d
  refuses the file or silently drops the parameter (and so the analog scaling). They are cut
  or padded to the count (blank labels and descriptions, scale 1, offset 0).
- the header: ezc3d writes a new one, without the input's events (words 150-234) or maximum
  interpolation gap, and with the scale factor -1 whatever POINT:SCALE says (the `c3d` reader
  refuses such a file); POINT:SCALE it copies as is, positive (integer data) for an integer
  input although it writes floats. Here POINT:SCALE is written as minus its magnitude (float
  data, the residuals' scale kept) and the header's scale factor, events and gap are written
  into ezc3d's file before it is moved into place (Intel format, which ezc3d always writes).
- ANALOG:OFFSET is never copied: ezc3d writes the analog samples as floats that read back, with
  offset 0, as the same values in physical units; the offsets become 0.
- a character parameter whose only entries are empty (SUBJECTS:NAMES ['']) is written with no
  entry; it is written as one space, which readers strip back to ''.
- ezc3d adds an empty ROTATION group to a file without rotations; it is not given the chance.
- the first frame: ezc3d counts it from 0 and writes it + 1 (a file starting at frame 0 is
  written with ``first_frame_as_zero``).

References
----------
.. [1] C3D.ORG, "The C3D File Format: A Technical User Guide", Motion Lab Systems, 2008.
"""

from __future__ import annotations

import numbers
import os
import re
import struct
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import ezc3d
import numpy as np

from ..errors import InputFileError, OutputError
from ..io.c3d_header import read_c3d_layout
from ..io.common import UNIT_TO_MM, check_writable_points, point_array, unique_labels
from ..system.files import atomic_path

__all__ = ["GROUP", "MEASURED_SUFFIX", "ParameterValue", "write_c3d_export"]

#: What ``<label>`` gets for the copy of its measured trajectory.
MEASURED_SUFFIX = "_measured"
#: The parameter group of the settings.
GROUP = "TCPE"
#: A TCPE parameter's value: text, a number, or a list of either (None: left out).
ParameterValue = str | int | float | bool | Sequence[str] | Sequence[float] | None

# C3D parameter types, as ezc3d's dictionaries give them
_CHAR, _INT, _FLOAT = -1, 2, 4
# one dimension of a C3D parameter holds at most 255 entries (a byte)
_MAX_ENTRIES = 255
_INT16 = (-32768, 32767)
_FLOAT32_EXACT = 2**24
_NAME = re.compile(r"[A-Z][A-Z0-9_]{0,126}")
# header, in bytes (C3D guide, "The header section"; ezc3d's Header::write)
_HEADER_MAX_GAP = 10
_HEADER_SCALE = 12
_HEADER_N_EVENTS = 300
_HEADER_EVENT_TIMES = 304
_HEADER_EVENT_DISPLAY = 376
_HEADER_EVENT_LABELS = 396
_MAX_HEADER_EVENTS = 18


def write_c3d_export(
    path: str | os.PathLike[str],
    *,
    source: str | os.PathLike[str] | None,
    labels: Sequence[str],
    points: np.ndarray,
    rate: float,
    first_frame: int,
    replaced: Mapping[str, np.ndarray],
    added: Mapping[str, np.ndarray],
    parameters: Mapping[str, ParameterValue],
) -> None:
    """Write the STA-compensated C3D of a trial, atomically.

    Parameters
    ----------
    path : the file to write (replaced if it exists; its folder is made if missing).
    source : the trial's C3D file, or None for a trial read from a CSV file (a C3D is then
        built from `labels` and `points`).
    labels : the trial's markers, as :func:`tcpe_cli.io.read_c3d` names them (the file's
        labels stripped, blank ones ``M012``, repeated ones ``LASI_2``).
    points : (n_frames, n_markers, 3) ndarray, mm, NaN for gaps: the trial's measured markers.
        From a source they only check that it is the trial's file (the source's own data are
        copied); without one they are the markers written.
    rate : float, Hz, POINT:RATE of a C3D built from scratch (a source keeps its own).
    first_frame : int, the file frame number of the first frame (header word 4).
    replaced : label -> (n_frames, 3) ndarray, mm: the reconstruction of each marker of
        `labels` to replace; a frame with a NaN coordinate is a gap.
    added : label -> (n_frames, 3) ndarray, mm: points to add (landmarks), NaN for gaps, under
        the labels given (prefix them with ``Subject:`` to keep the input's form); none may
        be a label of the file or of a measured copy.
    parameters : name -> value, the TCPE group's settings. Names are upper-cased and must read
        ``[A-Z][A-Z0-9_]*`` (127 characters at most); RECONSTRUCTED and LANDMARKS are taken.
        A str is CHAR (cut into 255-character entries if longer); an int INT (16 bits; FLOAT
        beyond, text beyond 2**24); a bool INT 0 or 1; a float FLOAT (C3D stores float32); a
        list of str CHAR entries, of numbers INT or FLOAT (255 entries at most); None is left
        out.

    Raises
    ------
    OutputError
        Mismatched shapes, infinite coordinates, labels that are not the trial's (or collide:
        a landmark named like a point of the file, a ``_measured`` copy that already exists),
        a source whose frames, first frame or labels are not the trial's, POINT:UNITS other than
        mm, cm or m, frame numbers beyond the header's 16 bits, a parameter that C3D cannot
        hold, or a file that cannot be written.
    InputFileError
        A source that is not a readable C3D file any more.

    Examples
    --------
    >>> import tempfile
    >>> folder = Path(tempfile.mkdtemp())
    >>> points = np.array([[[1.0, 2.0, 3.0]], [[4.0, 5.0, 6.0]]])
    >>> reconstruction = np.array([[1.5, 2.0, 3.0], [np.nan, np.nan, np.nan]])
    >>> write_c3d_export(folder / "t.tcpe.c3d", source=None, labels=["LASI"], points=points,
    ...                  rate=100.0, first_frame=7, replaced={"LASI": reconstruction},
    ...                  added={}, parameters={"pose_method": "combined", "min_group": 2})
    >>> out = ezc3d.c3d(str(folder / "t.tcpe.c3d"))
    >>> out["parameters"]["POINT"]["LABELS"]["value"]
    ['LASI', 'LASI_measured']
    >>> out["data"]["points"][:3, :, 1].T.tolist()  # frame 8: a gap, and the measured value
    [[nan, nan, nan], [4.0, 5.0, 6.0]]
    >>> out["parameters"]["TCPE"]["POSE_METHOD"]["value"], out["header"]["points"]["first_frame"]
    (['combined'], 6)
    """
    path = Path(path)
    labels = [str(label) for label in labels]
    points = point_array(points, labels, path)
    n_frames = points.shape[0]
    if n_frames == 0:
        raise OutputError(f"{path}: expected at least one frame, found none")
    check_writable_points(points, path)
    first_frame = int(first_frame)
    last_frame = first_frame + n_frames - 1
    if first_frame < 0 or last_frame > 0xFFFF:
        raise OutputError(
            f"{path}: the C3D header holds frame numbers 0 to 65535, the trial runs from frame "
            f"{first_frame} to {last_frame}"
        )
    rate = float(rate)
    if not (np.isfinite(rate) and rate > 0):
        raise OutputError(f"{path}: expected a positive frame rate in Hz, found {rate!r}")
    replaced = _trajectories(replaced, n_frames, "replaced", path)
    added = _trajectories(added, n_frames, "added", path)
    not_markers = [label for label in replaced if label not in labels]
    if not_markers:
        raise OutputError(
            f"{path}: expected replaced markers among the trial's labels, found "
            + ", ".join(map(repr, not_markers))
        )
    tcpe = _tcpe_group(parameters, list(replaced), list(added), path)

    if source is None:
        c3d = ezc3d.c3d()
        base = _Points.from_arrays(labels, points, rate, c3d)
        scale = -1.0
        events = None
    else:
        source = Path(source)
        c3d = _read_source(source, n_frames, first_frame)
        base = _Points.from_source(c3d, labels, source)
        scale = _point_scale(c3d)
        events = _header_events(c3d)
        _fit_analog_parameters(c3d)
    base.extend(labels, replaced, added, path)
    base.store(c3d, scale)
    if "ROTATION" not in c3d["parameters"] and c3d["data"]["rotations"].size == 0:
        del c3d["data"]["rotations"]  # or ezc3d adds an empty ROTATION group
    if GROUP in c3d["parameters"]:
        del c3d["parameters"][GROUP]
    c3d["parameters"][GROUP] = tcpe
    _keep_blank_texts(c3d)
    c3d["header"]["points"]["first_frame"] = max(first_frame - 1, 0)  # ezc3d counts from 0
    max_gap = int(c3d.c3d_swig.header().nbMaxInterpGap()) if source is not None else None

    with atomic_path(path, suffix=".c3d") as tmp:
        try:
            c3d.write(os.fspath(tmp), first_frame_as_zero=first_frame == 0)
        except (RuntimeError, ValueError, TypeError) as exc:
            raise OutputError(f"{path}: ezc3d could not write the file: {exc}") from exc
        _patch_header(tmp, scale, events, max_gap, path)


class _Points:
    """The points of the export as ezc3d takes them, with the trial's name for each."""

    def __init__(
        self,
        names: list[str],
        trial_labels: Sequence[str],
        xyz: np.ndarray,
        residuals: np.ndarray,
        masks: np.ndarray,
        descriptions: list[str],
        factor: float,
    ) -> None:
        self.names = names  # as the file spells them
        self.index = {label: i for i, label in enumerate(trial_labels)}
        self.xyz = xyz  # (3, n_points, n_frames), the file's units
        self.residuals = residuals  # (n_points, n_frames)
        self.masks = masks  # (7, n_points, n_frames) bool
        self.descriptions = descriptions
        self.factor = factor  # mm per unit of the file

    @classmethod
    def from_arrays(cls, labels, points, rate, c3d) -> _Points:
        """A CSV trial's markers, in mm, into a new ezc3d object."""
        c3d["parameters"]["POINT"]["RATE"]["value"] = [rate]
        c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
        gap = np.isnan(points).any(axis=-1).T
        xyz = np.where(gap, 0.0, points.transpose(2, 1, 0))
        n_points, n_frames = gap.shape
        return cls(
            list(labels),
            list(labels),
            xyz,
            np.where(gap, -1.0, 0.0),
            np.zeros((7, n_points, n_frames), dtype=bool),
            [""] * n_points,
            1.0,
        )

    @classmethod
    def from_source(cls, c3d, labels: list[str], source: Path) -> _Points:
        """The source's points as ezc3d read them, named as the trial names them."""
        point = c3d["parameters"]["POINT"]
        xyz = np.array(c3d["data"]["points"][:3], dtype=np.float64)
        n_points, n_frames = xyz.shape[1:]
        names = _fit(_joined(point, "LABELS"), n_points, "")
        trial_labels, _ = unique_labels(names)
        unknown = [label for label in labels if label not in set(trial_labels)]
        if unknown:
            raise OutputError(
                f"{source}: expected the trial's markers among the file's points, "
                "found no " + ", ".join(map(repr, unknown[:5]))
            )
        units = point["UNITS"]["value"] if "UNITS" in point else []
        unit = str(units[0]).strip().lower() if len(units) else ""
        if unit and unit not in UNIT_TO_MM:
            raise OutputError(f"{source}: expected POINT:UNITS 'mm', 'cm' or 'm', found {unit!r}")
        meta = c3d["data"]["meta_points"]
        residuals = np.array(meta["residuals"][0], dtype=np.float64)
        masks = np.array(meta["camera_masks"], dtype=bool)
        if masks.shape != (7, n_points, n_frames):
            masks = np.zeros((7, n_points, n_frames), dtype=bool)
        descriptions = _fit(_joined(point, "DESCRIPTIONS"), n_points, "")
        factor = UNIT_TO_MM[unit] if unit else 1.0  # blank: mm, as read_c3d reads it
        return cls(names, trial_labels, xyz, residuals, masks, descriptions, factor)

    def extend(self, labels, replaced, added, path: Path) -> None:
        """Replace the reconstructed markers, then append their measured copies and the
        landmarks."""
        ordered = [label for label in labels if label in replaced]  # the file's order
        copies = [self.index[label] for label in ordered]
        new_names = [label + MEASURED_SUFFIX for label in ordered] + list(added)
        taken = {name.strip() for name in self.names} | set(self.index)
        clashes = [
            name for k, name in enumerate(new_names) if name in taken or name in new_names[:k]
        ]
        if clashes:
            raise OutputError(
                f"{path}: expected new labels, found {', '.join(map(repr, clashes))} already in "
                "the file (a landmark named like a marker of the trial belongs in the replaced "
                "markers)"
            )
        n_frames = self.xyz.shape[2]
        n_added = len(added)
        self.xyz = np.concatenate(
            [self.xyz, self.xyz[:, copies], np.zeros((3, n_added, n_frames))], axis=1
        )
        self.residuals = np.concatenate(
            [self.residuals, self.residuals[copies], np.zeros((n_added, n_frames))]
        )
        self.masks = np.concatenate(
            [self.masks, self.masks[:, copies], np.zeros((7, n_added, n_frames), dtype=bool)],
            axis=1,
        )
        self.descriptions += ["measured, before TCPE"] * len(copies) + [
            "landmark reconstructed by TCPE"
        ] * n_added
        first_added = len(self.names) + len(copies)
        self.names += new_names
        targets = [(self.index[label], xyz) for label, xyz in replaced.items()]
        targets += [(first_added + k, xyz) for k, xyz in enumerate(added.values())]
        for i, trajectory in targets:
            gap = np.isnan(trajectory).any(axis=-1)
            self.xyz[:, i] = np.where(gap, 0.0, trajectory.T / self.factor)
            self.residuals[i] = np.where(gap, -1.0, 0.0)  # 0: a computed point
            self.masks[:, i] = False
        if len(self.names) > 0xFFFF:
            raise OutputError(
                f"{path}: the C3D header holds at most 65535 points, the export "
                f"has {len(self.names)}"
            )

    def store(self, c3d, scale: float) -> None:
        """Put the points into the ezc3d object: data, LABELS, DESCRIPTIONS, SCALE."""
        point = c3d["parameters"]["POINT"]
        for stem in ("LABELS", "DESCRIPTIONS", "UNITS"):  # ezc3d makes LABELS2... itself
            for name in [key for key in point if re.fullmatch(rf"{stem}\d+", key)]:
                del point[name]
        # a new list: ezc3d extends it in place
        point["LABELS"] = _entry(_CHAR, list(self.names), _description(point, "LABELS"))
        if len(self.names) <= _MAX_ENTRIES:
            point["DESCRIPTIONS"] = _entry(
                _CHAR, list(self.descriptions), _description(point, "DESCRIPTIONS")
            )
        elif "DESCRIPTIONS" in point:
            del point["DESCRIPTIONS"]  # ezc3d writes DESCRIPTIONS and DESCRIPTIONS2, blank
        point["SCALE"] = _entry(_FLOAT, np.array([scale]), _description(point, "SCALE"))
        n_points, n_frames = self.residuals.shape
        data = np.ones((4, n_points, n_frames))
        data[:3] = self.xyz
        c3d["data"]["points"] = data
        c3d["data"]["meta_points"] = {
            "residuals": self.residuals[np.newaxis],
            "camera_masks": self.masks,
        }


def _read_source(source: Path, n_frames: int, first_frame: int):
    """The source, parsed by ezc3d, after checking it is the trial's file."""
    layout = read_c3d_layout(source)
    if (layout.n_frames, layout.first_frame) != (n_frames, first_frame):
        raise OutputError(
            f"{source}: expected the trial's file, {n_frames} frames from frame {first_frame}; "
            f"the file holds {layout.n_frames} frames from frame {layout.first_frame}"
        )
    try:
        c3d = ezc3d.c3d(os.fspath(source))
    except (RuntimeError, ValueError, OSError) as exc:
        raise InputFileError(f"ezc3d could not read the file: {exc}", source) from exc
    if c3d["data"]["points"].shape[2] != n_frames:
        raise InputFileError(
            f"expected {n_frames} frames as the file declares, ezc3d read "
            f"{c3d['data']['points'].shape[2]}",
            source,
        )
    return c3d


def _trajectories(given: Mapping[str, np.ndarray], n_frames: int, what: str, path: Path):
    """label -> (n_frames, 3) float64, checked: shapes, finite or NaN, labels a C3D keeps."""
    out: dict[str, np.ndarray] = {}
    for label, trajectory in given.items():
        label = str(label)
        if not label.strip() or label != label.strip():
            raise OutputError(
                f"{path}: expected {what} labels without blanks around them, found {label!r}"
            )
        if len(label.encode()) > _MAX_ENTRIES:
            raise OutputError(f"{path}: expected labels of at most 255 bytes, found {label!r}")
        trajectory = np.asarray(trajectory, dtype=np.float64)
        if trajectory.shape != (n_frames, 3):
            raise OutputError(
                f"{path}: expected the {what} trajectory of {label!r} as "
                f"({n_frames}, 3), found {trajectory.shape}"
            )
        if np.isinf(trajectory).any() or (np.abs(trajectory) > np.finfo(np.float32).max).any():
            raise OutputError(
                f"{path}: expected finite coordinates or NaN for gaps in the "
                f"{what} trajectory of {label!r}"
            )
        out[label] = trajectory
    return out


def _tcpe_group(
    parameters: Mapping[str, ParameterValue], replaced: list[str], added: list[str], path: Path
) -> dict[str, Any]:
    """The TCPE group as ezc3d's dictionaries hold a group."""
    group: dict[str, Any] = {
        "__METADATA__": {
            "DESCRIPTION": "tcpe-cli: TCPE soft-tissue artefact compensation",
            "IS_LOCKED": False,
        },
    }
    for key, value in parameters.items():
        name = str(key).upper()
        if not _NAME.fullmatch(name):
            raise OutputError(
                f"{path}: TCPE:{key}: expected a parameter name of A-Z, 0-9 and _, "
                "starting with a letter, 127 characters at most"
            )
        if name in group or re.fullmatch(r"(RECONSTRUCTED|LANDMARKS)\d*", name):
            raise OutputError(
                f"{path}: TCPE:{name}: expected each parameter once and none "
                "named RECONSTRUCTED or LANDMARKS (the export's own)"
            )
        if value is not None:
            group[name] = _parameter(value, f"{path}: TCPE:{name}")
    for name, items, description in (
        ("RECONSTRUCTED", replaced, "markers replaced by their TCPE reconstruction"),
        ("LANDMARKS", added, "landmarks added, reconstructed by TCPE"),
    ):
        for k in range(0, max(len(items), 1), _MAX_ENTRIES):  # NAME, NAME2...: as LABELS2
            chunk = items[k : k + _MAX_ENTRIES] or [" "]
            group[name + (str(k // _MAX_ENTRIES + 1) if k else "")] = _entry(
                _CHAR, chunk, description
            )
    return group


def _parameter(value: ParameterValue, where: str) -> dict[str, Any]:
    """One setting as an ezc3d parameter entry."""
    if isinstance(value, (bool, np.bool_)):
        return _entry(_INT, np.array([int(value)]))
    if isinstance(value, numbers.Integral):
        return _number_entry([int(value)], where)
    if isinstance(value, numbers.Real):
        return _entry(_FLOAT, np.array([float(value)]))
    if isinstance(value, str):
        return _entry(_CHAR, _pieces(value) or [" "])
    if isinstance(value, (Sequence, np.ndarray)):
        items = list(value)
        if len(items) > _MAX_ENTRIES:
            raise OutputError(
                f"{where}: expected at most {_MAX_ENTRIES} entries, found {len(items)}"
            )
        texts = [item for item in items if isinstance(item, str)]
        if len(texts) == len(items):
            if any(len(item.encode()) > _MAX_ENTRIES for item in texts):
                raise OutputError(f"{where}: expected entries of at most 255 bytes")
            return _entry(_CHAR, [item or " " for item in texts] or [" "])
        if all(isinstance(item, numbers.Real) for item in items):
            return _number_entry(items, where)
    raise OutputError(
        f"{where}: expected a str, int, float, bool or a list of str or of numbers, "
        f"found {type(value).__name__} {value!r}"
    )


def _number_entry(items: list, where: str) -> dict[str, Any]:
    """INT where every number is an integer within 16 bits, else FLOAT (integers exact to
    2**24); a single integer beyond that is written as text."""
    integral = all(isinstance(v, numbers.Integral) for v in items)
    if integral and all(_INT16[0] <= v <= _INT16[1] for v in items):
        return _entry(_INT, np.array([int(v) for v in items]))
    if integral and any(abs(v) > _FLOAT32_EXACT for v in items):
        if len(items) == 1:
            return _entry(_CHAR, [str(int(items[0]))])
        raise OutputError(
            f"{where}: expected integers within +-2**24 (float32), found {max(items, key=abs)}"
        )
    return _entry(_FLOAT, np.array([float(v) for v in items]))


def _entry(kind: int, value, description: str = "") -> dict[str, Any]:
    return {"type": kind, "description": description, "is_locked": False, "value": value}


def _description(group: Mapping, name: str) -> str:
    """The description of a group's parameter, '' if it has none."""
    return str(group[name].get("description", "")) if name in group else ""


def _pieces(text: str) -> list[str]:
    """`text` cut into entries of at most 255 bytes (UTF-8), never inside a character."""
    pieces: list[str] = []
    current: list[str] = []
    size = 0
    for char in text:
        n = len(char.encode())
        if size + n > _MAX_ENTRIES:
            pieces.append("".join(current))
            current, size = [], 0
        current.append(char)
        size += n
    if current:
        pieces.append("".join(current))
    return pieces


def _joined(group: Mapping, stem: str) -> list[str]:
    """A group's STEM, STEM2, STEM3... parameters' entries, joined (LABELS beyond 255)."""
    values = list(group[stem]["value"]) if stem in group else []
    k = 2
    while f"{stem}{k}" in group:
        values += list(group[f"{stem}{k}"]["value"])
        k += 1
    return [str(v) for v in values]


def _fit(values: list, n: int, fill) -> list:
    """`values` cut or padded with `fill` to `n` entries."""
    return list(values[:n]) + [fill] * max(n - len(values), 0)


def _point_scale(c3d) -> float:
    """POINT:SCALE as the export writes it: negative (float data), the input's magnitude (the
    residuals' unit); -1 where the input has none."""
    point = c3d["parameters"]["POINT"]
    values: np.ndarray | list[float] = (
        np.asarray(point["SCALE"]["value"], dtype=np.float64) if "SCALE" in point else []
    )
    scale = abs(float(values[0])) if len(values) and np.isfinite(values[0]) else 0.0
    return -scale if scale > 0 else -1.0


def _fit_analog_parameters(c3d) -> None:
    """ANALOG:LABELS, SCALE, OFFSET, UNITS, DESCRIPTIONS cut or padded to the channels."""
    analog = c3d["parameters"]["ANALOG"]
    n_channels = c3d["data"]["analogs"].shape[1]
    labels = _joined(analog, "LABELS")
    if len(labels) != n_channels or "LABELS" not in analog:  # Vicon omits it without analogs
        for name in [key for key in analog if re.fullmatch(r"LABELS\d+", key)]:
            del analog[name]
        analog["LABELS"] = _entry(
            _CHAR, _fit(labels, n_channels, ""), _description(analog, "LABELS")
        )
    for name, fill in (("SCALE", 1.0), ("OFFSET", 0), ("UNITS", ""), ("DESCRIPTIONS", "")):
        if name not in analog:
            continue
        value = analog[name]["value"]
        if len(value) == n_channels or len(value) == 0:
            continue
        fitted = _fit(list(value), n_channels, fill)
        analog[name]["value"] = fitted if isinstance(value, list) else np.array(fitted)


def _keep_blank_texts(c3d) -> None:
    """Character parameters whose entries are all empty get one space each (ezc3d would write
    [''] with no entry at all; readers strip the space back to '')."""
    for group_name in c3d["parameters"]:
        group = c3d["parameters"][group_name]
        for name, parameter in group.items():
            if name == "__METADATA__" or parameter.get("type") != _CHAR:
                continue
            value = parameter["value"]
            if len(value) and all(not str(v) for v in value):
                parameter["value"] = [" "] * len(value)


def _header_events(c3d) -> tuple[int, list[float], list[int], list[bytes]] | None:
    """The source header's events: count, times (s), display words, labels (4 bytes each);
    None if it has none."""
    header = c3d.c3d_swig.header()
    n_events = int(header.nbEvents())
    if n_events == 0:
        return None
    times = [float(t) for t in header.eventsTime()][:_MAX_HEADER_EVENTS]
    display = [int(d) & 0xFFFF for d in header.eventsDisplay()][: _MAX_HEADER_EVENTS // 2]
    labels = [str(s).encode("latin-1", "replace")[:4].ljust(4, b" ") for s in header.eventsLabel()][
        :_MAX_HEADER_EVENTS
    ]
    return (
        min(n_events, _MAX_HEADER_EVENTS),
        _fit(times, _MAX_HEADER_EVENTS, 0.0),
        _fit(display, _MAX_HEADER_EVENTS // 2, 0),
        _fit(labels, _MAX_HEADER_EVENTS, b"    "),
    )


def _patch_header(tmp: Path, scale: float, events, max_gap: int | None, path: Path) -> None:
    """Write into ezc3d's header (Intel) what it leaves out: the scale factor POINT:SCALE has,
    the input's events and maximum interpolation gap."""
    try:
        with open(tmp, "r+b") as f:
            f.seek(_HEADER_SCALE)
            f.write(struct.pack("<f", scale))
            if max_gap is not None:
                f.seek(_HEADER_MAX_GAP)
                f.write(struct.pack("<H", max_gap & 0xFFFF))
            if events is not None:
                n_events, times, display, labels = events
                f.seek(_HEADER_N_EVENTS)
                f.write(struct.pack("<H", n_events))
                f.seek(_HEADER_EVENT_TIMES)
                f.write(struct.pack("<18f", *times))
                f.seek(_HEADER_EVENT_DISPLAY)
                f.write(struct.pack("<9H", *display))
                f.seek(_HEADER_EVENT_LABELS)
                f.write(b"".join(labels))
    except OSError as exc:
        raise OutputError(f"{path}: cannot write the file: {exc.strerror or exc}") from exc
