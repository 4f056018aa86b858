"""Segments end to end (issue 12): segments, a static trial, landmarks, joints and the STA-compensated
exports, through the command line (``tcpe run`` and ``tcpe batch``) and ``process_file``.

Real recordings only:

- FunctionalLHip_first120.c3d with FunctionalStatic_first10.c3d as its static (BTK sample data,
  one subject and session, 120 Hz, first frame 165; 36 analog channels at 1080 Hz, 3 force
  platforms): the thigh LF01-05 and shank LT01-05 clusters, LKNE and LANK worn in both trials.
- pc_int.c3d (c3d.org sample02 as 16-bit integers, 9 header events, 2 force platforms, gaps):
  a three-marker foot whose TCPE estimate is missing in about a third of the frames.
- ktk_sample_static.c3d with ktk_sample_propulsion.c3d (kineticstoolkit's tutorial pair, units
  m, about 70 Hz, lab X forward, Y up): three-marker arm and forearm clusters and the lateral
  epicondyle.

Nothing here is a number copied from an output: every value is either recomputed independently
(a static mean, a least-squares rigid fit, a rotation composed with scipy, the input file read
by ezc3d, by the `c3d` package or by OpenSim) or held to physiological bounds.
"""

from __future__ import annotations

import json
import shutil
import warnings

import ezc3d
import numpy as np
import pyarrow.parquet as pq
import pytest
from _shared import DATA, invoke
from scipy.spatial.transform import Rotation

from tcpe_cli.batching.work import RunOptions, process_file
from tcpe_cli.engine import METHODS
from tcpe_cli.io import read_trial
from tcpe_cli.io.c3d import write_c3d_arrays
from tcpe_cli.pipeline.settings import Joint, Segment, Settings

LHIP = DATA / "FunctionalLHip_first120.c3d"
STATIC = DATA / "FunctionalStatic_first10.c3d"
PC_INT = DATA / "pc_int.c3d"
KTK_STATIC = DATA / "ktk_sample_static.c3d"
KTK_MOTION = DATA / "ktk_sample_propulsion.c3d"

THIGH = ["LF01", "LF02", "LF03", "LF04", "LF05"]
SHANK = ["LT01", "LT02", "LT03", "LT04", "LT05"]
ARM = ["ArmR1", "ArmR2", "ArmR3"]
FOREARM = ["ForearmR1", "ForearmR2", "ForearmR3"]
TCPE_METHODS = ["all", "combined", "E", "dphi"]
UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}

MARKER_COLUMNS = [
    "frame",
    "time_s",
    "segment",
    "point",
    "kind",
    "x",
    "y",
    "z",
    "x_measured",
    "y_measured",
    "z_measured",
    "distance_mm",
    "pose_source",
]
JOINT_COLUMNS = [
    "frame",
    "time_s",
    "joint",
    "method",
    "angle_1",
    "angle_2",
    "angle_3",
    "q_w",
    "q_x",
    "q_y",
    "q_z",
    "near_gimbal_lock",
]

GAIT_ARGS = [
    "--static",
    STATIC,
    "--segment",
    "thigh=" + ",".join(THIGH),
    "--segment",
    "shank=" + ",".join(SHANK),
    "--landmark",
    "thigh=LKNE",
    "--landmark",
    "shank=LKNE,LANK",
    "--joint",
    "knee=thigh:shank",
]
#: the gait run's segments: cluster markers and landmarks, in the order given
GAIT_SEGMENTS = {"thigh": (THIGH, ["LKNE"]), "shank": (SHANK, ["LKNE", "LANK"])}
#: LKNE is given for two segments, LANK is a point of the trial: all three get '_<segment>'
GAIT_LANDMARKS = {
    ("thigh", "LKNE"): "LKNE_thigh",
    ("shank", "LKNE"): "LKNE_shank",
    ("shank", "LANK"): "LANK_shank",
}

#: pc_int: a foot with gaps (RFT1 is missing in 31 % of the frames) and a shank whose landmark
#: RTA2 is a point of the trial (so it is exported as RTA2_shank); no static
PC_SEGMENTS = {
    "foot": (["RFT1", "RFT2", "RFT3"], []),
    "shank": (["RSK1", "RSK2", "RSK3", "RTA1"], ["RTA2"]),
}
PC_LANDMARKS = {("shank", "RTA2"): "RTA2_shank"}
PC_ARGS = [
    "--segment",
    "foot=RFT1,RFT2,RFT3",
    "--segment",
    "shank=RSK1,RSK2,RSK3,RTA1",
    "--landmark",
    "shank=RTA2",
    "--min-group",
    1,
]


def read_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the readers' notices (renamed labels, blank units)
        return read_trial(path)


# --- helpers: the outputs as arrays ---------------------------------------------------------


def table(path):
    return pq.read_table(path).to_pandas()


def frames_of(per_frame, segment):
    return per_frame[per_frame["segment"] == segment].sort_values("frame").reset_index(drop=True)


def points_of(markers):
    """(segment, point) -> its rows of the markers table, sorted by frame."""
    return {
        key: rows.sort_values("frame").reset_index(drop=True)
        for key, rows in markers.groupby(["segment", "point"], sort=False)
    }


def xyz(rows, suffix=""):
    return rows[[f"x{suffix}", f"y{suffix}", f"z{suffix}"]].to_numpy(dtype=float)


def rotations(rows, method):
    """scipy Rotations of one method's quaternions (w, x, y, z in the table), and where they
    are finite."""
    q = rows[[f"q_{method}_{c}" for c in "wxyz"]].to_numpy(dtype=float)
    ok = np.isfinite(q).all(-1)
    safe = np.where(ok[:, None], q, [1.0, 0, 0, 0])
    return Rotation.from_quat(safe[:, [1, 2, 3, 0]]), ok


def static_mean(static, names):
    """The mean of `names` over the static's frames in which every one of them is seen,
    computed here without the package."""
    idx = [static.labels.index(n) for n in names]
    p = static.points[:, idx]
    seen = np.isfinite(p).all(axis=(1, 2))
    assert seen.any()
    return p[seen].mean(0)


def kabsch(X, x):
    """The least-squares rigid fit x ~ R X + t (Kabsch), written out here."""
    cX, cx = X.mean(0), x.mean(0)
    U, _, Vt = np.linalg.svd((X - cX).T @ (x - cx))
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, cx - R @ cX


def rms(d):
    d = np.asarray(d)
    return float(np.sqrt(np.nanmean(d**2)))


