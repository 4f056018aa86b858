"""The least-squares estimates the TCPE method is compared with (sec. 2.4, eqs. 20-23).

Both fit the cluster markers that are visible in the frame and in the reference; their centroids
(eq. 20) are taken over that same subset, so a missing marker gives the fit of the cluster without
it. Nothing loops over frames; frames without enough markers are NaN, never an exception.
"""

from __future__ import annotations

import numpy as np

from .rotations import _det3, matrix_from_quat, nearest_rotation_quat

__all__ = [
    "COPLANAR_TOL",
    "COLLINEAR_TOL",
    "centred_moments",
    "symmetric_eigvals3",
    "homogeneous_deformation",
    "rigid_body",
]

#: HD needs the smallest eigenvalue of sum dX (x) dX above this share of the largest.
COPLANAR_TOL = 1e-9
#: RB needs the second singular value of the centred reference above this share of the first.
COLLINEAR_TOL = 1e-6


def centred_moments(points: np.ndarray, reference: np.ndarray):
    """Eq. 20 on the visible subset, and the two sums of eqs. 22-23.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) or (n_frames, n_markers, 3) ndarray, mm; NaN where missing.

    Returns
    -------
    A : (n_frames, 3, 3) sum_i dx_i (x) dX_i.
    B : (n_frames, 3, 3) sum_i dX_i (x) dX_i.
    n_visible : (n_frames,) int, markers finite in both the frame and the reference.
    """
    reference = np.broadcast_to(reference, points.shape)
    visible = np.isfinite(points).all(-1) & np.isfinite(reference).all(-1)
    w = visible.astype(np.float64)[..., None]
    n_visible = visible.sum(-1)
    x = np.where(visible[..., None], points, 0.0)
    X = np.where(visible[..., None], reference, 0.0)
    count = np.maximum(n_visible, 1)[:, None, None]
    dx = (x - x.sum(-2, keepdims=True) / count) * w  # eq. 20
    dX = (X - X.sum(-2, keepdims=True) / count) * w
    A = np.einsum("fni,fnj->fij", dx, dX)
    B = np.einsum("fni,fnj->fij", dX, dX)
    return A, B, n_visible


def symmetric_eigvals3(B: np.ndarray) -> np.ndarray:
    """Eigenvalues of symmetric (..., 3, 3) matrices, largest first, in closed form: (..., 3).

    The trigonometric solution of the characteristic cubic (Smith 1961).
    """
    q = np.trace(B, axis1=-2, axis2=-1) / 3
    p1 = B[..., 0, 1] ** 2 + B[..., 0, 2] ** 2 + B[..., 1, 2] ** 2
    p2 = (
        (B[..., 0, 0] - q) ** 2 + (B[..., 1, 1] - q) ** 2 + (B[..., 2, 2] - q) ** 2 + 2 * p1
    )
    p = np.sqrt(p2 / 6)
    with np.errstate(divide="ignore", invalid="ignore"):
        Bn = (B - q[..., None, None] * np.eye(3)) / p[..., None, None]
        r = np.clip(_det3(Bn) / 2, -1.0, 1.0)
    phi = np.arccos(np.where(p > 0, r, 1.0)) / 3
    l1 = q + 2 * p * np.cos(phi)
    l3 = q + 2 * p * np.cos(phi + 2 * np.pi / 3)
    l2 = 3 * q - l1 - l3
    return np.stack([l1, l2, l3], axis=-1)


def _inverse3(B: np.ndarray) -> np.ndarray:
    """Inverse of (..., 3, 3) matrices by cofactors (callers pass only well-conditioned ones)."""
    c = np.cross(B[..., 1, :], B[..., 2, :])
    det = (B[..., 0, :] * c).sum(-1)
    adj_t = np.stack([c, np.cross(B[..., 2, :], B[..., 0, :]), np.cross(B[..., 0, :], B[..., 1, :])], -2)
    return np.swapaxes(adj_t, -1, -2) / det[..., None, None]


def _rank2(A: np.ndarray) -> np.ndarray:
    """True where A's second singular value exceeds COLLINEAR_TOL times its first: the nearest
    rotation to A is then unique (the present markers are not collinear)."""
    eig = symmetric_eigvals3(np.swapaxes(A, -1, -2) @ A)
    return eig[..., 1] > COLLINEAR_TOL**2 * eig[..., 0]


def homogeneous_deformation(points: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """Homogeneous-deformation fit, eq. 22, with its rotation (eq. 8-10) and strain norm (eq. 14).

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.

    Returns
    -------
    dict with ``F`` (n_frames, 3, 3) F-bar, ``R`` (n_frames, 3, 3) R-bar, ``q`` (n_frames, 4),
    ``E_norm`` (n_frames,) ||E||_HD and ``valid`` (n_frames,) bool: at least 4 visible markers
    that are not coplanar in the reference nor collinear in the frame. The others are NaN where
    not valid.

    Notes
    -----
    R-bar is the polar rotation of F-bar; where det F-bar <= 0 (no proper polar rotation exists)
    it is the nearest proper rotation, U diag(1, 1, det(U V^T)) V^T.
    """
    A, B, n_visible = centred_moments(points, reference)
    eig = symmetric_eigvals3(B)
    valid = (n_visible >= 4) & (eig[..., 2] > COPLANAR_TOL * eig[..., 0]) & _rank2(A)
    B_safe = np.where(valid[:, None, None], B, np.eye(3))
    F = A @ _inverse3(B_safe)  # eq. 22
    C = np.swapaxes(F, -1, -2) @ F
    E = (C - np.eye(3)) / 2  # eq. 9
    E_norm = np.sqrt((E * E).sum((-2, -1)))  # eq. 14
    q = nearest_rotation_quat(np.where(valid[:, None, None], F, np.eye(3)))
    nan = np.nan
    return {
        "F": np.where(valid[:, None, None], F, nan),
        "R": np.where(valid[:, None, None], matrix_from_quat(q), nan),
        "q": np.where(valid[:, None], q, nan),
        "E_norm": np.where(valid, E_norm, nan),
        "valid": valid,
    }


def rigid_body(points: np.ndarray, reference: np.ndarray) -> dict[str, np.ndarray]:
    """Rigid-body least-squares fit, eq. 23: R-hat, the proper rotation nearest F-hat.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.

    Returns
    -------
    dict with ``R`` (n_frames, 3, 3), ``q`` (n_frames, 4) and ``valid`` (n_frames,) bool: at
    least 3 visible markers that are collinear neither in the reference nor in the frame (the
    rotation is then unique). R and q are NaN where not valid.
    """
    A, B, n_visible = centred_moments(points, reference)
    eig = symmetric_eigvals3(B)  # squared singular values of the centred reference
    valid = (n_visible >= 3) & (eig[..., 1] > COLLINEAR_TOL**2 * eig[..., 0]) & _rank2(A)
    q = nearest_rotation_quat(np.where(valid[:, None, None], A, np.eye(3)))  # eq. 23
    return {
        "R": np.where(valid[:, None, None], matrix_from_quat(q), np.nan),
        "q": np.where(valid[:, None], q, np.nan),
        "valid": valid,
    }
