"""``tcpe run`` on a file of the STA data-sharing format: the file's segments analysed with the
bone's pose as the truth, anatomical frames from the bone's landmarks, the knee's clinical
angles, and every error against the bone. The files are written by the tests (tests/_sta.py):
the public recordings carry no licence."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from _shared import invoke
from _sta import synthetic_leg, write_sta_mat, write_sta_xml
from scipy.spatial.transform import Rotation

import tcpe_cli
from tcpe_cli.pipeline.settings import POSE_METHODS

N = 120


def frames_for(side: str) -> list[str]:
    """The thigh's and the shank's ISB frames from the synthetic leg's landmarks: y from the
    epicondyles' (malleoli's) midpoint to the hip (knee) joint centre, z to the right (from
    the medial to the lateral point on the right, the other way on the left)."""
    thigh, shank = f"{side}_thigh", f"{side}_shank"
    to_right = {"R": ("ME", "LE", "MM", "LM"), "L": ("LE", "ME", "LM", "MM")}[side]
    epicondyles = f"{thigh}.LE+{thigh}.ME"
    malleoli = f"{shank}.LM+{shank}.MM"
    thigh_frame = (
        f"origin={epicondyles};y={epicondyles},{thigh}.HJC;"
        f"yz={thigh}.{to_right[0]},{thigh}.{to_right[1]}"
    )
    shank_frame = (
        f"origin={malleoli};y={malleoli},{shank}.KJC;yz={shank}.{to_right[2]},{shank}.{to_right[3]}"
    )
    return ["--frame", f"{thigh}={thigh_frame}", "--frame", f"{shank}={shank_frame}"]


def run_leg(tmp_path, name="leg", *, side="R", skin_motion=0.0, writer=write_sta_mat, extra=()):
    path = writer(
        tmp_path / f"{name}.{'mat' if writer is write_sta_mat else 'xml'}",
        {"subj01": {"trial01": synthetic_leg(N, skin_motion=skin_motion, side=side)}},
        {"sampling_frequency": "100 Hz"},
    )
    out = tmp_path / f"out-{name}"
    knee = f"knee={side}_thigh:{side}_shank"
    result = invoke(
        "run", path, "--joint", knee, *frames_for(side), "--no-plots", "--out", out, *extra
    )
    assert result.exit_code == 0, result.output
    stem = out / f"{name}.subj01.trial01"
    return {
        "path": f"{stem}.tcpe.parquet",
        "result": result,
        "frames": pd.read_parquet(f"{stem}.tcpe.parquet"),
        "markers": pd.read_parquet(f"{stem}.tcpe-markers.parquet"),
        "joints": pd.read_parquet(f"{stem}.tcpe-joints.parquet"),
        "report": json.loads((out / f"{name}.subj01.trial01.tcpe-report.json").read_text()),
    }


def test_markers_rigid_on_the_bone_give_every_method_no_error(tmp_path):
    leg = run_leg(tmp_path)
    report = leg["report"]
    assert set(report["segments"]) == {"R_thigh", "R_shank"}  # the pelvis has no markers
    for segment in ("R_thigh", "R_shank"):
        poses = report["segments"][segment]["poses"]
        for m in POSE_METHODS:
            e = poses["errors_3d"][m]
            assert e["frames"] == N, (segment, m)
            assert e["angle_max_deg"] < 1e-9 and e["translation_max_mm"] < 1e-9, (segment, m)
        for landmark, by_method in poses["landmark_errors"].items():
            for m, e in by_method.items():
                assert e["frames"] == N and e["max_mm"] < 1e-9, (landmark, m)
        table1 = report["segments"][segment]["methods"]
        for m, row in table1.items():
            if row["rmse"] is not None:
                assert row["rmse"] < 1e-9, (segment, m)
    for m, e in report["joints"]["knee"]["errors"].items():
        assert e["frames"] == N and max(e["max_deg"]) < 1e-9, m
    # and the warned rate, read from the file's free text
    assert "rate 100 Hz read from the free text of info.sampling_frequency" in leg["result"].stderr
    assert "segment pelvis of subj01.trial01 has 0 skin markers" in leg["result"].stderr


def test_the_truth_is_the_bones_pose_and_the_frames_move_with_each_method(tmp_path):
    leg = run_leg(tmp_path, skin_motion=6.0)
    thigh = leg["frames"][leg["frames"]["segment"] == "R_thigh"].reset_index(drop=True)
    file = synthetic_leg(N, skin_motion=6.0)["R_thigh"]
    gR = file["gRa"].reshape(-1, 3, 3)  # row-major, as the format stores it
    # the true pose is the bone's since the reference frame: gR_i gR_ref^T
    meta = json.loads(pq.read_schema(leg["path"]).metadata[b"tcpe"])
    assert meta["segments"]["R_thigh"]["axis_vector"] == [0.0, 1.0, 0.0]  # the lab's y
    ref = meta["segments"]["R_thigh"]["reference_frame"] - 1
    q = thigh[[f"q_true_{c}" for c in "xyzw"]].to_numpy()
    np.testing.assert_allclose(
        Rotation.from_quat(q).as_matrix(), gR @ gR[ref].T, atol=1e-12, rtol=0
    )
    # the true anatomical frame is the bone's own (its axes are the file's ISB axes here)
    a = thigh[[f"a_true_{c}" for c in "xyzw"]].to_numpy()
    np.testing.assert_allclose(Rotation.from_quat(a).as_matrix(), gR, atol=1e-9, rtol=0)
    o = thigh[[f"o_true_{c}" for c in "xyz"]].to_numpy()
    LE, ME = (np.array(file["ALs"][k]) for k in ("LE", "ME"))
    np.testing.assert_allclose(o, gR @ ((LE + ME) / 2) + file["gta"], atol=1e-9, rtol=0)
    # with skin motion the methods' frames differ from the bone's, by their own poses
    a_rb = thigh[[f"a_RB_{c}" for c in "xyzw"]].to_numpy()
    q_rb = thigh[[f"q_RB_{c}" for c in "xyzw"]].to_numpy()
    A_ref = Rotation.from_quat(a[ref])  # RB's frame at the reference is the bone's
    np.testing.assert_allclose(
        Rotation.from_quat(a_rb).as_matrix(),
        (Rotation.from_quat(q_rb) * A_ref).as_matrix(),
        atol=1e-9,
        rtol=0,
    )
    assert leg["report"]["segments"]["R_thigh"]["poses"]["errors_3d"]["RB"]["angle_max_deg"] > 0.1


@pytest.mark.parametrize("side", ["R", "L"])
def test_the_knees_angles_are_its_frames_zxy_and_clinical_on_both_sides(tmp_path, side):
    leg = run_leg(tmp_path, side=side, skin_motion=4.0)
    frames, joints = leg["frames"], leg["joints"]
    for m in ("true", "combined", "RB"):

        def axes(segment, m=m):
            rows = frames[frames["segment"] == segment].sort_values("frame")
            return Rotation.from_quat(rows[[f"a_{m}_{c}" for c in "xyzw"]].to_numpy())

        relative = axes(f"{side}_thigh").inv() * axes(f"{side}_shank")
        got = joints[joints["method"] == m].sort_values("frame")
        np.testing.assert_allclose(
            got[["angle_1", "angle_2", "angle_3"]].to_numpy(),
            relative.as_euler("ZXY", degrees=True),
            atol=1e-9,
            rtol=0,
            err_msg=m,
        )
    true = joints[joints["method"] == "true"].sort_values("frame")
    knee = np.rad2deg(np.arccos(np.clip(np.cos(np.deg2rad(true["angle_1"])), -1, 1)))
    # a flexing knee: flexion positive, 0 to 60 degrees, on both sides; no ab/adduction; and a
    # hinge, so the axial rotation stays what the frames' offset makes it: the malleoli of the
    # synthetic leg, (-10, 0, +-35) and (10, 0, -+35), put the shank's z atan(20/70) off the
    # bone's about its y, the anterior axis turned laterally: external, on both sides
    np.testing.assert_allclose(true["flexion"], knee, atol=1e-9)
    assert true["flexion"].max() == pytest.approx(60, abs=0.1) and true["flexion"].min() > -1e-9
    np.testing.assert_allclose(true["adduction"], 0, atol=1e-9)
    offset = -np.degrees(np.arctan2(20, 70))
    np.testing.assert_allclose(true["internal_rotation"], offset, atol=1e-9)
    assert (true["angle_1"] <= 1e-9).all()  # about a z to the right, knee flexion is negative
    meta = leg["report"]["joints"]["knee"]
    assert meta["sequence"] == "ZXY"


def test_a_left_knee_reads_as_the_mirrored_right_one(tmp_path):
    """The synthetic left leg is the right one mirrored (its skin motion is not, so the rigid
    markers' estimates are compared besides the truth)."""
    right = run_leg(tmp_path, "right", side="R")["joints"]
    left = run_leg(tmp_path, "left", side="L")["joints"]
    columns = ["flexion", "adduction", "internal_rotation"]
    assert right[right["method"] == "true"]["flexion"].max() > 59
    for m in ("true", "combined", "RB"):
        r = right[right["method"] == m].sort_values("frame")[columns].to_numpy()
        l_ = left[left["method"] == m].sort_values("frame")[columns].to_numpy()
        np.testing.assert_allclose(l_, r, atol=1e-6, err_msg=m)


def test_mat_and_xml_give_the_same_results(tmp_path):
    mat = run_leg(tmp_path, "m", skin_motion=5.0)
    xml = run_leg(tmp_path, "x", skin_motion=5.0, writer=write_sta_xml)
    pd.testing.assert_frame_equal(mat["frames"], xml["frames"])
    pd.testing.assert_frame_equal(mat["joints"], xml["joints"])


def test_trial_picks_the_trial_of_a_file_of_two_subjects(tmp_path):
    path = write_sta_mat(
        tmp_path / "two.mat",
        {
            "subj01": {"trial01": synthetic_leg(N, knee_max_deg=60.0)},
            "subj02": {
                "trial01": synthetic_leg(N, knee_max_deg=20.0),
                "trial02": synthetic_leg(N, knee_max_deg=40.0),
            },
        },
    )
    largest = {}
    out = tmp_path / "out"  # one folder: each trial's outputs are named with its key
    for key in (None, "subj02.trial01", "subj02.trial02"):
        args = ["--trial", key] if key else []
        knee = ("--joint", "knee=R_thigh:R_shank", *frames_for("R"))
        result = invoke("run", path, *args, "--rate", 100, *knee, "--no-plots", "--out", out)
        assert result.exit_code == 0, result.output
        assert "free text" not in result.stderr  # --rate given: nothing read from text
        joints = pd.read_parquet(out / f"two.{key or 'subj01.trial01'}.tcpe-joints.parquet")
        largest[key] = joints[joints["method"] == "true"]["flexion"].max()
    assert largest == pytest.approx({None: 60, "subj02.trial01": 20, "subj02.trial02": 40}, abs=0.1)
    unknown = invoke("run", path, "--trial", "subj03.trial01", "--rate", 100, "--out", tmp_path)
    assert unknown.exit_code != 0 and len(unknown.stderr.strip().splitlines()) == 1
    assert "subj03.trial01" in unknown.stderr and "subj02.trial02" in unknown.stderr


def test_a_frame_naming_what_is_not_a_landmark_is_refused(tmp_path):
    path = write_sta_mat(
        tmp_path / "leg.mat",
        {"subj01": {"trial01": synthetic_leg(N)}},
        {"sampling_frequency": "100"},
    )
    bad = "R_thigh=origin=R_thigh.LE;y=R_thigh.LE,R_thigh.HJC;yz=R_thigh.ME,R_thigh.XX"
    result = invoke("run", path, "--frame", bad, "--no-plots", "--out", tmp_path / "o")
    assert result.exit_code == 2, result.output
    line = result.stderr.strip()
    assert len(line.splitlines()) == 1
    assert "--frame R_thigh: R_thigh.XX is not a landmark of segment R_thigh" in line, line
    assert not (tmp_path / "o").exists()


def test_a_segments_file_gives_frames_and_sides_and_the_run_prints_clinical_angles(tmp_path):
    path = write_sta_mat(
        tmp_path / "leg.mat",
        {"subj01": {"trial01": synthetic_leg(N)}},
        {"sampling_frequency": "100"},
    )
    toml = tmp_path / "leg.toml"
    toml.write_text(
        "[segment.R_thigh]\n"
        'side = "right"\n'
        "[segment.R_thigh.frame]\n"
        'origin = "R_thigh.LE+R_thigh.ME"\n'
        'y = "R_thigh.LE+R_thigh.ME,R_thigh.HJC"\n'
        'yz = "R_thigh.ME,R_thigh.LE"\n'
        "[segment.R_shank.frame]\n"
        'origin = "R_shank.LM+R_shank.MM"\n'
        'y = "R_shank.LM+R_shank.MM,R_shank.KJC"\n'
        'yz = "R_shank.MM,R_shank.LM"\n'
        "[joint.knee]\n"
        'proximal = "R_thigh"\n'
        'distal = "R_shank"\n',
        encoding="utf-8",
    )
    from_file = invoke("run", path, "--segments", toml, "--out", tmp_path / "t")
    assert from_file.exit_code == 0, from_file.output
    page = (tmp_path / "t" / "leg.subj01.trial01.tcpe-report.html").read_text(encoding="utf-8")
    for heading in ("Clinical angles", "Landmarks against the truth", "Errors against the true"):
        assert heading in page, heading  # the page says what the Markdown says
    knee = ("--joint", "knee=R_thigh:R_shank", *frames_for("R"), "--side", "R_thigh=right")
    by_options = invoke("run", path, *knee, "--no-plots", "--out", tmp_path / "o")
    assert by_options.exit_code == 0, by_options.output
    line = [x for x in from_file.stdout.splitlines() if x.startswith("joint knee")]
    assert line == [x for x in by_options.stdout.splitlines() if x.startswith("joint knee")]
    assert line[0].startswith("joint knee (ZXY, combined): flexion 0.0 to 60.0, adduction ")
    pd.testing.assert_frame_equal(
        pd.read_parquet(tmp_path / "t" / "leg.subj01.trial01.tcpe-joints.parquet"),
        pd.read_parquet(tmp_path / "o" / "leg.subj01.trial01.tcpe-joints.parquet"),
    )


def test_segment_chooses_a_segments_markers_and_the_others_stay_the_files(tmp_path):
    leg = synthetic_leg(N)
    leg["R_thigh"]["mrk"].update(
        {f"X{k:02d}": leg["R_thigh"]["mrk"]["M01"] + [0.0, 10.0 * k, 0.0] for k in range(1, 20)}
    )  # 25 markers on the thigh
    path = write_sta_mat(
        tmp_path / "leg.mat", {"subj01": {"trial01": leg}}, {"sampling_frequency": "100"}
    )
    cut = invoke("run", path, "--no-plots", "--out", tmp_path / "cut")
    assert cut.exit_code == 0, cut.output
    assert "segment R_thigh has 25 skin markers: analysed with its first 20" in cut.stderr
    meta = json.loads(
        pq.read_schema(tmp_path / "cut" / "leg.subj01.trial01.tcpe.parquet").metadata[b"tcpe"]
    )
    assert len(meta["segments"]["R_thigh"]["cluster"]) == 20
    chosen = "R_thigh=R_thigh.M01,R_thigh.M02,R_thigh.M03,R_thigh.M04"
    own = invoke("run", path, "--segment", chosen, "--no-plots", "--out", tmp_path / "own")
    assert own.exit_code == 0, own.output
    assert "first 20" not in own.stderr
    meta = json.loads(
        pq.read_schema(tmp_path / "own" / "leg.subj01.trial01.tcpe.parquet").metadata[b"tcpe"]
    )
    assert meta["segments"]["R_thigh"]["cluster"] == chosen.split("=")[1].split(",")
    assert meta["segments"]["R_thigh"]["reference"][0] == "R_thigh.bone_o"  # the file's truth
    assert set(meta["segments"]) == {"R_thigh", "R_shank"}
    wrong = invoke("run", path, "--segment", "R_foot=R_thigh.M01,R_thigh.M02,R_thigh.M03")
    assert wrong.exit_code == 2 and "no segment 'R_foot' in subj01.trial01" in wrong.stderr
    # a joint to a segment the file gives (the shank), beside the one chosen (the thigh)
    knee = ("--joint", "knee=R_thigh:R_shank")
    joint = invoke("run", path, "--segment", chosen, *knee, "--no-plots", "--out", tmp_path / "j")
    assert joint.exit_code == 0, joint.output
    joints = pd.read_parquet(tmp_path / "j" / "leg.subj01.trial01.tcpe-joints.parquet")
    assert set(joints["joint"]) == {"knee"}
    # a joint to a segment the trial lacks is left out with a note, as in a batch of legs
    typo = invoke("run", path, "--segment", chosen, "--joint", "knee=R_thigh:R_shin")
    assert typo.exit_code == 0, typo.output
    assert "joint knee (R_thigh:R_shin) is left out" in typo.stderr


def test_the_joint_pose_method_chooses_the_pair_that_agrees_at_the_knee(tmp_path):
    """--pose-method joint: per frame, of the thigh's and the shank's candidates (combined,
    soft, wRB, RB), the pair whose knee centres (KJC of each) agree best. Exact on markers rigid
    on the bones; where one thigh marker slides over the bone (the shank's rigid), it beats the
    thigh's rigid fit, which averages the sliding marker in."""
    rigid = run_leg(tmp_path, "rigid", extra=("--pose-method", "joint"))
    for segment in ("R_thigh", "R_shank"):
        poses = rigid["report"]["segments"][segment]["poses"]
        assert poses["pose_method"] == "joint"
        assert poses["errors_3d"]["joint"]["angle_max_deg"] < 1e-9
    leg = synthetic_leg(N)
    s = np.linspace(0, np.pi, N)
    leg["R_thigh"]["mrk"]["M01"] = leg["R_thigh"]["mrk"]["M01"] + 15.0 * np.stack(
        [np.sin(s), np.sin(2 * s), 0.5 * np.sin(s)], axis=1
    )
    path = write_sta_mat(tmp_path / "slide.mat", {"subj01": {"trial01": leg}})
    args = ("--joint", "knee=R_thigh:R_shank", "--rate", 100, "--no-plots")
    result = invoke("run", path, *args, "--pose-method", "joint", "--out", tmp_path / "s")
    assert result.exit_code == 0, result.output
    assert "Pose by frame (joint: the pair that agrees at the joint)" in result.stdout
    report = json.loads((tmp_path / "s" / "slide.subj01.trial01.tcpe-report.json").read_text())
    thigh = report["segments"]["R_thigh"]["poses"]["errors_3d"]
    assert thigh["RB"]["angle_rms_deg"] > 0.5  # the sliding marker is seen
    assert thigh["joint"]["angle_rms_deg"] < 0.5 * thigh["RB"]["angle_rms_deg"], thigh
    # without a joint there is nothing to choose between: refused in one line
    alone = invoke("run", path, "--rate", 100, "--pose-method", "joint", "--out", tmp_path / "x")
    assert alone.exit_code == 2 and "--pose-method" in alone.stderr and "--joint" in alone.stderr


def test_the_other_options_apply_to_an_sta_trial(tmp_path):
    """--ref-frame, --min-group and the exports, on a trial of the format; the joint pose's
    tables record what it chooses between; the Markdown gives the joint's angle errors."""
    path = write_sta_mat(
        tmp_path / "leg.mat",
        {"subj01": {"trial01": synthetic_leg(N, skin_motion=5.0)}},
        {"sampling_frequency": "100"},
    )
    out = tmp_path / "o"
    options = ("--ref-frame", 10, "--min-group", 2, "--export", "c3d,trc")
    knee = ("--joint", "knee=R_thigh:R_shank", "--pose-method", "joint")
    result = invoke("run", path, *options, *knee, "--no-plots", "--out", out)
    assert result.exit_code == 0, result.output
    stem = out / "leg.subj01.trial01"
    meta = json.loads(pq.read_schema(f"{stem}.tcpe.parquet").metadata[b"tcpe"])
    assert meta["min_group"] == 2
    assert {s["reference_frame"] for s in meta["segments"].values()} == {10}
    assert meta["pose_method"] == "joint"
    assert meta["pose_fallback"] == ["combined", "soft", "wRB", "RB", "E", "dphi", "all"]
    exported = tcpe_cli.read_trial(f"{stem}.tcpe.c3d")
    assert "R_thigh.M01" in exported.labels and exported.n_frames == N
    assert Path(f"{stem}.tcpe.trc").is_file()
    md = Path(f"{stem}.tcpe-report.md").read_text(encoding="utf-8")
    assert "Errors against the true angles (method - true)" in md
    assert "| joint |" in md  # the joint pose's row of the 3-D errors


def test_a_joint_says_what_it_lacks_in_its_distal_segments_notes(tmp_path):
    """Segments whose names tell no side: the clinical angles are not given, and the shank's
    notes say why; a shank without the knee centre: no joint-consistent choice, said so."""
    leg = synthetic_leg(N)
    leg = {"thigh": leg["R_thigh"], "shank": leg["R_shank"]}
    del leg["shank"]["ALs"]["KJC"]
    path = write_sta_mat(tmp_path / "leg.mat", {"subj01": {"trial01": leg}})
    frames = (
        "--frame",
        "thigh=origin=thigh.LE+thigh.ME;y=thigh.LE+thigh.ME,thigh.HJC;yz=thigh.ME,thigh.LE",
        "--frame",
        "shank=origin=shank.LM+shank.MM;x=shank.HF,shank.LM,shank.MM;xy=shank.LM+shank.MM,shank.TT",
    )
    knee = ("--joint", "knee=thigh:shank", "--pose-method", "joint")
    result = invoke("run", path, "--rate", 100, *frames, *knee, "--no-plots", "--out", tmp_path)
    assert result.exit_code == 0, result.output
    lines = [x for x in result.stderr.splitlines() if "segment shank: joint knee" in x]
    assert any("neither shank nor thigh tells its side: give it (--side shank=" in x for x in lines)
    assert not any("\u27e6" in x for x in lines)  # no setting left unrendered
    assert any("its segments share no landmark" in x for x in lines)
    joints = pd.read_parquet(tmp_path / "leg.subj01.trial01.tcpe-joints.parquet")
    assert joints["flexion"].isna().all() and joints["angle_1"].notna().any()
