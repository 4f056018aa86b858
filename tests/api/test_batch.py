"""tcpe_cli.batch and BatchResult against what ``tcpe batch`` writes and prints for the same
trials."""

import json
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from _shared import SAMPLE_DATA

import tcpe_cli
from tcpe_cli.api import FailedTrial, TcpeWarning, TrialSummary
from tcpe_cli.errors import InputFileError, SelectionError
from tcpe_cli.output.parquet import METADATA_KEY
from tcpe_cli.pipeline.table1 import PAPER_TABLE1, TABLE_METHODS

STEMS = [f"pendulum_trial{k}" for k in range(1, 6)]


def tcpe_batch(*args, cwd: Path) -> subprocess.CompletedProcess:
    """The command itself, in its own process, as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "tcpe_cli.cli", "batch", *map(str, args)],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )


@pytest.fixture(scope="module")
def trials(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("trials") / "sample"
    shutil.copytree(SAMPLE_DATA, folder)
    return folder


@pytest.fixture(scope="module")
def cli_out(trials) -> Path:
    out = trials.parent / "cli"
    done = tcpe_batch(trials, "--out", out, cwd=trials.parent)
    assert done.returncode == 0, done.stderr
    return out


@pytest.fixture(scope="module")
def api(trials):
    out = trials.parent / "api"
    return tcpe_cli.batch(trials, out=out), out


@pytest.mark.slow
def test_batch_writes_what_tcpe_batch_writes(api, cli_out):
    result, out = api
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in cli_out.iterdir())
    for stem in STEMS:  # the per-trial Parquet and reports, byte for byte
        for suffix in (".tcpe.parquet", ".tcpe-report.json", ".tcpe-report.md"):
            assert (out / f"{stem}{suffix}").read_bytes() == (
                cli_out / f"{stem}{suffix}"
            ).read_bytes(), stem + suffix
    for name in ("tcpe-report.json", "tcpe-report.md"):
        assert (out / name).read_bytes() == (cli_out / name).read_bytes()
    assert result.report_paths == [out / "tcpe-report.md", out / "tcpe-report.json"]


@pytest.mark.slow
def test_the_pooled_report_is_the_pooled_json(api, cli_out):
    result, _ = api
    pooled = json.loads((cli_out / "tcpe-report.json").read_text())
    assert result.report.to_dict() == pooled
    assert result.report._repr_markdown_() == (cli_out / "tcpe-report.md").read_text()
    assert "<table>" in result.report._repr_html_()
    assert "<table>" in result._repr_html_()
    table = result.report.to_frame()
    assert list(table.index) == list(TABLE_METHODS)  # the paper's six, then those beyond
    assert table.loc["combined", "rmse"] == pytest.approx(pooled["methods"]["combined"]["rmse"])
    assert pooled["settings"]["reference_given"] is False  # the default, as the command's


@pytest.mark.slow
def test_one_summary_per_trial(api, cli_out):
    result, out = api
    assert result.failed == [] and result.interrupted is None
    assert [t.name for t in result.trials] == [f"{s}.c3d" for s in STEMS[:4]] + [
        "pendulum_trial5.csv"
    ]
    pooled = json.loads((cli_out / "tcpe-report.json").read_text())
    assert [t.name for t in result.trials] == [t["path"] for t in pooled["trials"]]
    for trial, stem in zip(result.trials, STEMS):
        assert isinstance(trial, TrialSummary) and trial.note is None
        assert trial.report.to_dict() == json.loads(
            (cli_out / f"{stem}.tcpe-report.json").read_text()
        )
        assert trial.outputs[0] == out / f"{stem}.tcpe.parquet"
        assert all(p.is_file() for p in trial.outputs)
        table = pq.read_table(cli_out / f"{stem}.tcpe.parquet")
        frames = trial.frames()
        assert frames.equals(table.to_pandas())
        assert frames.attrs == json.loads(table.schema.metadata[METADATA_KEY])
    assert "5 trials" in repr(result)


@pytest.mark.slow
def test_a_list_of_files_and_a_file_that_fails(trials, tmp_path):
    broken = tmp_path / "broken.c3d"
    broken.write_bytes(b"not a c3d file at all" * 10)
    files = [trials / "pendulum_trial2.c3d", broken, trials / "pendulum_trial5.csv"]
    with pytest.warns(
        TcpeWarning,
        match=r"1 of 3 files failed \(BatchResult.failed\): "
        rf".*{broken.name}",
    ):
        result = tcpe_cli.batch(files, out=tmp_path / "api", jobs=1)
    assert [t.path for t in result.trials] == [files[0], files[2]]
    assert len(result.failed) == 1 and isinstance(result.failed[0], FailedTrial)
    path, error = result.failed[0]
    assert path == broken
    done = tcpe_batch(*files, "--out", tmp_path / "cli", "--jobs", 1, cwd=tmp_path)
    assert done.returncode == 1
    assert f"tcpe: error: {error}" in done.stderr.splitlines()  # the line the command prints
    assert result.report.to_dict() == json.loads(
        (tmp_path / "cli" / "tcpe-report.json").read_text()
    )


@pytest.mark.slow
def test_selections_as_lists_and_the_paper_comparison(trials, tmp_path):
    one = [trials / "pendulum_trial1.c3d"]
    by_text = tcpe_cli.batch(one, out=tmp_path / "a", cluster="markers5-11", jobs=1)
    by_indices = tcpe_cli.batch(
        one, out=tmp_path / "b", cluster=range(4, 11), axis=[0, 1], reference=[0, 1, 2, 3], jobs=1
    )
    a, b = by_text.report.to_dict(), by_indices.report.to_dict()
    assert a["settings"]["reference_given"] is False and b["settings"]["reference_given"] is True
    del a["settings"], b["settings"]
    assert a == b
    comparison = by_text.report.compare_paper()
    assert comparison.loc["combined", ("paper", "rmse")] == PAPER_TABLE1["combined"]["rmse"]
    assert comparison["here"].equals(by_text.report.to_frame())
    # a label is a label, even with a ',' in it: not in this trial, the trial fails, and its
    # error reaches the caller whole (class and parameter), not as text to match
    with pytest.warns(TcpeWarning, match="1 of 1 files failed"):
        failing = tcpe_cli.batch(one, out=tmp_path / "c", cluster=["SOFT,1", "SOFT2", "SOFT3"])
    (failed,) = failing.failed
    assert isinstance(failed.exception, SelectionError)
    assert failed.exception.parameter.render("cli") == "--cluster"
    assert failed.exception.path == failed.path and "cluster=: no marker 'SOFT,1'" in failed.error
    with pytest.raises(SelectionError, match="index -1 is negative"):
        tcpe_cli.batch(one, out=tmp_path / "c", cluster=[-1, 5, 6])
    with pytest.raises(InputFileError, match="no such file or folder"):
        tcpe_cli.batch(tmp_path / "nowhere")
    without = tcpe_cli.batch(one, out=tmp_path / "d", reference=None, jobs=1)
    with pytest.raises(ValueError, match="no frame was compared with a ground truth"):
        without.report.compare_paper()


def test_trial_warnings_are_tcpe_warnings_naming_the_file(trials, tmp_path):
    one = trials / "pendulum_trial1.c3d"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = tcpe_cli.batch(one, out=tmp_path, cluster="markers5-7", min_group=1, jobs=1)
    messages = [str(w.message) for w in caught if w.category is TcpeWarning]
    assert any(m.startswith(f"{one}: ") and "HD is not available" in m for m in messages)
    assert any("HD is not available" in w for w in result.trials[0].warnings)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TcpeWarning)  # filterable by its class
        tcpe_cli.batch(one, out=tmp_path, cluster="markers5-7", min_group=1, jobs=1)


def test_the_package_attribute_batch_stays_the_function():
    import tcpe_cli.batching.runner  # the package whose name is near

    assert tcpe_cli.batch is tcpe_cli.api.batch and callable(tcpe_cli.batch)
    assert tcpe_cli.BatchResult is tcpe_cli.api.BatchResult
    code = (
        "import tcpe_cli.batching.runner, tcpe_cli\n"
        "assert tcpe_cli.batch.__module__ == 'tcpe_cli.api', tcpe_cli.batch\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_readers_warning_is_an_input_file_warning(tmp_path):
    """A C3D file with blank POINT:UNITS: the reader's warning comes as InputFileWarning, once,
    naming the file; the analysis' as TcpeWarning."""
    from tcpe_cli.errors import InputFileWarning
    from tcpe_cli.io.c3d import write_c3d_arrays
    from tcpe_cli.simulate import simulate_trial

    trial = simulate_trial(11, n_cycles=1)
    path = tmp_path / "Gait.c3d"
    write_c3d_arrays(path, trial.labels, trial.points, trial.rate, units="")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = tcpe_cli.batch(
            path, out=tmp_path / "out", cluster="markers5-7", min_group=1, jobs=1
        )
    read = [str(w.message) for w in caught if w.category is InputFileWarning]
    analysed = [str(w.message) for w in caught if w.category is TcpeWarning]
    assert len(read) == 1 and read[0].startswith(f"{path}: ") and "UNITS is blank" in read[0]
    assert analysed and all("UNITS" not in m for m in analysed)
    assert read[0] == f"{path}: {result.trials[0].warnings[0]}"
