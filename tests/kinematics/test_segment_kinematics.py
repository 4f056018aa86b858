"""Segment kinematics (tcpe_cli.segments): static reference, poses, landmarks, joints, errors.

Known answers by construction (an exact rigid motion of two segments and a known joint rotation,
built with matrices written out here rather than with scipy), the batched functions against
per-frame loops, a real rigid box, and a real static + motion pair of one subject.
"""

from __future__ import annotations

import numpy as np
import pytest
from _shared import DATA
from scipy.spatial.transform import Rotation

from tcpe_cli.engine import analyse_cluster
from tcpe_cli.engine.poses import translation
from tcpe_cli.engine.rotations import matrix_from_quat, quat_from_matrix
from tcpe_cli.errors import SelectionError, SettingsError
from tcpe_cli.io import read_trial
from tcpe_cli.kinematics.joints import cardan_angles, joint_rotation
from tcpe_cli.kinematics.poses import (
    artefact_distance,
    geodesic_angle,
    pose_errors,
    reconstruct,
    rms_and_max,
)
from tcpe_cli.pipeline.analysis import prepare
from tcpe_cli.pipeline.settings import Settings, parse_frame_range
from tcpe_cli.pipeline.static import static_frames, static_reference
from tcpe_cli.trial import Trial

THIGH = ["LF01", "LF02", "LF03", "LF04", "LF05"]
SHANK = ["LT01", "LT02", "LT03", "LT04", "LT05"]
TCPE_METHODS = ["all", "combined", "E", "dphi"]


def rx(a):
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([[one, zero, zero], [zero, c, -s], [zero, s, c]]).transpose(2, 0, 1)


def ry(a):
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([[c, zero, s], [zero, one, zero], [-s, zero, c]]).transpose(2, 0, 1)


def rz(a):
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([[c, -s, zero], [s, c, zero], [zero, zero, one]]).transpose(2, 0, 1)


ELEMENTARY = {"X": rx, "Y": ry, "Z": rz}


