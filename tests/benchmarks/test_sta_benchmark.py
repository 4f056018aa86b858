"""benchmarks/sta_benchmark.py (``make sta-benchmark DATA=FOLDER``) on a folder of synthetic STA
data-sharing files written here (tests/_sta.py): its pooled numbers are those of the trials' own
report JSON, as ``tcpe run FILE --trial KEY`` writes it."""

from __future__ import annotations

import doctest
import json
import math
import re
import shutil
import subprocess
import sys

import pytest
from _shared import ROOT, invoke
from _sta import synthetic_leg, write_sta_mat, write_sta_xml

SCRIPT = ROOT / "benchmarks" / "sta_benchmark.py"
sys.path.insert(0, str(SCRIPT.parent))

import sta_benchmark  # benchmarks/ is not a package: imported from its folder

from tcpe_cli.pipeline.table1 import TABLE_METHODS as METHODS  # the paper's six and those beyond it

RATE = 100.0


def write_folder(root):
    """A rigid left leg (XML; every method's error is rounding), two trials of a right leg with
    skin motion (MAT, in a subfolder, two subjects of different lengths), a file that is not in
    the format and a text file the benchmark does not look at. Returns (file, trial key) of
    every trial."""
    write_sta_xml(
        root / "rigid.xml",
        {"subj01": {"trial01": synthetic_leg(30, side="L")}},
        {"sampling_frequency": "100 Hz"},
    )
    (root / "lab2").mkdir()
    write_sta_mat(
        root / "lab2" / "skin.mat",
        {
            "subj01": {"trial01": synthetic_leg(40, skin_motion=6.0)},
            "subj02": {"trial01": synthetic_leg(30, skin_motion=10.0, seed=1)},
        },
        {"sampling_frequency": "100 Hz"},
    )
    (root / "broken.mat").write_bytes(b"not a MATLAB file")
    (root / "notes.txt").write_text("not looked at")
    return [  # in path order
        ("lab2/skin.mat", "subj01.trial01"),
        ("lab2/skin.mat", "subj02.trial01"),
        ("rigid.xml", "subj01.trial01"),
    ]


def own_reports(root, trials, out):
    """Each trial's report JSON as ``tcpe run FILE --trial KEY --rate 100`` writes it."""
    reports = {}
    for k, (name, key) in enumerate(trials):
        result = invoke(
            "run", root / name, "--trial", key, "--rate", RATE, "--no-plots", "--out", out / str(k)
        )
        assert result.exit_code == 0, result.output
        stem = f"{(root / name).stem}.{key}"
        reports[name, key] = json.loads((out / str(k) / f"{stem}.tcpe-report.json").read_text())
    return reports