def check_poses_reconstruct_the_markers_table(per_frame, markers, trial, references, method):
    """Every point of the markers table is R X + t of its segment's pose in the per-frame
    table (X from `references`), its measurement the trial's, its distance their gap."""
    by_point = points_of(markers)
    frames = trial.first_frame + np.arange(trial.n_frames)
    for segment, (labels, X) in references.items():
        rows = frames_of(per_frame, segment)
        np.testing.assert_array_equal(rows["frame"], frames)
        R, ok = rotations(rows, method)
        t = rows[[f"t_{method}_{c}" for c in "xyz"]].to_numpy(dtype=float)
        assert np.isfinite(t[ok]).all() and np.isnan(t[~ok]).all()
        for k, label in enumerate(labels):
            point = by_point[segment, label]
            np.testing.assert_array_equal(point["frame"], frames)
            want = R.apply(X[k]) + t
            want[~ok] = np.nan
            np.testing.assert_allclose(
                xyz(point), want, atol=1e-8, rtol=0, err_msg=f"{segment} {label}"
            )
            measured = (
                trial.points[:, trial.labels.index(label)]
                if label in trial.labels
                else np.full((trial.n_frames, 3), np.nan)
            )
            np.testing.assert_allclose(xyz(point, "_measured"), measured, atol=1e-9, rtol=0)
            distance = np.linalg.norm(xyz(point) - measured, axis=-1)
            np.testing.assert_allclose(point["distance_mm"], distance, atol=1e-9, rtol=0)


def check_joints(per_frame, joints_table, joint, proximal, distal, sequence, methods):
    """Each method's joint rotation is R_proximal^T R_distal of the per-frame table's
    quaternions (composed here with scipy) and its angles are that rotation's, in `sequence`."""
    rows = joints_table[joints_table["joint"] == joint]
    assert sorted(set(rows["method"]) - {"pose"}) == sorted(methods)
    for m in methods:
        got = rows[rows["method"] == m].sort_values("frame").reset_index(drop=True)
        R_p, ok_p = rotations(frames_of(per_frame, proximal), m)
        R_d, ok_d = rotations(frames_of(per_frame, distal), m)
        ok = ok_p & ok_d
        q = got[["q_w", "q_x", "q_y", "q_z"]].to_numpy(dtype=float)
        angles = got[["angle_1", "angle_2", "angle_3"]].to_numpy(dtype=float)
        assert np.isfinite(q[ok]).all() and np.isnan(q[~ok]).all(), m
        assert np.isnan(angles[~ok]).all(), m
        if not ok.any():
            continue
        want = (R_p.inv() * R_d).as_matrix()[ok]
        from_q = Rotation.from_quat(q[ok][:, [1, 2, 3, 0]]).as_matrix()
        np.testing.assert_allclose(from_q, want, atol=1e-9, err_msg=m)
        from_angles = Rotation.from_euler(sequence, angles[ok], degrees=True).as_matrix()
        np.testing.assert_allclose(from_angles, want, atol=1e-9, err_msg=m)
        # scipy's range for a Cardan sequence: the middle angle within +-90 degrees
        assert np.abs(angles[ok, 1]).max() <= 90 and np.abs(angles[ok]).max() <= 180


# --- the command on the real static + motion pair ----------------------------------


@pytest.fixture(scope="module")
def gait(tmp_path_factory):
    """The issue's command, with figures, on FunctionalLHip + FunctionalStatic."""
    out = tmp_path_factory.mktemp("gait")
    result = invoke("run", LHIP, *GAIT_ARGS, "--export", "c3d,trc", "--out", out)
    assert result.exit_code == 0, result.output
    stem = LHIP.stem
    trial, static = read_quietly(LHIP), read_quietly(STATIC)
    references = {
        name: (labels + marks, static_mean(static, labels + marks))
        for name, (labels, marks) in GAIT_SEGMENTS.items()
    }
    return {
        "out": out,
        "stem": stem,
        "output": result.output,
        "trial": trial,
        "references": references,
        "frames": table(out / f"{stem}.tcpe.parquet"),
        "markers": table(out / f"{stem}.tcpe-markers.parquet"),
        "joints": table(out / f"{stem}.tcpe-joints.parquet"),
        "report": json.loads((out / f"{stem}.tcpe-report.json").read_text()),
    }


@pytest.fixture(scope="module")
def one_segment(tmp_path_factory):
    """The one-segment form on the same trial, --ref-frame k and --static TRIAL --static-frames
    k:k: (the per-frame table by --ref-frame, by --static)."""
    out = tmp_path_factory.mktemp("one")
    k = read_quietly(LHIP).first_frame + 37
    common = ["--cluster", ",".join(THIGH), "--reference", "none", "--axis", "z", "--no-plots"]
    by_frame = invoke("run", LHIP, *common, "--ref-frame", k, "--out", out / "frame")
    assert by_frame.exit_code == 0, by_frame.output
    by_static = invoke(
        "run",
        LHIP,
        *common,
        "--static",
        LHIP,
        "--static-frames",
        f"{k}:{k}",
        "--out",
        out / "static",
    )
    assert by_static.exit_code == 0, by_static.output
    name = f"{LHIP.stem}.tcpe.parquet"
    return table(out / "frame" / name), table(out / "static" / name), k