def intrinsic(sequence, angles_deg):
    """R = R_a(angle_1) R_b(angle_2) R_c(angle_3): intrinsic rotations, written out by hand."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    R = np.broadcast_to(np.eye(3), (len(a), 3, 3))
    for k, axis in enumerate(sequence):
        R = R @ ELEMENTARY[axis](a[:, k])
    return R


def rigid(R, t, X):
    return np.einsum("fij,mj->fmi", R, X) + t[:, None, :]


# --------------------------------------------------------------------------- exact rigid motion


@pytest.fixture(scope="module")
def two_segments():
    """A thigh (5 markers, 4 rigid pins) and a shank (5 markers) with knee and ankle landmarks,
    a static trial of them (labels with a 'Subject:' prefix) and a 40-frame motion trial without
    the landmarks, in which the knee flexes 0 to 70 degrees with some ab/adduction and axial
    rotation about a fixed knee centre while the thigh swings and travels."""
    rng = np.random.default_rng(12)
    thigh = np.array([[30, 60, 560], [70, 55, 520], [40, 75, 470], [80, 65, 430], [50, 85, 400.0]])
    pins = np.array([[0, 40, 600], [20, 90, 540], [-10, 60, 480], [15, 30, 450.0]])
    shank = np.array([[40, 70, 330], [75, 60, 290], [45, 80, 240], [85, 70, 200], [55, 90, 160.0]])
    knee, ankle = np.array([50.0, 100, 380]), np.array([60.0, 90, 80])
    static_labels = [f"Ann:{m}" for m in THIGH + SHANK] + [
        "Ann:TP1",
        "Ann:TP2",
        "Ann:TP3",
        "Ann:TP4",
        "Ann:LKNE",
        "Ann:LANK",
    ]
    body = np.concatenate([thigh, shank, pins, knee[None], ankle[None]])
    # 6 frames averaging to the body exactly (+e, -e pairs), and one with a gap, 50 mm off
    e = rng.normal(size=(3, len(body), 3)) * 0.5
    frames = np.concatenate([body + e, body - e, body[None] + 50.0])
    frames[6, 6] = np.nan  # LT02 missing where everything is 50 mm off: that frame is left out
    static = Trial(static_labels, frames, 100.0, first_frame=20)

    n = 40
    s = np.linspace(0, 1, n)
    R_p = Rotation.from_rotvec(np.stack([0.3 * s, -0.8 * s, 0.2 + 0.4 * s], -1)).as_matrix()
    t_p = np.stack([900 * s, -200 * s, 30 * np.sin(6 * s)], -1)
    joint_deg = np.stack([70 * s, 12 * np.sin(5 * s), -15 + 25 * s], -1)  # YXZ
    R_j = intrinsic("YXZ", joint_deg)
    R_d = R_p @ R_j
    t_d = np.einsum("fij,j->fi", R_p, knee) + t_p - np.einsum("fij,j->fi", R_d, knee)
    x_thigh, x_pins, x_shank = rigid(R_p, t_p, thigh), rigid(R_p, t_p, pins), rigid(R_d, t_d, shank)
    x_thigh[5, 2] = np.nan  # a gap: the fits and centroids use the others
    x_shank[9, 0] = np.nan
    labels = THIGH + SHANK + ["TP1", "TP2", "TP3", "TP4"]
    motion = Trial(labels, np.concatenate([x_thigh, x_shank, x_pins], 1), 100.0, first_frame=1)
    return {
        "static": static,
        "motion": motion,
        "R_p": R_p,
        "t_p": t_p,
        "R_d": R_d,
        "t_d": t_d,
        "joint_deg": joint_deg,
        "knee": knee,
        "ankle": ankle,
        "thigh": thigh,
        "shank": shank,
        "pins": pins,
    }


def test_exact_rigid_motion_recovers_poses_landmarks_markers_and_joint_angles(two_segments):
    s = two_segments
    static, motion = s["static"], s["motion"]
    ref_t = static_reference(static, THIGH + ["LKNE"], name="thigh")
    ref_s = static_reference(static, SHANK + ["LKNE", "LANK"], name="shank")
    ref_pins = static_reference(static, ["TP1", "TP2", "TP3", "TP4"])
    # the frame with LT02 missing (everything 50 mm off) is left out of the shank's mean only
    assert static_frames(static, SHANK + ["LKNE", "LANK"]).tolist() == [20, 21, 22, 23, 24, 25]
    assert static_frames(static, THIGH + ["LKNE"]).tolist() == list(range(20, 27))
    np.testing.assert_allclose(
        ref_s, np.concatenate([s["shank"], [s["knee"], s["ankle"]]]), atol=1e-12
    )
    x_t, x_s = motion.points[:, :5], motion.points[:, 5:10]
    # the thigh's mean includes the 50 mm frame (LT02 is not a thigh marker): its reference is
    # the body moved by 50/7 mm, and its poses must absorb that shift exactly
    offset = 50.0 / 7
    np.testing.assert_allclose(
        ref_t, np.concatenate([s["thigh"], [s["knee"]]]) + offset, atol=1e-12
    )
    thigh = analyse_cluster(
        x_t,
        ref_t[:5],
        [0, 0, 1],
        true_points=motion.points[:, 10:],
        true_reference=ref_pins - offset,
    )
    shank = analyse_cluster(x_s, ref_s[:5], [0, 0, 1])
    t_thigh, t_shank = thigh.translations, shank.translations
    assert list(t_thigh) == ["true", *TCPE_METHODS, "HD", "RB", "soft", "wRB", "combined3"]
    t_p_shifted = s["t_p"] - np.einsum("fij,j->fi", s["R_p"], np.full(3, offset))
    for m, q in thigh.quaternions.items():
        np.testing.assert_allclose(matrix_from_quat(q), s["R_p"], atol=1e-9, err_msg=m)
        expected = s["t_p"] if m == "true" else t_p_shifted
        np.testing.assert_allclose(t_thigh[m], expected, atol=1e-9, err_msg=m)
    for m, q in shank.quaternions.items():
        np.testing.assert_allclose(matrix_from_quat(q), s["R_d"], atol=1e-9, err_msg=m)
        np.testing.assert_allclose(t_shank[m], s["t_d"], atol=1e-9, err_msg=m)
        # landmarks (not in the motion trial) and markers, from the shank's pose
        knee_ankle = reconstruct(q, t_shank[m], ref_s[5:])
        np.testing.assert_allclose(
            knee_ankle, rigid(s["R_d"], s["t_d"], np.stack([s["knee"], s["ankle"]])), atol=1e-9
        )
        d = artefact_distance(x_s, reconstruct(q, t_shank[m], ref_s[:5]))
        assert np.isnan(d[9, 0]) and np.nanmax(d) < 1e-9
        # the knee landmark from the thigh is the same point as from the shank
        knee_thigh = reconstruct(thigh.quaternions[m], t_thigh[m], ref_t[5:])
        np.testing.assert_allclose(knee_thigh, knee_ankle[:, :1], atol=1e-9)
        angles, near_lock = cardan_angles(joint_rotation(thigh.quaternions[m], q), "YXZ")
        np.testing.assert_allclose(angles, s["joint_deg"], atol=1e-9, err_msg=m)
        assert not near_lock.any()
        errors = pose_errors(q, t_shank[m], quat_from_matrix(s["R_d"]), s["t_d"])
        assert np.nanmax(errors.angle) < 1e-9 and np.nanmax(errors.distance) < 1e-9


def test_translation_is_the_least_squares_one_frame_by_frame():
    """Batched translations equal a per-frame loop that minimises sum |x - R X - t|^2 (its
    gradient is zero at t), with gaps, markers the estimate did not use, and missing rotations."""
    rng = np.random.default_rng(3)
    n_frames, n_markers = 25, 6
    X = rng.normal(size=(n_markers, 3)) * 60
    X[4] = np.nan  # a marker not in the reference
    q = rng.normal(size=(n_frames, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q[3] = np.nan
    x = rng.normal(size=(n_frames, n_markers, 3)) * 60 + 500
    x[rng.random((n_frames, n_markers)) < 0.2] = np.nan
    x[7] = np.nan  # no marker at all
    used = rng.random((n_frames, n_markers)) < 0.7
    for mask in (None, used):
        t = translation(x, X, q, used=mask)
        for f in range(n_frames):
            keep = np.isfinite(x[f]).all(-1) & np.isfinite(X).all(-1)
            if mask is not None:
                keep &= mask[f]
            if not keep.any() or f == 3:
                assert np.isnan(t[f]).all()
                continue
            R = matrix_from_quat(q[f])
            residual = x[f, keep] - X[keep] @ R.T - t[f]
            assert np.allclose(residual.sum(0), 0, atol=1e-9)  # the least-squares optimum
            assert np.allclose(t[f], x[f, keep].mean(0) - R @ X[keep].mean(0))


def test_engine_translations_rest_on_each_estimates_markers():
    """A TCPE group's translation is the least-squares one over the vertices of its TCPEs in
    that frame (a marker that slides out of the groups no longer counts), HD's and RB's over
    every visible marker, the truth's over its reference markers."""
    rng = np.random.default_rng(5)
    X = rng.normal(size=(6, 3)) * 50
    x = X + rng.normal(size=(30, 6, 3)) * 2.0
    x[:, 5] += np.linspace(0, 25, 30)[:, None]  # one marker slides: its TCPEs leave the groups
    x[4, 2] = np.nan
    Y = rng.normal(size=(4, 3)) * 80
    y = Y + rng.normal(size=(30, 4, 3)) * 0.1
    result = analyse_cluster(x, X, [0, 0, 1], keep_tcpes=True, true_points=y, true_reference=Y)
    members = {
        "all": result.valid,
        "combined": result.in_combined,
        "E": result.in_E,
        "dphi": result.in_dphi,
    }
    left_out = 0
    for group, inside in members.items():
        used = np.zeros((30, 6), dtype=bool)
        for f in range(30):
            used[f, result.triangles[inside[f]].ravel()] = True
        left_out += (~used[-5:, 5]).sum()
        expected = translation(x, X, result.quaternions[group], used=used)
        np.testing.assert_array_equal(result.translations[group], expected, err_msg=group)
    assert left_out > 0 and np.isfinite(result.translations["combined"]).all()
    for m in ("HD", "RB"):
        np.testing.assert_array_equal(
            result.translations[m], translation(x, X, result.quaternions[m])
        )
    np.testing.assert_array_equal(
        result.translations["true"], translation(y, Y, result.quaternions["true"])
    )


