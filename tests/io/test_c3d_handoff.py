"""How the C3D parser's child process hands its arrays back: plain .npy files in a private
folder in memory (/dev/shm) when there is room, never a file left behind, not a bit changed."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import ezc3d
import numpy as np
import pytest
from _shared import DATA

from tcpe_cli.errors import InputFileError, ParseFailedError
from tcpe_cli.io import (
    InputFileWarning,
    _c3d_worker,
    read_c3d,
    read_trial,
    start_reading,
    write_vicon_csv,
)
from tcpe_cli.io import c3d as c3d_module
from tcpe_cli.io.c3d import C3DReading, write_c3d_arrays

posix_only = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals")


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """Point both places the child's folder may go (RAM folder, temporary folder) at empty test
    folders; return them."""
    ram, tmp = tmp_path / "ram", tmp_path / "tmp"
    ram.mkdir()
    tmp.mkdir()
    monkeypatch.setattr(c3d_module, "_RAM_FOLDER", str(ram))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    return SimpleNamespace(ram=ram, tmp=tmp)


def left_behind(scratch) -> list[Path]:
    return sorted(scratch.ram.iterdir()) + sorted(scratch.tmp.iterdir())


def fake_worker(tmp_path: Path, monkeypatch, body: str) -> None:
    """Make read_c3d run `body` as its child process instead of the ezc3d worker."""
    script = tmp_path / "fake_worker.py"
    script.write_text(textwrap.dedent(body))
    monkeypatch.setattr(c3d_module, "_WORKER_SCRIPT", script)


# Files the fake workers below leave in OUT before they fail, as a child dying half-way would.
WRITE_SOME = """
    import sys
    from pathlib import Path
    out = Path(sys.argv[2])
    (out / "points.npy").write_bytes(b"half a file")
    (out / "error.txt").write_text("RuntimeError: half-way")
