"""The estimates beyond the paper (tcpe_cli.engine.extended): exact on rigid clusters, equal to
the paper's estimates where their weights are the paper's, better than the rigid-body fit where
one marker deforms, the same batched as frame by frame, and their invariants as properties."""

from __future__ import annotations

import os

import numpy as np
import pytest
from _synthetic import random_cluster
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tcpe_cli.engine import analyse_cluster
from tcpe_cli.engine.extended import (
    joint_consistent_poses,
    marker_weights,
    rotate,
    soft_weights,
    tcpe_geodesic_median,
    tcpe_quaternions,
    tcpe_soft_mean,
    tcpe_translations,
    tcpe_weighted_rigid_fit,
    weighted_translation,
)
from tcpe_cli.engine.groups import select_group
from tcpe_cli.engine.poses import group_vertices
from tcpe_cli.engine.rotations import karcher_mean_quat, karcher_mean_weighted, quat_exp

PROPERTY = settings(
    max_examples=int(os.environ.get("TCPE_HYPOTHESIS_EXAMPLES", "25")), deadline=None, database=None
)
AXIS = np.array([0.0, 1.0, 0.0])


def scalar_first(rotations: Rotation) -> np.ndarray:
    """(n, 4) quaternions (w, x, y, z) of scipy rotations."""
    return rotations.as_quat()[:, [3, 0, 1, 2]]


def angle_error_deg(q: np.ndarray, q_true: np.ndarray) -> np.ndarray:
    """The angle of R_true^T R of each frame, deg (stable near 0)."""
    q = np.asarray(q)
    dot = np.abs((q * q_true).sum(-1))
    cross = np.linalg.norm(
        q_true[:, :1] * q[:, 1:] - q[:, :1] * q_true[:, 1:] - np.cross(q_true[:, 1:], q[:, 1:]),
        axis=-1,
    )
    return np.degrees(2 * np.arctan2(cross, dot))


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a))))


def bone_motion(n_frames: int) -> tuple[Rotation, np.ndarray]:
    """A gait-like bone rotation (flexion to 60 deg about y, some ab- and axial rotation) and
    translation, mm."""
    s = np.linspace(0, 2 * np.pi, n_frames)
    angles = np.stack([8 * np.sin(s + 0.3), 30 * (1 - np.cos(s)), 5 * np.sin(2 * s)], axis=1)
    translation = np.stack([400 * s / (2 * np.pi), 20 * np.sin(2 * s), 900 + 10 * np.cos(s)], 1)
    return Rotation.from_euler("xyz", angles, degrees=True), translation


def rigid_points(X: np.ndarray, rotations: Rotation, translation: np.ndarray) -> np.ndarray:
    return np.einsum("fij,mj->fmi", rotations.as_matrix(), X) + translation[:, None]


