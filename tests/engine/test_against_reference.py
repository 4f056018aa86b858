"""The vectorised engine equals the plain per-frame reference implementation.

Every output of ``analyse_cluster`` is compared, frame by frame and TCPE by TCPE, with
``tests/reference_tcpe.py`` on synthetic soft-tissue data with gaps: per-TCPE strain norms,
angles, relative-rotation norms, the normalised measures N, group membership, the seven
method rotations and angles, the quaternions, E_HD and the counts. Angles agree to 1e-9 deg.
"""

from __future__ import annotations

import numpy as np
import pytest
import reference_tcpe as ref
from _synthetic import make_soft_tissue_trial

from tcpe_cli.engine import EngineSettings, analyse_cluster

ANGLE_TOL = 1e-9  # deg
NORM_TOL = 1e-9  # strain norms and the normalised measures N (dimensionless)
MATRIX_TOL = 1e-10  # rotation matrix entries and quaternion components

CASES = {
    # name: (n_markers, n_frames, seed, threshold, min_group, modify)
    "n4": (4, 240, 4, 0.1, 3, None),
    "n5": (5, 240, 5, 0.1, 3, None),
    "n7": (7, 160, 7, 0.1, 3, None),
    "n7-degenerate": (7, 100, 17, 0.1, 3, "degenerate"),
    "n6-settings": (6, 100, 6, 0.25, 4, None),
}


def _degenerate(trial):
    """Markers 0, 1, 2 collinear in the reference, marker 6 absent from the reference, and
    marker 5 on the segment 3-4 in some frames (TCPE 3-4-5 degenerate there)."""
    points = trial.points.copy()
    reference = trial.reference.copy()
    reference[2] = reference[0] + 0.4 * (reference[1] - reference[0])
    reference[6] = np.nan
    frames = np.arange(0, len(points), 7)
    points[frames, 5] = 0.5 * (points[frames, 3] + points[frames, 4])
    return points, reference


#: the cases whose reference run (per frame, in Python) takes longest: slow (make test runs them)
SLOW_CASES = {"n5", "n6-settings", "n7", "n7-degenerate"}


@pytest.fixture(
    scope="module",
    params=[pytest.param(c, marks=pytest.mark.slow) if c in SLOW_CASES else c for c in CASES],
)
def pair(request):
    """(name, settings, engine result, reference result, trial) for one case."""
    n, n_frames, seed, threshold, min_group, modify = CASES[request.param]
    trial = make_soft_tissue_trial(np.random.default_rng(seed), n, n_frames)
    points, reference = trial.points, trial.reference
    if modify == "degenerate":
        points, reference = _degenerate(trial)
    settings = EngineSettings(threshold=threshold, min_group=min_group)
    eng = analyse_cluster(
        points,
        reference,
        trial.axis,
        true_points=trial.true_points,
        true_reference=trial.true_reference,
        settings=settings,
    )
    expected = ref.reference_analyse(
        points,
        reference,
        trial.axis,
        true_points=trial.true_points,
        true_reference=trial.true_reference,
        threshold=threshold,
        min_group=min_group,
    )
    return request.param, settings, eng, expected, points


# --------------------------------------------------------------------------- helpers