# --------------------------------------------------------------------------- joints


@pytest.mark.parametrize("sequence", ["YXZ", "ZXY"])
def test_known_relative_rotation_gives_its_cardan_angles(sequence):
    """R_joint = R_proximal^T R_distal, its intrinsic angles built by hand as
    R_a(angle_1) R_b(angle_2) R_c(angle_3); the proximal segment turned arbitrarily."""
    expected = np.array(
        [
            [35.0, -12.0, 8.0],
            [-60.0, 25.0, -110.0],
            [0.0, 0.0, 0.0],
            [170.0, -82.0, 45.0],
            [np.nan] * 3,
        ]
    )
    R_joint = intrinsic(sequence, np.nan_to_num(expected))
    R_prox = intrinsic("ZYX", [[40, 20, -30], [-100, 60, 10], [5, 5, 5], [0, 0, 0], [1, 2, 3]])
    q_p, q_d = quat_from_matrix(R_prox), quat_from_matrix(R_prox @ R_joint)
    q_d[4] = np.nan
    q = joint_rotation(q_p, q_d)
    np.testing.assert_allclose(matrix_from_quat(q[:4]), R_joint[:4], atol=1e-12)
    angles, near_lock = cardan_angles(q, sequence)
    np.testing.assert_allclose(angles, expected, atol=1e-9)
    assert near_lock.tolist() == [False, False, False, True, False]  # -82: within 10 of -90
    # R_distal R_proximal^T, the relative rotation in lab axes, is another one: other angles
    wrong, _ = cardan_angles(
        quat_from_matrix(R_prox @ R_joint @ R_prox.transpose(0, 2, 1)), sequence
    )
    assert not np.allclose(wrong[:2], expected[:2], atol=1)