def all_estimates(points: np.ndarray, X: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Every estimate of extended.py on a cluster, each with its pose (q, t), from what
    analyse_cluster computes, as the engine would wire them in."""
    res = analyse_cluster(points, X, AXIS)
    q, _ = tcpe_quaternions(points, X, res.triangles)
    taking_part = np.isfinite(res.N_E)
    N_t = tcpe_translations(points, X, res.triangles, q, taking_part)["N_t"]
    n_markers = len(X)
    out = {"RB": {"q": res.quaternions["RB"], "t": res.translations["RB"]}}
    weights = {
        "soft": soft_weights(res.N_combined),
        "soft_tukey": soft_weights(res.N_combined, kind="tukey"),
        "soft_t": soft_weights((res.N_E + res.N_dphi + N_t) / 3),
    }
    for name, w in weights.items():
        q_soft, converged = tcpe_soft_mean(q, w)
        assert converged.all()
        t = weighted_translation(points, X, q_soft, marker_weights(w, res.triangles, n_markers))
        out[name] = {"q": q_soft, "t": t}
    q_med, converged = tcpe_geodesic_median(q, taking_part.astype(float))
    assert converged.all()
    t_med = weighted_translation(
        points, X, q_med, marker_weights(taking_part, res.triangles, n_markers)
    )
    out["median"] = {"q": q_med, "t": t_med}
    group3 = select_group(((res.N_E + res.N_dphi + N_t) / 3).T, taking_part.T, 0.1, 3).T
    q3, converged = karcher_mean_quat(q, group3)
    assert converged.all()
    used = group_vertices(group3.T, res.triangles, n_markers)
    out["combined3"] = {"q": q3, "t": weighted_translation(points, X, q3, used.astype(float))}
    for name, w in {"wRB": res.in_combined, "wRB_soft": weights["soft"]}.items():
        fit = tcpe_weighted_rigid_fit(points, X, marker_weights(w, res.triangles, n_markers))
        assert fit["valid"].all()
        out[name] = {"q": fit["q"], "t": fit["t"]}
    return out


# --------------------------------------------------------------------------- rigid: exact


def test_every_estimate_is_exact_on_a_rigid_cluster():
    rng = np.random.default_rng(20)
    X = random_cluster(rng, 7)
    rotations = Rotation.random(40, random_state=rng)
    translation = rng.uniform(-500, 500, size=(40, 3))
    points = rigid_points(X, rotations, translation)
    q_true = scalar_first(rotations)
    for name, est in all_estimates(points, X).items():
        assert angle_error_deg(est["q"], q_true).max() < 1e-9, name
        t_error = est["t"] - translation
        assert np.abs(t_error).max() < 1e-9 * 1000, name  # mm, on lab coordinates of 1 m


def test_translation_measure_vanishes_on_a_rigid_cluster():
    rng = np.random.default_rng(21)
    X = random_cluster(rng, 6)
    rotations = Rotation.random(10, random_state=rng)
    points = rigid_points(X, rotations, rng.uniform(-500, 500, size=(10, 3)))
    res = analyse_cluster(points, X, AXIS)
    q, valid = tcpe_quaternions(points, X, res.triangles)
    out = tcpe_translations(points, X, res.triangles, q, valid)
    assert np.nanmax(out["dt_norm"]) < 1e-9
    # every TCPE puts the centroid where the motion does
    centroid = X.mean(0)
    expected = rotations.apply(centroid) + (points[:, 0] - rotations.apply(X[0]))
    assert np.abs(out["p"] - expected[:, None]).max() < 1e-9


def test_joint_choice_is_exact_on_rigid_segments():
    rng = np.random.default_rng(22)
    n = 30
    thigh_X, shank_X = random_cluster(rng, 5), random_cluster(rng, 5)
    knee_thigh, knee_shank = thigh_X.mean(0) + [0, 0, -200], shank_X.mean(0) + [0, 0, 150]
    R_t, T_t = bone_motion(n)
    R_s = Rotation.random(n, random_state=rng)
    T_s = R_t.apply(knee_thigh) + T_t - R_s.apply(knee_shank)  # the knees meet
    thigh, shank = rigid_points(thigh_X, R_t, T_t), rigid_points(shank_X, R_s, T_s)
    est_t, est_s = all_estimates(thigh, thigh_X), all_estimates(shank, shank_X)
    names = list(est_t)
    out = joint_consistent_poses(
        np.stack([est_t[m]["q"] for m in names], 1),
        np.stack([est_t[m]["t"] for m in names], 1),
        knee_thigh,
        np.stack([est_s[m]["q"] for m in names], 1),
        np.stack([est_s[m]["t"] for m in names], 1),
        knee_shank,
    )
    assert out["gap"].max() < 1e-9
    assert angle_error_deg(out["q_proximal"], scalar_first(R_t)).max() < 1e-9
    assert angle_error_deg(out["q_distal"], scalar_first(R_s)).max() < 1e-9
    assert np.abs(out["t_proximal"] - T_t).max() < 1e-6
    assert np.abs(out["t_distal"] - T_s).max() < 1e-6


# --------------------------------------------------------------------------- the paper's weights


def test_weighted_karcher_with_equal_weights_is_the_mean_bit_for_bit():
    rng = np.random.default_rng(23)
    q = quat_exp(0.3 * rng.normal(size=(12, 9, 3)))  # spread sets, as TCPEs are
    mask = rng.random((12, 9)) < 0.6
    mask[:, 0] = True
    expected, ok = karcher_mean_quat(q, mask)
    got, got_ok = karcher_mean_weighted(q, mask.astype(float))
    assert np.array_equal(got, expected) and np.array_equal(got_ok, ok)
    got_3, _ = karcher_mean_weighted(q, 3.0 * mask)  # any constant: 3 / (3 n) may round apart
    assert np.abs(got_3 - expected).max() <= 2e-16


def test_soft_mean_with_the_groups_membership_is_the_papers_average():
    rng = np.random.default_rng(24)
    X = random_cluster(rng, 7)
    R, T = bone_motion(60)
    points = rigid_points(X, R, T) + rng.normal(scale=1.5, size=(60, 7, 3))  # every TCPE strained
    res = analyse_cluster(points, X, AXIS)
    q, _ = tcpe_quaternions(points, X, res.triangles)
    for group in ("combined", "E", "dphi"):
        members = getattr(res, f"in_{group}")
        q_avg, converged = tcpe_soft_mean(q, members.astype(float))
        assert converged.all()
        # the engine averages the four groups in one batch, so its power iteration may take
        # a step more or less: equal to rounding
        assert np.abs(q_avg - res.quaternions[group]).max() <= 1e-15, group
    q_all, _ = tcpe_soft_mean(q, res.valid.astype(float))
    assert np.abs(q_all - res.quaternions["all"]).max() <= 1e-15


def test_weighted_fit_and_translation_with_equal_weights_are_the_papers():
    rng = np.random.default_rng(25)
    X = random_cluster(rng, 7)
    R, T = bone_motion(50)
    points = rigid_points(X, R, T) + rng.normal(scale=2.0, size=(50, 7, 3))
    points[5:9, 2] = np.nan  # a gap: the fits take the visible markers
    res = analyse_cluster(points, X, AXIS)
    fit = tcpe_weighted_rigid_fit(points, X, np.ones(7))
    assert np.abs(fit["q"] - res.quaternions["RB"]).max() < 1e-12
    assert np.abs(fit["t"] - res.translations["RB"]).max() < 1e-9
    used = group_vertices(res.in_combined.T, res.triangles, 7)
    t = weighted_translation(points, X, res.quaternions["combined"], used.astype(float))
    assert np.abs(t - res.translations["combined"]).max() < 1e-9


# --------------------------------------------------------------------------- one marker deforms


def deforming_cluster(n_frames: int = 240, amplitude: float = 12.0):
    """Seven markers on a bone in gait-like motion; marker 6 slides over it by up to
    ``amplitude`` mm (the skin), the others are fixed to it."""
    rng = np.random.default_rng(26)
    X = random_cluster(rng, 7, size=45.0)
    R, T = bone_motion(n_frames)
    s = np.linspace(0, 2 * np.pi, n_frames)
    slide = amplitude * np.stack([np.sin(s), 0.6 * (1 - np.cos(s)), 0.4 * np.sin(2 * s)], 1)
    local = np.broadcast_to(X, (n_frames, 7, 3)).copy()
    local[:, 6] += slide
    points = np.einsum("fij,fmj->fmi", R.as_matrix(), local) + T[:, None]
    return points, X, R, T


def test_each_new_estimate_beats_the_rigid_fit_where_one_marker_deforms():
    points, X, R, _ = deforming_cluster()
    q_true = scalar_first(R)
    errors = {m: rms(angle_error_deg(e["q"], q_true)) for m, e in all_estimates(points, X).items()}
    assert errors["RB"] > 1.0  # the artefact is seen: degrees, not rounding
    for name, error in errors.items():
        if name != "RB":
            assert error < 0.5 * errors["RB"], (name, errors)


def test_the_translation_measure_tells_the_deformed_marker():
    points, X, _, _ = deforming_cluster()
    res = analyse_cluster(points, X, AXIS)
    q, _ = tcpe_quaternions(points, X, res.triangles)
    N_t = tcpe_translations(points, X, res.triangles, q, np.isfinite(res.N_E))["N_t"]
    has_6 = (res.triangles == 6).any(1)
    moving = np.nanmax(res.E_norm, axis=1) > 1e-6  # frames where the marker has slid
    assert np.nanmax(N_t[moving][:, ~has_6]) < 1e-6
    assert np.nanmin(N_t[moving][:, has_6]) > 0.0


def test_joint_consistency_picks_the_estimate_that_agrees_at_the_knee():
    points, X, R_t, T_t = deforming_cluster()
    n = len(points)
    knee_thigh = X.mean(0) + [0.0, 0.0, -220.0]
    rng = np.random.default_rng(27)
    shank_X = random_cluster(rng, 5)
    knee_shank = shank_X.mean(0) + [0.0, 0.0, 180.0]
    R_s = Rotation.from_euler("y", np.linspace(0, -50, n)[:, None], degrees=True) * R_t
    T_s = R_t.apply(knee_thigh) + T_t - R_s.apply(knee_shank)
    shank = rigid_points(shank_X, R_s, T_s)
    thigh_est = all_estimates(points, X)
    shank_res = analyse_cluster(shank, shank_X, AXIS)
    candidates = ["RB", "soft"]  # RB first: it is kept where the two agree as well
    out = joint_consistent_poses(
        np.stack([thigh_est[m]["q"] for m in candidates], 1),
        np.stack([thigh_est[m]["t"] for m in candidates], 1),
        knee_thigh,
        shank_res.quaternions["RB"][:, None],
        shank_res.translations["RB"][:, None],
        knee_shank,
    )
    rb_error = rms(angle_error_deg(thigh_est["RB"]["q"], scalar_first(R_t)))
    chosen_error = rms(angle_error_deg(out["q_proximal"], scalar_first(R_t)))
    assert chosen_error < 0.5 * rb_error
    assert (out["proximal"] == 1).mean() > 0.9
    # where RB's knee is off, RB is not chosen; the gap is the chosen pair's
    rb_knee = rotate(thigh_est["RB"]["q"], knee_thigh) + thigh_est["RB"]["t"]
    true_knee = R_t.apply(knee_thigh) + T_t
    off = np.linalg.norm(rb_knee - true_knee, axis=-1) > 1.0
    assert off.any() and (out["proximal"][off] == 1).all()
    assert np.all(out["gap"] <= np.linalg.norm(rb_knee - true_knee, axis=-1) + 1e-9)


def test_joint_tolerance_keeps_the_first_candidate_unless_another_is_clearly_better():
    identity = np.array([1.0, 0, 0, 0])
    q = np.broadcast_to(identity, (3, 2, 4))
    t = np.array([[[1.0, 0, 0], [0, 0, 0]], [[5.0, 0, 0], [0, 0, 0]], [[np.nan] * 3, [0, 0, 0]]])
    zeros = np.zeros((3, 1, 3))
    out = joint_consistent_poses(q, t, [0.0, 0, 0], q[:, :1], zeros, [0.0, 0, 0], tolerance=2.0)
    assert out["proximal"].tolist() == [0, 1, 1]  # within 2 mm: kept; 5 mm off or none: not
    assert out["gap"].tolist() == [1.0, 0.0, 0.0]
    none = joint_consistent_poses(
        q[:, :1], t[:, :1] * np.nan, [0, 0, 0], q[:, :1], zeros, [0, 0, 0]
    )
    assert none["proximal"].tolist() == [-1] * 3 and np.isnan(none["q_proximal"]).all()


# --------------------------------------------------------------------------- batched = per frame


def test_batched_equals_frame_by_frame():
    points, X, _, _ = deforming_cluster(n_frames=24)
    points[3:6, 1] = np.nan
    res = analyse_cluster(points, X, AXIS)
    q, _ = tcpe_quaternions(points, X, res.triangles)
    part = np.isfinite(res.N_E)
    w = soft_weights(res.N_combined)
    mw = marker_weights(w, res.triangles, 7)
    batched = {
        "translations": tcpe_translations(points, X, res.triangles, q, part)["dt_norm"],
        "soft": tcpe_soft_mean(q, w)[0],
        "median": tcpe_geodesic_median(q, w)[0],
        "wRB": tcpe_weighted_rigid_fit(points, X, mw)["q"],
        "t": weighted_translation(points, X, res.quaternions["combined"], mw),
        "weights": w,
    }
    for f in range(len(points)):
        one = slice(f, f + 1)
        single = {
            "translations": tcpe_translations(points[one], X, res.triangles, q[one], part[one])[
                "dt_norm"
            ],
            "soft": tcpe_soft_mean(q[one], w[one])[0],
            "median": tcpe_geodesic_median(q[one], w[one])[0],
            "wRB": tcpe_weighted_rigid_fit(points[one], X, mw[one])["q"],
            "t": weighted_translation(points[one], X, res.quaternions["combined"][one], mw[one]),
            "weights": soft_weights(res.N_combined[one]),
        }
        for name, value in single.items():
            np.testing.assert_allclose(value, batched[name][one], rtol=0, atol=1e-12, err_msg=name)


def test_translation_measure_is_the_mean_distance_to_every_other_tcpe():
    """||dt||_I = sum_J |p_I - p_J| / (N_tri - 1) over the valid TCPEs, pair by pair, with
    markers missing, and on 9 markers (84 TCPEs: more than one block of 64 rows)."""
    rng = np.random.default_rng(29)
    for X in (deforming_cluster(n_frames=1)[1], random_cluster(rng, 9)):
        R, T = bone_motion(12)
        points = rigid_points(X, R, T) + rng.normal(scale=2.0, size=(12, len(X), 3))
        points[2:4, 1] = np.nan
        triangles = analyse_cluster(points[:1], X, AXIS).triangles
        q, valid = tcpe_quaternions(points, X, triangles)
        out = tcpe_translations(points, X, triangles, q, valid)
        for f in range(len(points)):
            ok = valid[f]
            p = out["p"][f, ok]
            pairwise = np.linalg.norm(p[:, None] - p[None], axis=-1).sum(1) / (ok.sum() - 1)
            np.testing.assert_allclose(out["dt_norm"][f, ok], pairwise, rtol=1e-9, atol=1e-9)
            assert np.isnan(out["dt_norm"][f, ~ok]).all() and np.isnan(out["p"][f, ~ok]).all()


def test_blocks_do_not_change_the_joint_choice():
    points, X, _, _ = deforming_cluster(n_frames=30)
    res = analyse_cluster(points, X, AXIS)
    q, _ = tcpe_quaternions(points, X, res.triangles)
    cand_q, cand_t = q[:, :6], rng_translations(points, X, res.triangles[:6], q[:, :6])
    args = (cand_q, cand_t, [0.0, 0, -200], cand_q[:, ::-1], cand_t[:, ::-1], [0.0, 0, -200])
    a = joint_consistent_poses(*args)
    b = joint_consistent_poses(*args, block_elements=1)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)


def rng_translations(points, X, triangles, q):
    """Each TCPE's own translation t_I = c_I(x) - R_I c_I(X): (n_frames, n, 3)."""
    return points[:, triangles].mean(2) - rotate(q, X[triangles].mean(1))


def test_joint_choice_equals_a_search_over_every_pair_frame_by_frame():
    rng = np.random.default_rng(28)
    n, k_p, k_d = 15, 4, 3
    q_p = scalar_first(Rotation.random(n * k_p, random_state=rng)).reshape(n, k_p, 4)
    q_d = scalar_first(Rotation.random(n * k_d, random_state=rng)).reshape(n, k_d, 4)
    t_p, t_d = rng.normal(size=(n, k_p, 3)) * 5, rng.normal(size=(n, k_d, 3)) * 5
    t_p[2, 1] = np.nan
    L_p, L_d = rng.normal(size=(2, 3)) * 10, rng.normal(size=(2, 3)) * 10
    out = joint_consistent_poses(q_p, t_p, L_p, q_d, t_d, L_d)
    for f in range(n):
        best = (np.inf, -1, -1)
        for a in range(k_p):
            for b in range(k_d):
                P = Rotation.from_quat(q_p[f, a, [1, 2, 3, 0]]).apply(L_p) + t_p[f, a]
                D = Rotation.from_quat(q_d[f, b, [1, 2, 3, 0]]).apply(L_d) + t_d[f, b]
                g = np.sqrt(np.mean(np.sum((P - D) ** 2, -1)))
                if g < best[0]:
                    best = (g, a, b)
        assert (out["proximal"][f], out["distal"][f]) == best[1:]
        assert out["gap"][f] == pytest.approx(best[0], abs=1e-9)


# --------------------------------------------------------------------------- properties


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), n_markers=st.integers(3, 9))
def test_weighted_fit_recovers_any_rigid_motion_with_any_weights(seed, n_markers):
    rng = np.random.default_rng(seed)
    X = random_cluster(rng, n_markers)
    rotations = Rotation.random(3, random_state=rng)
    translation = rng.uniform(-500, 500, size=(3, 3))
    points = rigid_points(X, rotations, translation)
    weights = rng.uniform(0.1, 5.0, size=(3, n_markers))
    fit = tcpe_weighted_rigid_fit(points, X, weights)
    assert fit["valid"].all()
    assert angle_error_deg(fit["q"], scalar_first(rotations)).max() < 1e-9
    assert np.abs(fit["t"] - translation).max() < 1e-8


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1), scale=st.floats(0.01, 100.0))
def test_weighted_mean_ignores_the_weights_scale_and_the_members_order(seed, scale):
    rng = np.random.default_rng(seed)
    q = quat_exp(0.4 * rng.normal(size=(5, 8, 3)))
    w = rng.uniform(0.0, 1.0, size=(5, 8))
    expected, _ = karcher_mean_weighted(q, w)
    order = rng.permutation(8)
    for q_avg in (
        karcher_mean_weighted(q, scale * w)[0],
        karcher_mean_weighted(q[:, order], w[:, order])[0],
    ):
        assert np.abs(np.abs((q_avg * expected).sum(-1)) - 1).max() < 1e-12
    median, _ = tcpe_geodesic_median(q, w)
    scaled, _ = tcpe_geodesic_median(q, scale * w)
    assert angle_error_deg(scaled, median).max() < 1e-6


