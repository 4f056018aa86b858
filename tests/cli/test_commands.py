"""The tcpe command line, through typer's CliRunner."""

import json
import shutil

import numpy as np
import pyarrow.parquet as pq
import pytest
from _shared import TCPE, invoke

from tcpe_cli.io import read_trial, write_c3d, write_vicon_csv
from tcpe_cli.pipeline.table1 import TABLE_METHODS
from tcpe_cli.simulate import simulate_trial


@pytest.fixture(scope="module")
def trials(tmp_path_factory):
    """One short simulated pendulum trial as C3D and as Vicon CSV."""
    folder = tmp_path_factory.mktemp("trials")
    trial = simulate_trial(11, n_cycles=1)
    write_c3d(trial, folder / "short.c3d")
    write_vicon_csv(trial, folder / "short.csv", subject="Pendulum")
    return folder


def test_info_numbers_every_marker(trials):
    result = invoke("info", trials / "short.c3d")
    assert result.exit_code == 0, result.output
    assert "rate:        120 Hz" in result.output
    trial = read_trial(trials / "short.c3d")
    for k, label in enumerate(trial.labels, start=1):
        assert f"{k:>3}  {label}" in result.output


def test_run_writes_every_output_and_prints_table1(trials, tmp_path):
    result = invoke("run", trials / "short.c3d", "--out", tmp_path, "--no-plots")
    assert result.exit_code == 0, result.output
    assert "| combined |" in result.output and "% improvement" in result.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["short.tcpe-report.json", "short.tcpe-report.md", "short.tcpe.parquet"]
    report = json.loads((tmp_path / "short.tcpe-report.json").read_text())
    assert set(report) >= {
        "trial",
        "frames",
        "frames_compared",
        "deformable_frames",
        "deformable_rule",
        "methods",
        "deformation",
    }
    assert list(report["methods"]) == list(TABLE_METHODS)
    assert set(report["methods"]["combined"]) == {
        "error_min",
        "error_max",
        "rmse",
        "rmse_deformable",
        "improvement_pct",
        "improvement_deformable_pct",
    }
    meta = json.loads(pq.read_schema(tmp_path / "short.tcpe.parquet").metadata[b"tcpe"])
    assert meta["cluster"] == [f"SOFT{k}" for k in range(1, 8)]
    assert meta["axis_markers"] == ["AXIS1", "AXIS2"] and len(meta["source_sha256"]) == 64


def test_triangles_writes_the_per_tcpe_table_and_changes_nothing_else(trials, tmp_path):
    plain, full = tmp_path / "plain", tmp_path / "full"
    assert invoke("run", trials / "short.c3d", "--out", plain, "--no-plots").exit_code == 0
    result = invoke("run", trials / "short.c3d", "--out", full, "--no-plots", "--triangles")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in full.iterdir()) == sorted(
        [p.name for p in plain.iterdir()] + ["short.tcpe-triangles.parquet"]
    )
    for name in ("short.tcpe.parquet", "short.tcpe-report.json", "short.tcpe-report.md"):
        assert (full / name).read_bytes() == (plain / name).read_bytes(), name
    frames = pq.read_table(plain / "short.tcpe.parquet")
    tri = pq.read_table(full / "short.tcpe-triangles.parquet")
    assert tri.num_rows == frames.num_rows * 35
    assert tri.schema.metadata[b"tcpe"] == frames.schema.metadata[b"tcpe"]
    sizes = tri.to_pandas().groupby("frame")["in_combined"].sum().to_numpy()
    np.testing.assert_array_equal(sizes, frames.column("n_combined").to_numpy())


def test_c3d_and_csv_give_the_same_angles(trials, tmp_path):
    for suffix in ("c3d", "csv"):
        result = invoke("run", trials / f"short.{suffix}", "--out", tmp_path / suffix, "--no-plots")
        assert result.exit_code == 0, result.output
    a = pq.read_table(tmp_path / "c3d" / "short.tcpe.parquet").to_pandas()
    b = pq.read_table(tmp_path / "csv" / "short.tcpe.parquet").to_pandas()
    for col in ("phi_true", "phi_combined", "phi_HD", "phi_RB"):
        np.testing.assert_allclose(a[col], b[col], atol=1e-3)


