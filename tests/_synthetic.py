"""Synthetic marker data with a known underlying motion, for the engine's and the pipeline's
tests: soft-tissue clusters over a rotating rigid segment (``make_soft_tissue_trial``) and a
swinging rod with rigid and soft markers (``pendulum``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from tcpe_cli.trial import Trial


@dataclass(frozen=True)
class SoftTissueTrial:
    """A synthetic recording.

    points : (n_frames, n_markers, 3) ndarray, mm, NaN = missing
    reference : (n_markers, 3) ndarray, mm
    axis : (3,) unit vector, the main axis of the underlying rotation
    true_points : (n_frames, n_true, 3) ndarray, mm, rigid markers (small noise, gaps)
    true_reference : (n_true, 3) ndarray, mm
    rotations : (n_frames, 3, 3) ndarray, the underlying (bone) rotation applied
    """

    points: np.ndarray
    reference: np.ndarray
    axis: np.ndarray
    true_points: np.ndarray
    true_reference: np.ndarray
    rotations: np.ndarray


def random_cluster(rng: np.random.Generator, n_markers: int, size: float = 50.0) -> np.ndarray:
    """n markers spread in 3D (anisotropic blob, mm) with no near-degenerate triangle."""
    while True:
        X = rng.normal(size=(n_markers, 3)) * size * np.array([1.0, 0.8, 0.5])
        X = X + rng.uniform(-500, 500, size=3)
        ok = True
        for i in range(n_markers):
            for j in range(i + 1, n_markers):
                for k in range(j + 1, n_markers):
                    d1, d2 = X[j] - X[i], X[k] - X[i]
                    area2 = np.linalg.norm(np.cross(d1, d2))
                    ok &= area2 > 0.05 * (d1 @ d1 + d2 @ d2 + (d2 - d1) @ (d2 - d1))
        if ok:
            return X


def smooth_series(rng: np.random.Generator, t: np.ndarray, n: int, amplitude, n_terms=3):
    """n smooth random signals over t (sum of sinusoids), shape (len(t), n)."""
    out = np.zeros((len(t), n))
    for _ in range(n_terms):
        freq = rng.uniform(0.2, 1.5, size=n)
        phase = rng.uniform(0, 2 * np.pi, size=n)
        out += rng.uniform(0.3, 1.0, size=n) * np.sin(2 * np.pi * freq * t[:, None] + phase)
    return out / n_terms * np.asarray(amplitude)


def make_soft_tissue_trial(
    rng: np.random.Generator,
    n_markers: int,
    n_frames: int,
    *,
    axis: np.ndarray | None = None,
    max_angle: float = 170.0,
    deformation: float = 0.08,
    noise: float = 0.2,
    gap_fraction: float = 0.1,
    sparse_frames: bool = True,
    n_true: int = 4,
) -> SoftTissueTrial:
    """A cluster on soft tissue over a rigid segment that rotates smoothly about ``axis``.

    Each marker i moves as x_i = c + T(t) + R(t) (X_i - c + u_i(t)) + noise, where R(t) is a
    smooth rotation mainly about ``axis`` (up to ``max_angle`` degrees, with off-axis
    wobble), T(t) a smooth translation and u_i(t) a smooth displacement of its own
    (inhomogeneous: about half the markers are "soft" and move ``deformation`` x the cluster
    size, the others a tenth of that). Gaps: random runs of NaN, and, when ``sparse_frames``,
    frames that keep only 4, 3, 2 or 1 markers (fewer than 3 valid TCPEs, HD or RB
    undefined). Rigid true markers follow R(t) with 0.02 mm noise and gaps of their own.
    """
    t = np.arange(n_frames) / 100.0
    if axis is None:
        axis = rng.normal(size=3)
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)

    X = random_cluster(rng, n_markers)
    centre = X.mean(axis=0)
    size = np.sqrt(((X - centre) ** 2).sum(axis=1).mean())

    omega = 2 * np.pi * rng.uniform(0.3, 0.8)
    angle = np.deg2rad(max_angle) * np.sin(omega * t + rng.uniform(0, 6))
    wobble = smooth_series(rng, t, 3, np.deg2rad(15.0))
    rotations = Rotation.from_rotvec(angle[:, None] * axis + wobble).as_matrix()
    rotations[0] = np.eye(3)  # the reference frame is frame 0 of the underlying motion
    translation = smooth_series(rng, t, 3, 40.0)

    soft = rng.random(n_markers) < 0.5
    amp = np.where(soft, deformation, 0.1 * deformation) * size
    u = np.stack([smooth_series(rng, t, 3, amp[i]) for i in range(n_markers)], axis=1)
    local = X - centre + u
    points = centre + translation[:, None, :] + np.einsum("fij,fnj->fni", rotations, local)
    points += rng.normal(scale=noise, size=points.shape)

    Y = random_cluster(rng, n_true, size=80.0)
    Yc = Y.mean(axis=0)
    true_points = Yc + translation[:, None, :] + np.einsum("fij,nj->fni", rotations, Y - Yc)
    true_points += rng.normal(scale=0.02, size=true_points.shape)

    _punch_gaps(rng, points, gap_fraction)
    _punch_gaps(rng, true_points, 0.5 * gap_fraction)
    if sparse_frames:
        for keep in (4, 3, 2, 1):
            for f in rng.choice(n_frames, size=max(1, n_frames // 40), replace=False):
                hide = rng.permutation(n_markers)[: max(0, n_markers - keep)]
                points[f, hide] = np.nan
        for f in rng.choice(n_frames, size=max(1, n_frames // 50), replace=False):
            true_points[f, rng.permutation(n_true)[: n_true - 2]] = np.nan
    return SoftTissueTrial(points, X, axis, true_points, Y, rotations)


def _punch_gaps(rng: np.random.Generator, points: np.ndarray, fraction: float) -> None:
    """Random runs of missing frames per marker, about ``fraction`` of all samples."""
    n_frames, n_markers, _ = points.shape
    for m in range(n_markers):
        n_runs = rng.poisson(fraction * n_frames / 8)
        for _ in range(n_runs):
            start = rng.integers(0, n_frames)
            points[start : start + rng.integers(1, 16), m] = np.nan


def pendulum(n_frames=240, n_soft=6, seed=0, wobble=8.0, first_frame=10):
    """A rigid rod swinging about the lab X axis with markers 1-2 on the axis, 3-4 on the rod and
    soft markers whose artefact grows with their distance from the rod's end; returns the trial
    and the true angle, rad."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / 120.0
    theta = 0.6 * np.sin(2 * np.pi * 0.8 * t)
    rigid = np.array([[-80, 0, 0], [80, 0, 0], [0, 0, -200], [30, 0, -300.0]])
    soft = np.array([0, 0, -420.0]) + rng.normal(size=(n_soft, 3)) * 40
    c, s = np.cos(theta), np.sin(theta)
    Q = np.zeros((n_frames, 3, 3))
    Q[:, 0, 0] = 1
    Q[:, 1, 1], Q[:, 1, 2], Q[:, 2, 1], Q[:, 2, 2] = c, -s, s, c
    body = np.concatenate([rigid, soft])
    lag = np.zeros((n_frames, len(body), 3))
    reach = np.linalg.norm(soft - soft.mean(0), axis=1) / 40
    lag[:, 4:, 1] = wobble * reach * np.cos(2 * np.pi * 0.8 * t)[:, None]
    points = (
        np.einsum("fij,fnj->fni", Q, body + lag) + rng.normal(size=(n_frames, len(body), 3)) * 0.1
    )
    labels = ["AX1", "AX2", "ROD1", "ROD2"] + [f"S{k}" for k in range(1, n_soft + 1)]
    return Trial(labels, points, 120.0, first_frame=first_frame), theta
