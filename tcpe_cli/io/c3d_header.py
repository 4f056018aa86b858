"""The C3D header and the few parameters that size the data, read without ezc3d.

ezc3d, the C3D parser tcpe-cli uses, takes a file at its word: on a truncated file it returns
fewer frames without a word, and a corrupt parameter section can crash it. This module reads the
512-byte header and walks the parameter section in plain Python, every offset bounds-checked, so
that a file can be checked against the data it declares before ezc3d sees it.

Layout (C3D User Guide, "The header section", "The parameter section"); words are 16-bit and
1-based, bytes 0-based::

    header   byte 0      block number of the parameter section (1-based, usually 2)
             byte 1      0x50, the C3D key
             word 2      3D points per frame
             word 3      analog values per 3D frame (channels x samples per frame)
             words 4, 5  first and last frame numbers (1-based; some writers start at 0)
             words 7-8   scale factor, float: negative means float data, positive 16-bit integers
             word 9      block number where the data starts
             word 10     analog samples per 3D frame
             words 11-12 frame rate, float
    parameter section, first 4 bytes: byte 2 number of blocks, byte 3 processor type
             (84 Intel, 85 DEC, 86 MIPS); then group and parameter records, each pointing to the
             next with a 16-bit offset.

Intel and DEC files store integers little-endian; DEC floats are VAX F-floats; MIPS (SGI) files
are big-endian throughout.

References
----------
.. [1] C3D.ORG, "The C3D File Format: A Technical User Guide", Motion Lab Systems, 2008.
"""

from __future__ import annotations

import math
import os
import struct
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputFileError, TruncatedFileError, UnsupportedFormatError

__all__ = ["PROCESSORS", "C3DLayout", "read_c3d_layout"]

BLOCK = 512
#: Processor type byte of the parameter section -> the name used in messages.
PROCESSORS = {84: "Intel", 85: "DEC", 86: "MIPS"}
# Parameters that size the data block; all others are skipped without being decoded.
_WANTED = {
    "POINT:USED",
    "POINT:FRAMES",
    "POINT:RATE",
    "ANALOG:USED",
    "ANALOG:RATE",
    "TRIAL:ACTUAL_START_FIELD",
    "TRIAL:ACTUAL_END_FIELD",
}
_MAX_EZC3D_FRAMES = 0xFFFF


@dataclass(frozen=True)
class C3DLayout:
    """Where a C3D file's frames are and how many it declares.

    Attributes
    ----------
    processor : 'Intel' or 'DEC' (MIPS files are refused before a layout is made).
    n_points : 3D points per frame (POINT:USED, else header word 2).
    n_analog_values : analog values per 3D frame, channels x samples per frame.
    first_frame : header word 4, the number of the first frame (1-based; 0 from some writers).
    n_frames : frames declared (POINT:FRAMES, else header words 4-5).
    is_float : True for float data, False for scaled 16-bit integers.
    data_offset : int, bytes, where the first frame starts.
    rate : float, Hz, the header's frame rate.
    """

    processor: str
    n_points: int
    n_analog_values: int
    first_frame: int
    n_frames: int
    is_float: bool
    data_offset: int
    rate: float

    @property
    def frame_bytes(self) -> int:
        """Bytes per frame: x, y, z, residual per point, then the analog values."""
        return (4 * self.n_points + self.n_analog_values) * (4 if self.is_float else 2)

    @property
    def data_bytes(self) -> int:
        """Bytes of the declared frames."""
        return self.n_frames * self.frame_bytes

    def frames_held(self, file_size: int) -> int:
        """How many complete frames a file of `file_size` bytes holds."""
        if self.frame_bytes == 0:
            return self.n_frames
        return max(0, file_size - self.data_offset) // self.frame_bytes