def test_gimbal_lock_is_flagged_not_warned():
    """At a middle angle of 90 degrees (Cardan) or 0 (Euler), scipy's warning is not passed on
    (warnings are errors in this suite): the angles still give the rotation, and are flagged."""
    for sequence, angles in (
        ("YXZ", [[30.0, 90.0, 0.0], [10.0, -89.99, 20.0]]),
        ("YXY", [[30.0, 0.0, 0.0], [40.0, 179.99, 10.0]]),
    ):
        R = intrinsic(sequence, angles)
        got, near_lock = cardan_angles(quat_from_matrix(R), sequence)
        assert near_lock.all()
        np.testing.assert_allclose(intrinsic(sequence, got), R, atol=1e-6)
    with pytest.raises(SettingsError, match="got 'yxz'"):
        cardan_angles(np.array([[1.0, 0, 0, 0]]), "yxz")
    with pytest.raises(SettingsError, match="got 'XXZ'"):
        cardan_angles(np.array([[1.0, 0, 0, 0]]), "XXZ")


def test_pose_errors_against_the_truth():
    rng = np.random.default_rng(8)
    R_true = Rotation.random(20, random_state=rng)
    error = Rotation.from_rotvec(rng.normal(size=(20, 3)) * 0.1)
    R = R_true * error
    deg = np.degrees(error.magnitude())
    wxyz = lambda r: np.roll(r.as_quat(), 1, axis=-1)  # scipy is scalar last
    t_true = rng.normal(size=(20, 3)) * 100
    t = t_true + [3.0, 4.0, 0.0]
    errors = pose_errors(wxyz(R), t, -wxyz(R_true), t_true)  # -q is the same rotation
    np.testing.assert_allclose(errors.angle, deg, atol=1e-9)
    np.testing.assert_allclose(errors.distance, 5.0, atol=1e-12)
    p = np.array([100.0, -50.0, 300.0])
    at_p = pose_errors(wxyz(R), t, wxyz(R_true), t_true, point=p)
    np.testing.assert_allclose(
        at_p.distance, np.linalg.norm(R.apply(p) + t - R_true.apply(p) - t_true, axis=-1), atol=1e-9
    )
    assert np.isnan(geodesic_angle(np.full(4, np.nan), np.array([1.0, 0, 0, 0])))


def test_rms_and_max_leave_nan_out():
    rms, largest = rms_and_max(np.array([[1.0, np.nan, 2.0], [np.nan, np.nan, 2.0]]))
    np.testing.assert_allclose(rms, [1.0, np.nan, 2.0])
    np.testing.assert_allclose(largest, [1.0, np.nan, 2.0])


