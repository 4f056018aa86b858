"""The Parquet tables of a trial's results: the per-frame table (its columns, metadata and
schema without a reference) and the per-TCPE table streamed chunk by chunk."""

import json

import numpy as np
import pyarrow.parquet as pq
import pytest
from _synthetic import pendulum

from tcpe_cli.engine import METHODS
from tcpe_cli.output.parquet import METADATA_KEY, TriangleTableWriter, frame_table, write_frames
from tcpe_cli.output.report import report_markdown
from tcpe_cli.pipeline.analysis import analyse_trial
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.pipeline.table1 import ReportKind, table1, trial_errors

FRAME_COLUMNS = (
    ["frame", "time_s"]
    + [f"phi_{m}" for m in METHODS]
    + [f"q_{m}_{c}" for m in METHODS for c in "wxyz"]
    + [f"t_{m}_{c}" for m in METHODS for c in "xyz"]
    + [
        "E_max_all",
        "E_max_combined",
        "E_HD",
        "dphi_max_all",
        "dphi_max_combined",
        "n_tcpe",
        "n_E",
        "n_dphi",
        "n_combined",
        "n_combined3",
        "deformable",
    ]
)


def test_frame_table_columns_and_metadata(tmp_path):
    trial, _ = pendulum()
    tr = analyse_trial(trial, Settings())
    path = tmp_path / "t.tcpe.parquet"
    write_frames(tr, path, {"threshold": 0.1})
    table = pq.read_table(path)
    assert table.column_names == FRAME_COLUMNS
    assert json.loads(table.schema.metadata[METADATA_KEY]) == {"threshold": 0.1}
    df = table.to_pandas()
    assert df["frame"].iloc[0] == 10 and df["time_s"].iloc[1] == pytest.approx(1 / 120)
    assert (df["n_tcpe"] == 20).all()
    q = df[[f"q_combined_{c}" for c in "wxyz"]].to_numpy()
    assert np.allclose(np.linalg.norm(q, axis=1), 1) and (q[:, 0] >= 0).all()


def test_no_reference_keeps_the_schema():
    trial, _ = pendulum()
    tr = analyse_trial(trial, Settings(reference=None, axis="x"))
    table = frame_table(tr)
    assert table.column_names == FRAME_COLUMNS
    assert np.isnan(table.column("phi_true").to_numpy()).all()
    report = table1([trial_errors(tr, "t")], "t")
    assert report.kind is ReportKind.ANGLES and "no error can be computed" in report.note
    assert "no error can be computed" in report.to_dict()["no_reference"]
    assert "angle_min" in report.methods["combined"]
    assert "no error can be computed" in report_markdown(report)


def test_triangle_table_streams_one_row_per_frame_and_tcpe(tmp_path):
    trial, _ = pendulum(n_frames=300)
    path = tmp_path / "t.tcpe-triangles.parquet"
    with TriangleTableWriter(path, [f"T{k}" for k in range(20)], trial.first_frame, {"k": 1}) as w:
        tr = analyse_trial(trial, Settings(), on_chunk=w.write)
    df = pq.read_table(path).to_pandas()
    assert list(df.columns) == [
        "frame",
        "tcpe",
        "phi",
        "E_norm",
        "dphi_norm",
        "N_E",
        "N_dphi",
        "N_combined",
        "in_E",
        "in_dphi",
        "in_combined",
        "dt_norm",
        "N_t",
        "in_combined3",
    ]
    assert len(df) == 300 * 20
    assert df["frame"].iloc[0] == 10 and df["tcpe"].iloc[21] == "T1"
    sizes = df.groupby("frame")["in_combined"].sum().to_numpy()
    np.testing.assert_array_equal(sizes, tr.result.group_size["combined"])


def test_failed_write_leaves_no_partial_file_and_keeps_the_old_one(tmp_path):
    trial, _ = pendulum(n_frames=300)
    path = tmp_path / "t.tcpe-triangles.parquet"
    path.write_bytes(b"earlier output")

    def explode(chunk):
        raise KeyboardInterrupt

    with (
        pytest.raises(KeyboardInterrupt),
        TriangleTableWriter(path, [f"T{k}" for k in range(20)], trial.first_frame) as w,
    ):
        analyse_trial(trial, Settings(), on_chunk=lambda c: (w.write(c), explode(c)))
    assert path.read_bytes() == b"earlier output"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
