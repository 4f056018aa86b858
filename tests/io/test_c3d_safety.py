"""Corrupt, truncated and unsupported C3D files: an error naming the file, never a crash."""

from __future__ import annotations

import shutil
import signal
import sys
import tempfile
import textwrap
import time
import warnings
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from _shared import DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tcpe_cli.errors import (
    InputFileError,
    ParseFailedError,
    TruncatedFileError,
    UnsupportedFormatError,
)
from tcpe_cli.io import InputFileWarning, c3d_header, read_c3d, read_trial
from tcpe_cli.io import c3d as c3d_module
from tcpe_cli.io.c3d import write_c3d_arrays
from tcpe_cli.io.c3d_header import read_c3d_layout

posix_only = pytest.mark.skipif(sys.platform == "win32", reason="needs POSIX signals")
linux_only = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="needs RLIMIT_AS enforced (Linux)"
)


def patched_copy(tmp_path: Path, name: str, offset: int, value: int) -> Path:
    """A copy of pc_real.c3d with one byte changed."""
    data = bytearray((DATA / "pc_real.c3d").read_bytes())
    data[offset] = value
    path = tmp_path / name
    path.write_bytes(bytes(data))
    return path


def fake_worker(tmp_path: Path, monkeypatch, body: str) -> None:
    """Make read_c3d run `body` as its child process instead of the ezc3d worker."""
    script = tmp_path / "fake_worker.py"
    script.write_text(textwrap.dedent(body))
    monkeypatch.setattr(c3d_module, "_WORKER_SCRIPT", script)


# --- files refused before ezc3d sees them --------------------------------------------------


def test_empty_file():
    with pytest.raises(InputFileError, match="empty") as info:
        read_c3d(DATA / "Empty.c3d")
    assert info.value.path == DATA / "Empty.c3d"


def test_mips_file_is_refused_clearly():
    with pytest.raises(
        UnsupportedFormatError, match=r"MIPS \(SGI\) C3D files are not supported by ezc3d"
    ):
        read_trial(DATA / "sgi_int.c3d")


def test_truncated_file_is_not_a_shorter_trial(tmp_path):
    path = tmp_path / "cut.c3d"
    path.write_bytes((DATA / "pc_real.c3d").read_bytes()[:60_000])
    # 6144 bytes of header and parameters, then 832-byte frames (36 points and 64 analog
    # values): 60,000 bytes hold 64 whole frames. Without the analog values in the frame size
    # the file would seem to hold 93 frames and pass.
    with pytest.raises(TruncatedFileError, match="cut.c3d: truncated: 64 of 89 frames"):
        read_c3d(path)


@pytest.mark.parametrize("size", [100, 511, 1000])
def test_file_cut_inside_header_or_parameters(tmp_path, size):
    path = tmp_path / "stub.c3d"
    path.write_bytes((DATA / "pc_real.c3d").read_bytes()[:size])
    with pytest.raises(TruncatedFileError, match="truncated"):
        read_c3d(path)


def test_random_bytes_named_c3d(tmp_path):
    path = tmp_path / "noise.c3d"
    path.write_bytes(np.random.default_rng(7).bytes(4096))
    with pytest.raises(InputFileError, match="noise.c3d: not a C3D file"):
        read_c3d(path)


def test_unknown_processor_type(tmp_path):
    path = patched_copy(tmp_path, "cpu.c3d", 512 + 3, 99)
    with pytest.raises(InputFileError, match="processor type .* found 99"):
        read_c3d(path)


def test_parameter_block_number_below_2(tmp_path):
    path = patched_copy(tmp_path, "zero.c3d", 0, 0)
    with pytest.raises(InputFileError, match="block number .* found 0"):
        read_c3d(path)


def test_file_without_points(tmp_path):
    path = tmp_path / "analog_only.c3d"
    write_c3d_arrays(path, [], np.zeros((3, 0, 3)), 100.0)
    with pytest.raises(InputFileError, match="expected 3D points, found none"):
        read_c3d(path)


