"""Bad input through the command line: one clear line naming the file, the right exit status,
no traceback, and no output left behind (issue 4's list of cases)."""

import numpy as np
import pytest
from _shared import DATA, TCPE, runner

from tcpe_cli.cli import app
from tcpe_cli.io import write_c3d, write_vicon_csv
from tcpe_cli.simulate import simulate_trial
from tcpe_cli.trial import Trial


@pytest.fixture(scope="module")
def base():
    return simulate_trial(31, n_cycles=1)


def run(*args):
    return runner.invoke(app, ["run", *map(str, args), "--no-plots"])


def assert_refused(result, code, *words, out=None):
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    lines = [ln for ln in result.output.splitlines() if ln.startswith("tcpe: error:")]
    assert len(lines) == 1, result.output
    for w in words:
        assert w in lines[0], lines[0]
    if out is not None:
        assert not any(out.iterdir()) if out.exists() else True


def variant(tmp_path, base, name, points=None, labels=None, csv=False):
    trial = Trial(labels or base.labels, base.points if points is None else points, base.rate)
    path = tmp_path / name
    (write_vicon_csv if csv else write_c3d)(trial, path)
    return path


@pytest.mark.parametrize("name", ["Empty.c3d", "badParameterOffset.c3d", "sgi_int.c3d"])
def test_unreadable_real_files(name, tmp_path):
    assert_refused(run(DATA / name, "--out", tmp_path), 1, name, out=tmp_path)


def test_missing_path_and_folder(tmp_path):
    assert_refused(run(tmp_path / "missing.c3d"), 1, "missing.c3d")
    folder = tmp_path / "folder.c3d"
    folder.mkdir()
    assert_refused(run(folder), 1, "folder.c3d")


def test_random_bytes_and_truncated_c3d(tmp_path, base):
    junk = tmp_path / "junk.c3d"
    junk.write_bytes(np.random.default_rng(0).bytes(5000))
    assert_refused(run(junk, "--out", tmp_path / "o1"), 1, "junk.c3d")
    good = variant(tmp_path, base, "good.c3d")
    cut = tmp_path / "cut.c3d"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size * 2 // 3])
    assert_refused(run(cut, "--out", tmp_path / "o2"), 1, "cut.c3d", "truncated")


@pytest.mark.parametrize(
    "text,words",
    [
        ("Frame,Sub Frame\n1,0\n", ["no.csv", "Trajectories"]),
        (
            (
                "Trajectories\n120\n,,A:M1,,,A:M2\nFrame,Sub Frame,X,Y,Z,X,Y,Z\n,,mm,mm,mm,mm,mm,mm\n"
                "1,0,1,2,3,4,5,6\n2,0,1,2\n"
            ),
            ["ragged.csv", "line 7"],
        ),
        (
            "Trajectories\n120\n,,A:M1,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,2,abc\n",
            ["nonnum.csv", "line 6"],
        ),
        ("Trajectories\n,,A:M1,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,2,3\n", ["norate.csv"]),
        (
            "Trajectories\n120\n,,A:M1,,\nFrame,Sub Frame,X,Y,Z\n,,in,in,in\n1,0,1,2,3\n",
            ["inches.csv"],
        ),
        (
            "Trajectories\n120\n,,A:M1,,\nFrame,Sub Frame,X,Y,Z\n,,mm,mm,mm\n1,0,1,inf,3\n",
            ["inf.csv", "line 6"],
        ),
    ],
)
def test_bad_csv(tmp_path, text, words):
    path = tmp_path / words[0]
    path.write_text(text)
    assert_refused(run(path, "--out", tmp_path / "out"), 1, *words)


@pytest.mark.slow
def test_selection_errors_are_usage_errors(tmp_path, base):
    path = variant(tmp_path, base, "t.c3d")
    out = tmp_path / "out"
    assert_refused(
        run(path, "--cluster", "SOFT1,SOFT2,SOFTX", "--out", out), 2, "SOFTX", "Available", out=out
    )
    assert_refused(run(path, "--cluster", "markers5-12", "--out", out), 2, "out of range")
    assert_refused(run(path, "--cluster", "SOFT1,SOFT2,SOFT1", "--out", out), 2, "twice")
    assert_refused(run(path, "--cluster", "SOFT1,SOFT2", "--out", out), 2, "at least 3")
    assert_refused(run(path, "--ref-frame", "100000", "--out", out), 2, "--ref-frame")


