"""Read and write Vicon Nexus CSV exports: the Trajectories section to and from a Trial.

The layout read; line numbers below are relative to the section's first line::

    Trajectories                     1  section name (modern Nexus; 'TRAJECTORIES' in older
                                        exports); other sections (Devices...) may come first
    100                              2  frame rate, Hz (older exports: '100,Hz')
    ,,Subj:LASI,,,Subj:RASI,,,...    3  labels, above each marker's X column
    Frame,Sub Frame,X,Y,Z,X,Y,Z,...  4  older exports: 'Field #,X,Y,Z,...' (no Sub Frame)
    ,,mm,mm,mm,mm,mm,mm,...          5  units (older exports have no units row: mm)
    1,0,12.5,-3.25,880.1,,,,...      6  data rows; empty cells (or NaN) are gaps
                                        ends at a blank line, another section or the end
                                        (a section's name with data rows right after it
                                        is a stray line among them: an error)

After the blank line that ends the data only another section may follow (a known section name, or a
name alone on its line above a rate) or the end of the file: anything else would be rows lost
without a word, and is an error.

Sub Frame must be 0 on every row: exports with several rows per frame (a trajectory rate
above the frame rate) are refused rather than guessed at.

A CSV does not say which of its columns are markers. Older Vicon exports (pyCGM's sample data)
put the model's outputs among the trajectories, as C3D files do; unlike C3D files they do not
declare them. A label (without its 'Subject:' prefix) whose last CamelCase word is Angle(s),
Force(s), Moment(s) or Power(s), optionally followed by an '_suffix', is taken for a model
output as Plug-in Gait and pyCGM2 name them (``LHipAngles``, ``LAbsAnkleAngle``,
``RGroundReactionForce``, ``LHipMoment_PyCGM1``) and kept apart in ``Trial.other_points``;
marker names (``LASI``, ``ANGLE1``) never match. On pyCGM's sample trial this sets apart exactly
the 26 points its C3D twin declares in POINT:ANGLES. See :func:`csv_point_kind`.

Files that are not text CSV are told apart before parsing: a C3D file named ``.csv`` (byte 2
is the C3D key 0x50) and UTF-16 or UTF-32 text (a byte-order mark, or NUL bytes) are refused
saying what they are.

The numeric block is parsed by pandas' C parser: 100,000 frames of 40 markers read in a few
seconds. Every error names the file and the 1-based line.
"""

from __future__ import annotations

import csv
import io
import os
import re
from pathlib import Path

import numpy as np

from ..errors import InputFileError, OutputError
from ..system.files import atomic_path
from ..trial import POINT_KINDS, Trial
from .common import (
    UNIT_TO_MM,
    check_input_file,
    check_writable_points,
    notice,
    read_file_bytes,
    unique_labels,
)

__all__ = ["read_vicon_csv", "write_vicon_csv"]

# First cells of the section headers Nexus writes; any of them ends the Trajectories data.
_SECTIONS = frozenset({"trajectories", "devices", "joints", "model outputs", "segments"})
# Cells read as a gap: empty, or NaN as MATLAB and pandas write it.
_GAP_CELLS = ["", "NaN", "nan", "NAN"]
# Decimals written per coordinate, mm: 1e-6 mm, far below any capture system's resolution.
_DECIMALS = 6
# A model output's name: its last CamelCase word, then an optional '_suffix' (csv_point_kind).
_MODEL_OUTPUT = re.compile(r"(?<=[a-z])(Angle|Force|Moment|Power)s?(?:_\w+)?$")
# How many bytes are looked at to tell binary and UTF-16 files from text.
_SNIFF_BYTES = 4096


