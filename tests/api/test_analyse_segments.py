"""The Python API with segments, a static trial, landmarks, joints and exports (issues #12 and
#13): ``tcpe_cli.analyse`` gives what ``tcpe run`` writes, as DataFrames."""

import json
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from _shared import DATA, runner

import tcpe_cli
from tcpe_cli.cli import app
from tcpe_cli.io import read_trial

MOTION = DATA / "FunctionalLHip_first120.c3d"
STATIC = DATA / "FunctionalStatic_first10.c3d"
THIGH = ["LF01", "LF02", "LF03", "LF04", "LF05"]
SHANK = ["LT01", "LT02", "LT03", "LT04", "LT05"]
OPTIONS = {
    "segments": {"thigh": THIGH, "shank": {"markers": SHANK, "landmarks": ["LANK"]}},
    "static": STATIC,
    "landmarks": {"thigh": "LKNE", "shank": ["LKNE"]},
    "joints": {"knee": "thigh:shank"},
    "export": ("trc",),
}
COMMAND = [
    "run",
    str(MOTION),
    "--static",
    str(STATIC),
    "--segment",
    "thigh=" + ",".join(THIGH),
    "--segment",
    "shank=" + ",".join(SHANK),
    "--landmark",
    "thigh=LKNE",
    "--landmark",
    "shank=LANK,LKNE",
    "--joint",
    "knee=thigh:shank",
    "--export",
    "trc",
    "--no-plots",
]


@pytest.fixture(scope="module")
def result():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = tcpe_cli.analyse(MOTION, **OPTIONS)
    out.caught = caught
    return out


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("run")
    outcome = runner.invoke(app, [*COMMAND, "--out", str(folder)])
    assert outcome.exit_code == 0, outcome.output
    return folder


def _same(frame: pd.DataFrame, path: Path) -> None:
    expected = pq.read_table(path).to_pandas()
    pd.testing.assert_frame_equal(frame, expected)
    assert frame.attrs == json.loads(pq.read_schema(path).metadata[b"tcpe"])


def test_tables_equal_what_tcpe_run_writes(result, written):
    stem = MOTION.stem
    _same(result.frames, written / f"{stem}.tcpe.parquet")
    _same(result.markers, written / f"{stem}.tcpe-markers.parquet")
    _same(result.joints, written / f"{stem}.tcpe-joints.parquet")
    report = json.loads((written / f"{stem}.tcpe-report.json").read_text())
    assert (
        json.loads(json.dumps(result.report.to_dict(), default=float).replace("NaN", "null"))
        == report
    )
    assert set(report["segments"]) == {"thigh", "shank"} and "knee" in report["joints"]


def test_a_row_a_frame_and_segment_and_the_poses_agree_with_it(result):
    frames, poses = result.frames, result.poses
    n = result.trial_result.trial.n_frames
    assert len(frames) == 2 * n and list(frames["segment"].unique()) == ["thigh", "shank"]
    assert list(poses.columns) == [
        "frame",
        "time_s",
        "segment",
        "method",
        "q_w",
        "q_x",
        "q_y",
        "q_z",
        "t_x",
        "t_y",
        "t_z",
    ]
    combined = poses[(poses["method"] == "combined") & (poses["segment"] == "shank")]
    shank = frames[frames["segment"] == "shank"].set_index("frame").loc[combined["frame"]]
    np.testing.assert_array_equal(combined["t_y"].to_numpy(), shank["t_combined_y"].to_numpy())
    np.testing.assert_array_equal(combined["q_w"].to_numpy(), shank["q_combined_w"].to_numpy())


def test_landmarks_are_where_the_markers_table_and_the_segment_put_them(result):
    markers = result.markers
    landmarks = markers[markers["kind"] == "landmark"]
    assert sorted(set(zip(landmarks["segment"], landmarks["point"]))) == [
        ("shank", "LANK"),
        ("shank", "LKNE"),
        ("thigh", "LKNE"),
    ]
    # LKNE is worn in the motion trial too: its distance from either bone's reconstruction is
    # soft-tissue motion of a skin marker, a few mm to a few cm
    knee = landmarks[landmarks["point"] == "LKNE"]["distance_mm"]
    assert 1.0 < knee.median() < 30.0 and knee.max() < 60.0