def test_more_frames_than_ezc3d_reads_is_refused(tmp_path):
    path = tmp_path / "long.c3d"
    write_c3d_arrays(path, ["A"], np.ones((3, 1, 3)), 100.0)
    c3d = ezc3d.c3d(str(path))
    c3d.add_parameter("TRIAL", "ACTUAL_START_FIELD", [1, 0])
    c3d.add_parameter("TRIAL", "ACTUAL_END_FIELD", [70_000 & 0xFFFF, 70_000 >> 16])
    c3d.write(str(path))
    with pytest.raises(UnsupportedFormatError, match="declares 70000 frames"):
        read_c3d(path)


def test_read_errors_of_the_system_become_input_file_error(tmp_path, monkeypatch):
    """Make the reads fail as missing permissions would (a test run as root has them all)."""

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    shutil.copy(DATA / "MyCube.c3d", tmp_path / "cube.c3d")
    shutil.copy(DATA / "pyomeca_markers_first60.csv", tmp_path / "markers.csv")
    monkeypatch.setattr(c3d_header, "open", denied, raising=False)
    monkeypatch.setattr(Path, "read_bytes", denied)
    for name in ("cube.c3d", "markers.csv"):
        with pytest.raises(
            InputFileError, match=f"{name}: cannot read the file: Permission denied"
        ):
            read_trial(tmp_path / name)


@pytest.mark.slow
@settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    changes=st.lists(st.tuples(st.integers(0, 6143), st.integers(0, 255)), min_size=1, max_size=8),
    keep=st.one_of(st.none(), st.integers(0, 80_384)),
)
def test_property_header_reader_never_fails_otherwise(tmp_path, changes, keep):
    """Any bytes in the header and parameter section, any length: a layout or InputFileError."""
    data = bytearray((DATA / "pc_real.c3d").read_bytes())
    for offset, value in changes:
        data[offset] = value
    path = tmp_path / "mutant.c3d"
    path.write_bytes(bytes(data[:keep]))
    try:
        layout = read_c3d_layout(path)
    except InputFileError as exc:
        assert exc.path == path
    else:
        assert layout.frames_held(path.stat().st_size) >= layout.n_frames >= 0
        assert layout.frame_bytes >= 0


def test_layout_counts_analog_values_in_the_frame():
    layout = read_c3d_layout(DATA / "pc_real.c3d")
    assert (layout.n_points, layout.n_analog_values, layout.n_frames) == (36, 64, 89)
    assert layout.frame_bytes == (4 * 36 + 64) * 4
    assert read_c3d_layout(DATA / "pc_int.c3d").frame_bytes == (4 * 36 + 64) * 2
    assert read_c3d_layout(DATA / "Dec_real.c3d").processor == "DEC"
    assert read_c3d_layout(DATA / "Dec_real.c3d").rate == 50.0  # a VAX float decoded


# --- files ezc3d refuses, crashes or hangs on ------------------------------------------------


def test_ezc3d_exception_becomes_input_file_error():
    with pytest.raises(
        InputFileError, match="badParameterOffset.c3d: ezc3d could not read the file"
    ):
        read_c3d(DATA / "badParameterOffset.c3d")


def test_real_crash_reproducer_is_an_error_not_a_crash(tmp_path):
    # one byte in the parameter section makes ezc3d 1.7.2 die of SIGSEGV (ParseFailedError);
    # the contract, whatever ezc3d version, is an InputFileError naming the file
    path = DATA / "crash_segv_ezc3d172.c3d"  # pc_real.c3d with byte 2680 set to 0x5F
    with pytest.raises(InputFileError, match="crash_segv_ezc3d172.c3d"):
        read_c3d(path)


@linux_only
def test_runaway_allocation_is_stopped_by_the_memory_cap(tmp_path):
    # one byte in a description makes ezc3d 1.7.2 allocate without bound (12 GB in 12 s)
    path = patched_copy(tmp_path, "alloc.c3d", 3106, 176)
    start = time.perf_counter()
    with pytest.raises(InputFileError, match="alloc.c3d"):
        read_c3d(path, parse_timeout=20)
    assert time.perf_counter() - start < 15