@pytest.mark.slow
def test_gait_run_writes_every_output_with_the_columns_named(gait, one_segment):
    out, stem = gait["out"], gait["stem"]
    names = {p.name for p in out.iterdir()}
    expected = {
        f"{stem}.{suffix}"
        for suffix in (
            "tcpe.parquet",
            "tcpe-markers.parquet",
            "tcpe-joints.parquet",
            "tcpe-report.json",
            "tcpe-report.md",
            "tcpe-report.html",
            "tcpe.c3d",
            "tcpe.trc",
        )
    }
    assert expected <= names
    figures = names - expected
    assert f"{stem}.tcpe-fig-joints.png" in figures
    kinds = {}
    for segment in GAIT_SEGMENTS:
        prefix = f"{stem}.tcpe-fig-{segment}-"
        kinds[segment] = {n[len(prefix) :] for n in figures if n.startswith(prefix)}
        assert kinds[segment] and all(k.endswith(".png") for k in kinds[segment]), segment
    assert kinds["thigh"] == kinds["shank"]  # the same figures for every segment, no others
    assert figures == {f"{stem}.tcpe-fig-joints.png"} | {
        f"{stem}.tcpe-fig-{s}-{k}" for s in GAIT_SEGMENTS for k in kinds[s]
    }
    for name in figures:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name

    n_frames = gait["trial"].n_frames
    # per frame: the one-segment table's columns and a segment column; a row a frame and segment
    frames = gait["frames"]
    single = one_segment[0]
    assert "segment" not in single.columns
    assert sorted(frames.columns) == sorted([*single.columns, "segment"])
    for m in METHODS:
        wanted = [f"phi_{m}", *(f"q_{m}_{c}" for c in "wxyz"), *(f"t_{m}_{c}" for c in "xyz")]
        assert set(wanted) <= set(frames.columns), m
    assert len(frames) == n_frames * 2
    assert frames.groupby(["frame", "segment"]).size().eq(1).all()
    assert set(frames["segment"]) == set(GAIT_SEGMENTS)
    # markers: a row a frame and point of each segment (its cluster, then its landmarks)
    markers = gait["markers"]
    assert list(markers.columns) == MARKER_COLUMNS
    n_points = sum(len(a) + len(b) for a, b in GAIT_SEGMENTS.values())
    assert len(markers) == n_frames * n_points
    for segment, (labels, marks) in GAIT_SEGMENTS.items():
        rows = markers[markers["segment"] == segment]
        kinds = rows.groupby("point")["kind"].agg(set).to_dict()
        assert kinds == {**{m: {"marker"} for m in labels}, **{m: {"landmark"} for m in marks}}
        assert rows.groupby("point").size().eq(n_frames).all()
    # joints: a row a frame, joint and method (no truth markers: no 'true'), and the pose's
    joints = gait["joints"]
    assert list(joints.columns) == JOINT_COLUMNS
    assert len(joints) == n_frames * (len(METHODS[1:]) + 1)
    assert set(joints["joint"]) == {"knee"}
    assert set(joints["method"]) == {*METHODS[1:], "pose"}
    meta = json.loads(pq.read_schema(out / f"{stem}.tcpe-joints.parquet").metadata[b"tcpe"])
    assert meta["joints"]["knee"]["sequence"] == "YXZ"
    assert (meta["joints"]["knee"]["proximal"], meta["joints"]["knee"]["distal"]) == (
        "thigh",
        "shank",
    )
    # time: seconds since the first frame, in every table
    trial = gait["trial"]
    for name, t in (("frames", frames), ("markers", markers), ("joints", joints)):
        np.testing.assert_allclose(
            t["time_s"], (t["frame"] - trial.first_frame) / trial.rate, atol=1e-12, err_msg=name
        )
    # the report: a section a segment, the joint
    report = gait["report"]
    assert set(report["segments"]) == set(GAIT_SEGMENTS)
    assert set(report["joints"]) == {"knee"}


@pytest.mark.slow
def test_gait_markers_table_is_the_poses_applied_to_the_static(gait):
    """x = R X + t with the per-frame table's combined pose and X the static's mean posture
    (computed here): the markers and the landmarks, never in the static's frames' gaps."""
    check_poses_reconstruct_the_markers_table(
        gait["frames"], gait["markers"], gait["trial"], gait["references"], "combined"
    )
    # the report's artefact distances are the markers table's
    by_point = points_of(gait["markers"])
    for segment in GAIT_SEGMENTS:
        points = gait["report"]["segments"][segment]["poses"]["points"]
        for label, summary in points.items():
            d = by_point[segment, label]["distance_mm"].to_numpy()
            assert summary["frames"] == np.isfinite(d).sum()
            assert summary["rms_mm"] == pytest.approx(rms(d), rel=1e-9), (segment, label)
            assert summary["max_mm"] == pytest.approx(np.nanmax(d), rel=1e-9)


@pytest.mark.slow
def test_gait_knee_angles_and_landmark_distances_are_plausible(gait):
    check_joints(gait["frames"], gait["joints"], "knee", "thigh", "shank", "YXZ", METHODS[1:])
    joints = gait["joints"]
    assert not joints["near_gimbal_lock"].any()
    for m, rows in joints.groupby("method"):
        flexion, adduction, rotation = rows[["angle_1", "angle_2", "angle_3"]].to_numpy().T
        assert np.isfinite(flexion).all(), m
        # a hip functional movement: the knee bends, within the knee's range, and the static
        # (standing) is near full extension; ab/adduction and axial rotation stay small
        assert -10 < flexion.min() and flexion.max() < 90, m
        assert np.ptp(flexion) > 10, m
        assert np.abs(adduction).max() < 15 and np.abs(rotation).max() < 30, m
    # the report's ranges are the table's
    for m, row in gait["report"]["joints"]["knee"]["methods"].items():
        rows = joints[joints["method"] == m]
        assert row["angle_1_min"] == pytest.approx(rows["angle_1"].min(), rel=1e-12)
        assert row["angle_1_max"] == pytest.approx(rows["angle_1"].max(), rel=1e-12)
    # the lateral knee and ankle markers, worn in both trials: their reconstruction as
    # landmarks lies a few mm to about 2 cm from their measurement (skin over the condyle)
    by_point = points_of(gait["markers"])
    for segment, label in GAIT_LANDMARKS:
        d = by_point[segment, label]["distance_mm"].to_numpy()
        assert np.isfinite(d).all(), (segment, label)
        assert 1 < rms(d) < 20 and d.max() < 35, (segment, label, rms(d), d.max())
    # the knee from the thigh and from the shank: the same point within their artefacts
    gap = np.linalg.norm(xyz(by_point["thigh", "LKNE"]) - xyz(by_point["shank", "LKNE"]), axis=-1)
    assert rms(gap) < 30
    # the clusters' own markers move little relative to their pose
    for (segment, label), rows in by_point.items():
        if rows["kind"].iloc[0] == "marker":
            assert rms(rows["distance_mm"]) < 15, (segment, label)


# --- --static of the trial's own frame k is --ref-frame k ----------------------------------


def test_static_of_the_trials_own_frame_is_its_ref_frame(one_segment):
    by_frame, by_static, k = one_segment
    assert list(by_static.columns) == list(by_frame.columns)
    np.testing.assert_array_equal(by_static["frame"], by_frame["frame"])
    compared = [c for c in by_frame.columns if c.startswith(("phi_", "q_", "t_"))]
    assert len(compared) == 10 * 8  # 10 estimates: phi, q (4) and t (3) of each
    for c in compared:
        np.testing.assert_allclose(by_static[c], by_frame[c], atol=1e-12, rtol=0, err_msg=c)
    # not vacuous: the estimates exist, and frame k is the reference (identity, no translation)
    at_k = by_frame[by_frame["frame"] == k].iloc[0]
    for m in METHODS[1:]:
        assert np.isfinite(by_frame[f"phi_{m}"]).all(), m
        assert at_k[f"q_{m}_w"] == pytest.approx(1.0, abs=1e-12)
        assert abs(at_k[f"t_{m}_x"]) < 1e-9 and abs(at_k[f"t_{m}_z"]) < 1e-9
    assert np.ptp(by_frame["phi_combined"]) > 5