@PROPERTY
@given(seed=st.integers(0, 2**32 - 1))
def test_translation_measure_does_not_depend_on_the_lab_origin(seed):
    rng = np.random.default_rng(seed)
    points, X, _, _ = deforming_cluster(n_frames=8)
    triangles = np.array([[0, 1, 2], [0, 1, 6], [2, 3, 6], [3, 4, 5]])
    q, valid = tcpe_quaternions(points, X, triangles)
    a, b = rng.uniform(-1000, 1000, size=(2, 3))
    here = tcpe_translations(points, X, triangles, q, valid)
    there = tcpe_translations(points + b, X + a, triangles, q, valid)
    np.testing.assert_allclose(there["dt_norm"], here["dt_norm"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(there["p"], here["p"] + b, rtol=0, atol=1e-9)


@PROPERTY
@given(
    N=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=12),
    threshold=st.floats(0.01, 1.0),
    kind=st.sampled_from(["gaussian", "tukey"]),
)
def test_soft_weights_fall_with_N_and_keep_the_smallest(N, threshold, kind):
    N = np.array(N)[None]
    N = (N - N.min()) / (np.ptp(N) or 1.0)  # eq. 17: the smallest is 0
    w = soft_weights(N, threshold, kind=kind)
    order = np.argsort(N[0], kind="stable")
    assert np.all(np.diff(w[0, order]) <= 0)  # falls with N
    assert w.max() == 1.0 and np.all((w >= 0) & (w <= 1))
    # the three smallest weigh at least what a TCPE at the threshold weighs
    floor = np.exp(-1.0) if kind == "gaussian" else 0.5625
    assert np.all(w[0, order[:3]] >= floor - 1e-12)


# --------------------------------------------------------------------------- refused


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="threshold must be above 0"):
        soft_weights(np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="kind must be one of gaussian, tukey"):
        soft_weights(np.zeros((1, 3)), kind="huber")
    with pytest.raises(ValueError, match="min_group must be at least 1"):
        soft_weights(np.zeros((1, 3)), min_group=0)
    with pytest.raises(ValueError, match="weights must be >= 0"):
        karcher_mean_weighted(np.array([[1.0, 0, 0, 0]]), np.array([-1.0]))
    X = np.eye(3) * 50
    with pytest.raises(ValueError, match="marker weights must be >= 0"):
        tcpe_weighted_rigid_fit(X[None], X, [1.0, -1.0, 1.0])
    q, t = np.ones((2, 1, 4)) / 2, np.zeros((2, 1, 3))
    with pytest.raises(ValueError, match="landmarks must be"):
        joint_consistent_poses(q, t, np.zeros((2, 3)), q, t, np.zeros(3))
    with pytest.raises(ValueError, match="distal candidates must be"):
        joint_consistent_poses(q, t, np.zeros(3), q[:1], t[:1], np.zeros(3))
    with pytest.raises(ValueError, match="tolerance"):
        joint_consistent_poses(q, t, np.zeros(3), q, t, np.zeros(3), tolerance=-1.0)


