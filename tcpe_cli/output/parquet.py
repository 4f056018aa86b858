"""Parquet outputs: one row a frame (``<stem>.tcpe.parquet``) and one row a frame and TCPE
(``<stem>.tcpe-triangles.parquet``, written chunk by chunk). Angles in degrees."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..engine import METHODS, ClusterResult
from ..pipeline import TrialResult
from .atomic import atomic_path

__all__ = ["frame_table", "write_frames", "TriangleTableWriter", "METADATA_KEY"]

#: The key of the settings JSON in the Parquet files' key-value metadata.
METADATA_KEY = b"tcpe"


def frame_table(tr: TrialResult, metadata: dict | None = None) -> pa.Table:
    """The per-frame table: angles, quaternions, deformation maxima, group sizes."""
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
    cols["E_max_all"] = r.E_max["all"]
    cols["E_max_combined"] = r.E_max["combined"]
    cols["E_HD"] = r.E_HD
    cols["dphi_max_all"] = r.dphi_max["all"]
    cols["dphi_max_combined"] = r.dphi_max["combined"]
    cols["n_tcpe"] = r.n_valid.astype(np.int32)
    for g in ("E", "dphi", "combined"):
        cols[f"n_{g}"] = r.group_size[g].astype(np.int32)
    cols["deformable"] = tr.deformable
    table = pa.table(cols)
    if metadata is not None:
        table = table.replace_schema_metadata({METADATA_KEY: json.dumps(metadata)})
    return table


def write_frames(tr: TrialResult, path: str | Path, metadata: dict) -> None:
    with atomic_path(path) as tmp:
        pq.write_table(frame_table(tr, metadata), tmp)


class TriangleTableWriter:
    """Streams the per-TCPE table to Parquet, one row group per engine chunk.

    Use as a context manager around the analysis; the file appears only if the block succeeds.
    """

    SCHEMA_FIELDS = [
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
    ]

    def __init__(self, path: str | Path, first_frame: int, metadata: dict | None = None):
        self.path = Path(path)
        self.first_frame = first_frame
        schema = pa.schema(self.SCHEMA_FIELDS)
        if metadata is not None:
            schema = schema.with_metadata({METADATA_KEY: json.dumps(metadata)})
        self.schema = schema
        self._labels: pa.Array | None = None
        self._atomic = atomic_path(self.path)
        self._writer: pq.ParquetWriter | None = None

    def __enter__(self) -> TriangleTableWriter:
        tmp = self._atomic.__enter__()
        self._writer = pq.ParquetWriter(tmp, self.schema)
        return self

    def set_labels(self, labels: list[str]) -> None:
        self._labels = pa.array(labels, pa.string())

    def write(self, chunk: ClusterResult, labels: list[str] | None = None) -> None:
        if labels is not None and self._labels is None:
            self.set_labels(labels)
        n_frames, n_tcpes = chunk.valid.shape
        frames = self.first_frame + np.arange(chunk.start, chunk.stop, dtype=np.int64)
        index = pa.array(np.tile(np.arange(n_tcpes, dtype=np.int32), n_frames))
        columns = [
            pa.array(np.repeat(frames, n_tcpes)),
            pa.DictionaryArray.from_arrays(index, self._labels),
        ]
        for name, _ in self.SCHEMA_FIELDS[2:]:
            columns.append(pa.array(getattr(chunk, name).ravel()))
        self._writer.write_table(pa.Table.from_arrays(columns, schema=self.schema))

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            self._writer.close()
        finally:
            self._atomic.__exit__(exc_type, exc, tb)
        return False