def wrapped_deg(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def assert_close(actual, expected, tol, what, *, angle=False):
    """Same NaN pattern and |actual - expected| <= tol elsewhere, with where it fails."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, f"{what}: shape {actual.shape} != {expected.shape}"
    nan_a, nan_e = np.isnan(actual), np.isnan(expected)
    bad = np.argwhere(nan_a != nan_e)
    assert len(bad) == 0, (
        f"{what}: NaN in one but not the other at {bad[:5].tolist()} "
        f"(engine {actual[tuple(bad[0])]}, reference {expected[tuple(bad[0])]})"
    )
    diff = np.where(nan_e, 0.0, actual - np.where(nan_e, 0.0, expected))
    diff = np.abs(wrapped_deg(diff) if angle else diff)
    worst = np.unravel_index(np.argmax(diff), diff.shape) if diff.size else ()
    assert diff.size == 0 or diff[worst] <= tol, (
        f"{what}: max difference {diff[worst]:.3e} > {tol:.0e} at {list(worst)} "
        f"(engine {actual[worst]!r}, reference {expected[worst]!r})"
    )


# --------------------------------------------------------------------------- the data


def test_cases_cover_gaps_and_sparse_frames(pair):
    """The data exercise what the comparison is meant to cover."""
    name, settings, _, expected, points = pair
    missing = np.isnan(points).any(axis=2)
    assert missing.any(axis=1).sum() >= 10, "frames with missing markers"
    assert (expected.n_valid < settings.min_group).sum() >= 3, "frames with too few TCPEs"
    assert (expected.n_valid >= settings.min_group).sum() >= 0.6 * len(points)
    # the filter is not trivial: some frames have groups smaller than 'all'
    assert (expected.in_combined.sum(axis=1) < expected.valid.sum(axis=1)).sum() >= 10
    if name == "n4":
        # the exact tie N_combined = (1 + 0)/2 = (0 + 1)/2 at the cut of the fallback, which
        # the specification breaks by TCPE order (a stable sort)
        N = expected.N_combined
        third_fourth = [np.sort(N[f][expected.valid[f]])[2:4].tolist() for f in range(len(N))]
        assert third_fourth.count([0.5, 0.5]) >= 5
    if name == "n7-degenerate":
        assert not expected.valid[:, 0].any()  # TCPE 0-1-2, collinear in the reference
        assert not expected.valid[:, expected.triangles[:, 2] == 6].any()


# --------------------------------------------------------------------------- per TCPE


def test_triangles_and_validity(pair):
    _, _, eng, expected, _ = pair
    np.testing.assert_array_equal(eng.triangles, expected.triangles)
    np.testing.assert_array_equal(eng.valid, expected.valid)
    np.testing.assert_array_equal(eng.n_valid, expected.n_valid)


@pytest.mark.parametrize("key", ["E_norm", "N_E", "N_dphi", "N_combined"])
def test_per_tcpe_measures(pair, key):
    _, _, eng, expected, _ = pair
    assert_close(getattr(eng, key), getattr(expected, key), NORM_TOL, key)


@pytest.mark.parametrize("key", ["phi", "dphi_norm"])
def test_per_tcpe_angles(pair, key):
    _, _, eng, expected, _ = pair
    assert_close(getattr(eng, key), getattr(expected, key), ANGLE_TOL, key, angle=True)


@pytest.mark.parametrize("kind", ["E", "dphi", "combined"])
def test_group_membership(pair, kind):
    """Exactly the same TCPEs in every group; a difference is explained, not tolerated."""
    _, settings, eng, expected, _ = pair
    got = np.asarray(getattr(eng, f"in_{kind}"))
    want = getattr(expected, f"in_{kind}")
    if not np.array_equal(got, want):
        f, i = np.argwhere(got != want)[0]
        N = getattr(expected, f"N_{kind}")[f]
        pytest.fail(
            f"in_{kind} differs in frame {f}, TCPE {i}: engine {got[f, i]}, reference "
            f"{want[f, i]}; N = {N[i]!r} (threshold {settings.threshold}), passing "
            f"{int(np.sum(N <= settings.threshold))}, group sizes engine "
            f"{int(got[f].sum())} reference {int(want[f].sum())}"
        )


# --------------------------------------------------------------------------- estimates


@pytest.mark.parametrize("method", ref.METHODS)
def test_method_angles(pair, method):
    _, _, eng, expected, _ = pair
    assert_close(eng.angles[method], expected.angles[method], ANGLE_TOL, method, angle=True)


@pytest.mark.parametrize("method", ref.METHODS)
def test_method_rotations_and_quaternions(pair, method):
    _, _, eng, expected, _ = pair
    assert_close(eng.rotations[method], expected.rotations[method], MATRIX_TOL, method)
    q_eng = np.asarray(eng.quaternions[method])
    q_ref = expected.quaternions[method]
    # w = 0 leaves the sign open; align on the largest component there only
    flip = np.isclose(q_ref[:, 0], 0.0, atol=1e-12) & (np.sum(q_eng * q_ref, axis=1) < 0)
    q_eng = np.where(flip[:, None], -q_eng, q_eng)
    assert_close(q_eng, q_ref, MATRIX_TOL, f"quaternion {method}")


def test_homogeneous_strain(pair):
    _, _, eng, expected, _ = pair
    assert_close(eng.E_HD, expected.E_HD, NORM_TOL, "E_HD")


@pytest.mark.parametrize("key", ["group_size", "E_max", "dphi_max"])
@pytest.mark.parametrize("group", ref.GROUPS)
def test_group_summaries(pair, key, group):
    """Per frame: the size of each group and its largest ||E|| and ||dphi|| (deg)."""
    _, _, eng, expected, _ = pair
    tol = ANGLE_TOL if key == "dphi_max" else NORM_TOL
    assert_close(getattr(eng, key)[group], getattr(expected, key)[group], tol, f"{key}[{group}]")


def test_convergence_and_counts(pair):
    _, _, eng, expected, _ = pair
    assert np.asarray(expected.converged).all()
    np.testing.assert_array_equal(eng.converged, expected.converged)
    assert eng.counts == expected.counts