# --- the exported C3D, read back by ezc3d and by the `c3d` package -------------------------


@pytest.fixture(scope="module")
def pc_run(tmp_path_factory):
    """pc_int.c3d (integers, header events, gaps) with two segments, exports, no figures."""
    out = tmp_path_factory.mktemp("pc")
    result = invoke("run", PC_INT, *PC_ARGS, "--export", "c3d,trc", "--out", out, "--no-plots")
    assert result.exit_code == 0, result.output
    stem = PC_INT.stem
    return {
        "out": out,
        "stem": stem,
        "trial": read_quietly(PC_INT),
        "frames": table(out / f"{stem}.tcpe.parquet"),
        "markers": table(out / f"{stem}.tcpe-markers.parquet"),
    }


#: the gait run (its fixture runs the whole command with figures, about 6 s) is slow
GAIT_CASE = pytest.param("gait", marks=pytest.mark.slow)


def export_case(request, name):
    if name == "gait":
        run = request.getfixturevalue("gait")
        return LHIP, run, GAIT_SEGMENTS, GAIT_LANDMARKS
    run = request.getfixturevalue("pc_run")
    return PC_INT, run, PC_SEGMENTS, PC_LANDMARKS


def expected_points(run, segments, landmarks):
    """What the export must hold besides the trial: each segment marker's reconstruction and
    each landmark's, from the markers table (n_frames, 3) mm; and the replaced labels."""
    by_point = points_of(run["markers"])
    order = run["trial"].labels  # the measured copies follow the file's order
    pairs = [(s, label) for s, (labels, _) in segments.items() for label in labels]
    replaced = {
        label: xyz(by_point[s, label])
        for s, label in sorted(pairs, key=lambda p: order.index(p[1]))
    }
    added = {name: xyz(by_point[key]) for key, name in landmarks.items()}
    return replaced, added


def as_stored(xyz_mm, factor):
    """A trajectory in mm as the file stores it: float32 in the file's units, NaN gaps."""
    out = (np.asarray(xyz_mm) / factor).astype(np.float32).astype(np.float64)
    out[np.isnan(out).any(axis=-1)] = np.nan
    return out


def ezc3d_labels(c3d):
    point = c3d["parameters"]["POINT"]
    labels, k = list(point["LABELS"]["value"]), 2
    while f"LABELS{k}" in point:
        labels += point[f"LABELS{k}"]["value"]
        k += 1
    return labels[: c3d["data"]["points"].shape[1]]


@pytest.mark.parametrize("case", [GAIT_CASE, "pc_int"])
def test_exported_c3d_read_back_by_ezc3d(case, request):
    source, run, segments, landmarks = export_case(request, case)
    out = run["out"] / f"{run['stem']}.tcpe.c3d"
    trial = run["trial"]
    replaced, added = expected_points(run, segments, landmarks)
    a = ezc3d.c3d(str(source), extract_forceplat_data=True)
    b = ezc3d.c3d(str(out), extract_forceplat_data=True)
    factor = UNIT_TO_MM[trial.units]
    names = ezc3d_labels(a)
    n = len(names)
    assert ezc3d_labels(b) == names + [f"{m}_measured" for m in replaced] + list(added)
    index = {label: names.index(label) for label in replaced}

    xyz_a, xyz_b = a["data"]["points"][:3], b["data"]["points"][:3]
    res_a, res_b = (c["data"]["meta_points"]["residuals"][0] for c in (a, b))
    kept = [i for i in range(n) if i not in index.values()]
    np.testing.assert_array_equal(xyz_b[:, kept], xyz_a[:, kept].astype(np.float32))
    np.testing.assert_array_equal(res_b[kept], res_a[kept])
    gaps = 0
    for label, want in replaced.items():
        i = index[label]
        gap = np.isnan(want).any(axis=-1)
        np.testing.assert_array_equal(xyz_b[:, i].T, as_stored(want, factor), err_msg=label)
        np.testing.assert_array_equal(res_b[i][gap], -1.0)  # a gap, not the measurement
        assert (res_b[i][~gap] >= 0).all(), label
        gaps += gap.sum()
        # the measured copy: the input's trajectory and residuals exactly
        np.testing.assert_array_equal(
            xyz_b[:, n + list(replaced).index(label)], xyz_a[:, i].astype(np.float32)
        )
        np.testing.assert_array_equal(res_b[n + list(replaced).index(label)], res_a[i])
    for k, want in enumerate(added.values()):
        np.testing.assert_array_equal(xyz_b[:, n + len(replaced) + k].T, as_stored(want, factor))
    # the gaps are the frames without a pose, where the marker was often measured
    no_pose = {s: ~rotations(frames_of(run["frames"], s), "combined")[1] for s in segments}
    assert gaps == sum(no_pose[s].sum() * len(labels) for s, (labels, _) in segments.items())
    if case == "pc_int":
        foot = index["RFT2"]
        assert no_pose["foot"].sum() > 10
        assert (res_a[foot][no_pose["foot"]] >= 0).sum() > 5  # measured, exported as a gap

    np.testing.assert_array_equal(b["data"]["analogs"], a["data"]["analogs"])
    assert a["data"]["analogs"].shape[1] > 0
    assert len(b["data"]["platform"]) == len(a["data"]["platform"]) > 0
    for pa, pb in zip(a["data"]["platform"], b["data"]["platform"]):
        for key in (
            "force",
            "moment",
            "center_of_pressure",
            "Tz",
            "corners",
            "origin",
            "cal_matrix",
        ):
            np.testing.assert_array_equal(pb[key], pa[key], err_msg=key)
    assert b["header"]["points"]["first_frame"] == a["header"]["points"]["first_frame"]
    assert b["header"]["points"]["first_frame"] + 1 == trial.first_frame
    ha, hb = a.c3d_swig.header(), b.c3d_swig.header()
    assert hb.nbEvents() == ha.nbEvents() and hb.eventsTime() == ha.eventsTime()
    assert hb.eventsLabel()[: ha.nbEvents()] == ha.eventsLabel()[: ha.nbEvents()]
    if case == "pc_int":
        assert ha.nbEvents() == 9
    tcpe = b["parameters"]["TCPE"]
    assert sorted(tcpe["RECONSTRUCTED"]["value"]) == sorted(replaced)
    assert tcpe["LANDMARKS"]["value"] == list(added)
    assert tcpe["POSE_METHOD"]["value"] == ["combined"]
    assert tcpe["SEGMENTS"]["value"] == list(segments)


def parameter_values(p):
    """A numeric parameter's values, whatever the processor format (a DEC file's floats are
    written back as Intel's)."""
    kind = {1: "int8", 2: "int16", 4: "float"}[p.bytes_per_element]
    return np.asarray(getattr(p, f"{kind}_array" if p.dimensions else f"{kind}_value")).tolist()


