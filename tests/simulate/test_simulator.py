"""The sample-data simulator: determinism, layout of the trial, rigid and soft markers, files."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from _shared import SAMPLE_DATA

from tcpe_cli.engine import analyse_cluster
from tcpe_cli.io import read_trial
from tcpe_cli.simulate import (
    LABELS,
    PendulumRig,
    sample_trial,
    simulate_trial,
    write_sample_data,
)
from tcpe_cli.trial import Trial

SAMPLE_FILES = [f"pendulum_trial{k}.c3d" for k in range(1, 5)] + ["pendulum_trial5.csv"]


def rod_angle(trial: Trial) -> np.ndarray:
    """(n_frames,) degrees, the angle of ROD1 -> ROD2 about AXIS1 -> AXIS2 from the first frame."""
    p = trial.points
    axis = p[0, 1] - p[0, 0]
    axis /= np.linalg.norm(axis)
    rod = p[:, 3] - p[:, 2]
    rod -= (rod @ axis)[:, None] * axis
    ref = rod[0]
    sin = np.cross(ref, rod) @ axis
    return np.degrees(np.arctan2(sin, rod @ ref))


def triangle_strains(trial: Trial) -> np.ndarray:
    """(n_frames, 35) ||E|| of every triangle of the soft markers (eqs. 5-9, 14), first frame as
    the reference; computed here, independently of the engine."""
    x = trial.points[:, 4:]
    X = x[0]
    out = []
    for i, j, k in itertools.combinations(range(x.shape[1]), 3):
        D1, D2 = X[j] - X[i], X[k] - X[i]
        D3 = np.cross(D1, D2)
        area = np.linalg.norm(D3)
        D3 /= area
        reciprocal = np.stack([np.cross(D2, D3) / area, np.cross(D3, D1) / area, D3])
        d1, d2 = x[:, j] - x[:, i], x[:, k] - x[:, i]
        d3 = np.cross(d1, d2)
        d3 /= np.linalg.norm(d3, axis=-1, keepdims=True)
        F = np.einsum("fai,aj->fij", np.stack([d1, d2, d3], axis=1), reciprocal)
        E = 0.5 * (np.swapaxes(F, -1, -2) @ F - np.eye(3))
        out.append(np.sqrt((E * E).sum(axis=(-1, -2))))
    return np.stack(out, axis=-1)


@pytest.fixture(scope="module")
def short_trial() -> Trial:
    return simulate_trial(7, n_cycles=1)


@pytest.fixture(scope="module")
def sample_trials() -> list[Trial]:
    return [sample_trial(k) for k in range(1, 6)]


def test_same_call_same_arrays():
    a = simulate_trial(11, n_cycles=1, n_gaps=2)
    b = simulate_trial(11, n_cycles=1, n_gaps=2)
    np.testing.assert_array_equal(a.points, b.points)  # NaN in the same places too
    assert a.labels == b.labels and a.rate == b.rate


def test_seeds_differ():
    a = simulate_trial(1, n_cycles=1)
    b = simulate_trial(2, n_cycles=1)
    assert a.n_frames != b.n_frames or not np.allclose(a.points, b.points)


def test_trial_layout(short_trial):
    assert short_trial.labels == LABELS
    assert LABELS[:4] == ("AXIS1", "AXIS2", "ROD1", "ROD2")
    assert LABELS[4:] == tuple(f"SOFT{k}" for k in range(1, 8))
    assert short_trial.points.shape == (short_trial.n_frames, 11, 3)
    assert short_trial.points.dtype == np.float64
    assert short_trial.rate == 120.0
    assert short_trial.first_frame == 1
    assert short_trial.units == "mm"
    assert not short_trial.missing.any()
    assert 2.0 < short_trial.n_frames / short_trial.rate < 6.0  # rest, lift, one cycle


def test_rate_is_honoured():
    trial = simulate_trial(3, n_cycles=1, rate=100.0)
    assert trial.rate == 100.0
    # the same motion at another frame rate lasts about as long
    assert abs(trial.n_frames / 100.0 - simulate_trial(3, n_cycles=1).n_frames / 120.0) < 0.1


def test_rigid_markers_are_rigid(short_trial):
    p = short_trial.points[:, :4]
    d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)[:, *np.triu_indices(4, 1)]
    spread = d - d.mean(axis=0)
    assert np.abs(spread).max() < 1.5  # noise only: 0.2 mm root-mean-square per marker
    assert spread.std() < 0.25


def test_without_noise_rigid_markers_are_exact():
    trial = simulate_trial(5, n_cycles=1, noise_mm=0.0)
    p = trial.points
    d = np.linalg.norm(p[:, :4, None] - p[:, None, :4], axis=-1)
    np.testing.assert_allclose(d, np.broadcast_to(d[0], d.shape), atol=1e-9)
    # markers 1-2 are on the axis: they do not move
    np.testing.assert_allclose(p[:, :2], np.broadcast_to(p[0, :2], p[:, :2].shape), atol=1e-9)
    # the axis is horizontal and about 150 mm long
    axis = p[0, 1] - p[0, 0]
    assert abs(axis[2]) < 1e-9 and abs(np.linalg.norm(axis) - 150.0) < 1e-9


def test_pendulum_swings_both_sides():
    trial = simulate_trial(4, n_cycles=2, amplitude=35.0, noise_mm=0.0)
    angle = rod_angle(trial)
    assert abs(angle[0]) < 1e-9  # the first frame: hanging at rest, the reference
    assert abs(angle.max() - 35.0) < 0.5  # lifted to the amplitude on the positive side
    assert -40.0 < angle.min() < -28.0  # the free side reaches about minus the amplitude
    assert angle[-1] < -25.0  # the trial ends at the free side's extreme


def test_starts_at_rest_in_equilibrium():
    p = simulate_trial(4, n_cycles=1, noise_mm=0.0).points
    # hanging still with the implant settled under gravity for the first 0.2 s at least
    np.testing.assert_array_equal(p[:24], np.broadcast_to(p[0], p[:24].shape))


def test_hand_pushes_on_the_positive_side_only():
    rig = PendulumRig()
    trial = simulate_trial(9, n_cycles=2, noise_mm=0.0, rig=rig)
    theta = np.radians(rod_angle(trial))
    dt = 1.0 / trial.rate
    omega = np.gradient(theta, dt)
    alpha = np.gradient(omega, dt)
    hand = alpha + 9810.0 / rig.equivalent_length * np.sin(theta) + rig.damping * omega
    frames = np.arange(trial.n_frames)
    swinging = (frames > np.argmax(theta < 0)) & (frames < trial.n_frames - 2)  # after release
    assert np.abs(hand[swinging & (theta < 0)]).max() < 0.5  # rad/s^2: free on the negative side
    assert hand[swinging & (theta > 0)].min() < -15.0  # stopped and pushed back on the positive
    assert (hand[swinging] < -10.0).any() and theta[swinging & (hand < -10.0)].min() > 0


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_cycles"):
        simulate_trial(1, n_cycles=0)
    with pytest.raises(ValueError, match="rate"):
        simulate_trial(1, rate=-120.0)


def test_soft_markers_deform(short_trial):
    E = triangle_strains(short_trial)
    assert E[0].max() < 1e-12
    assert E.max() > 0.3  # the push deforms the implant
    # some triangles stay nearly rigid while others deform a lot
    assert E.max(axis=0).min() < 0.1


def test_artefact_grows_with_height():
    rig = PendulumRig()
    trial = simulate_trial(6, n_cycles=1, noise_mm=0.0, rig=rig)
    p = trial.points
    # each soft marker's position in the rod's frame: undo the pendulum's motion (Kabsch on 1-4)
    X = p[0, :4]
    x = p[:, :4]
    H = np.einsum("fni,nj->fij", x - x.mean(axis=1, keepdims=True), X - X.mean(axis=0))
    U, _, Vt = np.linalg.svd(H)
    U[:, :, -1] *= np.sign(np.linalg.det(U @ Vt))[:, None]  # markers 1-4 are coplanar: det +1
    R = U @ Vt
    soft = np.einsum("fji,fnj->fni", R, p[:, 4:] - x.mean(axis=1, keepdims=True)) + X.mean(axis=0)
    largest = np.linalg.norm(soft - p[0, 4:], axis=-1).max(axis=0)  # (7,) mm
    heights = rig.heights()
    assert largest[np.argmax(heights)] > 10 * largest[np.argmin(heights)]
    assert largest[np.argmax(heights)] > 10.0  # mm: the top of the implant swings
    assert largest[np.argmin(heights)] < 3.0  # near the base it follows the rod
    assert np.corrcoef(heights, np.log(largest))[0, 1] > 0.8


def test_gaps_are_short_and_on_soft_markers():
    trial = simulate_trial(8, n_cycles=1, n_gaps=3)
    missing = trial.missing
    assert missing.any()
    assert not missing[:, :4].any()
    assert not missing[0].any()  # the reference frame is complete
    for m in range(4, 11):
        runs = np.diff(np.concatenate([[0], missing[:, m].astype(int), [0]]))
        lengths = np.flatnonzero(runs == -1) - np.flatnonzero(runs == 1)
        assert np.all(lengths <= 16)  # 3-8 frames each, two may touch
    assert np.isnan(trial.points[missing]).all()


@pytest.mark.slow
def test_tcpe_beats_least_squares_on_sample_trials(sample_trials):
    errors: dict[str, list[np.ndarray]] = {}
    for trial in sample_trials:
        p = trial.points
        res = analyse_cluster(
            p[:, 4:], p[0, 4:], p[0, 1] - p[0, 0], true_points=p[:, :4], true_reference=p[0, :4]
        )
        for m in ("all", "combined", "E", "dphi", "HD", "RB"):
            errors.setdefault(m, []).append(res.angles[m] - res.angles["true"])
    rmse = {m: np.sqrt(np.nanmean(np.concatenate(e) ** 2)) for m, e in errors.items()}
    assert rmse["combined"] < 0.9 * rmse["all"], rmse
    for m in ("combined", "E", "dphi"):
        assert rmse[m] < 0.9 * min(rmse["HD"], rmse["RB"]), rmse


@pytest.mark.slow
def test_written_files_read_back(tmp_path, sample_trials):
    paths = write_sample_data(tmp_path)
    assert [p.name for p in paths] == SAMPLE_FILES
    for path, trial in zip(paths, sample_trials):
        assert path.stat().st_size < 1_000_000
        back = read_trial(path)
        assert back.labels == trial.labels
        assert back.rate == trial.rate
        assert back.first_frame == trial.first_frame
        np.testing.assert_array_equal(back.missing, trial.missing)
        atol = 1e-3 if path.suffix == ".c3d" else 1e-6  # float32 in C3D, 6 decimals in CSV, mm
        np.testing.assert_allclose(back.points, trial.points, rtol=0, atol=atol)


@pytest.mark.slow
@pytest.mark.parametrize("k", range(1, 6))
def test_shipped_sample_data_is_the_simulators(k, sample_trials):
    back = read_trial(SAMPLE_DATA / SAMPLE_FILES[k - 1])
    trial = sample_trials[k - 1]
    assert back.labels == trial.labels and back.n_frames == trial.n_frames
    np.testing.assert_allclose(back.points, trial.points, rtol=0, atol=2e-3)
