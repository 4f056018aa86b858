"""What the command line says, once and plainly (issue 11): a file's warnings as one line each,
``tcpe: warning: FILE: message``, never also as a raw Python warning, and from a batch not in
the middle of its progress lines; and the smaller messages: an axis vector of two numbers, an
``--out`` that is a file, a CSV that is UTF-16 text or a C3D file, ``--compare-paper`` without a
ground truth."""

from __future__ import annotations

import re
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from _shared import DATA, SAMPLE_DATA, TCPE, invoke

from tcpe_cli.errors import InputFileError, SelectionError
from tcpe_cli.io import InputFileWarning, read_trial
from tcpe_cli.io.c3d import write_c3d_arrays
from tcpe_cli.pipeline.labels import parse_axis
from tcpe_cli.simulate import simulate_trial

BLANK_UNITS = "POINT:UNITS is blank: coordinates read as mm"


def tcpe(*args, cwd: Path) -> subprocess.CompletedProcess:
    """The console script, as a user runs it: Python's default warning filters, real stderr."""
    return subprocess.run(
        [TCPE, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300, check=False
    )


@pytest.fixture(scope="module")
def blank_units(tmp_path_factory):
    """Two pendulum trials whose C3D files leave POINT:UNITS blank (read as mm, with a warning),
    in a folder 'trials'."""
    folder = tmp_path_factory.mktemp("blank") / "trials"
    folder.mkdir()
    trial = simulate_trial(11, n_cycles=1)
    for name in ("Gait.c3d", "Walk.c3d"):
        write_c3d_arrays(folder / name, trial.labels, trial.points, trial.rate, units="")
    return folder


def warning_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if BLANK_UNITS in line]


# --- (b) a file's warnings: one line each, once ----------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("command", ["info", "run"])
def test_a_file_warning_is_one_line_once(blank_units, command, tmp_path):
    args = ["--no-plots", "--out", tmp_path] if command == "run" else []
    done = tcpe(command, "trials/Gait.c3d", *args, cwd=blank_units.parent)
    assert done.returncode == 0, done.stderr
    assert "InputFileWarning" not in done.stderr and ".py:" not in done.stderr, done.stderr
    assert warning_lines(done.stderr) == [f"tcpe: warning: trials/Gait.c3d: {BLANK_UNITS}"]


@pytest.mark.slow
@pytest.mark.parametrize("jobs", ["1", "2"])
def test_batch_prints_each_trials_warnings_once_apart_from_its_progress(
    blank_units, jobs, tmp_path
):
    done = tcpe("batch", "trials", "--jobs", jobs, "--out", tmp_path, cwd=blank_units.parent)
    assert done.returncode == 0, done.stderr
    assert "InputFileWarning" not in done.stderr and ".py:" not in done.stderr, done.stderr
    names = ("Gait.c3d", "Walk.c3d")
    assert sorted(warning_lines(done.stderr)) == [
        f"tcpe: warning: trials/{name}: {BLANK_UNITS}" for name in names
    ]
    lines = done.stderr.splitlines()
    progress = [line.split(" ", 1) for line in lines if line.startswith("[")]
    assert sorted(p[0] for p in progress) == ["[1/2]", "[2/2]"]
    assert sorted(p[1] for p in progress) == [f"trials/{name} ok" for name in names]
    assert all(line.startswith(("[", "tcpe: ")) for line in lines), done.stderr


def test_the_library_still_warns_naming_the_file_and_keeps_the_text_without_it(blank_units):
    path = blank_units / "Gait.c3d"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputFileWarning)
        trial = read_trial(path)
    assert [str(w.message) for w in caught] == [f"{path}: {BLANK_UNITS}"]
    assert trial.warnings == (BLANK_UNITS,)


# --- (c) the smaller messages ----------------------------------------------------------------


LABELS = ("AXIS1", "AXIS2", "T1", "T2")


@pytest.mark.parametrize("text", ["1,2", "1, 2", "0,1,0,1", "7"])
def test_an_axis_vector_needs_three_components(text):
    with pytest.raises(SelectionError, match="a vector needs three components") as info:
        parse_axis(text, LABELS)
    assert "Did you mean" not in str(info.value)


def test_numeric_labels_are_still_markers_in_the_axis():
    assert parse_axis("1,2", ("1", "2", "3")) == (None, [0, 1])
    assert parse_axis("S:1,S:2", ("S:1", "S:2")) == (None, [0, 1])