def test_reference_none_and_lab_axis(trials, tmp_path):
    result = invoke(
        "run",
        trials / "short.c3d",
        "--reference",
        "none",
        "--axis",
        "x",
        "--cluster",
        "markers5-11",
        "--out",
        tmp_path,
        "--no-plots",
    )
    assert result.exit_code == 0, result.output
    assert "no error can be computed" in result.output


def test_usage_errors_exit_2_with_one_line(trials, tmp_path):
    result = invoke(
        "run", trials / "short.c3d", "--cluster", "SOFT1,SOFT2,SOFTT3", "--out", tmp_path
    )
    assert result.exit_code == 2
    assert "no marker 'SOFTT3'" in result.output and "SOFT3" in result.output
    assert "Traceback" not in result.output
    assert not list(tmp_path.iterdir())


def test_threads_give_the_same_outputs_and_must_be_positive(trials, tmp_path):
    for threads in (1, 3):
        result = invoke(
            "run",
            trials / "short.c3d",
            "--out",
            tmp_path / str(threads),
            "--no-plots",
            "--triangles",
            "--threads",
            threads,
        )
        assert result.exit_code == 0, result.output
    for name in ("short.tcpe.parquet", "short.tcpe-triangles.parquet"):
        a = pq.read_table(tmp_path / "1" / name).to_pandas()
        b = pq.read_table(tmp_path / "3" / name).to_pandas()
        assert a.equals(b), name
    for command in ("run", "batch"):
        result = invoke(command, trials / "short.c3d", "--out", tmp_path / "bad", "--threads", 0)
        assert result.exit_code == 2
        assert "--threads: must be at least 1, got 0" in result.output
    assert not (tmp_path / "bad").exists()


def test_missing_file_exits_1(tmp_path):
    result = invoke("run", tmp_path / "nope.c3d")
    assert result.exit_code == 1
    assert "nope.c3d" in result.output and "Traceback" not in result.output


def test_batch_mirrors_folders_pools_and_lists_failures(trials, tmp_path):
    src = tmp_path / "src"
    for sub in ("a", "b"):
        (src / sub).mkdir(parents=True)
        shutil.copy(trials / "short.c3d", src / sub / "short.c3d")
    (src / "b" / "broken.c3d").write_bytes(b"not a c3d file at all" * 40)
    out = tmp_path / "out"
    result = invoke("batch", src, "--out", out, "--jobs", "2")
    assert result.exit_code == 1, result.output
    assert (out / "a" / "short.tcpe.parquet").is_file()
    assert (out / "b" / "short.tcpe.parquet").is_file()
    assert "broken.c3d" in result.output
    assert "[3/3]" in result.output  # progress, one line a file when not on a terminal
    pooled = json.loads((out / "tcpe-report.json").read_text())
    assert pooled["frames"] == 2 * pq.read_metadata(out / "a" / "short.tcpe.parquet").num_rows
    assert [t["trial"] for t in pooled["trials"]] == ["short", "short"]
    assert len(pooled["failures"]) == 1 and "broken.c3d" in pooled["failures"][0]["file"]
    assert "Files that failed" in (out / "tcpe-report.md").read_text()


def test_batch_of_nothing_fails(tmp_path):
    result = invoke("batch", tmp_path)
    assert result.exit_code == 1
    assert "no .c3d or .csv trial found" in result.output