def test_segments_rotations_triangles_and_figures(result):
    assert set(result.segments) == {"thigh", "shank"}
    with pytest.raises(ValueError, match="name one"):
        result.rotations("combined")
    assert len(result.rotations("combined", segment="shank")) == 120
    assert result.triangles(segment="thigh")["tcpe"].nunique() == 10
    figures = result.figures()
    assert "joints" in figures and "thigh-angles" in figures and "shank-selection" in figures


def test_warnings_name_their_segment(result):
    texts = [str(w.message) for w in result.caught if issubclass(w.category, tcpe_cli.TcpeWarning)]
    assert any("segment shank:" in t and "ill-conditioned" in t for t in texts)


def test_save_writes_what_tcpe_run_writes(result, written, tmp_path):
    paths = result.save(tmp_path, plots=False)
    names = sorted(p.name for p in paths)
    assert names == sorted(p.name for p in written.iterdir() if p.is_file())
    for name in names:
        if name.endswith((".trc", ".md")):
            assert (tmp_path / name).read_bytes() == (written / name).read_bytes(), name
        elif name.endswith(".parquet"):
            pd.testing.assert_frame_equal(
                pq.read_table(tmp_path / name).to_pandas(),
                pq.read_table(written / name).to_pandas(),
            )


def test_a_static_trial_object_is_analysed_and_saved_from_the_result(tmp_path):
    static = read_trial(STATIC)
    result = tcpe_cli.analyse(MOTION, segments={"thigh": THIGH}, static=static)
    assert result.metadata["static"]["source"] == STATIC.name
    written = result.save(tmp_path, plots=False)
    assert all(p.is_file() for p in written) and written[0].name.endswith(".tcpe.parquet")


def test_api_settings_errors_are_the_commands():
    with pytest.raises(tcpe_cli.SettingsError, match="no segment 'femur'"):
        tcpe_cli.analyse(
            MOTION, segments={"thigh": THIGH, "shank": SHANK}, joints={"knee": "femur:shank"}
        )
    with pytest.raises(tcpe_cli.SettingsError, match=r"landmarks\['shank'\]: no segment .shank."):
        tcpe_cli.analyse(MOTION, segments={"thigh": THIGH}, landmarks={"shank": "LANK"})
    with pytest.raises(tcpe_cli.SelectionError, match="LF09"):
        tcpe_cli.analyse(MOTION, segments={"thigh": ["LF01", "LF02", "LF09"]}, static=STATIC)


def test_a_frames_landmarks_are_matched_as_the_selection_matches_them():
    """A Vicon subject's prefix ('Ann:AXIS1'): the landmarks given bare are the file's, and so
    are the frame's; the frame is the one of the same trial without the prefix."""
    from tcpe_cli.simulate import simulate_trial
    from tcpe_cli.trial import Trial

    plain = simulate_trial(1, n_cycles=1)
    prefixed = Trial(["Ann:" + label for label in plain.labels], plain.points, plain.rate)
    kwargs: dict = {
        "segments": {"rod": "SOFT1,SOFT2,SOFT3,SOFT4"},
        "landmarks": {"rod": "AXIS1,AXIS2,ROD1"},
        "frames": {"rod": "origin=AXIS1;x=AXIS1,AXIS2;xy=AXIS1,AXIS2,ROD1"},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = tcpe_cli.analyse(plain, **kwargs).frames
        b = tcpe_cli.analyse(prefixed, **kwargs).frames
    frame_columns = [c for c in a.columns if c.startswith(("a_", "o_"))]
    assert a[[c for c in frame_columns if "_combined_" in c]].notna().all().all()
    pd.testing.assert_frame_equal(a[frame_columns], b[frame_columns])
