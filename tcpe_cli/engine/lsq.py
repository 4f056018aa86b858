"""The least-squares estimates the TCPE method is compared with (sec. 2.4, eqs. 20-23).

Both fit the cluster markers that are visible in the frame and in the reference; their centroids
(eq. 20) are taken over that same subset, so a missing marker gives the fit of the cluster without
it. Nothing loops over frames; frames without enough markers are NaN, never an exception.

Inside, every 3x3 matrix is component first, ``(3, 3, n_frames)`` (see ``rotations``).
"""

from __future__ import annotations

import numpy as np

from .rotations import _last, det3_cf, matrix_from_quat_cf, nearest_rotation_quat_cf, psd_eigvals3_cf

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

_EYE = np.eye(3)[:, :, None]


def _markers_first(points: np.ndarray, reference: np.ndarray):
    """(n_frames, n_markers, 3) points and (n_markers, 3) or (n_frames, n_markers, 3) reference
    as (3, n_markers, n_frames) arrays."""
    x = np.ascontiguousarray(np.transpose(points, (2, 1, 0)))
    X = np.asarray(reference, dtype=np.float64)
    X = X.T[:, :, None] if X.ndim == 2 else np.transpose(X, (2, 1, 0))
    return x, np.broadcast_to(X, x.shape)


def _centred_moments_cf(x: np.ndarray, X: np.ndarray):
    """Eq. 20 on the visible subset, and the two sums of eqs. 22-23: x, X (3, n_markers, n)
    -> A, B (3, 3, n), n_visible (n,)."""
    visible = np.isfinite(x).all(0) & np.isfinite(X).all(0)  # (n_markers, n)
    n_visible = visible.sum(0)
    w = visible.astype(np.float64)
    count = np.maximum(n_visible, 1)
    x = np.where(visible, x, 0.0)
    X = np.where(visible, X, 0.0)
    dx = (x - x.sum(1, keepdims=True) / count) * w  # eq. 20
    dX = (X - X.sum(1, keepdims=True) / count) * w
    A = np.einsum("imn,jmn->ijn", dx, dX)
    B = np.einsum("imn,jmn->ijn", dX, dX)
    return A, B, n_visible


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
    A, B, n_visible = _centred_moments_cf(*_markers_first(points, reference))
    return _last(A, 2), _last(B, 2), n_visible


def symmetric_eigvals3(B: np.ndarray) -> np.ndarray:
    """Eigenvalues of symmetric positive semi-definite (..., 3, 3) matrices, largest first, in
    closed form: (..., 3). See ``rotations.psd_eigvals3_cf``."""
    return _last(psd_eigvals3_cf(np.ascontiguousarray(np.moveaxis(B, (-2, -1), (0, 1)))), 1)


def _transpose_times(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A^T B of (3, 3, n) matrices."""
    return np.einsum("kin,kjn->ijn", A, B)


def _inverse3_cf(B: np.ndarray) -> np.ndarray:
    """Inverse of (3, 3, n) matrices by cofactors (callers pass only well-conditioned ones)."""
    cof = np.empty_like(B)
    for i in range(3):
        for j in range(3):
            i1, i2, j1, j2 = (i + 1) % 3, (i + 2) % 3, (j + 1) % 3, (j + 2) % 3
            cof[j, i] = B[i1, j1] * B[i2, j2] - B[i1, j2] * B[i2, j1]  # the adjugate
    return cof / det3_cf(B)


def _rank2(A: np.ndarray) -> np.ndarray:
    """True where A's second singular value exceeds COLLINEAR_TOL times its first: the nearest
    rotation to A is then unique (the present markers are not collinear). A (3, 3, n)."""
    eig = psd_eigvals3_cf(_transpose_times(A, A))
    return eig[1] > COLLINEAR_TOL**2 * eig[0]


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
    A, B, n_visible = _centred_moments_cf(*_markers_first(points, reference))
    eig = psd_eigvals3_cf(B)
    valid = (n_visible >= 4) & (eig[2] > COPLANAR_TOL * eig[0]) & _rank2(A)
    F = np.einsum("ikn,kjn->ijn", A, _inverse3_cf(np.where(valid, B, _EYE)))  # eq. 22
    E = (_transpose_times(F, F) - _EYE) / 2  # eq. 9
    E_norm = np.sqrt((E * E).sum((0, 1)))  # eq. 14
    q = nearest_rotation_quat_cf(np.where(valid, F, _EYE))
    return {
        "F": _last(np.where(valid, F, np.nan), 2),
        "R": _last(np.where(valid, matrix_from_quat_cf(q), np.nan), 2),
        "q": np.where(valid, q, np.nan).T,
        "E_norm": np.where(valid, E_norm, np.nan),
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
    A, B, n_visible = _centred_moments_cf(*_markers_first(points, reference))
    eig = psd_eigvals3_cf(B)  # squared singular values of the centred reference
    valid = (n_visible >= 3) & (eig[1] > COLLINEAR_TOL**2 * eig[0]) & _rank2(A)
    q = nearest_rotation_quat_cf(np.where(valid, A, _EYE))  # eq. 23
    return {
        "R": _last(np.where(valid, matrix_from_quat_cf(q), np.nan), 2),
        "q": np.where(valid, q, np.nan).T,
        "valid": valid,
    }