"""


# --- where the arrays go ---------------------------------------------------------------------


@pytest.mark.skipif(not hasattr(os, "statvfs"), reason="needs os.statvfs")
def test_the_child_writes_to_the_ram_folder_when_it_can(scratch, tmp_path, monkeypatch):
    assert c3d_module._scratch_folder(10_000) == str(scratch.ram)
    seen = tmp_path / "seen.txt"
    fake_worker(
        tmp_path,
        monkeypatch,
        f"""
        import sys
        from pathlib import Path
        Path({str(seen)!r}).write_text(str(Path(sys.argv[2]).parent))
        (Path(sys.argv[2]) / "error.txt").write_text("RuntimeError: checked")
        sys.exit(3)
        """,
    )
    with pytest.raises(InputFileError, match="RuntimeError: checked"):
        read_c3d(DATA / "pc_real.c3d")
    assert Path(seen.read_text()) == scratch.ram
    assert left_behind(scratch) == []


def test_default_ram_folder_is_dev_shm():
    assert c3d_module._RAM_FOLDER == "/dev/shm"


def test_missing_ram_folder_falls_back_to_the_temporary_folder(scratch, monkeypatch):
    monkeypatch.setattr(c3d_module, "_RAM_FOLDER", str(scratch.ram / "absent"))
    assert c3d_module._scratch_folder(10_000) is None
    assert read_c3d(DATA / "MyCube.c3d").n_frames == 1
    assert left_behind(scratch) == []


@pytest.mark.skipif(not hasattr(os, "statvfs"), reason="needs os.statvfs")
def test_full_ram_folder_falls_back_to_the_temporary_folder(scratch, monkeypatch):
    free = 64 << 20  # a container's /dev/shm, nearly all of it free
    monkeypatch.setattr(
        os, "statvfs", lambda path: SimpleNamespace(f_bavail=free // 4096, f_frsize=4096)
    )
    assert c3d_module._scratch_folder(1 << 20) == str(scratch.ram)
    assert c3d_module._scratch_folder(40 << 20) is None  # needs twice its size and a margin


def test_the_worker_writes_plain_npy_files_that_can_be_mapped(tmp_path):
    done = subprocess.run(
        [sys.executable, "-P", _c3d_worker.__file__, str(DATA / "pc_real.c3d"), str(tmp_path), "0"],
        capture_output=True,
        check=False,
    )
    assert done.returncode == _c3d_worker.EXIT_OK, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        f"{name}.npy" for name in _c3d_worker.ARRAYS
    )
    for name in _c3d_worker.ARRAYS:
        assert (tmp_path / f"{name}.npy").read_bytes()[:6] == b"\x93NUMPY"  # not a zip
    points = np.load(tmp_path / "points.npy", mmap_mode="r")
    assert isinstance(points, np.memmap)
    assert (points.dtype, points.shape) == (np.float32, (3, 36, 89))


# --- not a bit changed -----------------------------------------------------------------------


def analog_file(tmp_path: Path) -> Path:
    """Points together with analog channels at 10 samples a frame (the child skips these)."""
    rng = np.random.default_rng(3)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [120.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B", "C"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["m"]
    c3d["parameters"]["ANALOG"]["RATE"]["value"] = [1200.0]
    c3d["parameters"]["ANALOG"]["LABELS"]["value"] = ["F1", "F2", "F3", "F4"]
    data = np.ones((4, 3, 50))
    data[:3] = rng.normal(size=(3, 3, 50))
    c3d["data"]["points"] = data
    c3d["data"]["analogs"] = rng.normal(size=(1, 4, 500))
    path = tmp_path / "analog.c3d"
    c3d.write(str(path))
    return path


@pytest.mark.parametrize(
    "name",
    ["pc_real.c3d", "pc_int.c3d", "Dec_real.c3d", "MyCube.c3d", "pycgm_Sample_Static_first40.c3d"],
)
def test_arrays_are_exactly_those_of_ezc3d_read_in_process(name):
    check_arrays_against_ezc3d(DATA / name)


def test_arrays_of_a_file_with_analogs_are_exactly_those_of_ezc3d(tmp_path):
    check_arrays_against_ezc3d(analog_file(tmp_path))


def check_arrays_against_ezc3d(path: Path) -> None:
    with c3d_module.C3DReading(path) as reading:
        raw = reading.raw()
    c3d = ezc3d.c3d(str(path))  # the full wrapper: analogs, camera masks and all
    points = np.asarray(c3d["data"]["points"][:3], dtype=np.float32)
    expected = np.ascontiguousarray(points.transpose(2, 1, 0), dtype=np.float64)
    assert raw["points"].dtype == np.float64 and raw["points"].flags.c_contiguous
    assert raw["points"].tobytes() == expected.tobytes()  # NaN payloads included
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"][0], dtype=np.float32)
    assert raw["residuals"].tobytes() == residuals.tobytes()
    point = c3d["parameters"]["POINT"]
    assert list(raw["labels"]) == [str(s) for s in point["LABELS"]["value"]][: len(raw["labels"])]
    assert list(raw["units"]) == [str(s) for s in point["UNITS"]["value"]]
    assert raw["rate"].tolist() == np.asarray(point["RATE"]["value"], dtype=float).ravel().tolist()
    assert not any(isinstance(a, np.memmap) for a in raw.values())


# --- nothing left behind ---------------------------------------------------------------------


def test_successful_reads_leave_no_temporary_file(scratch, tmp_path):
    for path in (DATA / "MyCube.c3d", DATA / "pc_real.c3d", analog_file(tmp_path)):
        read_c3d(path)
    assert left_behind(scratch) == []


def test_read_refused_after_the_handoff_leaves_no_temporary_file(scratch, tmp_path):
    path = tmp_path / "inch.c3d"  # parsed fine, refused by the parent after loading the arrays
    write_c3d_arrays(path, ["A"], np.ones((2, 1, 3)), 100.0, units="in")
    with pytest.raises(InputFileError, match="POINT:UNITS"):
        read_c3d(path)
    assert left_behind(scratch) == []


def test_file_ezc3d_rejects_leaves_no_temporary_file(scratch):
    with pytest.raises(InputFileError, match="ezc3d could not read the file"):
        read_c3d(DATA / "badParameterOffset.c3d")
    assert left_behind(scratch) == []


@pytest.mark.slow
def test_real_crash_and_hang_leave_no_temporary_file(scratch):
    with pytest.raises(InputFileError, match="crash_segv_ezc3d172.c3d"):
        read_c3d(DATA / "crash_segv_ezc3d172.c3d")
    with pytest.raises(InputFileError, match="hang_loop_ezc3d172.c3d"):
        read_c3d(DATA / "hang_loop_ezc3d172.c3d", parse_timeout=1.5)
    assert left_behind(scratch) == []


@pytest.mark.parametrize(
    ("ending", "error", "message"),
    [
        pytest.param(
            "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)",
            ParseFailedError,
            "crashed",
            marks=posix_only,
        ),
        ("import time; time.sleep(60)", ParseFailedError, "did not finish within 0.5 s"),
        ("sys.exit(4)", ParseFailedError, "ran out of memory"),
        ("sys.exit(3)", InputFileError, "RuntimeError: half-way"),
        ("raise OSError(28, 'No space left on device')", ParseFailedError, "exit code 1"),
    ],
)
def test_child_failing_half_way_leaves_no_temporary_file(
    scratch, tmp_path, monkeypatch, ending, error, message
):
    fake_worker(tmp_path, monkeypatch, WRITE_SOME + f"    {ending}\n")
    with pytest.raises(error, match=message):
        read_c3d(DATA / "pc_real.c3d", parse_timeout=0.5)
    assert left_behind(scratch) == []


@posix_only
def test_interrupted_parent_stops_the_child_and_leaves_no_temporary_file(
    scratch, tmp_path, monkeypatch, sigint_raises
):
    pid_file = tmp_path / "child.pid"
    fake_worker(
        tmp_path,
        monkeypatch,
        WRITE_SOME
        + f"""
    import os, signal, time
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # only the parent is interrupted
    Path({str(pid_file)!r}).write_text(str(os.getpid()))
    time.sleep(60)
    """,
    )

    def interrupt():
        deadline = time.monotonic() + 20
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        os.kill(os.getpid(), signal.SIGINT)

    timer = threading.Thread(target=interrupt)
    timer.start()
    start = time.perf_counter()
    try:
        with pytest.raises(KeyboardInterrupt):
            read_c3d(DATA / "pc_real.c3d")
    finally:
        timer.join()
    assert time.perf_counter() - start < 15
    assert left_behind(scratch) == []
    with pytest.raises(ProcessLookupError):  # killed and reaped, not left running
        os.kill(int(pid_file.read_text()), 0)


# --- a reading started ahead (tcpe run parses while it loads) ---------------------------------


@posix_only
def test_a_reading_left_unread_stops_its_child_and_leaves_no_temporary_file(
    scratch, tmp_path, monkeypatch
):
    pid_file = tmp_path / "child.pid"
    fake_worker(
        tmp_path,
        monkeypatch,
        WRITE_SOME
        + f"""
    import os, time
    Path({str(pid_file)!r}).write_text(str(os.getpid()))
    time.sleep(60)
    """,
    )
    with start_reading(DATA / "pc_real.c3d"):
        assert left_behind(scratch) != []  # the child's folder, made when the reading starts
        deadline = time.monotonic() + 20
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
    assert left_behind(scratch) == []
    with pytest.raises(ProcessLookupError):  # killed and reaped, not left running
        os.kill(int(pid_file.read_text()), 0)


@pytest.mark.slow
def test_the_parse_timeout_of_a_reading_counts_from_its_start(scratch, tmp_path, monkeypatch):
    fake_worker(tmp_path, monkeypatch, "import time; time.sleep(60)\n")
    with C3DReading(DATA / "pc_real.c3d", parse_timeout=1.5) as reading:
        time.sleep(1.6)
        start = time.perf_counter()
        with pytest.raises(ParseFailedError, match="did not finish within 1.5 s"):
            reading.trial()
        # no more waiting: the time is up. Waiting again would take 1.5 s; raising at once takes
        # milliseconds, well under 1.2 s on a loaded 2-core machine
        assert time.perf_counter() - start < 1.2
    assert left_behind(scratch) == []


def test_a_reading_that_cannot_start_raises_from_trial_as_read_trial_does(scratch, tmp_path):
    truncated = tmp_path / "truncated.c3d"
    truncated.write_bytes((DATA / "pc_real.c3d").read_bytes()[:3000])
    cases = [
        (tmp_path / "missing.c3d", {}, InputFileError, "no such file"),
        (truncated, {}, InputFileError, "truncated"),
        (DATA / "pc_real.c3d", {"parse_timeout": 0}, ValueError, "positive parse_timeout"),
    ]
    for path, options, error, message in cases:
        with start_reading(path, **options) as reading:  # nothing raised, nothing started
            assert left_behind(scratch) == []
            with pytest.raises(error, match=message):
                reading.trial()
            with pytest.raises(error, match=message):
                read_trial(path, **options)


def test_a_started_reading_gives_the_trial_read_trial_gives(scratch, tmp_path):
    csv = tmp_path / "trial.csv"
    write_vicon_csv(read_trial(DATA / "pc_real.c3d"), csv)
    for path in (DATA / "pc_real.c3d", csv):
        with start_reading(path) as reading:
            trial = reading.trial()
        expected = read_trial(path)
        assert trial.labels == expected.labels and trial.rate == expected.rate
        assert trial.points.tobytes() == expected.points.tobytes()
    assert left_behind(scratch) == []


def test_warnings_of_a_read_are_unchanged(scratch, tmp_path):
    path = tmp_path / "blank.c3d"
    write_c3d_arrays(path, ["A", "A"], np.ones((2, 2, 3)), 100.0, units="")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputFileWarning)
        trial = read_c3d(path)
    assert trial.labels == ("A", "A_2")
    assert len(caught) == len(trial.warnings) == 2
    assert left_behind(scratch) == []


# --- folders of readers that were killed ------------------------------------------------------

needs_flock = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX flock and signals")


def age(folder: Path, seconds: float) -> None:
    then = time.time() - seconds
    os.utime(folder, (then, then))


@needs_flock
def test_folder_of_a_killed_reader_is_removed_by_the_next_read(scratch, tmp_path):
    pids = tmp_path / "pids.txt"
    worker = tmp_path / "slow_worker.py"
    worker.write_text(
        textwrap.dedent(
            WRITE_SOME
            + f"""
    import os, time
    Path({str(pids)!r}).write_text(f"{{os.getppid()}} {{os.getpid()}}")
    time.sleep(60)
    """
        )
    )
    code = (
        "from pathlib import Path\n"
        "import tcpe_cli.io.c3d as m\n"
        f"m._RAM_FOLDER = {str(scratch.ram)!r}\n"
        f"m._WORKER_SCRIPT = Path({str(worker)!r})\n"
        f"m.read_c3d({str(DATA / 'pc_real.c3d')!r})\n"
    )
    reader = subprocess.Popen([sys.executable, "-c", code])
    try:
        deadline = time.monotonic() + 60
        while not pids.exists() or " " not in pids.read_text():
            assert reader.poll() is None, "the reader ended before its child started"
            assert time.monotonic() < deadline
            time.sleep(0.02)
    finally:
        reader.kill()  # SIGKILL: no clean-up of its own
        reader.wait()
    parent, child = map(int, pids.read_text().split())
    assert parent == reader.pid
    with contextlib.suppress(ProcessLookupError):
        os.kill(child, signal.SIGKILL)
    (orphan,) = scratch.ram.iterdir()
    read_c3d(DATA / "MyCube.c3d")
    assert orphan.exists()  # too recent: maybe a reader that has not taken its lock yet
    age(orphan, 2 * c3d_module._ORPHAN_AGE)
    read_c3d(DATA / "MyCube.c3d")
    assert left_behind(scratch) == []


@needs_flock
def test_folder_of_a_living_reader_is_left_alone(scratch):
    import fcntl

    folder = scratch.ram / f"{c3d_module._SCRATCH_PREFIX}alive"
    folder.mkdir()
    with open(folder / c3d_module._LOCK_NAME, "wb") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # as a reader whose child runs for minutes
        age(folder, 10 * c3d_module._ORPHAN_AGE)
        read_c3d(DATA / "MyCube.c3d")
        assert left_behind(scratch) == [folder]
    age(folder, 10 * c3d_module._ORPHAN_AGE)
    read_c3d(DATA / "MyCube.c3d")
    assert left_behind(scratch) == []


@needs_flock
def test_folders_this_reader_did_not_make_are_left_alone(scratch):
    other = scratch.ram / f"{c3d_module._SCRATCH_PREFIX}no-lock"  # an older version's, say
    other.mkdir()
    (other / "result.npz").write_bytes(b"")
    unrelated = scratch.ram / "someone-else"
    unrelated.mkdir()
    for folder in (other, unrelated):
        age(folder, 10 * c3d_module._ORPHAN_AGE)
    read_c3d(DATA / "MyCube.c3d")
    assert left_behind(scratch) == sorted([other, unrelated])