@pytest.mark.slow
def test_pooled_table_is_the_trials_own_reports_pooled(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    trials = write_folder(data)
    numbers_path = tmp_path / "sta.json"
    run = subprocess.run(
        [sys.executable, SCRIPT, data, "--rate", str(RATE), "--jobs", "2", "--json", numbers_path],
        check=False,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    out = run.stdout
    numbers = json.loads(numbers_path.read_text())
    reports = own_reports(data, trials, tmp_path / "own")

    # every trial, with each segment's errors exactly as its own report gives them
    assert [(t["file"], t["key"]) for t in numbers["trials"]] == trials
    units = {}  # (file, key, segment) -> method -> errors_3d row
    for t in numbers["trials"]:
        report = reports[t["file"], t["key"]]
        assert set(t["segments"]) == set(report["segments"]) - {"pelvis"}
        for segment, methods in t["segments"].items():
            own = report["segments"][segment]["poses"]["errors_3d"]
            assert set(methods) == set(METHODS)
            for method, row in methods.items():
                assert row["frames"] == own[method]["frames"]
                assert row["angle_rms_deg"] == own[method]["angle_rms_deg"]
            units[t["file"], t["key"], segment] = own
    assert len(units) == 6

    # the pooled rows: frames-weighted RMS over the trials of a segment name
    pooled = {(r["segment"], r["method"]): r for r in numbers["pooled"]}
    segments = ["R_thigh", "R_shank", "L_thigh", "L_shank"]  # as the trials first give them
    assert list(pooled) == [(s, m) for s in segments for m in METHODS]
    for (segment, method), row in pooled.items():
        have = [u[method] for (_, _, s), u in units.items() if s == segment]
        n = sum(h["frames"] for h in have)
        rms = math.sqrt(sum(h["frames"] * h["angle_rms_deg"] ** 2 for h in have) / n)
        assert (row["trials"], row["frames"]) == (len(have), n)
        assert row["angle_rms_deg"] == pytest.approx(rms, rel=1e-12)
        assert row["angle_max_deg"] == max(h["angle_max_deg"] for h in have)
        line = (
            f"| {segment} | {method} | {len(have)} | {n} | {sta_benchmark._number(rms)} "
            f"| {sta_benchmark._number(row['angle_max_deg'])} |"
        )
        assert line in out
    assert pooled["R_thigh", "RB"]["frames"] == 70  # 40 + 30 frames: pooled over subjects

    # markers rigid on the bone: every method's error is rounding, no method beats RB there
    for segment in ("L_thigh", "L_shank"):
        for method in METHODS:
            assert pooled[segment, method]["angle_rms_deg"] < 1e-9
        for method in (m for m in METHODS if m != "RB"):
            row = pooled[segment, method]
            assert (row["beats_rb"], row["ties_rb"], row["compared_rb"]) == (0, 1, 1)
    # with skin motion, the errors are degrees
    assert pooled["R_thigh", "RB"]["angle_rms_deg"] > 0.5

    # beats RB: units (segment x trial) whose RMS is lower than RB's by more than 1e-9 deg
    for method in (m for m in METHODS if m != "RB"):
        diffs = [u[method]["angle_rms_deg"] - u["RB"]["angle_rms_deg"] for u in units.values()]
        expected = {
            "beats": sum(d < -1e-9 for d in diffs),
            "ties": sum(abs(d) <= 1e-9 for d in diffs),
            "loses": sum(d > 1e-9 for d in diffs),
            "compared": 6,
        }
        assert numbers["beats_rb"][method] == expected
        assert expected["ties"] == 2  # the rigid leg's two segments
        line = f"| {method} | {expected['beats']} | 2 | {expected['loses']} | 6 |"
        assert line in out

    # the file that is not in the format is listed with its one-line error, and is not fatal
    assert [(f["file"], f["key"]) for f in numbers["failed"]] == [("broken.mat", None)]
    assert "Failed (1):\n\n- broken.mat: " in out
    assert "3 trials, 6 segment x trial units, of 3 files found; 1 failed" in out
    # the run's time and the machine, last
    assert re.fullmatch(r"\d+\.\d s on .+, \d+ cores, Python .+", out.splitlines()[-1])
    assert numbers["seconds"] > 0 and numbers["machine"] in out


def test_without_a_folder_it_says_what_to_pass_and_where_the_data_are(capsys):
    with pytest.raises(SystemExit) as exit_:
        sta_benchmark.main([])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert "make sta-benchmark DATA=FOLDER" in err and "STAOpenData/Data" in err


@pytest.mark.skipif(shutil.which("make") is None, reason="no make")
def test_make_target_without_data_installs_nothing_and_says_what_to_pass():
    run = subprocess.run(
        ["make", "--no-print-directory", "-s", "sta-benchmark", "DATA="],
        cwd=ROOT,
        check=False,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert run.returncode != 0
    assert "make sta-benchmark DATA=FOLDER" in run.stderr
    assert "STAOpenData/Data" in run.stderr
    assert "pip" not in run.stdout + run.stderr


def test_a_folder_without_files_is_an_error(tmp_path, capsys):
    assert sta_benchmark.main([str(tmp_path)]) == 1
    captured = capsys.readouterr()
    assert "no .mat or .xml file below" in captured.err
    assert "0 trials, 0 segment x trial units, of 0 files found." in captured.out


def test_the_benchmarks_examples():
    failures, tests = doctest.testmod(sta_benchmark)
    assert tests >= 3 and failures == 0


def test_an_exact_zero_is_a_number_and_a_missing_one_is_nan():
    """Rigid markers give an error of exactly 0: it is 0, not a missing number."""
    report = {
        "segments": {
            "thigh": {
                "poses": {
                    "errors_3d": {
                        "RB": {"frames": 5, "angle_rms_deg": 0.0, "angle_max_deg": 0.0},
                        "E": {"frames": 5, "angle_rms_deg": 1.0, "angle_max_deg": None},
                    }
                }
            }
        }
    }
    errors = sta_benchmark.trial_errors(report)["thigh"]
    assert errors["RB"]["angle_max_deg"] == 0.0
    assert math.isnan(errors["E"]["angle_max_deg"])