@pytest.mark.slow
def test_batch_with_plots_links_each_trial_page(trials, tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(trials / "short.csv", src / "one.csv")
    out = tmp_path / "out"
    result = invoke("batch", src, "--out", out, "--plots", "--jobs", "1")
    assert result.exit_code == 0, result.output
    page = (out / "tcpe-report.html").read_text()
    assert 'href="one.tcpe-report.html"' in page
    assert (out / "one.tcpe-report.html").is_file()
    assert (out / "one.tcpe-fig-angles.png").is_file()


def test_a_file_named_twice_runs_once(trials, tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    shutil.copy(trials / "short.c3d", src / "short.c3d")
    out = tmp_path / "out"
    result = invoke("batch", src / "short.c3d", src, "--out", out, "--jobs", "1")
    assert result.exit_code == 0, result.output
    pooled = json.loads((out / "tcpe-report.json").read_text())
    assert [t["trial"] for t in pooled["trials"]] == ["short"]


def test_two_trials_with_one_stem_in_one_folder_are_told_apart(trials, tmp_path):
    """short.c3d and short.csv in one folder both run, their outputs named from the whole file
    name (issue #11; tests/test_archives.py tests the rule further)."""
    result = invoke("batch", trials, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "out" / "short.c3d.tcpe.parquet").is_file()
    assert (tmp_path / "out" / "short.csv.tcpe.parquet").is_file()


@pytest.mark.slow
def test_sigterm_leaves_no_partial_output(tmp_path):
    """A run killed with SIGTERM while it writes (the per-TCPE table, streamed into the staging
    folder) removes its temporary files and its staging folder."""
    import signal
    import subprocess
    import time

    trial = simulate_trial(12, n_cycles=1)
    long = np.tile(trial.points, (120, 1, 1))
    from tcpe_cli.trial import Trial

    write_vicon_csv(Trial(trial.labels, long, 120.0), tmp_path / "long.csv", subject="P")
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [TCPE, "run", tmp_path / "long.csv", "--out", out, "--no-plots", "--triangles"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 120
    while not (out.exists() and any(p.suffix == ".part" for p in out.glob(".tcpe-staging.*/*"))):
        assert proc.poll() is None, "the run ended before it began writing"
        assert time.time() < deadline
        time.sleep(0.05)
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    assert proc.returncode != 0
    assert list(out.iterdir()) == []


def test_run_says_what_is_wrong_with_its_options_before_what_is_wrong_with_the_file(
    trials, tmp_path
):
    """tcpe run starts parsing a C3D file before it checks its options (the parse then runs
    while the rest loads); the options' errors still come first, the file's after them."""
    truncated = tmp_path / "truncated.c3d"
    truncated.write_bytes((trials / "short.c3d").read_bytes()[:3000])
    cases = [
        (["--parse-timeout", "0"], "--parse-timeout: must be more than 0"),
        (["--threshold", "2"], "--threshold: must be between 0 and 1"),
        (["--threads", "0"], "--threads: must be at least 1"),
        ([], "truncated"),
    ]
    for options, message in cases:
        for file in (truncated, tmp_path / "missing.c3d", trials / "short.c3d"):
            if not options and file.name == "short.c3d":
                continue  # nothing wrong
            result = invoke("run", file, "--out", tmp_path / "out", "--no-plots", *options)
            expected = "no such file" if not options and file.name == "missing.c3d" else message
            assert result.exit_code != 0 and expected in result.output, result.output
    assert not (tmp_path / "out").exists()


def test_run_writes_beside_the_file_by_default(trials, tmp_path):
    shutil.copy(trials / "short.csv", tmp_path / "here.csv")
    result = invoke("run", tmp_path / "here.csv", "--no-plots")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "here.tcpe.parquet").is_file()
    assert (tmp_path / "here.tcpe-report.json").is_file()


def test_starting_the_command_line_loads_no_heavy_library():
    import subprocess
    import sys

    code = (
        "import sys\nfrom typer.testing import CliRunner\nfrom tcpe_cli.cli import app\n"
        "CliRunner().invoke(app, ['--help'])\n"
        "print([m for m in ('pyarrow', 'pandas', 'ezc3d', 'matplotlib', 'dask') "
        "if m in sys.modules])"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"