def read_vicon_csv(path: str | os.PathLike[str]) -> Trial:
    """Read the marker trajectories of a Vicon Nexus CSV export.

    Parameters
    ----------
    path : a CSV file holding a 'Trajectories' section (see the module docstring).

    Returns
    -------
    Trial
        ``points`` (n_frames, n_markers, 3) in mm, NaN for empty cells; ``first_frame`` from the
        Frame column; ``labels`` without the 'Subject:' prefix when every marker has the same
        subject and the bare names are unique (else 'Subject:Marker'), blank ones named
        ``M012`` by position, repeated ones made unique (``LASI_2``). Columns named as model
        outputs (:func:`csv_point_kind`) are not markers: only their labels are kept, in
        ``other_points``.

    Raises
    ------
    InputFileError
        A C3D file, UTF-16 or UTF-32 text or binary data named .csv, or no markers; with the
        line: no Trajectories section; a missing or non-numeric rate; header rows not
        in the layout above; units other than mm, cm or m; a data row with the wrong number of
        cells; a cell that is not a number; an infinite value; frame numbers that do not follow
        one another; a Sub Frame other than 0; no data rows.

    Warns
    -----
    InputFileWarning
        Blank units (read as mm), renamed labels, a file that is not UTF-8; the same sentences
        are kept in ``Trial.warnings``.
    """
    path = check_input_file(path)
    notes: list[str] = []
    data = read_file_bytes(path)
    _refuse_non_text(data, path)
    text = _decode(data, path, notes)
    del data
    lines = text.split("\n")
    del text  # the lines hold it now; a long trial's text is hundreds of MB
    if lines[-1] == "":
        lines.pop()
    lines = [line.removesuffix("\r") for line in lines]
    return _TrajectoriesParser(lines, path, notes).parse()