def test_frames_without_weight_or_markers_have_no_estimate():
    X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    points = np.stack([X, X])
    fit = tcpe_weighted_rigid_fit(points, X, np.array([[1.0, 1, 1, 1], [1.0, 1, 0, 0]]))
    assert fit["valid"].tolist() == [True, False] and np.isnan(fit["q"][1]).all()
    q = np.broadcast_to([1.0, 0, 0, 0], (2, 4, 4))
    q_soft, converged = tcpe_soft_mean(q, np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0]]))
    assert np.isnan(q_soft[1]).all() and converged.all()
    q_med, _ = tcpe_geodesic_median(q, np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0]]))
    assert np.allclose(q_med[0], [1, 0, 0, 0]) and np.isnan(q_med[1]).all()


def test_the_engines_combined3_is_the_translation_measure_and_the_papers_filter_and_mean():
    points, X, _, _ = deforming_cluster(n_frames=40)
    points[5:9, 2] = np.nan
    result = analyse_cluster(points, X, AXIS)
    q, _ = tcpe_quaternions(points, X, result.triangles)
    measure = tcpe_translations(points, X, result.triangles, q, np.isfinite(result.N_E))
    np.testing.assert_allclose(result.dt_norm, measure["dt_norm"], rtol=0, atol=1e-9)
    moving = np.nanmax(measure["dt_norm"], axis=1) > 1e-6  # eq. 17 of rounding elsewhere
    assert moving.sum() > 30
    np.testing.assert_allclose(result.N_t[moving], measure["N_t"][moving], rtol=0, atol=1e-9)
    ours = all_estimates(points, X)["combined3"]
    group3 = select_group(
        ((result.N_E + result.N_dphi + result.N_t) / 3).T, np.isfinite(result.N_E).T, 0.1, 3
    ).T
    np.testing.assert_array_equal(result.in_combined3, group3)
    assert angle_error_deg(result.quaternions["combined3"], ours["q"]).max() < 1e-9
    np.testing.assert_allclose(result.translations["combined3"], ours["t"], rtol=0, atol=1e-9)
    assert result.group_size["combined3"].tolist() == group3.sum(1).tolist()


def test_the_engine_gives_the_new_estimates_beside_the_papers():
    """analyse_cluster's 'soft', 'wRB' and 'combined3' are these functions' estimates, exact on
    a rigid cluster, below RB where one marker deforms, and the paper's six are what they
    were."""
    from tcpe_cli.engine import EXTENDED, METHODS

    assert METHODS[-3:] == EXTENDED == ("soft", "wRB", "combined3")
    points, X, R, _ = deforming_cluster()
    q_true = scalar_first(R)
    result = analyse_cluster(points, X, [0.0, 0.0, 1.0])
    errors = {m: rms(angle_error_deg(result.quaternions[m], q_true)) for m in METHODS[1:]}
    assert errors["RB"] > 1.0
    for m in EXTENDED:
        assert errors[m] < 0.5 * errors["RB"], (m, errors)
    _, T = bone_motion(len(points))
    exact = analyse_cluster(rigid_points(X, R, T), X, [0.0, 0.0, 1.0])
    for m in EXTENDED:
        assert angle_error_deg(exact.quaternions[m], q_true).max() < 1e-9, m
        np.testing.assert_allclose(exact.translations[m], T, atol=1e-9)