def read_c3d_layout(path: Path) -> C3DLayout:
    """Read a C3D file's header and sizing parameters and check the file holds its frames.

    Parameters
    ----------
    path : a C3D file.

    Returns
    -------
    C3DLayout

    Raises
    ------
    InputFileError
        Not a C3D file (no 0x50 key, unknown processor type, unreadable sizes).
    UnsupportedFormatError
        A MIPS (SGI) file, or more frames than ezc3d reads (65535).
    TruncatedFileError
        The file is shorter than its header, parameter section or declared frames.
    """
    header, section, size = _read_head(path)
    if len(header) < BLOCK:
        raise TruncatedFileError(
            f"truncated: expected a {BLOCK}-byte C3D header, found {size} bytes", path
        )
    if header[1] != 0x50:
        raise InputFileError(
            f"not a C3D file: expected the key 0x50 in byte 2, found 0x{header[1]:02x}", path
        )
    param_block = header[0]
    if param_block < 2:
        raise InputFileError(
            "not a readable C3D file: expected the parameter section's block number (2 or more) "
            f"in byte 1, found {param_block}",
            path,
        )
    if len(section) < 4:
        raise TruncatedFileError(
            f"truncated: the parameter section (block {param_block}) is missing", path
        )
    processor_byte = section[3]
    processor = PROCESSORS.get(processor_byte)
    if processor is None:
        raise InputFileError(
            "not a readable C3D file: expected processor type 84 (Intel), 85 (DEC) or 86 (MIPS) "
            f"in byte 4 of the parameter section, found {processor_byte}",
            path,
        )
    if processor == "MIPS":
        raise UnsupportedFormatError(
            "MIPS (SGI) C3D files are not supported by ezc3d; convert the file to Intel format "
            "(for example with Mokka or btk) and read that",
            path,
        )

    word = struct.Struct("<H")
    words = [word.unpack_from(header, 2 * i)[0] for i in range(12)]  # words[k] is word k + 1
    n_points_header, n_analog_header = words[1], words[2]
    first, last = words[3], words[4]
    scale = _float(header[12:16], processor)
    data_block = words[8]
    rate = _float(header[20:24], processor)
    params = _numeric_parameters(section, processor)

    n_points = _count(params, "POINT:USED", n_points_header)
    n_frames = _frame_count(params, first, last, path)
    n_analog = _analog_values(params, n_analog_header, words[9])
    if data_block < 1:
        raise InputFileError(
            f"not a readable C3D file: expected the data block number in word 9, found {data_block}",
            path,
        )
    layout = C3DLayout(
        processor=processor,
        n_points=n_points,
        n_analog_values=n_analog,
        first_frame=first,
        n_frames=n_frames,
        is_float=scale < 0,
        data_offset=(data_block - 1) * BLOCK,
        rate=rate,
    )
    held = layout.frames_held(size)
    if held < layout.n_frames:
        raise TruncatedFileError(f"truncated: {held} of {layout.n_frames} frames", path)
    return layout


def _read_head(path: Path) -> tuple[bytes, bytes, int]:
    """The header block, the parameter section (as far as the file holds it) and the file size.

    Reads only those blocks, not the data, however large the file.
    """
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            header = f.read(BLOCK)
            section = b""
            if len(header) == BLOCK and header[0] >= 2:
                f.seek((header[0] - 1) * BLOCK)
                section = f.read(4)
                if len(section) == 4:
                    section += f.read(max(section[2], 1) * BLOCK - 4)
    except OSError as exc:
        raise InputFileError(f"cannot read the file: {exc.strerror or exc}", path) from exc
    return header, section, size


def _float(raw: bytes, processor: str) -> float:
    """One 4-byte float in the file's format (Intel IEEE, DEC VAX F-float)."""
    if processor == "DEC":
        # VAX F: the two 16-bit halves are swapped and the exponent bias is 2 larger than IEEE's
        (value,) = struct.unpack("<f", raw[2:4] + raw[0:2])
        return value / 4.0
    (value,) = struct.unpack("<f", raw)
    return value


