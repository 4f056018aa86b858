"""Parquet outputs: one row a frame (``<stem>.tcpe.parquet``) and one row a frame and TCPE
(``<stem>.tcpe-triangles.parquet``, written chunk by chunk with ``--triangles``). Angles in
degrees."""

from __future__ import annotations

import json
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar, Literal, Self

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..engine import METHODS, ClusterResult
from ..kinematics.frames import CLINICAL_ANGLES
from ..pipeline.analysis import TrialResult
from ..pipeline.bodies import POSE, frame_poses
from ..system.files import atomic_path

if TYPE_CHECKING:
    from ..pipeline.bodies import JointResult, SegmentPoints
    from ..pipeline.products import TrialProducts

__all__ = [
    "DEFORMABLE_UNRELIABLE_KEY",
    "METADATA_KEY",
    "TriangleTableWriter",
    "frame_table",
    "joints_table",
    "markers_table",
    "products_frame_table",
    "products_joints_table",
    "products_markers_table",
    "segments_frame_table",
    "write_frames",
    "write_table",
]

#: The key of the settings JSON in the Parquet files' key-value metadata.
METADATA_KEY = b"tcpe"
#: The key, in the ``deformable`` column's own metadata, of why that column cannot be trusted
#: (``TrialResult.deformable_unreliable``: HD ill-conditioned or not available); absent where
#: it can.
DEFORMABLE_UNRELIABLE_KEY = b"unreliable"


def _arrow(values: np.ndarray) -> pa.Array:
    """A 1-D numpy column as an Arrow array of the same values (NaN stays NaN, not null).

    Built from the column's buffer: ``pa.array(ndarray)`` would import pandas on the way
    (0.2 s of a run that has no other use for it).

    Examples
    --------
    >>> _arrow(np.array([1.5, np.nan])).to_pylist()[0], _arrow(np.array([True, False, True]))
    (1.5, <pyarrow.lib.BooleanArray object at ...>
    [
      true,
      false,
      true
    ])
    """
    values = np.ascontiguousarray(values)
    if values.dtype == np.bool_:  # Arrow packs booleans 8 a byte, least significant bit first
        data = np.packbits(values, bitorder="little")
        return pa.Array.from_buffers(pa.bool_(), len(values), [None, pa.py_buffer(data)])
    kind = pa.from_numpy_dtype(values.dtype)
    return pa.Array.from_buffers(kind, len(values), [None, pa.py_buffer(values)])


def _arrow_strings(texts: list[str]) -> pa.Array:
    """Strings as an Arrow string array, built from its buffers as :func:`_arrow` does.

    Examples
    --------
    >>> _arrow_strings(["SOFT1-SOFT2-SOFT3", "é"]).to_pylist()
    ['SOFT1-SOFT2-SOFT3', 'é']
    """
    data = [t.encode("utf-8") for t in texts]
    offsets = np.zeros(len(data) + 1, dtype=np.int32)
    np.cumsum([len(d) for d in data], out=offsets[1:])
    return pa.Array.from_buffers(
        pa.string(), len(data), [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(data))]
    )


def _encoding(schema: pa.Schema) -> dict:
    """How a table's columns are written (``pq.write_table``'s and ``ParquetWriter``'s
    options): the columns that repeat dictionary-encoded (:func:`_dictionary_columns`), the
    float ones byte-stream split (each value's bytes regrouped by position, so that the
    slowly varying exponent and leading mantissa bytes of a trajectory compress together), and
    every page zstd-compressed. Measured on a 5-minute 120 Hz trial's per-frame table (68
    columns): 18.0 MB with snappy alone, 16.8 MB with zstd, 14.9 MB with both; the values are
    the same bits. Readers need Parquet's BYTE_STREAM_SPLIT encoding (format 2.8): pyarrow,
    pandas, polars, DuckDB and Spark read it."""
    floats = [f.name for f in schema if pa.types.is_floating(f.type)]
    return {
        "use_dictionary": _dictionary_columns(schema),
        "use_byte_stream_split": floats,
        "compression": "zstd",
    }