def test_run_with_a_two_number_axis_is_one_usage_line(blank_units, tmp_path):
    result = invoke("run", blank_units / "Gait.c3d", "--axis", "1,2", "--out", tmp_path)
    assert result.exit_code == 2, result.output
    assert (
        result.output.strip()
        .splitlines()[-1]
        .endswith(
            "--axis: a vector needs three components x,y,z (as '0,1,0'), got 2 in '1,2'; or give "
            "two markers, or a lab axis x, y or z"
        )
    )


@pytest.mark.slow
@pytest.mark.parametrize("command", ["run", "batch"])
@pytest.mark.parametrize(
    "out,said",
    [
        ("afile", "afile: expected an output folder, found a file"),
        ("afile/sub", "afile/sub: expected an output folder, but afile is a file"),
    ],
)
def test_an_out_that_is_a_file_is_one_line(blank_units, tmp_path, command, out, said):
    (tmp_path / "afile").write_text("keep me")
    done = tcpe(command, blank_units / "Gait.c3d", "--out", out, "--no-plots", cwd=tmp_path)
    assert done.returncode == 1, done.stderr
    errors = [line for line in done.stderr.splitlines() if line.startswith("tcpe: error:")]
    assert errors == [f"tcpe: error: {said}"], done.stderr
    assert "File exists" not in done.stderr and "[1/1]" not in done.stderr
    assert (tmp_path / "afile").read_text() == "keep me"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.fixture(scope="module")
def nexus_text():
    return (DATA / "pyomeca_markers_first60.csv").read_text(encoding="utf-8")


@pytest.mark.parametrize(
    "encoding,found",
    [
        ("utf-16", "found UTF-16 text: export the CSV as UTF-8 or ASCII"),  # with its BOM
        ("utf-16-le", "found UTF-16 text (without a byte-order mark)"),
        ("utf-16-be", "found UTF-16 text (without a byte-order mark)"),
        ("utf-32", "found UTF-32 text"),
    ],
)
def test_a_utf16_csv_is_said_to_be_utf16(nexus_text, tmp_path, encoding, found):
    path = tmp_path / "export.csv"
    path.write_bytes(nexus_text.encode(encoding))
    with pytest.raises(
        InputFileError, match=re.escape(f"expected UTF-8 or ASCII text, {found}")
    ) as info:
        read_trial(path)
    assert "Trajectories" not in str(info.value) and info.value.path == path


@pytest.mark.parametrize("name", ["pc_real.c3d", "Dec_real.c3d", "pycgm_Sample_Static_first40.c3d"])
def test_a_c3d_file_named_csv_is_said_to_be_c3d(tmp_path, name):
    path = shutil.copy(DATA / name, tmp_path / "trial.csv")
    with pytest.raises(InputFileError, match="found a C3D file .* named .csv: rename it to .c3d"):
        read_trial(path)


def test_binary_data_named_csv_is_said_to_be_binary(tmp_path):
    path = tmp_path / "noise.csv"
    path.write_bytes(b"Trajectories\n" + np.random.default_rng(3).bytes(5000))
    with pytest.raises(InputFileError, match="found binary data"):
        read_trial(path)


@pytest.mark.slow
def test_compare_paper_with_reference_none_says_so_once(blank_units, tmp_path):
    base = (
        "batch",
        blank_units,
        "--reference",
        "none",
        "--cluster",
        "markers5-11",
        "--out",
        tmp_path,
        "--jobs",
        "1",
    )
    said = (
        "tcpe: warning: --compare-paper is ignored with --reference none: the paper's "
        "Table 1 holds errors against a ground truth"
    )
    result = invoke(*base, "--compare-paper")
    assert result.exit_code == 0, result.output
    assert result.output.splitlines().count(said) == 1
    assert "paper" not in invoke(*base).output


def test_a_joint_between_segments_no_trial_has_is_one_error_before_the_batch(tmp_path):
    """A batch of C3D and CSV files has the given segments in every trial: a joint to another
    is refused once, up front, not once a trial."""
    out = tmp_path / "out"
    result = invoke(
        "batch",
        SAMPLE_DATA,
        "--segment",
        "rod=markers5-11",
        "--joint",
        "knee=rod:shank",
        "--out",
        out,
    )
    assert result.exit_code == 2, result.output
    assert result.stderr.count("\n") == 1, result.stderr
    assert "--joint knee: no segment 'shank' (segments: rod)" in result.stderr
    assert not out.exists() or not any(out.rglob("*.parquet"))
