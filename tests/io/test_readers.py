"""Readers and writers of C3D and Vicon Nexus CSV files (tcpe_cli.io)."""

from __future__ import annotations

import shutil
import time
import warnings
from pathlib import Path

import ezc3d
import numpy as np
import pytest
from _shared import DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from tcpe_cli.errors import InputFileError, OutputError
from tcpe_cli.io import (
    InputFileWarning,
    read_c3d,
    read_trial,
    read_vicon_csv,
    write_c3d,
    write_vicon_csv,
)
from tcpe_cli.io.c3d import write_c3d_arrays
from tcpe_cli.trial import Trial

PC_SCALE = 0.28118187  # POINT:SCALE of pc_int.c3d, mm per integer unit


def assert_same_trial(actual: Trial, expected: Trial, atol: float) -> None:
    """Same labels, rate, first frame and gaps; points equal within `atol` mm."""
    assert actual.labels == expected.labels
    assert actual.rate == expected.rate
    assert actual.first_frame == expected.first_frame
    np.testing.assert_array_equal(actual.missing, expected.missing)
    np.testing.assert_allclose(actual.points, expected.points, rtol=0, atol=atol)


def make_trial(n_frames=12, n_markers=4, first_frame=1, rate=100.0, seed=0) -> Trial:
    """A trial with a few gaps, coordinates within 2 m."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-2000, 2000, (n_frames, n_markers, 3))
    points[rng.random((n_frames, n_markers)) < 0.2] = np.nan
    labels = tuple(f"MK{k}" for k in range(n_markers))
    return Trial(labels, points, rate, first_frame=first_frame)


def write_text(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# --- read_trial: choosing by suffix, paths that are not files ------------------------------


def test_read_trial_chooses_reader_by_suffix_in_any_case(tmp_path):
    c3d = shutil.copy(DATA / "MyCube.c3d", tmp_path / "cube.C3D")
    csv = shutil.copy(DATA / "pyomeca_markers_first60.csv", tmp_path / "markers.CSV")
    assert read_trial(c3d).n_frames == 1
    assert read_trial(csv).n_frames == 60


def test_read_trial_names_the_supported_suffixes(tmp_path):
    path = tmp_path / "trial.trc"
    path.write_text("x")
    with pytest.raises(InputFileError, match=r"\.c3d or \.csv.*'\.trc'") as info:
        read_trial(path)
    assert info.value.path == path


@pytest.mark.parametrize("name", ["missing.c3d", "missing.csv"])
def test_missing_file(tmp_path, name):
    with pytest.raises(InputFileError, match="no such file"):
        read_trial(tmp_path / name)


def test_folder_is_not_a_file(tmp_path):
    folder = tmp_path / "trial.c3d"
    folder.mkdir()
    with pytest.raises(InputFileError, match="found a folder"):
        read_trial(folder)


@pytest.mark.parametrize("name", ["empty.c3d", "empty.csv"])
def test_empty_file(tmp_path, name):
    (tmp_path / name).write_bytes(b"")
    with pytest.raises(InputFileError, match="empty"):
        read_trial(tmp_path / name)


# --- C3D: real files ---------------------------------------------------------------------


def test_pc_real_reads():
    trial = read_c3d(DATA / "pc_real.c3d")
    assert trial.points.shape == (89, 36, 3)
    assert trial.rate == 50.0
    assert trial.first_frame == 1
    assert trial.units == "mm"
    assert trial.labels[:3] == ("RFT1", "RFT2", "RFT3")
    assert trial.source == DATA / "pc_real.c3d"
    assert trial.warnings == ()
    assert 0 < trial.missing.mean() < 0.2  # the recording has gaps (negative residuals)
    assert np.isnan(trial.points[trial.missing]).all()
    assert np.isfinite(trial.points[~trial.missing]).all()


def test_intel_integer_and_dec_files_read_the_same_as_intel_float():
    real = read_c3d(DATA / "pc_real.c3d")
    dec = read_c3d(DATA / "Dec_real.c3d")
    integer = read_c3d(DATA / "pc_int.c3d")
    assert_same_trial(dec, real, atol=1e-4)
    # integers are scaled by POINT:SCALE: the two files differ by at most one integer unit
    assert_same_trial(integer, real, atol=1.001 * PC_SCALE)
    assert np.nanmedian(np.abs(integer.points - real.points)) < 0.01 * PC_SCALE


def test_one_frame_file_reads():
    trial = read_c3d(DATA / "MyCube.c3d")
    assert trial.points.shape == (1, 14, 3)
    assert trial.labels[0] == "PBLeiden01_1"
    assert not trial.missing.any()


def test_old_vicon_csv_reads_the_same_as_its_c3d_twin():
    from_c3d = read_trial(DATA / "pycgm_Sample_Static_first40.c3d")
    from_csv = read_trial(DATA / "pycgm_Sample_Static_first40.csv")
    # 141 points: 115 markers and 26 angles (declared in the C3D, known by name in the CSV)
    assert from_csv.points.shape == (40, 115, 3)
    bare = tuple(label.rpartition(":")[2] for label in from_c3d.labels)
    assert from_csv.labels == bare
    assert from_csv.other_points == from_c3d.other_points
    assert [len(v) for v in from_c3d.other_points.values()] == [26]
    assert from_csv.rate == from_c3d.rate == 100.0
    assert from_csv.first_frame == from_c3d.first_frame == 1
    np.testing.assert_array_equal(from_csv.missing, from_c3d.missing)
    np.testing.assert_allclose(from_csv.points, from_c3d.points, rtol=0, atol=1e-3)


# --- C3D: labels, units, gaps, frames ------------------------------------------------------


def test_labels_beyond_255_come_from_labels2(tmp_path):
    trial = make_trial(n_frames=3, n_markers=300)
    path = tmp_path / "many.c3d"
    write_c3d(trial, path)
    assert "LABELS2" in ezc3d.c3d(str(path))["parameters"]["POINT"]  # the test needs a LABELS2
    assert read_c3d(path).labels == trial.labels


def test_blank_and_repeated_labels_are_made_unique(tmp_path):
    path = tmp_path / "labels.c3d"
    points = np.ones((2, 5, 3))
    write_c3d_arrays(path, [" LASI ", "", "LASI", "M002", "RASI"], points, 100.0)
    with pytest.warns(InputFileWarning) as record:
        trial = read_c3d(path)
    # the blank one would be M002, which is taken: it gets the first free suffix
    assert trial.labels == ("LASI", "M002_2", "LASI_2", "M002", "RASI")
    assert len(record) == 2
    assert any("LASI_2" in w for w in trial.warnings)


@pytest.mark.parametrize(
    ("units", "factor"), [("mm", 1.0), ("cm", 10.0), ("m", 1000.0), ("MM", 1.0)]
)
def test_declared_units_are_converted_to_mm(tmp_path, units, factor):
    points = np.arange(18.0).reshape(2, 3, 3) + 1
    path = tmp_path / "units.c3d"
    write_c3d_arrays(path, ["A", "B", "C"], points, 200.0, units=units)
    trial = read_c3d(path)
    assert trial.units == units.lower()
    np.testing.assert_allclose(trial.points, points * factor, rtol=1e-6)


def test_blank_units_read_as_mm_with_a_warning(tmp_path):
    path = tmp_path / "blank.c3d"
    write_c3d_arrays(path, ["A"], np.ones((2, 1, 3)), 100.0, units="")
    with pytest.warns(InputFileWarning, match="POINT:UNITS is blank") as caught:
        trial = read_c3d(path)
    assert trial.units == "mm"
    # the warning names the file; the kept text does not (the Trial's source does)
    message = "POINT:UNITS is blank: coordinates read as mm"
    assert [str(w.message) for w in caught] == [f"{path}: {message}"]
    assert trial.warnings == (message,)


def test_other_units_are_an_error(tmp_path):
    path = tmp_path / "inch.c3d"
    write_c3d_arrays(path, ["A"], np.ones((2, 1, 3)), 100.0, units="in")
    with pytest.raises(InputFileError, match="expected POINT:UNITS 'mm', 'cm' or 'm', found 'in'"):
        read_c3d(path)


def test_gaps_from_zeros_and_negative_residuals(tmp_path):
    points = np.full((4, 3, 3), 5.0)
    residuals = np.zeros((4, 3))
    points[1, 0] = 0.0  # all three exactly 0: a gap (FunctionalLHip.c3d codes gaps so)
    points[2, 1] = (0.0, 0.0, 7.0)  # a real sample on the z axis
    residuals[3, 2] = -1.0  # the C3D mark of an invalid sample
    path = tmp_path / "gaps.c3d"
    write_c3d_arrays(path, ["A", "B", "C"], points, 100.0, residuals=residuals)
    trial = read_c3d(path)
    expected = np.zeros((4, 3), dtype=bool)
    expected[1, 0] = expected[3, 2] = True
    np.testing.assert_array_equal(trial.missing, expected)
    np.testing.assert_array_equal(trial.points[2, 1], (0.0, 0.0, 7.0))


@pytest.mark.parametrize("first_frame", [0, 1, 165, 65000])
def test_first_frame_is_header_word_4(tmp_path, first_frame):
    trial = make_trial(n_frames=5, first_frame=first_frame)
    path = tmp_path / "first.c3d"
    write_c3d(trial, path)
    assert read_c3d(path).first_frame == first_frame
    assert int.from_bytes(path.read_bytes()[6:8], "little") == first_frame


# --- C3D writer --------------------------------------------------------------------------


def test_c3d_round_trip_to_float32_precision(tmp_path):
    trial = make_trial(n_frames=50, n_markers=7, first_frame=12, rate=120.0)
    path = tmp_path / "round.c3d"
    write_c3d(trial, path)
    again = read_c3d(path)
    assert_same_trial(again, trial, atol=2000 * 2.0**-23)
    assert again.units == "mm"
    assert ezc3d.c3d(str(path))["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]


def test_c3d_gaps_are_written_as_residual_minus_one_and_no_nan(tmp_path):
    trial = make_trial()
    path = tmp_path / "gaps.c3d"
    write_c3d(trial, path)
    raw = ezc3d.c3d(str(path))
    residuals = raw["data"]["meta_points"]["residuals"][0].T
    np.testing.assert_array_equal(residuals < 0, trial.missing)
    assert np.all(residuals[trial.missing] == -1)


@pytest.mark.parametrize(("first_frame", "n_frames"), [(-1, 3), (65534, 3)])
def test_c3d_writer_refuses_frames_the_header_cannot_number(tmp_path, first_frame, n_frames):
    trial = make_trial(n_frames=n_frames, first_frame=first_frame)
    with pytest.raises(OutputError, match="frame numbers 0 to 65535"):
        write_c3d(trial, tmp_path / "frames.c3d")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("writer", [write_c3d, write_vicon_csv])
def test_writers_refuse_infinite_coordinates(tmp_path, writer):
    points = np.ones((2, 1, 3))
    points[1, 0, 2] = np.inf
    with pytest.raises(OutputError, match="found inf"):
        writer(Trial(("A",), points, 100.0), tmp_path / "inf.out")


def test_failed_write_leaves_neither_partial_file_nor_old_file_damaged(tmp_path, monkeypatch):
    path = tmp_path / "trial.c3d"
    write_c3d(make_trial(), path)
    before = path.read_bytes()

    def fail(self, name, **options):
        Path(name).write_bytes(b"half a file")
        raise RuntimeError("disk full")

    monkeypatch.setattr(ezc3d.c3d, "write", fail)
    with pytest.raises(OutputError, match="disk full"):
        write_c3d(make_trial(seed=1), path)
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trial.c3d"]


def test_writer_needs_an_existing_folder(tmp_path):
    with pytest.raises(OutputError, match="does not exist"):
        write_vicon_csv(make_trial(), tmp_path / "nowhere" / "trial.csv")


# --- Vicon CSV: real files -------------------------------------------------------------------


def test_modern_nexus_export_reads():
    trial = read_vicon_csv(DATA / "pyomeca_markers_first60.csv")
    assert trial.points.shape == (60, 51, 3)
    assert trial.rate == 100.0
    assert trial.first_frame == 1
    assert trial.units == "mm"
    # two subjects (boite, Daphnee): the prefixes stay
    assert trial.labels[:2] == ("boite:gauche_ext", "boite:gauche_int")
    assert trial.labels[8] == "Daphnee:ASISr"
    np.testing.assert_array_equal(trial.points[0, 0], (44.1628, -276.862, 675.697))
    np.testing.assert_array_equal(trial.points[-1, 0], (44.2439, -276.85, 675.689))
    assert trial.warnings == ()


# --- Vicon CSV: layout --------------------------------------------------------------------------

HEADER = [
    "Trajectories",
    "100",
    ",,Ann:LASI,,,Ann:RASI,,",
    "Frame,Sub Frame,X,Y,Z,X,Y,Z",
    ",,mm,mm,mm,mm,mm,mm",
]
ROWS = [
    "1,0,1.5,2.5,3.5,4,5,6",
    "2,0,1.6,,,4.1,5.1,6.1",
    "3,0,1.7,2.7,3.7,4.2,5.2,6.2",
]


def test_small_export_reads_with_gaps_and_bare_labels(tmp_path):
    trial = read_vicon_csv(write_text(tmp_path / "t.csv", HEADER + ROWS))
    assert trial.labels == ("LASI", "RASI")
    assert trial.points.shape == (3, 2, 3)
    np.testing.assert_array_equal(trial.missing, [[False, False], [True, False], [False, False]])
    np.testing.assert_array_equal(trial.points[2, 1], (4.2, 5.2, 6.2))


def test_a_partly_empty_sample_is_a_gap(tmp_path):
    rows = ["1,0,1.5,,3.5,4,5,6"]
    trial = read_vicon_csv(write_text(tmp_path / "t.csv", HEADER + rows))
    assert np.isnan(trial.points[0, 0]).all()


def test_trajectories_after_devices_end_at_blank_line(tmp_path):
    devices = [
        "Devices",
        "1000",
        ",,Force Plate 1,,",
        "Frame,Sub Frame,Fx,Fy,Fz",
        ",,N,N,N",
        "1,0,1,2,3",
        "1,1,1,2,3",
        "",
    ]
    after = ["", "Model Outputs", "100", "junk that is never read"]
    path = write_text(tmp_path / "t.csv", devices + HEADER + ROWS + after)
    trial = read_vicon_csv(path)
    assert trial.n_frames == 3
    assert trial.labels == ("LASI", "RASI")


def test_a_section_of_another_name_after_the_blank_line_ends_the_data(tmp_path):
    """A name alone on its line with a rate below it opens a section, even one this reader
    does not know; anything else after the blank line would be silently lost, and is an error."""
    path = write_text(tmp_path / "t.csv", HEADER + ROWS + ["", "Events", "100", "a,b,c"])
    assert read_vicon_csv(path).n_frames == 3


def test_next_section_name_ends_the_data(tmp_path):
    path = write_text(tmp_path / "t.csv", HEADER + ROWS + ["Model Outputs", "100"])
    assert read_vicon_csv(path).n_frames == 3


def test_windows_line_endings_and_bom(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(b"\xef\xbb\xbf" + "\r\n".join(HEADER + ROWS).encode() + b"\r\n")
    assert read_vicon_csv(path).n_frames == 3


def test_frame_column_gives_first_frame(tmp_path):
    rows = [f"{k},0,1,2,3,4,5,6" for k in (250, 251)]
    assert read_vicon_csv(write_text(tmp_path / "t.csv", HEADER + rows)).first_frame == 250


@pytest.mark.parametrize(("units", "factor"), [("cm", 10.0), ("m", 1000.0), ("MM", 1.0)])
def test_csv_units_are_converted_to_mm(tmp_path, units, factor):
    header = HEADER[:4] + [",," + ",".join([units] * 6)]
    trial = read_vicon_csv(write_text(tmp_path / "t.csv", header + ROWS[:1]))
    assert trial.units == units.lower()
    np.testing.assert_allclose(trial.points[0, 0], np.array([1.5, 2.5, 3.5]) * factor)


def test_csv_blank_units_read_as_mm_with_a_warning(tmp_path):
    header = HEADER[:4] + [",,,,,,,"]
    with pytest.warns(InputFileWarning, match="line 5: blank units"):
        trial = read_vicon_csv(write_text(tmp_path / "t.csv", header + ROWS))
    assert trial.units == "mm"
    assert len(trial.warnings) == 1


def test_modern_export_without_units_row_reads_as_mm_with_a_warning(tmp_path):
    with pytest.warns(InputFileWarning, match="line 5: no units row"):
        trial = read_vicon_csv(write_text(tmp_path / "t.csv", HEADER[:4] + ROWS))
    assert trial.n_frames == 3
    assert trial.units == "mm"


def test_labels_keep_subject_unless_one_subject_and_unique_names(tmp_path):
    def labels(row):
        header = ["Trajectories", "100", row, HEADER[3], HEADER[4]]
        return read_vicon_csv(write_text(tmp_path / "t.csv", header + ROWS)).labels

    assert labels(",,Ann:LASI,,,Bob:LASI,,") == ("Ann:LASI", "Bob:LASI")
    assert labels(",,Ann:LASI,,,RASI,,") == ("Ann:LASI", "RASI")
    with pytest.warns(InputFileWarning, match="repeated labels renamed: Ann:LASI_2"):
        assert labels(",,Ann:LASI,,,Ann:LASI,,") == ("Ann:LASI", "Ann:LASI_2")
    with pytest.warns(InputFileWarning, match="blank labels named by position: M002"):
        assert labels(",,LASI,,,,,") == ("LASI", "M002")


# --- Vicon CSV: errors, with the line -------------------------------------------------------


@pytest.mark.parametrize(
    ("lines", "match"),
    [
        (["Devices", "100", "1,0,1"], "expected a 'Trajectories' section"),
        (["Trajectories"], "line 2: expected the frame rate in Hz .* found the end of the file"),
        (["Trajectories", "fast"] + HEADER[2:] + ROWS, "line 2: expected the frame rate .*'fast'"),
        (["Trajectories", ""] + HEADER[2:] + ROWS, "line 2: expected the frame rate"),
        (["Trajectories", "-100"] + HEADER[2:] + ROWS, "line 2: expected the frame rate"),
        (HEADER[:3] + ["Time,X,Y,Z"] + ROWS, "line 4: expected 'Frame,Sub Frame,X,Y,Z"),
        (HEADER[:3] + ["Frame,Sub Frame,X,Y,Z,X,Z,Y"] + ROWS, "line 4: expected Y in column 7"),
        (HEADER[:3] + ["Frame,Sub Frame,X,Y,Z,X"] + ROWS, "line 4: expected X, Y, Z for each"),
        (HEADER[:4] + [",,mm,mm,mm,in,in,in"] + ROWS, "line 5: expected units .* found 'in'"),
        (HEADER[:4] + [",,mm,mm,mm,m,m,m"] + ROWS, "line 5: expected the same units .* m, mm"),
        (HEADER[:4] + [",,mm,mm,mm,mm,,mm"] + ROWS, "line 5: .* a blank cell in column 7"),
        (HEADER, "line 6: expected data rows .* found none"),
        (HEADER + ["", "1,0,1,2,3,4,5,6"], "line 6: expected data rows"),
        (HEADER + ROWS[:1] + ["2,0,1,2,3,4,5"] + ROWS[2:], "line 7: expected 8 cells, .* found 7"),
        (HEADER + ROWS[:1] + ["2,0,1,2,3,4,5,6,7"], "line 7: expected 8 cells, .* found 9"),
        (HEADER + ROWS[:2] + ["3,0,1,2,x,4,5,6"], "line 8: expected a number .*'x' in column 5"),
        (HEADER + ROWS[:2] + ['3,0,1,"2",3,4,5,6'], "line 8: expected a number .*'\"2\"'"),
        (HEADER + ROWS[:1] + ["2,0,1,2,3,inf,5,6"], "line 7: expected a finite coordinate"),
        (HEADER + ROWS[:1] + ["2,0,1,2,3,1e999,5,6"], "line 7: expected a finite coordinate"),
        (HEADER + ROWS[:1] + ["4,0,1,2,3,4,5,6"], "line 7: expected frame 2 .* found 4"),
        (HEADER + ROWS[:1] + ["1.5,0,1,2,3,4,5,6"], "line 7: expected a frame number .*'1.5'"),
        (HEADER + ROWS[:1] + ["2,1,1,2,3,4,5,6"], "line 7: expected Sub Frame 0, found '1'"),
        (HEADER + ROWS[:1] + ["", "2,0,1,2,3,4,5,6"], "line 7: expected the end .* from line 8"),
        (HEADER + ROWS[:1] + ["", "0"] + ROWS[1:], "line 8: expected another section's .*'0'"),
        (HEADER + ROWS[:1] + ["", "junk"] + ROWS[1:], "line 8: expected another section's name"),
        (HEADER + ROWS[:1] + ["2,0,1,2\r,3,4,5,6"], "line 7: expected one row per line"),
        (HEADER + ["1,0,True,2,3,4,5,6", "2,0,False,2,3,4,5,6"], "line 6: .*'True' in column 3"),
    ],
)
def test_csv_errors_name_the_line(tmp_path, lines, match):
    path = write_text(tmp_path / "bad.csv", lines)
    with pytest.raises(InputFileError, match=match) as info:
        read_vicon_csv(path)
    assert info.value.path == path


def test_not_utf8_is_read_as_windows_1252_with_a_warning(tmp_path):
    path = tmp_path / "t.csv"
    header = ["Trajectories", "100", ",,Daphnée:LASI,,,Daphnée:RASI,,"] + HEADER[3:]
    path.write_bytes("\n".join(header + ROWS).encode("cp1252"))
    with pytest.warns(InputFileWarning, match="line 3: not UTF-8"):
        trial = read_vicon_csv(path)
    assert trial.labels == ("LASI", "RASI")


def test_random_bytes_named_csv(tmp_path):
    path = tmp_path / "noise.csv"
    path.write_bytes(np.random.default_rng(3).bytes(5000))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputFileWarning)
        with pytest.raises(InputFileError):
            read_vicon_csv(path)


# --- Vicon CSV writer ----------------------------------------------------------------------


@pytest.mark.parametrize("subject", [None, "Ann"])
def test_csv_round_trip(tmp_path, subject):
    trial = make_trial(n_frames=30, n_markers=5, first_frame=7, rate=119.88)
    path = tmp_path / "t.csv"
    write_vicon_csv(trial, path, subject=subject)
    assert_same_trial(read_vicon_csv(path), trial, atol=5e-7 + 1e-9)
    label_row = path.read_text().splitlines()[2]
    assert label_row.startswith(",,Ann:MK0,,," if subject else ",,MK0,,,")


@pytest.mark.parametrize(
    ("labels", "subject", "match"),
    [(("A,B",), None, "labels without commas"), (("A",), "S:1", "subject name without")],
)
def test_csv_writer_refuses_what_a_cell_cannot_hold(tmp_path, labels, subject, match):
    trial = Trial(labels, np.ones((1, 1, 3)), 100.0)
    with pytest.raises(OutputError, match=match):
        write_vicon_csv(trial, tmp_path / "t.csv", subject=subject)


@pytest.mark.slow
def test_large_csv_reads_in_seconds(tmp_path):
    n_frames, n_markers = 100_000, 40
    rng = np.random.default_rng(0)
    cells = [f"{v:.4f}" for v in rng.uniform(-1000, 1000, 3 * n_markers)]
    cells[3:6] = ["", "", ""]  # one marker missing throughout
    row = ",".join(cells)
    header = [
        "Trajectories",
        "100",
        ",," + ",".join(f"S:M{k},," for k in range(n_markers))[:-2],
        "Frame,Sub Frame" + ",X,Y,Z" * n_markers,
        ",," + ",".join(["mm"] * 3 * n_markers),
    ]
    path = tmp_path / "big.csv"
    with open(path, "w") as f:
        f.write("\n".join(header) + "\n")
        f.writelines(f"{k},0,{row}\n" for k in range(1, n_frames + 1))
    start = time.perf_counter()
    trial = read_vicon_csv(path)
    elapsed = time.perf_counter() - start
    assert trial.points.shape == (n_frames, n_markers, 3)
    assert trial.missing[:, 1].all() and not trial.missing[:, 0].any()
    assert elapsed < 30, f"{elapsed:.1f} s to read {n_frames} frames"


# --- properties ------------------------------------------------------------------------------

labels_strategy = st.lists(
    st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,7}", fullmatch=True), min_size=1, max_size=5, unique=True
)


@st.composite
def trials(draw) -> Trial:
    labels = draw(labels_strategy)
    n_frames = draw(st.integers(1, 20))
    shape = (n_frames, len(labels), 3)
    points = draw(hnp.arrays(np.float64, shape, elements=st.floats(-1e4, 1e4, width=32)))
    gaps = draw(hnp.arrays(np.bool_, shape[:2]))
    points[gaps] = np.nan
    rate = draw(st.floats(1.0, 2000.0, allow_nan=False))
    first_frame = draw(st.integers(-10, 100_000))
    return Trial(tuple(labels), points, rate, first_frame=first_frame)


@pytest.mark.slow
@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(trial=trials(), subject=st.sampled_from([None, "Subj"]))
def test_property_csv_round_trip(tmp_path, trial, subject):
    path = tmp_path / "round.csv"
    write_vicon_csv(trial, path, subject=subject)
    assert_same_trial(read_vicon_csv(path), trial, atol=5e-7 + 1e-9)


garbage = st.text(
    alphabet=st.sampled_from(list('0123456789,.-+eE naNifTrjctos:XYZmm\t\r"#'))
    | st.characters(exclude_categories=("Cs",)),  # no lone surrogates: a file cannot hold them
    max_size=30,
)


@pytest.mark.parametrize("name", ["SEGMENTS", "Joints"])
def test_a_section_name_between_data_rows_is_an_error_not_the_end(name, tmp_path):
    """A section's name among the data rows (a stray line: a section's name is followed by its
    rate) would end the data and lose the rows after it: refused, naming the line. Found by
    the property below (hypothesis: 'SEGMENTS' after the first data row gave 1 frame of 2)."""
    trial = Trial(("A",), np.zeros((2, 1, 3)), 1.0, first_frame=0)
    path = tmp_path / "stray.csv"
    write_vicon_csv(trial, path)
    lines = path.read_text(encoding="utf-8").split("\n")
    lines.insert(6, name)
    path.write_text("\n".join(lines), encoding="utf-8")
    with pytest.raises(InputFileError, match=f"line 7: .*found '{name}' between data rows"):
        read_vicon_csv(path)
    # a section that follows the data, with its rate, still ends them
    lines[6:7] = [name, "100", "Frame,Sub Frame"]
    path.write_text("\n".join(lines), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputFileWarning)
        assert read_vicon_csv(path).n_frames == 1


@pytest.mark.slow
@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(trial=trials(), junk=garbage, where=st.integers(0, 10_000))
def test_property_garbage_line_gives_the_trial_or_input_file_error(tmp_path, trial, junk, where):
    path = tmp_path / "junk.csv"
    write_vicon_csv(trial, path)
    lines = path.read_text(encoding="utf-8").split("\n")
    lines.insert(where % len(lines), junk)
    path.write_text("\n".join(lines), encoding="utf-8")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InputFileWarning)
            again = read_vicon_csv(path)
    except InputFileError:
        return
    assert_same_trial(again, trial, atol=5e-7 + 1e-9)
