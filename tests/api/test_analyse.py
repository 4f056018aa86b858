"""The Python API (tcpe_cli.analyse, Result) against what ``tcpe run`` writes for the same file."""

import json
import shutil
import subprocess
import sys
import warnings
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from _shared import DATA, SAMPLE_TRIAL, invoke
from matplotlib.figure import Figure

import tcpe_cli
from tcpe_cli.api import TcpeWarning
from tcpe_cli.errors import SelectionError
from tcpe_cli.io import read_trial
from tcpe_cli.output.parquet import METADATA_KEY, TriangleTableWriter
from tcpe_cli.pipeline.table1 import TABLE_METHODS

SAMPLE = SAMPLE_TRIAL


def tcpe(*args):
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    return result


@pytest.fixture(scope="module")
def trial_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("trial") / SAMPLE.name
    shutil.copyfile(SAMPLE, path)
    return path


@pytest.fixture(scope="module")
def cli_out(trial_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli")
    tcpe("run", trial_file, "--no-plots", "--out", out)
    return out


@pytest.fixture(scope="module")
def result(trial_file):
    return tcpe_cli.analyse(trial_file)


def parquet_frame(path: Path):
    table = pq.read_table(path)
    return table.to_pandas(), json.loads(table.schema.metadata[METADATA_KEY])


def test_frames_equal_the_parquet_of_tcpe_run(result, cli_out):
    frame, metadata = parquet_frame(cli_out / "pendulum_trial1.tcpe.parquet")
    assert list(result.frames.columns) == list(frame.columns)
    assert result.frames.equals(frame)
    assert result.frames.attrs == metadata


def test_report_equals_the_json_report(result, cli_out):
    expected = json.loads((cli_out / "pendulum_trial1.tcpe-report.json").read_text())
    assert result.report.to_dict() == expected
    assert (
        result.report._repr_markdown_() == (cli_out / "pendulum_trial1.tcpe-report.md").read_text()
    )
    assert "<table>" in result.report._repr_html_()
    table = result.report.to_frame()
    assert list(table.index) == list(TABLE_METHODS)  # the paper's six, then those beyond
    assert table.loc["combined", "rmse"] == pytest.approx(expected["methods"]["combined"]["rmse"])
    assert result.report.kind is result.report.report.kind  # the Report's attributes read through


def test_rotations_are_the_parquet_quaternions_scalar_last(result):
    frames = result.frames
    q = frames[[f"q_combined_{c}" for c in "wxyz"]].to_numpy()
    q = q[np.isfinite(q).all(-1)]
    rotations = result.rotations("combined")
    assert len(rotations) == len(q) > 0
    np.testing.assert_allclose(rotations.as_quat(), q[:, [1, 2, 3, 0]], atol=1e-12)
    with pytest.raises(ValueError, match="method must be one of"):
        result.rotations("nope")


def test_triangles_have_the_per_tcpe_columns(result):
    table = result.triangles()
    assert list(table.columns) == [name for name, _ in TriangleTableWriter.SCHEMA_FIELDS]
    n_tcpes = len(result.trial_result.tcpe_labels)
    assert len(table) == len(result.frames) * n_tcpes
    assert list(table["tcpe"].cat.categories) == result.trial_result.tcpe_labels
    first = table[table["frame"] == result.frames["frame"].iloc[0]]
    assert list(first["tcpe"]) == result.trial_result.tcpe_labels


@pytest.mark.slow
def test_selections_as_lists_of_labels_and_of_indices(trial_file):
    labels = read_trial(trial_file).labels
    by_text = tcpe_cli.analyse(
        trial_file, cluster="markers5-11", reference="markers1-4", axis="markers1-2"
    )
    by_labels = tcpe_cli.analyse(
        trial_file, cluster=list(labels[4:11]), reference=list(labels[:4]), axis=list(labels[:2])
    )
    by_indices = tcpe_cli.analyse(
        trial_file, cluster=range(4, 11), reference=[0, 1, 2, 3], axis=(0, 1)
    )
    for other in (by_labels, by_indices):
        assert other.frames.equals(by_text.frames)
        assert other.frames.attrs == by_text.frames.attrs
    with pytest.raises(SelectionError, match="index 40 is out of range"):
        tcpe_cli.analyse(trial_file, cluster=[4, 5, 40])


def test_a_label_with_a_comma_is_selected_by_its_position(trial_file):
    trial = read_trial(trial_file)
    labels = list(trial.labels)
    labels[4] = "SOFT,1"
    trial = replace(trial, labels=tuple(labels), source=None)
    by_labels = tcpe_cli.analyse(trial, cluster=labels[4:11])
    by_indices = tcpe_cli.analyse(trial, cluster=list(range(4, 11)))
    assert by_labels.frames.equals(by_indices.frames)
    assert by_labels.frames.attrs["cluster"][0] == "SOFT,1"
    with pytest.raises(SelectionError, match="no marker 'SOFT,2'"):
        tcpe_cli.analyse(trial, cluster=["SOFT,2", "SOFT2", "SOFT3"])


@pytest.mark.slow
def test_without_reference_as_tcpe_run_reference_none(trial_file, tmp_path):
    result = tcpe_cli.analyse(trial_file, reference=None)
    tcpe("run", trial_file, "--no-plots", "--reference", "none", "--out", tmp_path)
    frame, metadata = parquet_frame(tmp_path / "pendulum_trial1.tcpe.parquet")
    assert result.frames.equals(frame) and result.frames.attrs == metadata
    assert result.frames["phi_true"].isna().all()
    expected = json.loads((tmp_path / "pendulum_trial1.tcpe-report.json").read_text())
    assert result.report.to_dict() == expected
    assert "no_reference" in expected


def test_save_writes_what_tcpe_run_writes(result, cli_out, tmp_path):
    paths = result.save(tmp_path / "saved", plots=False)
    assert sorted(p.name for p in paths) == sorted(p.name for p in cli_out.iterdir())
    assert sorted(p.name for p in (tmp_path / "saved").iterdir()) == sorted(p.name for p in paths)
    frame, metadata = parquet_frame(tmp_path / "saved" / "pendulum_trial1.tcpe.parquet")
    expected, expected_metadata = parquet_frame(cli_out / "pendulum_trial1.tcpe.parquet")
    assert frame.equals(expected) and metadata == expected_metadata
    for name in ("pendulum_trial1.tcpe-report.json", "pendulum_trial1.tcpe-report.md"):
        assert (tmp_path / "saved" / name).read_bytes() == (cli_out / name).read_bytes()


def test_save_with_triangles_writes_the_per_tcpe_table_as_tcpe_run_does(result, tmp_path):
    paths = result.save(tmp_path / "saved", plots=False, triangles=True)
    tcpe("run", result._source, "--no-plots", "--triangles", "--out", tmp_path / "cli")
    assert sorted(p.name for p in paths) == sorted(p.name for p in (tmp_path / "cli").iterdir())
    name = "pendulum_trial1.tcpe-triangles.parquet"
    saved, written = (pq.read_table(tmp_path / d / name).to_pandas() for d in ("saved", "cli"))
    assert saved.equals(written) and len(saved) == 35 * len(result.frames)
    assert saved.equals(result.triangles().astype({"tcpe": saved["tcpe"].dtype}))


@pytest.mark.slow
def test_save_with_plots_and_figures(result, tmp_path):
    paths = result.save(tmp_path, plots=True)
    assert all(p.is_file() for p in paths)
    assert {p.suffix for p in paths} == {".parquet", ".md", ".json", ".png", ".html"}
    figures = result.figures()
    assert list(figures) == ["angles", "strain", "rotation", "selection"]
    assert all(isinstance(f, Figure) for f in figures.values())


def test_a_trial_source_is_saved_from_the_result_it_holds(trial_file, tmp_path):
    result = tcpe_cli.analyse(read_trial(trial_file))
    written = result.save(tmp_path, plots=False)
    assert sorted(p.name for p in written) == sorted(p.name for p in tmp_path.iterdir())
    saved = pq.read_table(written[0])
    for column in ("phi_true", "phi_combined"):  # the held result's values, written as they are
        assert np.array_equal(
            saved[column].to_numpy(), result.frames[column].to_numpy(), equal_nan=True
        )


def test_analysis_warnings_are_tcpe_warnings(trial_file):
    with pytest.warns(TcpeWarning, match="HD is not available"):
        result = tcpe_cli.analyse(trial_file, cluster="markers5-7", min_group=1)
    assert any("HD is not available" in w for w in result.report.warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TcpeWarning)  # filterable by its class
        tcpe_cli.analyse(trial_file, cluster="markers5-7", min_group=1)


def test_import_stays_light_and_exports_the_api():
    code = (
        "import sys, tcpe_cli\n"
        "assert not {'numpy', 'pandas', 'matplotlib'} & set(sys.modules), sys.modules\n"
        "assert all(getattr(tcpe_cli, name) is not None for name in tcpe_cli.__all__)\n"
        "assert 'matplotlib' not in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    assert tcpe_cli.analyse is tcpe_cli.api.analyse and tcpe_cli.Trial is tcpe_cli.trial.Trial
    with pytest.raises(AttributeError):
        tcpe_cli.no_such_name  # noqa: B018


@pytest.mark.slow
def test_the_default_reference_must_be_rigid_a_passed_one_is_warned_about():
    """As on the command line: left out, markers 1-4 are refused where they are not rigid;
    passed, even as the same text, they are the caller's choice (a warning)."""
    not_rigid = DATA / "pc_real.c3d"  # markers 1-4 on foot and shank
    cluster = "RTH1,RTH2,RTH3,RSK2"
    with pytest.raises(
        SelectionError,
        match="the default rigid reference, markers1-4 .* is not rigid in this trial",
    ):
        tcpe_cli.analyse(not_rigid, cluster=cluster)
    labels = read_trial(not_rigid).labels
    results = []
    for reference in ("markers1-4", [0, 1, 2, 3], list(labels[:4])):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            results.append(tcpe_cli.analyse(not_rigid, cluster=cluster, reference=reference))
        assert [
            w
            for w in caught
            if issubclass(w.category, TcpeWarning)
            and "the reference markers are not rigid" in str(w.message)
        ], reference
    assert all(r.frames.equals(results[0].frames) for r in results)
    assert results[0].trial_result.settings.reference_given
    assert not tcpe_cli.analyse(SAMPLE).trial_result.settings.reference_given  # rigid: used