def _refuse_non_text(data: bytes, path: Path) -> None:
    """Refuse a C3D file named .csv, UTF-16 or UTF-32 text and other binary data, saying which.

    Raises
    ------
    InputFileError
        For a C3D file (byte 2 is the key 0x50, byte 1 a block number that is not a printable
        character, NUL bytes follow), a UTF-16 or UTF-32 byte-order mark, or NUL bytes in the
        first :data:`_SNIFF_BYTES` bytes (UTF-16 text without a byte-order mark has one in every
        other byte; anything else is binary data).
    """
    head = data[:_SNIFF_BYTES]
    if (
        len(head) >= 2
        and head[1] == 0x50
        and head[0] != 0
        and not 0x20 <= head[0] < 0x7F
        and b"\x00" in head
    ):
        raise InputFileError(
            "expected a Vicon CSV export, found a C3D file (C3D key 0x50 in byte 2) named .csv: "
            "rename it to .c3d",
            path,
        )
    if head.startswith((b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff")):
        found = "UTF-32 text"
    elif head.startswith((b"\xff\xfe", b"\xfe\xff")):
        found = "UTF-16 text"
    elif b"\x00" not in head:
        return
    elif head[0::2].count(0) > 0.9 * len(head[0::2]) or head[1::2].count(0) > 0.9 * len(head[1::2]):
        found = "UTF-16 text (without a byte-order mark)"
    else:
        raise InputFileError(
            "expected a text CSV file, found binary data (NUL bytes) in its first "
            f"{len(head)} bytes",
            path,
        )
    raise InputFileError(
        f"expected UTF-8 or ASCII text, found {found}: export the CSV as UTF-8 or ASCII "
        "(in Excel: 'CSV UTF-8', not 'Unicode Text')",
        path,
    )


def _decode(data: bytes, path: Path, notes: list[str]) -> str:
    """The file's text: UTF-8 (with or without BOM), else Windows-1252 with a notice."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        notice(f"line {line}: not UTF-8 text; read as Windows-1252", notes, path)
        return data.decode("cp1252", errors="replace")


def csv_point_kind(label: str) -> str | None:
    """The kind of a CSV column by its label: a :data:`~tcpe_cli.trial.POINT_KINDS` key for a
    model output as Plug-in Gait and pyCGM2 name them, None for a marker.

    Examples
    --------
    >>> [csv_point_kind(s) for s in ("Ann:LHipAngles", "LAbsAnkleAngle", "LHipMoment_PyCGM1")]
    ['angles', 'angles', 'moments']
    >>> [csv_point_kind(s) for s in ("LASI", "ANGLE1", "Angles", "LKneePowers")]
    [None, None, None, 'powers']
    """
    match = _MODEL_OUTPUT.search(label.rpartition(":")[2].strip())
    return None if match is None else f"{match.group(1).lower()}s"


class _TrajectoriesParser:
    """One pass over a CSV file's lines; `i` indices are 0-based, messages 1-based."""

    def __init__(self, lines: list[str], path: Path, notes: list[str]):
        self.lines = lines
        self.path = path
        self.notes = notes

    def error(self, message: str, index: int | None) -> InputFileError:
        return InputFileError(message, self.path, None if index is None else int(index) + 1)

    def line(self, index: int, expected: str) -> str:
        """Line `index`, or an error saying what was expected there instead of the end."""
        if index >= len(self.lines):
            raise self.error(f"expected {expected}, found the end of the file", index)
        return self.lines[index]

    def parse(self) -> Trial:
        start = self.find_section()
        rate = self.read_rate(start + 1)
        lead, n_markers, n_cells = self.read_columns(start + 3)
        raw_labels = self.read_labels(start + 2, lead, n_markers)
        units, first_data = self.read_units(start + 4, lead, n_markers)
        end = self.find_end(first_data, n_cells)
        values = self.read_block(first_data, end, n_cells)
        first_frame = self.check_frames(values, first_data, lead)

        coordinates = values[:, lead : lead + 3 * n_markers]
        if np.isinf(coordinates).any():
            row, col = np.argwhere(np.isinf(coordinates))[0]
            raise self.error(
                f"expected a finite coordinate, found {coordinates[row, col]} in column "
                f"{lead + col + 1}",
                first_data + row,
            )
        points = coordinates.reshape(len(values), n_markers, 3) * UNIT_TO_MM[units]
        points[~np.isfinite(points).all(axis=-1)] = np.nan  # a sample missing any coordinate

        labels, renamed = unique_labels(_strip_subject(raw_labels))
        for message in renamed:
            notice(f"line {start + 3}: {message}", self.notes, self.path)
        kinds = [csv_point_kind(label) for label in raw_labels]
        markers = [k for k, kind in enumerate(kinds) if kind is None]
        if not markers:
            raise self.error(
                f"expected markers, found none: the {n_markers} labels are named as model outputs "
                "(angles, forces, moments, powers)",
                start + 2,
            )
        other_points = {
            kind: tuple(label for label, k in zip(labels, kinds) if k == kind)
            for kind in POINT_KINDS
        }
        if len(markers) < n_markers:  # the Trial keeps the markers' points only
            points = points[:, markers]
            labels = [labels[k] for k in markers]
        return Trial(
            labels=tuple(labels),
            points=points,
            rate=rate,
            first_frame=first_frame,
            source=self.path,
            units=units,
            warnings=tuple(self.notes),
            other_points=other_points,
        )

    def find_section(self) -> int:
        for i, line in enumerate(self.lines):
            if line[:12].lower() == "trajectories" and not line[12:].strip(" ,\t"):
                return i
        raise self.error(
            "expected a 'Trajectories' section (a line reading Trajectories), found none", None
        )

    def read_rate(self, i: int) -> float:
        cell = self.line(i, "the frame rate in Hz after 'Trajectories'").split(",")[0].strip()
        try:
            rate = float(cell)
        except ValueError:
            rate = float("nan")
        if not (np.isfinite(rate) and rate > 0):
            raise self.error(
                f"expected the frame rate in Hz after 'Trajectories', found {cell!r}", i
            )
        return rate

    def read_columns(self, i: int) -> tuple[int, int, int]:
        """Check the 'Frame,Sub Frame,X,Y,Z...' row; return (lead columns, markers, cells)."""
        cells = [c.strip() for c in self.line(i, "the 'Frame,Sub Frame,X,Y,Z,...' row").split(",")]
        upper = [c.upper() for c in cells]
        lead = upper.index("X") if "X" in upper else -1
        names = [c.lower() for c in cells[: max(lead, 0)]]
        if names not in (["frame", "sub frame"], ["field #"], ["frame"]):
            raise self.error(
                "expected 'Frame,Sub Frame,X,Y,Z,...' (or 'Field #,X,Y,Z,...'), found "
                f"{','.join(cells[:5])!r}",
                i,
            )
        coords = upper[lead:]
        while coords and not coords[-1]:
            coords.pop()
        for k, name in enumerate(coords):
            if name != "XYZ"[k % 3]:
                raise self.error(
                    f"expected {'XYZ'[k % 3]} in column {lead + k + 1} (X, Y, Z for each "
                    f"marker), found {cells[lead + k]!r}",
                    i,
                )
        if len(coords) % 3:
            raise self.error(
                f"expected X, Y, Z for each marker, found {len(coords)} coordinate columns", i
            )
        return lead, len(coords) // 3, len(cells)

    def read_labels(self, i: int, lead: int, n_markers: int) -> list[str]:
        cells = self.lines[i].split(",")
        return [
            cells[lead + 3 * k].strip() if lead + 3 * k < len(cells) else ""
            for k in range(n_markers)
        ]

    def read_units(self, i: int, lead: int, n_markers: int) -> tuple[str, int]:
        """Units of the coordinates and the index of the first data row.

        A units row has an empty first cell (a data row starts with its frame number). Older
        exports ('Field #', no Sub Frame) have none and are in mm; a modern export without one
        is read as mm with a notice.
        """
        cells = self.line(i, "the units row or data rows").split(",")
        if cells[0].strip():
            if lead == 2:
                notice(f"line {i + 1}: no units row: coordinates read as mm", self.notes, self.path)
            return "mm", i
        units = [
            cells[lead + k].strip().lower() if lead + k < len(cells) else ""
            for k in range(3 * n_markers)
        ]
        found = sorted(set(units))
        if found == [""]:
            notice(f"line {i + 1}: blank units: coordinates read as mm", self.notes, self.path)
            return "mm", i + 1
        for k, unit in enumerate(units):
            if unit not in UNIT_TO_MM:
                found_here = repr(cells[lead + k].strip()) if unit else "a blank cell"
                raise self.error(
                    f"expected units 'mm', 'cm' or 'm', found {found_here} in column {lead + k + 1}",
                    i,
                )
        if len(found) > 1:
            raise self.error(
                f"expected the same units for every coordinate, found {', '.join(found)}", i
            )
        return found[0], i + 1

    def find_end(self, first: int, n_cells: int) -> int:
        """Index after the last data row: a blank line, another section's name or the end."""
        lines = self.lines
        j = first
        while j < len(lines):
            line = lines[j]
            if not line[:1].isdigit():
                if not line.strip(" ,\t"):
                    break
                if line.split(",", 1)[0].strip().lower() in _SECTIONS:
                    break
            j += 1
        if j == first:
            raise self.error("expected data rows after the header rows, found none", first)
        # a section's name ends the data; data rows right after it mean it is a stray line
        # among them (a section's name is followed by its rate), and they would be lost
        stray = j + 1 < len(lines) and lines[j].strip(" ,\t")
        if stray and _looks_like_data(lines[j + 1], n_cells):
            raise self.error(
                f"expected a data row or the end of the Trajectories data, found "
                f"{lines[j].strip()[:40]!r} between data rows",
                j,
            )
        if j < len(lines) and not lines[j].strip(" ,\t"):
            # a blank line ends the section; data rows after it mean the blank line is a stray
            k = next((k for k in range(j + 1, len(lines)) if lines[k].strip(" ,\t")), None)
            if k is not None and _looks_like_data(lines[k], n_cells):
                raise self.error(
                    f"expected the end of the Trajectories data at this blank line, found more "
                    f"data rows from line {k + 1}",
                    j,
                )
            if k is not None and not _starts_section(lines, k):
                # whatever it is, rows after it would be lost without a word
                raise self.error(
                    f"expected another section's name or the end of the file after the blank "
                    f"line that ends the Trajectories data, found {lines[k].strip()[:40]!r}",
                    k,
                )
        return j

    #: Data rows parsed at once: bounds the text held beside the lines while parsing.
    ROWS_PER_PARSE = 1 << 15

    def read_block(self, first: int, end: int, n_cells: int) -> np.ndarray:
        """(n_rows, n_cells) float ndarray of the data rows, every bad cell reported by line."""
        for k in range(first, end):
            line = self.lines[k]
            if line.count(",") != n_cells - 1:
                raise self.error(
                    f"expected {n_cells} cells, as in the 'Frame,...,X,Y,Z' row, found "
                    f"{line.count(',') + 1}",
                    k,
                )
        values = np.empty((end - first, n_cells))
        for start in range(first, end, self.ROWS_PER_PARSE):
            stop = min(start + self.ROWS_PER_PARSE, end)
            values[start - first : stop - first] = self._parse_rows(start, stop, n_cells)
        return values

    def _parse_rows(self, first: int, end: int, n_cells: int) -> np.ndarray:
        """Lines [first, end) as numbers, with pandas' C parser."""
        import pandas as pd  # here, not at the top: a run on C3D files never pays its import

        block = self.lines[first:end]
        text = "\n".join(block)
        if "\r" in text:  # the C parser would start a new row there
            k = text[: text.index("\r")].count("\n")
            raise self.error("expected one row per line, found a carriage return inside", first + k)
        # bytes, not io.StringIO: StringIO holds 4 bytes a character
        data = io.BytesIO(text.encode("utf-8", errors="replace"))
        del text
        try:
            frame = pd.read_csv(
                data,
                header=None,
                sep=",",
                quoting=csv.QUOTE_NONE,
                na_values=_GAP_CELLS,
                keep_default_na=False,
                skip_blank_lines=False,
                engine="c",
                low_memory=False,
            )
        except (pd.errors.ParserError, ValueError) as exc:
            raise self.error(f"the data rows could not be parsed: {exc}", first) from exc
        if frame.shape != (len(block), n_cells):
            raise self.error(
                f"expected {len(block)} rows of {n_cells} cells, the CSV parser found "
                f"{frame.shape[0]} rows of {frame.shape[1]}",
                first,
            )
        bad: list[tuple[int, int]] = []
        for col in range(n_cells):
            column = frame[col]
            if column.dtype.kind in "iuf":
                continue
            if column.dtype.kind == "b":  # pandas read the whole column as True/False words
                bad.append((0, col))
                continue
            numbers = pd.to_numeric(column, errors="coerce")
            wrong = (numbers.isna() & column.notna()).to_numpy()
            if wrong.any():
                bad.append((int(wrong.argmax()), col))
            frame[col] = numbers
        if bad:
            row, col = min(bad)
            cell = block[row].split(",")[col]
            raise self.error(
                f"expected a number or an empty cell, found {cell!r} in column {col + 1}",
                first + row,
            )
        return frame.to_numpy(dtype=np.float64)

    def check_frames(self, values: np.ndarray, first: int, lead: int) -> int:
        """Check the Frame (and Sub Frame) columns; return the first frame number."""
        frames = values[:, 0]
        wrong = ~np.isfinite(frames) | (frames != np.round(frames))
        if wrong.any():
            row = int(wrong.argmax())
            cell = self.lines[first + row].split(",")[0]
            raise self.error(f"expected a frame number in column 1, found {cell!r}", first + row)
        steps = np.diff(frames) != 1
        if steps.any():
            row = int(steps.argmax())
            raise self.error(
                f"expected frame {frames[row] + 1:.0f} (one row per frame, in order), found "
                f"{frames[row + 1]:.0f}",
                first + row + 1,
            )
        if lead == 2:
            sub = values[:, 1]
            wrong = sub != 0
            if wrong.any():
                row = int(wrong.argmax())
                cell = self.lines[first + row].split(",")[1]
                raise self.error(
                    f"expected Sub Frame 0, found {cell!r}: exports with several rows per frame "
                    "are not supported; export the trajectories at the capture rate",
                    first + row,
                )
        return int(frames[0])


def _starts_section(lines: list[str], k: int) -> bool:
    """True where line k opens a section: a known section name, or a name alone on its line
    followed by a line holding only a number (the section's rate), as Nexus writes them."""
    cells = [c.strip() for c in lines[k].split(",")]
    if cells[0].lower() in _SECTIONS:
        return True
    if not cells[0] or any(cells[1:]) or _is_number(cells[0]) or k + 1 >= len(lines):
        return False
    rate = [c.strip() for c in lines[k + 1].split(",")]
    return _is_number(rate[0]) and not any(rate[1:])


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _looks_like_data(line: str, n_cells: int) -> bool:
    """True for a line with a frame number first and the data rows' number of cells."""
    first = line.split(",", 1)[0].strip()
    return first.lstrip("+-").isdigit() and line.count(",") == n_cells - 1


def _strip_subject(labels: list[str]) -> list[str]:
    """Bare marker names if every label is 'Subject:Marker' with one subject and unique names.

    >>> _strip_subject(["Ann:LASI", "Ann:RASI"])
    ['LASI', 'RASI']
    >>> _strip_subject(["Ann:LASI", "Bob:LASI"])
    ['Ann:LASI', 'Bob:LASI']
    """
    parts = [label.partition(":") for label in labels]
    subjects = {subject for subject, colon, _ in parts if colon}
    bare = [name.strip() for _, colon, name in parts if colon]
    if (
        len(subjects) == 1
        and len(bare) == len(labels)
        and all(bare)
        and len(set(bare)) == len(bare)
    ):
        return bare
    return labels


def write_vicon_csv(trial: Trial, path: str | os.PathLike[str], subject: str | None = None) -> None:
    """Write a trial's marker trajectories as a Vicon Nexus 'Trajectories' CSV export.

    Coordinates are written in mm with 6 decimals, gaps as empty cells, frames numbered from
    ``trial.first_frame`` with Sub Frame 0. The file is written under a temporary name in the
    same folder and then moved into place: no partial file is ever left at `path`.

    Parameters
    ----------
    trial : the trial.
    path : the file to write (replaced if it exists).
    subject : written before each label as 'subject:label'; None writes the bare labels.
        :func:`read_vicon_csv` strips a shared subject again, so the labels read back equal
        ``trial.labels`` either way (unless the labels themselves are all 'X:name').

    Raises
    ------
    OutputError
        No frames or no markers, infinite coordinates, labels or subject with characters a CSV
        cell cannot hold (comma, line break; a colon in the subject), or a write that fails.
    """
    path = Path(path)
    if trial.n_frames == 0 or trial.n_markers == 0:
        raise OutputError(
            f"{path}: expected at least one frame and one marker, found {trial.n_frames} frames "
            f"of {trial.n_markers} markers"
        )
    check_writable_points(trial.points, path)
    if subject is not None and (not subject.strip() or set(subject) & set(",:\r\n")):
        raise OutputError(
            f"{path}: expected a subject name without commas, colons or line breaks, found "
            f"{subject!r}"
        )
    for label in trial.labels:
        if set(label) & set(",\r\n"):
            raise OutputError(
                f"{path}: expected labels without commas or line breaks, found {label!r}"
            )
    names = [f"{subject}:{label}" if subject else label for label in trial.labels]
    header = [
        "Trajectories",
        repr(float(trial.rate)).removesuffix(".0"),
        ",".join(["", ""] + [cell for name in names for cell in (name, "", "")]),
        "Frame,Sub Frame" + ",X,Y,Z" * trial.n_markers,
        ",," + ",".join(["mm"] * (3 * trial.n_markers)),
    ]
    points = np.where(trial.missing[..., np.newaxis], np.nan, trial.points)
    row_format = ",".join([f"%.{_DECIMALS}f"] * (3 * trial.n_markers))
    rows = (
        f"{frame},0," + (row_format % tuple(row)).replace("nan", "")
        for frame, row in zip(
            trial.frames.tolist(), points.reshape(trial.n_frames, -1).tolist(), strict=True
        )
    )
    with (
        atomic_path(path, suffix=".csv", make_folder=False) as tmp,
        open(tmp, "w", encoding="utf-8", newline="\n") as f,
    ):
        f.write("\n".join(header) + "\n")
        f.writelines(row + "\n" for row in rows)
