"""Issue 18, items 7 and 8: what a trial's run says it wrote, and what a rerun keeps.

- 7: every file a batch's trial lists was written, and every file written is listed (the
  sample data with every output asked for; a segmented trial, whose figures are named from its
  segments).
- 8: a rerun of the same input and settings keeps the earlier outputs it does not write itself
  (the figures of ``tcpe run`` under a ``tcpe batch`` without plots; the exports under a rerun
  without ``--export``); a rerun whose settings or input differ removes them and says why.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import pytest
from _shared import DATA, SAMPLE_DATA, SAMPLE_TRIAL, invoke

from tcpe_cli.batching.runner import run_batch
from tcpe_cli.batching.work import RunOptions, earlier_outputs_changed, process_file
from tcpe_cli.pipeline.settings import Joint, Segment, Settings

LHIP = DATA / "FunctionalLHip_first120.c3d"
STATIC = DATA / "FunctionalStatic_first10.c3d"
THIGH = "LF01,LF02,LF03,LF04,LF05"
SHANK = "LT01,LT02,LT03,LT04,LT05"


def files_in(folder: Path) -> set[Path]:
    """Every file below ``folder`` but the hidden ones (the lock) and the pooled report."""
    return {
        p for p in folder.rglob("*") if p.is_file() and not p.name.startswith((".", "tcpe-report."))
    }


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))


def quiet_batch(*args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return run_batch(*args, **kwargs)


# --- 7: what a trial lists is what was written --------------------------------------------


@pytest.mark.slow
def test_a_batch_lists_every_file_written_and_no_other(tmp_path):
    """Two sample trials (a C3D and a CSV) with figures, the per-TCPE table and both exports: 13
    kinds of output a trial may have, each listed only where it was written (0.2.0 listed all
    13 for every trial of the sample data: 50 of 65 never written)."""
    out = tmp_path / "out"
    trials = tmp_path / "trials"
    trials.mkdir()
    for name in ("pendulum_trial1.c3d", "pendulum_trial5.csv"):
        shutil.copy(SAMPLE_DATA / name, trials / name)
    run = quiet_batch(
        [trials],
        Settings(),
        out=out,
        jobs=1,
        options=RunOptions(plots=True, triangles=True, export=("c3d", "trc")),
    )
    assert len(run.finished) == 2 and not run.failures
    listed = [p for item in run.items for p in item.written]
    assert len(listed) == len(set(listed))
    assert all(p.is_file() for p in listed)
    assert set(listed) == files_in(out)
    for item in run.items:  # each trial's own: 5 tables and exports, 3 reports, 4 figures
        assert len(item.written) == 12, [p.name for p in item.written]
        assert all(p.name.startswith(item.path.stem + ".tcpe") for p in item.written)
        assert item.kept == []


@pytest.mark.slow
def test_a_segmented_trial_lists_its_segments_figures(tmp_path):
    """A thigh and a shank with a knee: the figures are each segment's and the joints', named
    so; the list is what the folder holds."""
    out = tmp_path / "out"
    settings = Settings(
        segments=(Segment("thigh", THIGH), Segment("shank", SHANK)),
        joints=(Joint("knee", "thigh", "shank", "YXZ"),),
    )
    run = quiet_batch(
        [LHIP], settings, out=out, jobs=1, options=RunOptions(plots=True, static=STATIC)
    )
    (item,) = run.items
    assert item.error is None, item.error
    stem = LHIP.stem
    figures = sorted(p.name for p in item.written if p.suffix == ".png")
    assert figures == sorted(
        [f"{stem}.tcpe-fig-{s}-{k}.png" for s in ("thigh", "shank") for k in FIGURES]
        + [f"{stem}.tcpe-fig-joints.png"]
    )
    assert set(item.written) == files_in(out)
    assert f"{stem}.tcpe-fig-angles.png" not in names(out)


FIGURES = ("angles", "strain", "rotation", "selection")


def test_process_file_returns_what_it_wrote(tmp_path):
    done = process_file(SAMPLE_TRIAL, tmp_path, Settings(), RunOptions())
    assert [p.name for p in done.written] == [
        "pendulum_trial1.tcpe.parquet",
        "pendulum_trial1.tcpe-report.md",
        "pendulum_trial1.tcpe-report.json",
    ]
    assert set(done.written) == files_in(tmp_path)


# --- 8: reruns keep what still describes them ---------------------------------------------


@pytest.fixture
def trial(tmp_path) -> Path:
    path = tmp_path / "swing.c3d"
    shutil.copy(SAMPLE_TRIAL, path)
    return path


FIGURE_FILES = [f"swing.tcpe-fig-{k}.png" for k in FIGURES] + ["swing.tcpe-report.html"]
TABLES = ["swing.tcpe-report.json", "swing.tcpe-report.md", "swing.tcpe.parquet"]


@pytest.mark.slow
def test_a_batch_after_a_run_of_the_same_analysis_keeps_its_figures(trial, tmp_path):
    """`tcpe run` (figures) then `tcpe batch` (no figures) of the same file and settings into
    one folder: the figures still describe the results, so they stay, and no warning says they
    described other ones (0.2.0 removed them, saying so)."""
    out = tmp_path / "out"
    assert invoke("run", trial, "--out", out).exit_code == 0
    pngs = {name: (out / name).read_bytes() for name in FIGURE_FILES}
    result = invoke("batch", trial, "--out", out)
    assert result.exit_code == 0, result.output
    assert "removed" not in result.output and "other results" not in result.output
    assert names(out) == sorted(FIGURE_FILES + TABLES + ["tcpe-report.json", "tcpe-report.md"])
    assert {name: (out / name).read_bytes() for name in FIGURE_FILES} == pngs
    assert "removed" not in (out / "swing.tcpe-report.md").read_text()


@pytest.mark.slow
def test_a_rerun_with_other_settings_removes_them_and_says_which(trial, tmp_path):
    out = tmp_path / "out"
    assert invoke("run", trial, "--out", out).exit_code == 0
    result = invoke("batch", trial, "--out", out, "--threshold", "0.3")
    assert result.exit_code == 0, result.output
    warning = [line for line in result.output.splitlines() if "removed" in line]
    assert len(warning) == 1, result.output
    assert "no longer describe this trial (other settings: threshold 0.1 -> 0.3)" in warning[0]
    assert all(name in warning[0] for name in FIGURE_FILES)
    assert names(out) == sorted(TABLES + ["tcpe-report.json", "tcpe-report.md"])


@pytest.mark.slow
def test_a_rerun_without_export_keeps_the_exports_until_the_poses_change(trial, tmp_path):
    """The exports (and the markers table of their poses) stay through a rerun without
    --export of the same settings; a rerun with another pose method removes them, naming it."""
    out = tmp_path / "out"
    assert invoke("run", trial, "--out", out, "--no-plots", "--export", "c3d,trc").exit_code == 0
    exports = ["swing.tcpe-markers.parquet", "swing.tcpe.c3d", "swing.tcpe.trc"]
    before = {name: (out / name).read_bytes() for name in exports}
    result = invoke("run", trial, "--out", out, "--no-plots")
    assert result.exit_code == 0, result.output
    assert "removed" not in result.output
    assert names(out) == sorted(TABLES + exports)
    assert {name: (out / name).read_bytes() for name in exports} == before

    result = invoke("run", trial, "--out", out, "--no-plots", "--pose-method", "RB")
    assert result.exit_code == 0, result.output
    warning = [line for line in result.output.splitlines() if "removed" in line]
    assert len(warning) == 1, result.output
    assert 'pose_method "combined" -> "RB"' in warning[0]
    assert all(name in warning[0] for name in exports)
    assert names(out) == TABLES


def test_result_save_keeps_and_removes_the_exports_as_tcpe_run_does(trial, tmp_path):
    """Result.save, the Python door, decides about an earlier run's exports as tcpe run does:
    kept through a save without them of the same settings, removed with another pose method."""
    import tcpe_cli

    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tcpe_cli.analyse(trial, export=["trc"]).save(out, plots=False)
        exports = ["swing.tcpe-markers.parquet", "swing.tcpe.trc"]
        before = {name: (out / name).read_bytes() for name in exports}
        tcpe_cli.analyse(trial).save(out, plots=False)
        assert names(out) == sorted(TABLES + exports)
        assert {name: (out / name).read_bytes() for name in exports} == before
        tcpe_cli.analyse(trial, pose_method="RB").save(out, plots=False)
    assert names(out) == TABLES
    report = (out / "swing.tcpe-report.md").read_text()
    assert 'pose_method "combined" -> "RB"' in report


@pytest.mark.slow
def test_a_changed_trial_file_removes_them_saying_the_file_changed(trial, tmp_path):
    out = tmp_path / "out"
    assert invoke("run", trial, "--out", out).exit_code == 0
    shutil.copy(SAMPLE_DATA / "pendulum_trial2.c3d", trial)  # another recording, same name
    result = invoke("run", trial, "--out", out, "--no-plots")
    assert result.exit_code == 0, result.output
    warning = [line for line in result.output.splitlines() if "removed" in line]
    assert len(warning) == 1, result.output
    assert "(the trial file has changed: its SHA-256 differs)" in warning[0]
    assert names(out) == TABLES


def test_outputs_whose_table_is_gone_are_removed_saying_so(trial, tmp_path):
    """Figures whose results table was deleted: nothing says what they describe, so they go."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "swing.tcpe-fig-angles.png").write_bytes(b"an earlier figure")
    done = process_file(trial, out, Settings(), RunOptions())
    (warning,) = [w for w in done.errors.warnings if "removed" in w]
    assert "no table records what they describe (swing.tcpe.parquet is missing" in warning
    assert done.removed == [out / "swing.tcpe-fig-angles.png"] and done.kept == []
    assert names(out) == TABLES


def test_what_changed_names_the_static_and_the_version(tmp_path):
    process_file(SAMPLE_TRIAL, tmp_path, Settings(), RunOptions())
    table = tmp_path / "pendulum_trial1.tcpe.parquet"
    from tcpe_cli.batching.work import _recorded

    now = _recorded(table)
    assert now is not None and earlier_outputs_changed(table, now) is None
    assert earlier_outputs_changed(table, {**now, "source": "elsewhere/x.c3d"}) is None
    newer = {**now, "tcpe_cli_version": "9.9.9"}
    assert f"written by tcpe-cli {now['tcpe_cli_version']}, this is 9.9.9" in str(
        earlier_outputs_changed(table, newer)
    )
    static = {**now, "static": {"source": "s.c3d", "source_sha256": "ab", "frames": None}}
    assert "made without a static trial" in str(earlier_outputs_changed(table, static))