@pytest.mark.slow
def test_real_endless_loop_reproducer_meets_the_time_limit(tmp_path):
    # one byte (a parameter's group number) sends ezc3d 1.7.2 into an endless loop
    path = DATA / "hang_loop_ezc3d172.c3d"  # pc_real.c3d with byte 5093 set to 122
    start = time.perf_counter()
    with pytest.raises(InputFileError, match="hang_loop_ezc3d172.c3d"):
        read_c3d(path, parse_timeout=1.5)
    assert time.perf_counter() - start < 10


@posix_only
def test_crash_of_the_parser_is_parse_failed_error(tmp_path, monkeypatch):
    fake_worker(tmp_path, monkeypatch, "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")
    with pytest.raises(ParseFailedError, match=r"pc_real.c3d: the C3D parser crashed \(signal 11"):
        read_c3d(DATA / "pc_real.c3d")


def test_parser_time_limit(tmp_path, monkeypatch):
    fake_worker(tmp_path, monkeypatch, "import time; time.sleep(60)")
    start = time.perf_counter()
    with pytest.raises(
        ParseFailedError, match="pc_real.c3d: the C3D parser did not finish within 0.5 s"
    ):
        read_c3d(DATA / "pc_real.c3d", parse_timeout=0.5)
    assert time.perf_counter() - start < 10


def test_parser_process_failure_reports_its_last_words(tmp_path, monkeypatch):
    fake_worker(tmp_path, monkeypatch, "raise ImportError('no module named ezc3d')")
    with pytest.raises(
        ParseFailedError, match=r"exit code 1\): ImportError: no module named ezc3d"
    ):
        read_c3d(DATA / "pc_real.c3d")


def test_parser_out_of_memory_is_parse_failed_error(tmp_path, monkeypatch):
    fake_worker(tmp_path, monkeypatch, "import sys; sys.exit(4)")
    with pytest.raises(ParseFailedError, match="ran out of memory"):
        read_c3d(DATA / "pc_real.c3d")


def test_nonpositive_time_limit_is_refused():
    with pytest.raises(ValueError, match="positive parse_timeout"):
        read_c3d(DATA / "pc_real.c3d", parse_timeout=0)


@pytest.mark.slow
@linux_only
def test_single_byte_corruptions_never_crash_the_caller(tmp_path):
    """Seeded single-byte changes in the header and parameter section: a Trial or an error."""
    source = (DATA / "pc_real.c3d").read_bytes()
    rng = np.random.default_rng(2024)
    for k in range(12):
        data = bytearray(source)
        data[int(rng.integers(0, 6144))] = int(rng.integers(0, 256))
        path = tmp_path / f"mutant{k}.c3d"
        path.write_bytes(bytes(data))
        try:
            with warnings.catch_warnings():  # mangled labels or units may be worked around
                warnings.simplefilter("ignore", InputFileWarning)
                trial = read_c3d(path, parse_timeout=20)
        except InputFileError as exc:
            assert exc.path == path
        else:
            assert trial.points.shape[2] == 3


def test_child_gets_one_blas_thread_and_no_script_folder_on_its_path(tmp_path, monkeypatch):
    fake_worker(
        tmp_path,
        monkeypatch,
        """
        import os, sys
        from pathlib import Path
        assert os.environ["OPENBLAS_NUM_THREADS"] == "1", os.environ.get("OPENBLAS_NUM_THREADS")
        assert str(Path(__file__).parent) not in sys.path, sys.path
        (Path(sys.argv[2]) / "error.txt").write_text("RuntimeError: checked")
        sys.exit(3)
        """,
    )
    with pytest.raises(InputFileError, match="RuntimeError: checked"):
        read_c3d(DATA / "pc_real.c3d")


def test_signal_name():
    assert c3d_module._signal_name(signal.SIGSEGV) == f"signal {int(signal.SIGSEGV)}, SIGSEGV"
    assert c3d_module._signal_name(250) == "signal 250"


def test_reading_leaves_no_temporary_files(tmp_path, monkeypatch):
    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    read_c3d(DATA / "MyCube.c3d")
    assert list(scratch.iterdir()) == []