def read_with_c3d_package(path):
    import c3d

    with open(path, "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = c3d.Reader(f)
        frames = list(reader.read_frames())
        labels = [s.strip() for s in reader.get("POINT:LABELS").string_array]
        k = 2
        while reader.get(f"POINT:LABELS{k}") is not None:
            labels += [s.strip() for s in reader.get(f"POINT:LABELS{k}").string_array]
            k += 1
        header = reader.header
        events = (header.event_count, np.array(header.event_timings), list(header.event_labels))
        fp = {
            name: reader.get(f"FORCE_PLATFORM:{name}")
            for name in ("USED", "TYPE", "ZERO", "CORNERS", "ORIGIN", "CHANNEL", "CAL_MATRIX")
        }
        fp = {name: None if p is None else parameter_values(p) for name, p in fp.items()}
        info = {
            "first_frame": reader.first_frame,
            "rate": reader.point_rate,
            "events": events,
            "force_platform": fp,
            "labels": labels[: reader.point_used],
        }
    points = np.array([frame[1] for frame in frames])
    analogs = np.array([frame[2] for frame in frames])
    return info, points, analogs


@pytest.mark.parametrize("case", [GAIT_CASE, "pc_int"])
def test_exported_c3d_read_back_by_the_c3d_package(case, request):
    source, run, segments, landmarks = export_case(request, case)
    out = run["out"] / f"{run['stem']}.tcpe.c3d"
    trial = run["trial"]
    replaced, added = expected_points(run, segments, landmarks)
    info_a, points_a, analogs_a = read_with_c3d_package(source)
    info_b, points_b, analogs_b = read_with_c3d_package(out)
    factor = UNIT_TO_MM[trial.units]
    names = info_a["labels"]
    n = len(names)
    assert info_b["labels"] == names + [f"{m}_measured" for m in replaced] + list(added)
    assert info_b["first_frame"] == info_a["first_frame"] == trial.first_frame
    assert info_b["rate"] == info_a["rate"]
    assert analogs_a.size > 0
    np.testing.assert_array_equal(analogs_b, analogs_a)
    assert info_b["events"][0] == info_a["events"][0]
    np.testing.assert_array_equal(info_b["events"][1], info_a["events"][1])
    assert info_b["events"][2] == info_a["events"][2]
    assert info_a["force_platform"]["USED"] is not None
    for name, raw in info_a["force_platform"].items():
        if raw is None:  # ezc3d writes every FORCE_PLATFORM parameter, empty if none
            assert info_b["force_platform"][name] in (None, []), name
        else:
            assert info_b["force_platform"][name] == raw, name
    assert info_a["force_platform"]["USED"] > 0 and len(info_a["force_platform"]["CORNERS"])

    index = {label: names.index(label) for label in replaced}
    kept = [i for i in range(n) if i not in index.values()]
    gap_a, gap_b = points_a[..., 3] < 0, points_b[..., 3] < 0
    np.testing.assert_array_equal(points_b[:, kept, :3], points_a[:, kept, :3])
    np.testing.assert_array_equal(gap_b[:, kept], gap_a[:, kept])
    for k, (label, want) in enumerate(replaced.items()):
        i = index[label]
        stored = as_stored(want, factor)
        gap = np.isnan(stored).any(axis=-1)
        np.testing.assert_array_equal(gap_b[:, i], gap, err_msg=label)
        np.testing.assert_array_equal(points_b[~gap, i, :3], stored[~gap], err_msg=label)
        assert (points_b[gap, i, :3] == 0).all(), label  # a gap is zeros, not the measurement
        np.testing.assert_array_equal(points_b[:, n + k, :3], points_a[:, i, :3])
        np.testing.assert_array_equal(gap_b[:, n + k], gap_a[:, i])
    for k, want in enumerate(added.values()):
        stored = as_stored(want, factor)
        gap = np.isnan(stored).any(axis=-1)
        np.testing.assert_array_equal(points_b[~gap, n + len(replaced) + k, :3], stored[~gap])
        np.testing.assert_array_equal(gap_b[:, n + len(replaced) + k], gap)


# --- the exported TRC, read back by OpenSim --------------------------------------------------


def opensim_table(path):
    import opensim

    t = opensim.TimeSeriesTableVec3(str(path))
    flat = t.flatten()  # kept in a name: a temporary's matrix would outlive it
    values = np.array(flat.getMatrix().to_numpy()).reshape(t.getNumRows(), t.getNumColumns(), 3)
    meta = {key: t.getTableMetaDataAsString(key) for key in t.getTableMetaDataKeys()}
    return list(t.getColumnLabels()), np.array(t.getIndependentColumn()), values, meta


def check_trc(path, trial, replaced, added):
    labels, times, values, meta = opensim_table(path)
    assert labels == list(trial.labels) + list(added)
    assert meta["Units"] == "mm"
    assert meta["OrigDataStartFrame"] == str(trial.first_frame)
    assert int(meta["NumFrames"]) == trial.n_frames == len(times)
    assert float(meta["DataRate"]) == pytest.approx(trial.rate, rel=1e-6)
    np.testing.assert_allclose(times, np.arange(trial.n_frames) / trial.rate, atol=1e-9)
    with open(path) as f:
        first_row = f.read().split("\n")[6]  # five header lines, a blank one, then the frames
    assert first_row.split("\t")[0] == str(trial.first_frame)
    want = trial.points.copy()
    for label, xyz_mm in replaced.items():
        want[:, trial.labels.index(label)] = xyz_mm
    want = np.concatenate([want, *(v[:, None] for v in added.values())], axis=1)
    gap = np.isnan(want).any(axis=-1)
    assert gap.any()
    np.testing.assert_array_equal(np.isnan(values).any(axis=-1), gap)
    assert np.isnan(values[gap]).all()
    np.testing.assert_allclose(values[~gap], want[~gap], atol=1e-6, rtol=0)


@pytest.mark.parametrize("case", [GAIT_CASE, "pc_int"])
def test_exported_trc_read_back_by_opensim(case, request):
    _, run, segments, landmarks = export_case(request, case)
    replaced, added = expected_points(run, segments, landmarks)
    if case == "pc_int":
        assert any(np.isnan(v).any() for v in replaced.values())  # gaps of the foot's pose
    check_trc(run["out"] / f"{run['stem']}.tcpe.trc", run["trial"], replaced, added)


# --- kineticstoolkit's static + propulsion pair, through process_file ------------------------


@pytest.fixture(scope="module")
def ktk(tmp_path_factory):
    out = tmp_path_factory.mktemp("ktk")
    settings = Settings(
        segments=(
            Segment("arm", ",".join(ARM), landmarks="LateralEpicondyleR"),
            Segment("forearm", ",".join(FOREARM), landmarks="LateralEpicondyleR"),
        ),
        # lab X forward, Y up, Z to the right: the elbow flexes about Z, the forearm's long
        # axis is near Y at the static posture
        joints=(Joint("elbow", "arm", "forearm", "ZXY"),),
        min_group=1,
    )
    process_file(KTK_MOTION, out, settings, RunOptions(static=KTK_STATIC, export=("c3d", "trc")))
    stem = KTK_MOTION.stem
    return {
        "out": out,
        "stem": stem,
        "report": json.loads((out / f"{stem}.tcpe-report.json").read_text()),
        "trial": read_quietly(KTK_MOTION),
        "static": read_quietly(KTK_STATIC),
        "frames": table(out / f"{stem}.tcpe.parquet"),
        "markers": table(out / f"{stem}.tcpe-markers.parquet"),
        "joints": table(out / f"{stem}.tcpe-joints.parquet"),
    }


@pytest.mark.slow
def test_ktk_pair_landmarks_joint_and_exports(ktk):
    trial, static = ktk["trial"], ktk["static"]
    assert trial.units == "m" and static.units == "m"
    report = ktk["report"]
    assert set(report["segments"]) == {"arm", "forearm"}
    assert report["joints"]["elbow"]["sequence"] == "ZXY"
    # the lab is Y up: the head is above the sternum
    head, sternum = (
        np.nanmean(static.points[:, static.labels.index(m)], 0) for m in ("Head1", "Sternum")
    )
    assert head[1] - sternum[1] > 150 and abs(head[2] - sternum[2]) < 150
    segments = {"arm": ARM, "forearm": FOREARM}
    references = {
        s: (labels + ["LateralEpicondyleR"], static_mean(static, labels + ["LateralEpicondyleR"]))
        for s, labels in segments.items()
    }
    check_poses_reconstruct_the_markers_table(
        ktk["frames"], ktk["markers"], trial, references, "combined"
    )
    by_point = points_of(ktk["markers"])
    for s in segments:
        assert set(by_point[s, "LateralEpicondyleR"]["kind"]) == {"landmark"}
    # RB is the least-squares rigid fit: its landmark equals a Kabsch fit's, frame by frame
    for s, labels in segments.items():
        X = references[s][1]
        x = trial.points[:, [trial.labels.index(m) for m in labels]]
        rows = frames_of(ktk["frames"], s)
        R, ok = rotations(rows, "RB")
        assert ok.all()
        t = rows[["t_RB_x", "t_RB_y", "t_RB_z"]].to_numpy()
        mine = []
        for f in range(trial.n_frames):
            R_f, t_f = kabsch(X[:-1], x[f])
            mine.append(R_f @ X[-1] + t_f)
        np.testing.assert_allclose(R.apply(X[-1]) + t, mine, atol=1e-6)
    # three-marker clusters: no HD; one TCPE, so every TCPE group is the same estimate
    assert ktk["frames"]["q_HD_w"].isna().all()
    for m in TCPE_METHODS[1:]:
        np.testing.assert_array_equal(ktk["frames"][f"q_{m}_w"], ktk["frames"]["q_all_w"])
    # the worn epicondyle: reconstructed from the forearm within about 2 cm; from the upper
    # arm, whose skin slides over the humerus' axial rotation, within a few cm
    d_fore = by_point["forearm", "LateralEpicondyleR"]["distance_mm"].to_numpy()
    d_arm = by_point["arm", "LateralEpicondyleR"]["distance_mm"].to_numpy()
    assert np.isfinite(d_fore).all() and np.isfinite(d_arm).all()
    assert 2 < rms(d_fore) < 20 and d_fore.max() < 40
    assert 2 < rms(d_arm) < 45 and d_arm.max() < 70
    for s, labels in segments.items():
        for label in labels:  # a marker's own artefact on a one-TCPE cluster: well below 1 mm
            assert rms(by_point[s, label]["distance_mm"]) < 1, (s, label)
    # the elbow: R_arm^T R_forearm of the poses, its angles in ZXY; pushing a wheelchair
    # flexes and extends it over tens of degrees, never beyond its range
    check_joints(
        ktk["frames"],
        ktk["joints"],
        "elbow",
        "arm",
        "forearm",
        "ZXY",
        [m for m in METHODS[1:] if m != "HD"] + ["HD"],
    )
    combined = ktk["joints"][ktk["joints"]["method"] == "combined"]
    flexion = combined["angle_1"].to_numpy()
    assert np.isfinite(flexion).all() and not combined["near_gimbal_lock"].any()
    assert np.ptp(flexion) > 30 and -60 < flexion.min() and flexion.max() < 150
    total = np.degrees(
        Rotation.from_quat(combined[["q_x", "q_y", "q_z", "q_w"]].to_numpy()).magnitude()
    )
    assert total.max() < 150

    # the exports: metres and the first frame kept; the landmark from two segments twice
    added = {
        "LateralEpicondyleR_arm": xyz(by_point["arm", "LateralEpicondyleR"]),
        "LateralEpicondyleR_forearm": xyz(by_point["forearm", "LateralEpicondyleR"]),
    }
    replaced = {
        label: xyz(by_point[s, label]) for s, labels in segments.items() for label in labels
    }
    b = ezc3d.c3d(str(ktk["out"] / f"{ktk['stem']}.tcpe.c3d"))
    assert b["parameters"]["POINT"]["UNITS"]["value"] == ["m"]
    labels = ezc3d_labels(b)
    assert labels[-2:] == list(added)
    for label, want in {**replaced, **added}.items():
        np.testing.assert_array_equal(
            b["data"]["points"][:3, labels.index(label)].T, as_stored(want, 1000.0), err_msg=label
        )
    again = read_quietly(ktk["out"] / f"{ktk['stem']}.tcpe.c3d")
    assert again.first_frame == trial.first_frame and again.units == "m"
    _, _, values, meta = opensim_table(ktk["out"] / f"{ktk['stem']}.tcpe.trc")
    assert meta["OrigDataStartFrame"] == str(trial.first_frame)
    assert meta["Units"] == "mm"
    factor = UNIT_TO_MM[meta["Units"]]
    trc_labels = list(trial.labels) + list(added)
    for label, want in {**replaced, **added}.items():
        np.testing.assert_allclose(
            values[:, trc_labels.index(label)] * factor, want, atol=1e-6, rtol=0, err_msg=label
        )


# --- tcpe batch with --segments FILE.toml ---------------------------------------------------


SEGMENTS_TOML = """\
[segment.thigh]
markers = ["LF01", "LF02", "LF03", "LF04", "LF05"]
landmarks = ["LKNE"]

[segment.shank]
markers = ["LT01", "LT02", "LT03", "LT04", "LT05"]
landmarks = ["LKNE", "LANK"]

[joint.knee]
proximal = "thigh"
distal = "shank"
sequence = "YXZ"
"""


@pytest.mark.slow
def test_batch_with_a_segments_file_pools_each_segment(gait, tmp_path):
    trials = tmp_path / "trials"
    trials.mkdir()
    for name in ("walk1", "walk2"):
        shutil.copyfile(LHIP, trials / f"{name}.c3d")
    toml = tmp_path / "gait.toml"
    toml.write_text(SEGMENTS_TOML)
    out = tmp_path / "out"
    result = invoke(
        "batch",
        trials,
        "--segments",
        toml,
        "--static",
        STATIC,
        "--export",
        "trc",
        "--no-plots",
        "--jobs",
        2,
        "--out",
        out,
    )
    assert result.exit_code == 0, result.output
    for name in ("walk1", "walk2"):
        for suffix in (
            "tcpe.parquet",
            "tcpe-markers.parquet",
            "tcpe-joints.parquet",
            "tcpe-report.json",
            "tcpe-report.md",
            "tcpe.trc",
        ):
            assert (out / f"{name}.{suffix}").is_file(), (name, suffix)
        assert not (out / f"{name}.tcpe.c3d").exists()  # only what --export asks for
    pooled = json.loads((out / "tcpe-report.json").read_text())
    assert set(pooled["segments"]) == set(GAIT_SEGMENTS)
    n_frames = gait["trial"].n_frames
    for segment in GAIT_SEGMENTS:
        section = pooled["segments"][segment]
        assert section["frames"] == 2 * n_frames, segment
        assert [t["trial"] for t in section["trials"]] == ["walk1", "walk2"]
        # the two copies are the same trial: pooled artefacts equal each trial's own
        own = json.loads((out / "walk1.tcpe-report.json").read_text())["segments"][segment]
        for label, row in own["poses"]["points"].items():
            pooled_row = section["poses"]["points"][label]
            assert pooled_row["frames"] == 2 * row["frames"], label
            assert pooled_row["rms_mm"] == pytest.approx(row["rms_mm"], rel=1e-12), label
            assert pooled_row["max_mm"] == row["max_mm"], label
    knee = json.loads((out / "walk1.tcpe-report.json").read_text())["joints"]["knee"]
    pooled_knee = pooled["joints"]["knee"]
    assert pooled_knee["sequence"] == knee["sequence"]
    for m, row in knee["methods"].items():
        assert pooled_knee["methods"][m]["angle_1_max"] == row["angle_1_max"], m
        assert pooled_knee["methods"][m]["frames"] == 2 * row["frames"], m
    # the file's segments, landmarks and joint are the command line's: the same tables
    for name in ("walk1", "walk2"):
        for suffix, columns in (
            ("tcpe-markers", ["segment", "point", "frame"]),
            ("tcpe-joints", ["joint", "method", "frame"]),
        ):
            got = table(out / f"{name}.{suffix}.parquet").sort_values(columns)
            run = gait["markers" if suffix == "tcpe-markers" else "joints"].sort_values(columns)
            assert list(got.columns) == list(run.columns)
            for c in got.columns:
                a, b = got[c].to_numpy(), run[c].to_numpy()
                if a.dtype.kind == "f":
                    np.testing.assert_array_equal(a, b, err_msg=f"{name} {suffix} {c}")
                else:
                    assert (a == b).all(), (name, suffix, c)


# --- usage errors: exit 2, one line that names the problem ---------------------------------


def error_lines(result):
    assert "Traceback" not in result.output
    return [line for line in result.output.splitlines() if line.startswith("tcpe: error:")]


@pytest.mark.slow
def test_static_missing_a_segment_marker_is_one_line_naming_it(tmp_path):
    static = read_quietly(STATIC)
    keep = [i for i, label in enumerate(static.labels) if label != "LT03"]
    lacking = tmp_path / "static_without_LT03.c3d"
    write_c3d_arrays(
        lacking,
        [static.labels[i] for i in keep],
        static.points[:, keep],
        static.rate,
        first_frame=static.first_frame,
    )
    args = [a if a != STATIC else lacking for a in GAIT_ARGS]
    result = invoke("run", LHIP, *args, "--no-plots", "--out", tmp_path / "run")
    assert result.exit_code == 2, result.output
    lines = error_lines(result)
    assert len(lines) == 1, result.output
    assert "'LT03'" in lines[0] and f"--static {lacking.name}" in lines[0], lines[0]
    assert not (tmp_path / "run").exists()
    # a batch reports it as each trial's failure, naming the marker, and writes no trial output
    result = invoke("batch", LHIP, *args, "--no-plots", "--out", tmp_path / "batch")
    assert result.exit_code != 0, result.output
    lines = error_lines(result)
    assert any("'LT03'" in line and lacking.name in line for line in lines), result.output
    assert not list((tmp_path / "batch").glob(f"{LHIP.stem}.*"))


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (
            [
                "--segment",
                "thigh=" + ",".join(THIGH),
                "--segment",
                "shank=" + ",".join(SHANK),
                "--joint",
                "knee=thigh:femur",
            ],
            ["femur", "knee"],
        ),
        (
            ["--segment", "thigh=" + ",".join(THIGH), "--reference", "LF01,LF02,LF03"],
            ["--reference", "SEGMENT="],
        ),
        # a marker of two clusters has two reconstructions: an export cannot hold both
        (
            [
                "--segment",
                "thigh=LF01,LF02,LF03,LF04",
                "--segment",
                "shank=LF04,LT01,LT02,LT03",
                "--export",
                "trc",
            ],
            ["LF04", "thigh", "shank", "--export"],
        ),
    ],
    ids=["unknown_segment_in_joint", "reference_without_segment", "marker_of_two_exported"],
)
def test_segment_usage_errors_exit_2(args, names, tmp_path):
    result = invoke("run", LHIP, *args, "--no-plots", "--out", tmp_path / "out")
    assert result.exit_code == 2, result.output
    lines = error_lines(result)
    assert len(lines) == 1, result.output
    for name in names:
        assert name in lines[0], lines[0]
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