def _dictionary_columns(schema: pa.Schema) -> list[str]:
    """The columns worth Parquet's dictionary encoding: all but the float ones.

    Counts, flags, frame numbers and TCPE names repeat; measured values almost never do, and
    trying a dictionary on them first made writing the per-frame table 3 to 5 times slower and
    its file a fifth larger (14.8 against 12.0 MB for a 5-minute 120 Hz trial).
    """
    return [f.name for f in schema if not pa.types.is_floating(f.type)]


def frame_table(
    tr: TrialResult, metadata: dict | None = None, *, frames: bool | None = None
) -> pa.Table:
    """The per-frame table: angles, quaternions, deformation maxima, group sizes; the
    ``deformable`` column carries :data:`DEFORMABLE_UNRELIABLE_KEY` in its metadata where the
    trial's deformable frames cannot be trusted. A segment with an anatomical frame adds its
    orientation and origin by method, ``a_<method>_w/x/y/z`` and ``o_<method>_x/y/z`` (mm),
    after the translations (``frames``: add them, NaN without a frame; None: where it has one).
    """
    r = tr.result
    n = r.n_frames
    cols: dict[str, np.ndarray] = {
        "frame": tr.trial.frames.astype(np.int64),
        "time_s": tr.trial.times,
    }
    for m in METHODS:
        cols[f"phi_{m}"] = r.angles.get(m, np.full(n, np.nan))
    for m in METHODS:
        q = r.quaternions.get(m, np.full((n, 4), np.nan))
        for k, c in enumerate("wxyz"):
            cols[f"q_{m}_{c}"] = q[:, k]
    for m in METHODS:
        t = r.translations.get(m, np.full((n, 3), np.nan))
        for k, c in enumerate("xyz"):
            cols[f"t_{m}_{c}"] = t[:, k]
    if frames or (frames is None and tr.selection.frame is not None):
        moving = frame_poses(tr) or {}
        for m in METHODS:
            a = moving.get(m, (np.full((n, 4), np.nan),))[0]
            for k, c in enumerate("wxyz"):
                cols[f"a_{m}_{c}"] = a[:, k]
        for m in METHODS:
            o = moving[m][1] if m in moving else np.full((n, 3), np.nan)
            for k, c in enumerate("xyz"):
                cols[f"o_{m}_{c}"] = o[:, k]
    cols["E_max_all"] = r.E_max["all"]
    cols["E_max_combined"] = r.E_max["combined"]
    cols["E_HD"] = r.E_HD
    cols["dphi_max_all"] = r.dphi_max["all"]
    cols["dphi_max_combined"] = r.dphi_max["combined"]
    cols["n_tcpe"] = r.n_valid.astype(np.int32)
    for g in ("E", "dphi", "combined", "combined3"):
        cols[f"n_{g}"] = r.group_size[g].astype(np.int32)
    cols["deformable"] = tr.deformable
    table = pa.table({name: _arrow(values) for name, values in cols.items()})
    if tr.deformable_unreliable is not None:  # the column flagged, as the report's is
        k = table.schema.get_field_index("deformable")
        flagged = table.schema.field(k).with_metadata(
            {DEFORMABLE_UNRELIABLE_KEY: tr.deformable_unreliable}
        )
        table = table.cast(table.schema.set(k, flagged))
    if metadata is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata)})
    return table


def segments_frame_table(trs: Sequence[TrialResult], metadata: dict | None = None) -> pa.Table:
    """The per-frame table of a trial of several segments: one row a frame and segment, the
    segments one after the other, each as :func:`frame_table` with a ``segment`` column after
    ``time_s``. Why a segment's deformable frames cannot be trusted is in the metadata's
    segment entry (a column's metadata is one for all segments)."""
    tables = []
    frames = any(tr.selection.frame is not None for tr in trs)  # every segment's columns alike
    for tr in trs:
        table = frame_table(tr, frames=frames).replace_schema_metadata(None)
        k = table.schema.get_field_index("deformable")
        tables.append(table.cast(table.schema.set(k, table.schema.field(k).remove_metadata())))
    table = pa.concat_tables(tables).combine_chunks()
    codes = np.repeat(np.arange(len(trs)), [t.num_rows for t in tables])
    table = table.add_column(
        2, "segment", _repeat_strings([tr.selection.segment for tr in trs], codes)
    )
    if metadata is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata)})
    return table