# --------------------------------------------------------------------------- static reference


def test_static_reference_matching_frames_and_errors():
    points = np.arange(5 * 3 * 3, dtype=float).reshape(5, 3, 3)
    points[1, 0] = np.nan  # A missing in file frame 11
    points[0, 1] = np.nan  # B missing in file frame 10
    points[:, 2] = np.nan  # C never seen
    static = Trial(
        ("S:A", "S:B", "S:C"),
        points,
        100.0,
        first_frame=10,
        other_points={"angles": ("S:LKneeAngles",)},
    )
    np.testing.assert_array_equal(
        static_reference(static, ["A", "S:B"]), points[[2, 3, 4]][:, :2].mean(0)
    )
    np.testing.assert_array_equal(
        static_reference(static, ["B"], frames=slice(11, 12)), points[1:3, 1].mean(0)[None]
    )
    np.testing.assert_array_equal(
        static_reference(static, ["B"], frames=parse_frame_range("13:")),
        points[3:, 1].mean(0)[None],
    )
    with pytest.raises(SelectionError, match="no marker 'D'"):
        static_reference(static, ["A", "D"])
    with pytest.raises(SelectionError, match="is an angle, not a marker"):
        static_reference(static, ["A", "LKneeAngles"])
    with pytest.raises(SelectionError, match="no marker 'markers2'"):
        static_reference(static, ["markers2"])  # a label, never a position in the static
    with pytest.raises(SettingsError, match=r"\(segment shank\): S:C is missing in every one"):
        static_reference(static, ["A", "C"], name="shank")
    with pytest.raises(SettingsError, match="frame 10, lacks S:B"):
        static_reference(static, ["A", "B"], frames=slice(10, 11))
    with pytest.raises(SettingsError, match="S:A is missing in every one of its frames 11-11"):
        static_reference(static, ["A", "B"], frames=slice(11, 11))
    with pytest.raises(SettingsError, match="has frames 10-14, none of them in that range"):
        static_reference(static, ["A"], frames=slice(20, 30))
    with pytest.raises(SettingsError, match="runs backwards"):
        parse_frame_range("30:20")
    with pytest.raises(SettingsError, match="expected a range"):
        parse_frame_range("20-30")


@pytest.fixture(scope="module")
def lhip():
    return read_trial(DATA / "FunctionalLHip_first120.c3d")


def test_static_of_the_trials_own_frame_k_is_its_ref_frame_k(lhip):
    k = lhip.first_frame + 37
    reference = static_reference(lhip, THIGH, frames=slice(k, k))
    np.testing.assert_array_equal(reference, lhip.points[37, [lhip.labels.index(m) for m in THIGH]])
    analysis = prepare(
        lhip, Settings(reference=None, axis="z", cluster=",".join(THIGH), ref_frame=k)
    )
    by_frame = analysis.run().result
    x = lhip.points[:, analysis.selection.cluster]
    by_static = analyse_cluster(x, reference, [0, 0, 1], keep_tcpes=False)
    for m, q in by_frame.quaternions.items():
        np.testing.assert_allclose(by_static.quaternions[m], q, atol=1e-12, equal_nan=True)
    t = by_static.translations
    for m in t:  # the reference frame's own pose is the identity
        assert np.abs(t[m][37]).max() < 1e-9, m


# --------------------------------------------------------------------------- real recordings


