"""The least-squares estimates the TCPE method is compared with (sec. 2.4, eqs. 20-23).

Both fit the cluster markers that are visible in the frame and in the reference; their centroids
(eq. 20) are taken over that same subset, so a missing marker gives the fit of the cluster without
it. Nothing loops over frames; frames without enough markers are NaN, never an exception.

Inside, every 3x3 matrix is component first, ``(3, 3, n_frames)`` (see ``rotations``).
"""

from __future__ import annotations

import numpy as np

from .rotations import (
    _last,
    det3_cf,
    gram_eigvals_cf,
    matrix_from_quat,
    nearest_rotation_quat_cf,
    psd_eigvals3_cf,
)

__all__ = [
    "COLLINEAR_TOL",
    "COPLANAR_TOL",
    "HD_CONDITIONING_LIMIT",
    "centred_moments",
    "cluster_fits",
    "homogeneous_deformation",
    "rigid_body",
    "symmetric_eigvals3",
]

#: HD needs the smallest eigenvalue of sum dX (x) dX above this share of the largest.
COPLANAR_TOL = 1e-9
#: Below this smallest/largest eigenvalue ratio of sum dX (x) dX the homogeneous fit exists but
#: is ill-conditioned: the cluster is nearly planar (its RMS extent across its plane is less than
#: a twentieth of that along its widest direction), and F-bar's part across the plane, so
#: ||E||_HD and HD's rotation, magnifies marker noise and soft-tissue motion. On 54 real and
#: simulated clusters (see the README), ||E||_HD was 7 to 840 times the median TCPE strain
#: (median 18) below it, 1.6 to 9 times (median 3.9) above it.
HD_CONDITIONING_LIMIT = 2.5e-3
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

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 20, 22 and 23. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    For a rigid motion x_i = Q X_i + t, A = Q B; a marker missing in the second frame leaves 3:

    >>> import numpy as np
    >>> from tcpe_cli.engine.lsq import centred_moments
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> points = np.stack([X @ Q.T + [100.0, 0, 0], X])
    >>> points[1, 3] = np.nan
    >>> A, B, n_visible = centred_moments(points, X)
    >>> n_visible.tolist(), np.allclose(A[0], Q @ B[0])
    ([4, 3], True)
    """
    A, B, n_visible = _centred_moments_cf(*_markers_first(points, reference))
    return _last(A, 2), _last(B, 2), n_visible


def symmetric_eigvals3(B: np.ndarray) -> np.ndarray:
    """Eigenvalues of symmetric positive semi-definite (..., 3, 3) matrices, largest first, in
    closed form: (..., 3). See ``rotations.psd_eigvals3_cf``.

    References
    ----------
    .. [1] O. K. Smith, "Eigenvalues of a symmetric 3 x 3 matrix", Commun. ACM 4(4), 168
           (1961). https://doi.org/10.1145/355578.366316

    Examples
    --------
    The small eigenvalues of a rank-one matrix v v^T come out as 0, not as rounding noise:

    >>> import numpy as np
    >>> from tcpe_cli.engine.lsq import symmetric_eigvals3
    >>> v = np.array([1.0, 2.0, 2.0])
    >>> print(np.round(symmetric_eigvals3(np.stack([np.diag([1.0, 3.0, 2.0]), np.outer(v, v)])), 6))
    [[3. 2. 1.]
     [9. 0. 0.]]
    """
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


def _rank2(gram_eig: np.ndarray) -> np.ndarray:
    """True where A's second singular value exceeds COLLINEAR_TOL times its first, given the
    eigenvalues of A^T A: the nearest rotation to A is then unique (the present markers are not
    collinear)."""
    return gram_eig[1] > COLLINEAR_TOL**2 * gram_eig[0]


class _Moments:
    """The sums of eqs. 20-23 of one cluster over a block of frames, with the rank tests."""

    def __init__(self, points: np.ndarray, reference: np.ndarray):
        self.A, self.B, self.n_visible = _centred_moments_cf(*_markers_first(points, reference))
        self.eig = psd_eigvals3_cf(self.B)  # squared singular values of the centred reference
        self.gram_eig = gram_eigvals_cf(self.A)  # and of A, for the rank test and the rotation
        self.present_rank2 = _rank2(self.gram_eig)

    def conditioning(self) -> np.ndarray:
        """(n,) the smallest over the largest eigenvalue of B = sum dX (x) dX over the markers
        visible in each frame: how far from planar the reference configuration of eq. 22 is
        (1/3 at most, 0 when coplanar); NaN with fewer than 4 visible markers. See
        :data:`HD_CONDITIONING_LIMIT`."""
        out = np.full(self.n_visible.shape, np.nan)
        np.divide(
            self.eig[2], self.eig[0], out=out, where=(self.n_visible >= 4) & (self.eig[0] > 0)
        )
        return out

    def hd(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 22: F-bar (identity where not valid), ||E||_HD and the validity. (F-bar's
        singular values differ from A's, so ``_nearest_rotations`` computes them.)"""
        valid = (self.n_visible >= 4) & (self.eig[2] > COPLANAR_TOL * self.eig[0])
        valid &= self.present_rank2
        F = np.einsum("ikn,kjn->ijn", self.A, _inverse3_cf(np.where(valid, self.B, _EYE)))
        F = np.where(valid, F, _EYE)
        E = (_transpose_times(F, F) - _EYE) / 2  # eq. 9
        E_norm = np.sqrt((E * E).sum((0, 1)))  # eq. 14
        return F, np.where(valid, E_norm, np.nan), valid

    def rb(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 23: F-hat = A (identity where not valid), the eigenvalues of its F-hat^T F-hat
        and the validity."""
        valid = (self.n_visible >= 3) & (self.eig[1] > COLLINEAR_TOL**2 * self.eig[0])
        valid &= self.present_rank2
        return np.where(valid, self.A, _EYE), np.where(valid, self.gram_eig, 1.0), valid


def _nearest_rotations(
    matrices: list[np.ndarray], gram_eig: list[np.ndarray | None], valid: list[np.ndarray]
) -> list[np.ndarray]:
    """The quaternions (n, 4) of the rotations nearest each (3, 3, n) matrix, NaN where not
    valid; all solved in one call (their frames side by side), which halves the passes.
    ``gram_eig``: each matrix's ``gram_eigvals_cf``, or None to compute it here."""
    eig = [gram_eigvals_cf(m) if e is None else e for m, e in zip(matrices, gram_eig)]
    q = nearest_rotation_quat_cf(np.concatenate(matrices, -1), np.concatenate(eig, -1))
    parts = np.split(q, np.cumsum([m.shape[-1] for m in matrices])[:-1], axis=-1)
    return [np.where(ok, part, np.nan).T for part, ok in zip(parts, valid)]


def cluster_fits(
    points: np.ndarray,
    reference: np.ndarray,
    true_points: np.ndarray | None = None,
    true_reference: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Both least-squares estimates of a cluster, and the true rotation when reference markers
    are given, from one pass over the moments of each.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.
    true_points, true_reference : (n_frames, m, 3) and (m, 3) ndarrays, mm, optional.

    Returns
    -------
    dict with ``HD``, ``RB`` and (when given) ``true`` quaternions (n_frames, 4), NaN where the fit
    is not valid (see ``homogeneous_deformation`` and ``rigid_body``), ``E_HD`` (n_frames,) and
    ``HD_conditioning`` (n_frames,): the smallest over the largest eigenvalue of
    sum dX (x) dX over the visible markers, NaN with fewer than 4 (see
    :data:`HD_CONDITIONING_LIMIT`).

    Notes
    -----
    The methods, and their references, are those of ``homogeneous_deformation`` (eq. 22) and
    ``rigid_body`` (eq. 23); the true rotation is the rigid-body fit of the reference markers.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 20-23. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    For a rigid motion both fits find the motion's rotation and no strain:

    >>> import numpy as np
    >>> from tcpe_cli.engine.lsq import cluster_fits
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> points = (X @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T)[None]
    >>> fits = cluster_fits(points, X)
    >>> sorted(fits)
    ['E_HD', 'HD', 'HD_conditioning', 'RB']
    >>> print(np.round(fits["E_HD"], 6))
    [0.]
    >>> half = np.radians(15)  # the quaternion of 30 degrees about z is (cos 15, 0, 0, sin 15)
    >>> np.allclose(fits["HD"], [[np.cos(half), 0, 0, np.sin(half)]])
    True
    >>> np.allclose(fits["RB"], fits["HD"])
    True
    """
    cluster = _Moments(points, reference)
    F, E_norm, hd_valid = cluster.hd()
    A, A_eig, rb_valid = cluster.rb()
    matrices, eig, valid, names = [F, A], [None, A_eig], [hd_valid, rb_valid], ["HD", "RB"]
    if true_points is not None:
        assert true_reference is not None, "true_points come with their true_reference"
        A_true, true_eig, true_valid = _Moments(true_points, true_reference).rb()
        matrices.append(A_true)
        eig.append(true_eig)
        valid.append(true_valid)
        names.append("true")
    return {
        "E_HD": E_norm,
        "HD_conditioning": cluster.conditioning(),
        **dict(zip(names, _nearest_rotations(matrices, eig, valid))),
    }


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
    F-bar = A B^-1 with A = sum_i dx_i (x) dX_i and B = sum_i dX_i (x) dX_i (eq. 22, after Sommer
    et al., as cited in [1]_). R-bar is the polar rotation of F-bar (eqs. 8-10), computed as the
    top eigenvector of Horn's matrix [2]_; where det F-bar <= 0 (no proper polar rotation exists)
    it is the nearest proper rotation, U diag(1, 1, det(U V^T)) V^T [3]_.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 8-10, 14 and 20-22. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    .. [3] S. Umeyama, "Least-squares estimation of transformation parameters between two
           point patterns", IEEE Trans. Pattern Anal. Mach. Intell. 13(4), 376-380 (1991).
           https://doi.org/10.1109/34.88573

    Examples
    --------
    A cluster rotated by 30 degrees about z after a 20% stretch along x: F-bar = Q diag(1.2, 1, 1),
    R-bar = Q, ||E|| = (1.2^2 - 1) / 2 = 0.22; in the second frame it is only rotated.

    >>> import numpy as np
    >>> from tcpe_cli.engine.lsq import homogeneous_deformation
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> F = Q @ np.diag([1.2, 1.0, 1.0])
    >>> hd = homogeneous_deformation(np.stack([X @ F.T + 5.0, X @ Q.T]), X)
    >>> print(np.round(hd["E_norm"], 6), hd["valid"])
    [0.22 0.  ] [ True  True]
    >>> np.allclose(hd["F"], [F, Q]), np.allclose(hd["R"], Q)
    (True, True)
    """
    F, E_norm, valid = _Moments(points, reference).hd()
    (q,) = _nearest_rotations([F], [None], [valid])
    return {
        "F": _last(np.where(valid, F, np.nan), 2),
        "R": matrix_from_quat(q),
        "q": q,
        "E_norm": E_norm,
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

    Notes
    -----
    R-hat maximises tr(R^T F-hat) over the proper rotations, which solves the least-squares
    problem eq. 3 under the constraint eq. 4 [1]_, [2]_: it is the polar rotation of F-hat (eq.
    23) where det F-hat > 0. It is computed as the top eigenvector of Horn's matrix [3]_, and
    as U diag(1, 1, det(U V^T)) V^T from the SVD F-hat = U S V^T [4]_, [5]_ where det F-hat <= 0
    or F-hat is nearly of rank one.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 3, 4 and 20-23. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] C. W. Spoor and F. E. Veldpaus, "Rigid body motion calculated from spatial
           co-ordinates of markers", J. Biomech. 13(4), 391-393 (1980).
           https://doi.org/10.1016/0021-9290(80)90020-2
    .. [3] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    .. [4] I. Söderkvist and P.-Å. Wedin, "Determining the movements of the skeleton using
           well-configured markers", J. Biomech. 26(12), 1473-1477 (1993).
           https://doi.org/10.1016/0021-9290(93)90098-Y
    .. [5] S. Umeyama, "Least-squares estimation of transformation parameters between two
           point patterns", IEEE Trans. Pattern Anal. Mach. Intell. 13(4), 376-380 (1991).
           https://doi.org/10.1109/34.88573

    Examples
    --------
    A rigid motion is recovered exactly; a frame with only 2 markers visible has no estimate.

    >>> import numpy as np
    >>> from tcpe_cli.engine.lsq import rigid_body
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> points = np.stack([X @ Q.T + [100.0, 0, 0], X])
    >>> points[1, 2:] = np.nan
    >>> rb = rigid_body(points, X)
    >>> rb["valid"].tolist(), np.allclose(rb["R"][0], Q), bool(np.isnan(rb["q"][1]).all())
    ([True, False], True, True)
    """
    A, A_eig, valid = _Moments(points, reference).rb()
    (q,) = _nearest_rotations([A], [A_eig], [valid])  # eq. 23
    return {"R": matrix_from_quat(q), "q": q, "valid": valid}