def write_table(table: pa.Table, path: str | Path) -> None:
    """Write a table atomically, encoded as :func:`_encoding` says."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, **_encoding(table.schema))


def write_frames(tr: TrialResult, path: str | Path, metadata: dict) -> None:
    write_table(frame_table(tr, metadata), path)


#: The joints table's methods: every estimate, then the pose the reconstructed markers are of.
ROW_METHODS = (*METHODS, POSE)


def _repeat_strings(texts: Sequence[str], index: np.ndarray) -> pa.DictionaryArray:
    """``texts[index]`` as a dictionary array; a text given twice (a landmark of two segments)
    is one entry of the dictionary."""
    unique = list(dict.fromkeys(texts))
    codes = np.array([unique.index(t) for t in texts], dtype=np.int32)[np.asarray(index)]
    return pa.DictionaryArray.from_arrays(_arrow(codes), _arrow_strings(unique))


def markers_table(
    points: Sequence[SegmentPoints],
    frames: np.ndarray,
    times: np.ndarray,
    metadata: dict | None = None,
) -> pa.Table:
    """One row a frame and point (frame-major, the segments' points in order): ``frame``,
    ``time_s``, ``segment``, ``point``, ``kind``, the reconstruction ``x``, ``y``, ``z``, the
    measurement ``x_measured``, ``y_measured``, ``z_measured`` (NaN where not measured),
    ``distance_mm`` between them, and ``pose_source``: the estimate whose pose reconstructed
    the point in that frame (the pose method, or the one it fell back to; null where the
    segment has no pose)."""
    n_frames = len(frames)
    segments = [p.segment for p in points]
    seg_of = np.concatenate([np.full(len(p.labels), k) for k, p in enumerate(points)])
    labels = [label for p in points for label in p.labels]
    kinds = [kind for p in points for kind in p.kinds]
    n_points = len(labels)
    rec = np.concatenate([p.reconstructed for p in points], axis=1).reshape(-1, 3)
    mea = np.concatenate([p.measured for p in points], axis=1).reshape(-1, 3)
    dist = np.concatenate([p.distance for p in points], axis=1).ravel()
    kind_names = ["marker", "landmark"]
    columns = {
        "frame": _arrow(np.repeat(frames.astype(np.int64), n_points)),
        "time_s": _arrow(np.repeat(times, n_points)),
        "segment": _repeat_strings(segments, np.tile(seg_of, n_frames)),
        "point": _repeat_strings(labels, np.tile(np.arange(n_points), n_frames)),
        "kind": _repeat_strings(
            kind_names, np.tile([kind_names.index(k) for k in kinds], n_frames)
        ),
    }
    for k, c in enumerate("xyz"):
        columns[c] = _arrow(rec[:, k])
    for k, c in enumerate("xyz"):
        columns[f"{c}_measured"] = _arrow(mea[:, k])
    columns["distance_mm"] = _arrow(dist)
    columns["pose_source"] = _pose_sources(points)
    table = pa.table(columns)
    if metadata is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata)})
    return table


def _pose_sources(points: Sequence[SegmentPoints]) -> pa.DictionaryArray:
    """Each row's estimate of its segment's pose (frame-major, the segments' points in
    order), as a dictionary of the estimates' names; null where the segment has no pose."""
    names = list(dict.fromkeys(m for p in points for m in p.pose.chain))
    codes = np.concatenate(
        [
            np.repeat(
                np.array([names.index(m) for m in p.pose.chain] + [-1], dtype=np.int32)[
                    p.pose.source
                ][:, None],
                len(p.labels),
                axis=1,
            )
            for p in points
        ],
        axis=1,
    ).ravel()
    seen = codes >= 0
    indices = pa.Array.from_buffers(
        pa.int32(),
        len(codes),
        [
            pa.py_buffer(np.packbits(seen, bitorder="little")),  # the validity bitmap
            pa.py_buffer(np.where(seen, codes, 0).astype(np.int32)),
        ],
        null_count=int((~seen).sum()),
    )
    return pa.DictionaryArray.from_arrays(indices, _arrow_strings(names))


def joints_table(
    joints: Sequence[JointResult],
    frames: np.ndarray,
    times: np.ndarray,
    metadata: dict | None = None,
) -> pa.Table:
    """One row a frame, joint and method (frame-major): ``frame``, ``time_s``, ``joint``,
    ``method``, ``angle_1``, ``angle_2``, ``angle_3`` (degrees, in the joint's sequence's
    order), ``q_w``, ``q_x``, ``q_y``, ``q_z``, ``near_gimbal_lock``; each joint's sequence in
    the metadata (``joints``)."""
    n_frames = len(frames)
    names = [j.joint.name for j in joints]
    pairs = [(k, m) for k, j in enumerate(joints) for m in j.angles]
    n = len(pairs)
    angles = np.stack([joints[k].angles[m] for k, m in pairs], axis=1).reshape(-1, 3)
    q = np.stack([joints[k].quaternions[m] for k, m in pairs], axis=1).reshape(-1, 4)
    near = np.stack([joints[k].near_gimbal_lock[m] for k, m in pairs], axis=1).ravel()
    columns = {
        "frame": _arrow(np.repeat(frames.astype(np.int64), n)),
        "time_s": _arrow(np.repeat(times, n)),
        "joint": _repeat_strings(names, np.tile([k for k, _ in pairs], n_frames)),
        "method": _repeat_strings(
            list(ROW_METHODS), np.tile([ROW_METHODS.index(m) for _, m in pairs], n_frames)
        ),
    }
    for k in range(3):
        columns[f"angle_{k + 1}"] = _arrow(angles[:, k])
    for k, c in enumerate("wxyz"):
        columns[f"q_{c}"] = _arrow(q[:, k])
    columns["near_gimbal_lock"] = _arrow(near)
    if any(j.framed for j in joints):  # between anatomical frames: the clinical angles
        nan3 = np.full((n_frames, 3), np.nan)
        clinical = np.stack(
            [(joints[k].clinical or {}).get(m, nan3) for k, m in pairs], axis=1
        ).reshape(-1, 3)
        for k, name in enumerate(CLINICAL_ANGLES):
            columns[name] = _arrow(clinical[:, k])
    table = pa.table(columns)
    meta = dict(metadata or {})
    meta["joints"] = {
        j.joint.name: {
            "proximal": j.joint.proximal,
            "distal": j.joint.distal,
            "sequence": j.joint.sequence,
            **({"between_frames": True, "side": j.side} if j.framed else {}),
        }
        for j in joints
    }
    return table.replace_schema_metadata({METADATA_KEY: json.dumps(meta)})


class TriangleTableWriter:
    """Streams the per-TCPE table to Parquet, one row group per engine chunk.

    Use as a context manager around the analysis; the file appears only if the block succeeds.
    Each chunk's rows are built in the caller's thread and encoded and written in a thread of
    the writer's own (pyarrow releases the GIL there), so writing overlaps the engine's next
    chunk; at most one chunk waits to be written.

    Parameters
    ----------
    path : the ``.tcpe-triangles.parquet`` file.
    labels : one name per TCPE, in the engine's order.
    first_frame : the file's number of the trial's first frame.
    metadata : the settings JSON stored under :data:`METADATA_KEY`.
    """

    SCHEMA_FIELDS: ClassVar[list[tuple[str, pa.DataType]]] = [
        ("frame", pa.int64()),
        ("tcpe", pa.dictionary(pa.int32(), pa.string())),
        ("phi", pa.float64()),
        ("E_norm", pa.float64()),
        ("dphi_norm", pa.float64()),
        ("N_E", pa.float64()),
        ("N_dphi", pa.float64()),
        ("N_combined", pa.float64()),
        ("in_E", pa.bool_()),
        ("in_dphi", pa.bool_()),
        ("in_combined", pa.bool_()),
        ("dt_norm", pa.float64()),
        ("N_t", pa.float64()),
        ("in_combined3", pa.bool_()),
    ]

    def __init__(
        self, path: str | Path, labels: list[str], first_frame: int, metadata: dict | None = None
    ):
        self.path = Path(path)
        self.first_frame = first_frame
        schema = pa.schema(self.SCHEMA_FIELDS)
        if metadata is not None:
            schema = schema.with_metadata({METADATA_KEY: json.dumps(metadata)})
        self.schema = schema
        self._labels = _arrow_strings(labels)
        self._atomic = atomic_path(self.path)
        self._writer: pq.ParquetWriter | None = None
        self._thread: ThreadPoolExecutor | None = None
        self._pending: Future | None = None

    def __enter__(self) -> Self:
        tmp = self._atomic.__enter__()
        try:
            self._writer = pq.ParquetWriter(tmp, self.schema, **_encoding(self.schema))
        except BaseException as exc:
            self._atomic.__exit__(type(exc), exc, exc.__traceback__)
            raise
        self._thread = ThreadPoolExecutor(1, thread_name_prefix="tcpe-triangles")
        return self

    def write(self, chunk: ClusterResult) -> None:
        """Queue one chunk's rows (frame-major, TCPEs in the engine's order)."""
        # the analysis gives the chunks it streams here their per-TCPE arrays (chunk_tcpes)
        assert chunk.valid is not None, "a chunk without its per-TCPE arrays"
        assert self._thread is not None and self._writer is not None, "write outside the block"
        n_frames, n_tcpes = chunk.valid.shape
        frames = self.first_frame + np.arange(chunk.start, chunk.stop, dtype=np.int64)
        index = _arrow(np.tile(np.arange(n_tcpes, dtype=np.int32), n_frames))
        columns = [
            _arrow(np.repeat(frames, n_tcpes)),
            pa.DictionaryArray.from_arrays(index, self._labels),
        ]
        for name, _ in self.SCHEMA_FIELDS[2:]:
            columns.append(_arrow(getattr(chunk, name).ravel()))
        table = pa.Table.from_arrays(columns, schema=self.schema)
        self._wait()  # the previous chunk is written (or its error raised) before the next
        self._pending = self._thread.submit(self._writer.write_table, table)

    def _wait(self) -> None:
        if self._pending is not None:
            pending, self._pending = self._pending, None
            pending.result()

    def __exit__(self, exc_type, exc, tb) -> Literal[False]:
        assert self._thread is not None and self._writer is not None  # set by __enter__
        try:
            try:
                self._wait()
            finally:
                self._thread.shutdown(wait=True)
                self._writer.close()
        except BaseException as error:  # a failed write fails the block, and the file goes
            self._atomic.__exit__(type(error), error, error.__traceback__)
            if exc is None:
                raise
            return False
        self._atomic.__exit__(exc_type, exc, tb)
        return False


def products_frame_table(products: TrialProducts) -> pa.Table:
    """``<stem>.tcpe.parquet`` of a trial's products: one row a frame (and segment)."""
    if not products.segmented:
        return frame_table(products.results[0], products.metadata)
    # a column's metadata is one for all segments: each one's flag is its own
    metadata = {
        **products.metadata,
        "segments": {
            name: {**described, "deformable_unreliable": tr.deformable_unreliable}
            for (name, described), tr in zip(
                products.metadata["segments"].items(), products.results
            )
        },
    }
    return segments_frame_table(products.results, metadata)


def products_markers_table(products: TrialProducts) -> pa.Table:
    """``<stem>.tcpe-markers.parquet`` of a trial's products: one row a frame and point."""
    trial = products.results[0].trial
    assert products.points is not None, "no markers table where no pose was asked for"
    return markers_table(products.points, trial.frames, trial.times, products.metadata)


def products_joints_table(products: TrialProducts) -> pa.Table:
    """``<stem>.tcpe-joints.parquet`` of a trial's products: one row a frame, joint and method."""
    trial = products.results[0].trial
    return joints_table(products.joints, trial.frames, trial.times, products.metadata)