def test_real_rigid_box_landmarks_reconstructed_within_its_noise():
    """The eight 'boite:' markers of the pyomeca recording are a rigid box: static from frames
    1-30, motion from frames 31-60, as recorded and carried by a large known rigid motion. Six
    markers are the cluster, the two inner ones landmarks: reconstructed to within the box's
    own noise by every method, and the same whichever rigid motion carries them."""
    trial = read_trial(DATA / "pyomeca_markers_first60.csv")
    box = [label for label in trial.labels if label.startswith("boite:")]
    assert len(box) == 8
    p = trial.points[:, :8]
    distances = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
    rigidity = np.ptp(distances, axis=0).max()  # mm, how much any pair's distance varies
    noise = np.sqrt(((p - p.mean(0)) ** 2).sum(-1).mean(0)).max()  # mm, RMS about the mean
    assert rigidity < 0.2 and noise < 0.05
    landmarks = ["gauche_int", "droite_int"]  # matched without the 'boite:' prefix
    cluster = [label for label in box if label.split(":")[1] not in landmarks]
    ref = static_reference(trial, cluster + landmarks, frames=slice(1, 30))
    s = np.linspace(0, 1, 30)[:, None]
    R = Rotation.from_rotvec(s * [0.6, -1.2, 0.9]).as_matrix()
    shift = s * [400.0, -250.0, 120.0]
    idx = [trial.labels.index(label) for label in cluster + [f"boite:{m}" for m in landmarks]]
    still = trial.points[30:, idx]
    results = {}
    for name, x in (
        ("still", still),
        ("moved", np.einsum("fij,fmj->fmi", R, still) + shift[:, None]),
    ):
        est = analyse_cluster(x[:, :6], ref[:6], [0, 0, 1])
        t = est.translations
        results[name] = {
            m: artefact_distance(x[:, 6:], reconstruct(q, t[m], ref[6:]))
            for m, q in est.quaternions.items()
        }
    for m, d in results["still"].items():
        rms, largest = rms_and_max(d)
        assert rms.max() < 2 * noise and largest.max() < rigidity, (m, rms, largest)
        np.testing.assert_allclose(results["moved"][m], d, atol=1e-6, err_msg=m)


def test_real_static_and_motion_pair_knee(lhip):
    """FunctionalStatic (its first 10 frames) as the static of FunctionalLHip (its first 120),
    one subject and session: thigh LF01-05 and shank LT01-05 clusters; LKNE and LANK, worn in
    both, reconstructed as landmarks and compared with their measurement; the knee's angles
    (lab X forward, Y to the left, Z up: 'YXZ' is flexion, ab/adduction, axial rotation)."""
    static = read_trial(DATA / "FunctionalStatic_first10.c3d")
    ref_t = static_reference(static, THIGH + ["LKNE"], name="thigh")
    ref_s = static_reference(static, SHANK + ["LKNE", "LANK"], name="shank")
    idx = {label: lhip.labels.index(label) for label in THIGH + SHANK + ["LKNE", "LANK"]}
    x_t, x_s = lhip.points[:, [idx[m] for m in THIGH]], lhip.points[:, [idx[m] for m in SHANK]]
    measured = lhip.points[:, [idx["LKNE"], idx["LANK"]]]
    thigh = analyse_cluster(x_t, ref_t[:5], [0, 0, 1])
    shank = analyse_cluster(x_s, ref_s[:5], [0, 0, 1])
    t_t, t_s = thigh.translations, shank.translations
    for m in thigh.quaternions:
        knee_t = artefact_distance(
            measured[:, :1], reconstruct(thigh.quaternions[m], t_t[m], ref_t[5:])
        )[:, 0]
        knee_s, ankle_s = artefact_distance(
            measured, reconstruct(shank.quaternions[m], t_s[m], ref_s[5:])
        ).T
        # a lateral knee marker moves over the epicondyle: about 1 cm, never many
        assert 3 < rms_and_max(knee_t)[0] < 20 and knee_t.max() < 35, m
        assert 3 < rms_and_max(knee_s)[0] < 20 and knee_s.max() < 35, m
        assert rms_and_max(ankle_s)[0] < (12 if m in ("all", "HD") else 6), m
        for x, est, ref, t in ((x_t, thigh, ref_t, t_t), (x_s, shank, ref_s, t_s)):
            markers = artefact_distance(x, reconstruct(est.quaternions[m], t[m], ref[:5]))
            assert rms_and_max(markers)[0].max() < 12, m
        angles, near_lock = cardan_angles(
            joint_rotation(thigh.quaternions[m], shank.quaternions[m])
        )
        flexion, adduction, rotation = angles.T
        assert not near_lock.any() and np.isfinite(angles).all()
        # the hip's functional movement bends the knee between about 5 and 30 degrees
        assert 0 < flexion.min() < 10 and 20 < flexion.max() < 35, m
        assert np.abs(adduction).max() < 10 and np.abs(rotation).max() < 25, m