def test_coinciding_axis_markers(tmp_path, base):
    pts = base.points.copy()
    pts[:, 1] = pts[:, 0]
    assert_refused(run(variant(tmp_path, base, "ax.c3d", pts)), 2, "coincide")


def test_collinear_cluster(tmp_path, base):
    pts = base.points.copy()
    pts[:, 4:] = pts[:, 2:3] + np.linspace(1, 2, 7)[None, :, None] * (pts[:, 3:4] - pts[:, 2:3])
    assert_refused(run(variant(tmp_path, base, "line.c3d", pts)), 2, "collinear")


def test_marker_missing_everywhere_and_in_the_reference_frame(tmp_path, base):
    pts = base.points.copy()
    pts[:, 6] = np.nan
    path = variant(tmp_path, base, "gone.c3d", pts)
    assert_refused(run(path), 2, "gone.c3d", "SOFT3 is missing in every frame", "--reference none")
    result = run(path, "--cluster", "SOFT1,SOFT2,SOFT4,SOFT5", "--out", tmp_path / "ok")
    assert result.exit_code == 0, result.output
    pts = base.points.copy()
    pts[3, 6] = np.nan
    path = variant(tmp_path, base, "hole.c3d", pts)
    assert_refused(run(path, "--ref-frame", "4"), 2, "--ref-frame 4", "SOFT3 missing")


def test_a_one_frame_trial_runs_and_says_so(tmp_path, base):
    path = variant(tmp_path, base, "one.c3d", base.points[:1])
    result = run(path, "--out", tmp_path)
    assert result.exit_code == 0, result.output
    assert "single frame" in result.output


def test_many_frames_without_estimate_are_counted_and_warned(tmp_path, base):
    pts = base.points.copy()
    pts[20:, 5:] = np.nan  # two soft markers left: no TCPE after frame 20
    result = run(variant(tmp_path, base, "sparse.c3d", pts), "--out", tmp_path)
    assert result.exit_code == 0, result.output
    n = len(pts)
    assert f"{n - 20} of {n} frames had no TCPE estimate" in result.output
    assert (
        f"{n - 20} of {n} frames had no TCPE estimate"
        in (tmp_path / "sparse.tcpe-report.md").read_text()
    )


def test_debug_shows_the_traceback(tmp_path):
    result = runner.invoke(app, ["--debug", "run", str(tmp_path / "missing.c3d")])
    assert result.exit_code == 1
    assert "Traceback" in result.output


def test_corrupted_csv_bytes_read_or_refused_in_time(tmp_path, base):
    """Seeded byte corruptions of a valid Vicon CSV: each is read as a trial of the right shape
    or refused with the tool's own error, quickly."""
    import time

    from tcpe_cli.errors import InputFileError
    from tcpe_cli.io import read_trial

    good = variant(tmp_path, base, "good.csv", csv=True).read_bytes()
    rng = np.random.default_rng(7)
    for k in range(40):
        data = bytearray(good)
        for _ in range(int(rng.integers(1, 4))):
            data[int(rng.integers(0, len(data)))] = int(rng.choice(list(b"0123456789,.-\n\r xe")))
        path = tmp_path / f"mutant{k}.csv"
        path.write_bytes(bytes(data))
        start = time.perf_counter()
        try:
            trial = read_trial(path)
        except InputFileError as exc:
            assert exc.path == path
        else:
            assert trial.points.shape[1:] == (base.n_markers, 3)
            assert trial.labels == base.labels
        assert time.perf_counter() - start < 5


@pytest.mark.parametrize(
    "args,words",
    [
        (["run", "--tresh", "1", "x.c3d"], ["No such option: --tresh", "--threshold"]),
        (["bogus"], ["No such command 'bogus'"]),
        (["run", "x.c3d", "--min-group", "many"], ["--min-group"]),
        (["run"], ["Missing argument"]),
    ],
)
def test_the_console_script_gives_usage_errors_in_one_line(args, words):
    import subprocess

    done = subprocess.run([TCPE, *args], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcpe: error:"), done.stderr
    for w in words:
        assert w in lines[0]