# --- what a new user met ----------------------------------------------------------------------


def test_a_segments_own_truth_markers_that_are_not_rigid_are_used_with_a_warning(tmp_path):
    """Truth markers named for a segment are the user's choice, never the pendulum's default:
    where they are not rigid they are used, with a warning, as a named --reference is."""
    result = invoke(
        "run",
        LHIP,
        "--segment",
        "shank=" + ",".join(SHANK),
        "--reference",
        "shank=LTIB,LANK,LKNE",
        "--no-plots",
        "--out",
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    assert "segment shank: the reference markers are not rigid" in result.output
    report = json.loads((tmp_path / f"{LHIP.stem}.tcpe-report.json").read_text())
    assert "errors_3d" in report["segments"]["shank"]["poses"]


def test_a_static_of_another_subject_is_warned_about(tmp_path):
    other = DATA / "pycgm_Sample_Static_first40.c3d"  # pyCGM's subject, the same labels
    result = invoke(
        "run",
        LHIP,
        "--static",
        other,
        "--segment",
        "thigh=LTHI,LKNE,LASI",
        "--min-group",
        1,
        "--no-plots",
        "--out",
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    assert "the static trial is recorded at 100 Hz and the trial at 120 Hz" in result.output
    assert "the static's cluster is not this trial's shape" in result.output
    own = invoke("run", LHIP, *GAIT_ARGS, "--no-plots", "--out", tmp_path / "own")
    assert own.exit_code == 0 and "not this trial's shape" not in own.output


def test_a_batch_skips_its_static_and_records_it(tmp_path):
    session = tmp_path / "session"
    session.mkdir()
    shutil.copy(LHIP, session / "walk.c3d")
    shutil.copy(STATIC, session / "static.c3d")
    result = invoke(
        "batch",
        session,
        *GAIT_ARGS[2:],
        "--static",
        session / "static.c3d",
        "--jobs",
        1,
        "--out",
        tmp_path / "out",
    )
    assert result.exit_code == 0, result.output
    assert "static.c3d is the static trial (--static): it is not analysed" in result.output
    assert not (tmp_path / "out" / "static.tcpe.parquet").exists()
    pooled = json.loads((tmp_path / "out" / "tcpe-report.json").read_text())
    assert [t["trial"] for t in pooled["trials"]] == ["walk"]
    assert pooled["settings"]["static"].endswith("static.c3d")


def test_usage_mistakes_are_one_line_and_exit_2(tmp_path):
    for args in (
        ["--static-frames", "16:20", "--segment", "thigh=" + ",".join(THIGH)],
        [*GAIT_ARGS, "--export", "c3d,,trc"],
        ["--segment", "foot=LF01,LF02,LF03"],
    ):
        result = invoke("run", LHIP, *args, "--no-plots", "--out", tmp_path)
        assert result.exit_code == 2, (args, result.output)
        assert "Traceback" not in result.output and result.output.count("tcpe: error:") == 1
    assert "--segment foot: a 3-marker cluster has 1 TCPE" in result.output


def test_one_segment_writes_its_triangles_and_the_joint_line_follows_the_pose_method(tmp_path):
    one = invoke(
        "run",
        LHIP,
        "--segment",
        "thigh=" + ",".join(THIGH),
        "--triangles",
        "--no-plots",
        "--out",
        tmp_path / "one",
    )
    assert one.exit_code == 0, one.output
    assert (tmp_path / "one" / f"{LHIP.stem}.tcpe-triangles.parquet").is_file()
    rb = invoke(
        "run", LHIP, *GAIT_ARGS, "--pose-method", "RB", "--no-plots", "--out", tmp_path / "rb"
    )
    assert rb.exit_code == 0 and "joint knee (YXZ, RB):" in rb.output


def test_a_landmark_takes_its_segments_subject_prefix():
    from tcpe_cli.pipeline.bodies import SegmentPoints, SegmentPose, export_points
    from tcpe_cli.trial import Trial

    xyz_ = np.zeros((2, 4, 3))
    pose = SegmentPose(np.zeros((2, 4)), np.zeros((2, 3)), ("combined",), np.zeros(2, np.int8))
    points = SegmentPoints(
        "arm",
        "combined",
        pose,
        ("Ann:A1", "Ann:A2", "Ann:A3", "EPIC"),
        ("marker",) * 3 + ("landmark",),
        xyz_,
        xyz_,
        np.zeros((2, 4)),
    )
    trial = Trial(("Ann:A1", "Ann:A2", "Ann:A3", "rig:R1"), np.zeros((2, 4, 3)), 100.0)
    assert list(export_points(trial, [points]).added) == ["Ann:EPIC"]


def test_frames_without_a_pose_where_markers_were_measured_are_said(tmp_path):
    pc = DATA / "pc_int.c3d"
    result = invoke(
        "run", pc, "--segment", "shank=RSK1,RSK2,RSK3,RTA1,RFT1", "--no-plots", "--out", tmp_path
    )
    assert result.exit_code == 0, result.output
    assert "frames with markers measured have no combined pose" in result.output


def test_the_one_segment_form_takes_landmarks_and_a_static(tmp_path):
    """--cluster is the one segment 'cluster': --landmark cluster=... and --static work on it,
    and its per-frame table keeps the columns of a run without segments (no segment column)."""
    result = invoke(
        "run",
        LHIP,
        "--cluster",
        ",".join(SHANK),
        "--reference",
        "none",
        "--axis",
        "y",
        "--landmark",
        "cluster=LANK",
        "--static",
        STATIC,
        "--no-plots",
        "--out",
        tmp_path,
    )
    assert result.exit_code == 0, result.output
    frames = table(tmp_path / f"{LHIP.stem}.tcpe.parquet")
    assert "segment" not in frames.columns and len(frames) == read_quietly(LHIP).n_frames
    markers = table(tmp_path / f"{LHIP.stem}.tcpe-markers.parquet")
    lank = markers[markers["point"] == "LANK"]
    assert set(lank["kind"]) == {"landmark"} and set(lank["segment"]) == {"cluster"}
    assert 0.5 < lank["distance_mm"].median() < 20.0  # a worn malleolus marker, from the shank
    wrong = invoke(
        "run",
        LHIP,
        "--cluster",
        ",".join(SHANK),
        "--landmark",
        "shank=LANK",
        "--no-plots",
        "--out",
        tmp_path / "wrong",
    )
    assert wrong.exit_code == 2 and "named 'cluster'" in wrong.output


def test_the_20_marker_limit_applies_per_segment(tmp_path):
    trial = read_quietly(LHIP)
    markers = [lab for k, lab in enumerate(trial.labels) if not trial.missing[:, k].all()]
    result = invoke(
        "run", LHIP, "--segment", "body=" + ",".join(markers[:21]), "--no-plots", "--out", tmp_path
    )
    assert result.exit_code == 2, result.output
    assert "--segment body: the segment has 21 markers (1,330 TCPEs), more than 20" in result.output