def _numeric_parameters(section: bytes, processor: str) -> dict[str, tuple[float, ...]]:
    """The wanted numeric parameters of a parameter section, as 'GROUP:NAME' -> values.

    Records that run past the section end the walk; a parameter's group may come after it.
    """
    groups: dict[int, str] = {}
    found: dict[tuple[int, str], tuple[float, ...]] = {}
    pos = 4
    end = len(section)
    while pos + 2 <= end:  # each record moves `pos` forward (offset > 0): the walk ends
        n_chars = abs(struct.unpack_from("<b", section, pos)[0])
        group_id = struct.unpack_from("<b", section, pos + 1)[0]
        if n_chars == 0 or group_id == 0:
            break
        name_end = pos + 2 + n_chars
        if name_end + 2 > end:
            break
        name = section[pos + 2 : name_end].decode("ascii", "replace").upper()
        (offset,) = struct.unpack_from("<h", section, name_end)
        if group_id < 0:
            groups[-group_id] = name
        else:
            values = _parameter_values(section, name_end + 2, processor)
            if values is not None:
                found[(group_id, name)] = values
        if offset <= 0:
            break
        pos = name_end + offset
    wanted = {}
    for (group_id, name), values in found.items():
        key = f"{groups.get(group_id, '?')}:{name}"
        if key in _WANTED:
            wanted[key] = values
    return wanted


def _parameter_values(section: bytes, pos: int, processor: str) -> tuple[float, ...] | None:
    """Numeric values of the parameter whose type byte is at `pos`; None if char or cut off."""
    if pos + 2 > len(section):
        return None
    data_type = struct.unpack_from("<b", section, pos)[0]
    n_dims = section[pos + 1]
    if data_type not in (1, 2, 4) or pos + 2 + n_dims > len(section):
        return None
    count = 1
    for d in section[pos + 2 : pos + 2 + n_dims]:
        count *= d
    start = pos + 2 + n_dims
    if start + count * data_type > len(section):
        return None
    if data_type == 1:
        return tuple(float(b) for b in section[start : start + count])
    if data_type == 2:
        return tuple(float(v) for v in struct.unpack_from(f"<{count}h", section, start))
    return tuple(
        _float(section[start + 4 * i : start + 4 * i + 4], processor) for i in range(count)
    )


def _whole(values: tuple[float, ...] | None, k: int = 0) -> int | None:
    """values[k] as an int, None if absent or not finite (a garbled float parameter)."""
    if not values or len(values) <= k or not math.isfinite(values[k]):
        return None
    return int(values[k])


def _count(params: dict[str, tuple[float, ...]], key: str, fallback: int) -> int:
    """A 16-bit count parameter, read as unsigned as ezc3d does, else `fallback`."""
    value = _whole(params.get(key))
    return fallback if value is None else value % 0x10000


def _frame_count(params: dict[str, tuple[float, ...]], first: int, last: int, path: Path) -> int:
    """Frames declared: POINT:FRAMES as ezc3d takes it, else the header's first and last frame.

    More than 65535 frames (header saturated, count in TRIAL:ACTUAL_START/END_FIELD) is refused:
    ezc3d stops at 65535.
    """
    start, end = params.get("TRIAL:ACTUAL_START_FIELD"), params.get("TRIAL:ACTUAL_END_FIELD")
    words = [_whole(start, 0), _whole(start, 1), _whole(end, 0), _whole(end, 1)]
    found = [w for w in words if w is not None]
    if len(found) == len(words):
        low_first, high_first, low_last, high_last = (w % 0x10000 for w in found)
        long_frames = (low_last | high_last << 16) - (low_first | high_first << 16) + 1
        if long_frames > _MAX_EZC3D_FRAMES:
            raise UnsupportedFormatError(
                f"the file declares {long_frames} frames (TRIAL:ACTUAL_END_FIELD); ezc3d reads "
                f"at most {_MAX_EZC3D_FRAMES}: split the trial into shorter files",
                path,
            )
    return _count(params, "POINT:FRAMES", max(0, last - first + 1))


def _analog_values(
    params: dict[str, tuple[float, ...]], header_values: int, header_samples: int
) -> int:
    """Analog values per 3D frame: ANALOG:USED x samples per frame, as ezc3d reads them.

    ezc3d takes the channel count from ANALOG:USED and the samples per frame from
    ANALOG:RATE / POINT:RATE (truncated) when the parameters exist, else from the header.
    """
    channels = _whole(params.get("ANALOG:USED"))
    analog_rate, point_rate = params.get("ANALOG:RATE"), params.get("POINT:RATE")
    samples = header_samples
    if analog_rate and point_rate and point_rate[0] > 0:
        ratio = _whole((analog_rate[0] / point_rate[0],))
        if ratio is not None:
            samples = max(0, ratio)
    if channels is None:
        return header_values
    return (channels % 0x10000) * samples
