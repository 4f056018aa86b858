"""Cut a C3D file to its first frames, byte for byte: ``python cut_c3d.py SOURCE TARGET N``.

Keeps the header, the parameter section and the first N frames exactly as the source stores
them (processor format, scale, analog data), and patches the three places that count frames:
header word 5 (last frame), POINT:FRAMES and, when present, TRIAL:ACTUAL_END_FIELD. Used once to
make pycgm_Sample_Static_first40.c3d (see PROVENANCE.md); Intel and DEC files only.
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

from tcpe_cli.io.c3d_header import BLOCK, read_c3d_layout


def parameter_data_offsets(data: bytes) -> dict[str, tuple[int, int]]:
    """'GROUP:NAME' -> (byte offset of the values, type) for every numeric parameter."""
    section = (data[0] - 1) * BLOCK
    groups: dict[int, str] = {}
    found: dict[tuple[int, str], tuple[int, int]] = {}
    pos = section + 4
    while True:
        n_chars = abs(struct.unpack_from("<b", data, pos)[0])
        group_id = struct.unpack_from("<b", data, pos + 1)[0]
        if n_chars == 0:
            break
        name = data[pos + 2 : pos + 2 + n_chars].decode("ascii")
        (offset,) = struct.unpack_from("<h", data, pos + 2 + n_chars)
        body = pos + 4 + n_chars
        if group_id < 0:
            groups[-group_id] = name
        else:
            data_type, n_dims = struct.unpack_from("<bB", data, body)
            found[(group_id, name)] = (body + 2 + n_dims, data_type)
        if offset == 0:
            break
        pos = pos + 2 + n_chars + offset
    return {f"{groups[g]}:{name}": where for (g, name), where in found.items()}


def cut(source: Path, target: Path, n_frames: int) -> None:
    layout = read_c3d_layout(source)
    data = bytearray(source.read_bytes())
    if not 0 < n_frames <= layout.n_frames:
        raise SystemExit(f"{source} has {layout.n_frames} frames, cannot keep {n_frames}")
    last = layout.first_frame + n_frames - 1
    struct.pack_into("<H", data, 8, last)
    offsets = parameter_data_offsets(bytes(data))
    where, data_type = offsets["POINT:FRAMES"]
    if data_type != 2:
        raise SystemExit(f"POINT:FRAMES is of type {data_type}, expected 2 (int16)")
    struct.pack_into("<H", data, where, n_frames)
    if "TRIAL:ACTUAL_END_FIELD" in offsets:
        where, _ = offsets["TRIAL:ACTUAL_END_FIELD"]
        struct.pack_into("<HH", data, where, last & 0xFFFF, last >> 16)
    end = layout.data_offset + n_frames * layout.frame_bytes
    kept = bytes(data[:end])
    kept += bytes(-len(kept) % BLOCK)  # whole 512-byte blocks, as C3D writers leave them
    target.write_bytes(kept)


if __name__ == "__main__":
    cut(Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3]))
