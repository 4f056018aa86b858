"""Rotations: quaternions, nearest rotation, the Karcher mean, angle about an axis.

Quaternions are unit 4-vectors ``(w, x, y, z)``, scalar first. The public functions take arrays
with the core dimension last (``(..., 4)``, ``(..., 3, 3)``) and broadcast over the leading ones.

The engine calls their component-first forms (names ending in ``_cf``): quaternions ``(4, ...)``
and matrices ``(3, 3, ...)``, so that each component is one contiguous array over frames and
every step is a single pass of a ufunc over it. Nothing here loops over frames. Inputs must be
finite where they are decomposed: callers mask missing data before they call.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "angle_about_axis",
    "angle_about_axis_quat",
    "axis_basis",
    "karcher_mean",
    "karcher_mean_quat",
    "matrix_from_quat",
    "nearest_rotation",
    "nearest_rotation_quat",
    "quat_canonical",
    "quat_exp",
    "quat_from_matrix",
    "quat_multiply",
    "wrap_angle",
]


def _first(a: np.ndarray, core: int) -> np.ndarray:
    """The last ``core`` axes moved to the front, contiguous: the component-first form."""
    return np.ascontiguousarray(np.moveaxis(a, tuple(range(-core, 0)), tuple(range(core))))


def _last(a: np.ndarray, core: int) -> np.ndarray:
    """The inverse of ``_first``: the first ``core`` axes moved to the end."""
    return np.moveaxis(a, tuple(range(core)), tuple(range(-core, 0)))


# --------------------------------------------------------------------------- quaternions


def quat_canonical_cf(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with w >= 0, component first (q and -q are one rotation): (4, ...)."""
    scale = np.copysign(1.0 / np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]), q[0])
    return q * scale


def quat_canonical(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with w >= 0 (the same rotations): (..., 4) -> (..., 4).

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import quat_canonical
    >>> print(quat_canonical(np.array([-1.0, 1.0, 1.0, 1.0])))  # made unit, and w >= 0
    [ 0.5 -0.5 -0.5 -0.5]
    """
    return _last(quat_canonical_cf(_first(q, 1)), 1)


def matrix_from_quat_cf(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions, component first: (4, ...) -> (3, 3, ...)."""
    w, x, y, z = q
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return np.stack(
        [
            np.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)]),
            np.stack([2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)]),
            np.stack([2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)]),
        ]
    )


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions: (..., 4) -> (..., 3, 3).

    Examples
    --------
    A quarter turn about z takes x to y:

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import matrix_from_quat
    >>> q = np.array([np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    >>> print(np.round(matrix_from_quat(q), 6))
    [[ 0. -1.  0.]
     [ 1.  0.  0.]
     [ 0.  0.  1.]]
    """
    return _last(matrix_from_quat_cf(_first(q, 1)), 2)


def _shepperd_columns(r) -> tuple[list, list]:
    """For a rotation r (3, 3, ...), K(r) + I = 4 q q^T (see ``_horn_matrix_cf``): its diagonal
    (4 w^2, 4 x^2, 4 y^2, 4 z^2) and its columns, each a multiple of q."""
    diag = [
        1 + r[0, 0] + r[1, 1] + r[2, 2],
        1 + r[0, 0] - r[1, 1] - r[2, 2],
        1 - r[0, 0] + r[1, 1] - r[2, 2],
        1 - r[0, 0] - r[1, 1] + r[2, 2],
    ]
    a, b, c = r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]  # 4 w (x, y, z)
    d, e, f = r[0, 1] + r[1, 0], r[0, 2] + r[2, 0], r[1, 2] + r[2, 1]  # 4 (xy, xz, yz)
    columns = [
        [diag[0], a, b, c],
        [a, diag[1], d, e],
        [b, d, diag[2], f],
        [c, e, f, diag[3]],
    ]
    return diag, columns


def quat_from_matrix_cf(r: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices, component first: (3, 3, ...) -> (4, ...).
    NaN stays NaN.

    Shepperd's method [1]_: the column of K(r) + I with the largest diagonal entry is the
    best-conditioned multiple of q. That is the first column wherever 1 + tr r >= 1 (rotations by
    less than 120 degrees, nearly all of a cluster's); only the others are sorted out.

    References
    ----------
    .. [1] S. W. Shepperd, "Quaternion from rotation matrix", J. Guidance and Control 1(3),
           223-224 (1978). https://doi.org/10.2514/3.55767b
    """
    trace1 = 1 + r[0, 0] + r[1, 1] + r[2, 2]  # 4 w^2
    q = np.stack([trace1, r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])  # column 0
    large = np.flatnonzero(~(trace1 >= 1.0).reshape(-1) & np.isfinite(trace1).reshape(-1))
    if large.size:
        sub = r.reshape(3, 3, -1)[:, :, large]
        diag_s, columns_s = _shepperd_columns(sub)
        k = np.argmax(np.stack(diag_s), axis=0)
        best = np.take_along_axis(np.array(columns_s), k[None, None], axis=0)[0]
        q.reshape(4, -1)[:, large] = best
    return quat_canonical_cf(q)


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices: (..., 3, 3) -> (..., 4). NaN stays NaN.

    By Shepperd's method [1]_ (see ``quat_from_matrix_cf``).

    References
    ----------
    .. [1] S. W. Shepperd, "Quaternion from rotation matrix", J. Guidance and Control 1(3),
           223-224 (1978). https://doi.org/10.2514/3.55767b

    Examples
    --------
    A quarter turn about z, and a half turn about x (where w = 0, Shepperd's other columns):

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import quat_from_matrix
    >>> R = np.array([[[0.0, -1, 0], [1, 0, 0], [0, 0, 1]], np.diag([1.0, -1, -1])])
    >>> print(np.round(quat_from_matrix(R), 6))
    [[0.707107 0.       0.       0.707107]
     [0.       1.       0.       0.      ]]
    """
    return _last(quat_from_matrix_cf(_first(R, 2)), 1)


def quat_multiply_cf(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p q, component first: (4, ...), (4, ...) -> (4, ...); R(p q) = R(p) R(q)."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p q of (..., 4) quaternions (broadcasting); R(p q) = R(p) R(q).

    Examples
    --------
    Two quarter turns about z make a half turn, (w, x, y, z) = (0, 0, 0, 1):

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import quat_exp, quat_multiply
    >>> quarter = quat_exp(np.array([0.0, 0.0, np.pi / 2]))
    >>> print(np.round(quat_multiply(quarter, quarter), 6))
    [0. 0. 0. 1.]
    """
    p, q = np.broadcast_arrays(p, q)
    return _last(quat_multiply_cf(_first(p, 1), _first(q, 1)), 1)


def quat_exp_cf(v: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (rad), component first: (3, ...) -> (4, ...)."""
    theta = np.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    half_sinc = 0.5 * np.sinc(theta / (2 * np.pi))  # sin(theta/2) / theta, also at theta = 0
    return np.concatenate([np.cos(theta / 2)[None], v * half_sinc])


def quat_exp(v: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (rad): (..., 3) -> (..., 4).

    Examples
    --------
    A quarter turn about z is (cos 45 deg, 0, 0, sin 45 deg); the zero vector is the identity:

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import quat_exp
    >>> print(np.round(quat_exp(np.array([[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]])), 6))
    [[0.707107 0.       0.       0.707107]
     [1.       0.       0.       0.      ]]
    """
    return _last(quat_exp_cf(_first(v, 1)), 1)


# --------------------------------------------------------------------------- nearest rotation


def _horn_matrix_cf(m: np.ndarray) -> np.ndarray:
    """The symmetric 4x4 matrix whose top eigenvector is the rotation nearest m, component first:
    (3, 3, ...) -> (4, 4, ...).

    For a rotation R = R(q), ``q^T K(m) q = tr(R^T m)`` (Horn's N [1]_, with S = m^T), so the
    rotation maximising tr(R^T m) over SO(3) is the quaternion of K's largest eigenvalue.

    References
    ----------
    .. [1] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    """
    k01, k02, k03 = m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]
    k12, k13, k23 = m[0, 1] + m[1, 0], m[0, 2] + m[2, 0], m[1, 2] + m[2, 1]
    return np.stack(
        [
            np.stack([m[0, 0] + m[1, 1] + m[2, 2], k01, k02, k03]),
            np.stack([k01, m[0, 0] - m[1, 1] - m[2, 2], k12, k13]),
            np.stack([k02, k12, -m[0, 0] + m[1, 1] - m[2, 2], k23]),
            np.stack([k03, k13, k23, -m[0, 0] - m[1, 1] + m[2, 2]]),
        ]
    )


def det3_cf(m: np.ndarray) -> np.ndarray:
    """Determinants of (3, 3, ...) matrices, by the rule of Sarrus: (...)."""
    return (
        m[0, 0] * (m[1, 1] * m[2, 2] - m[1, 2] * m[2, 1])
        - m[0, 1] * (m[1, 0] * m[2, 2] - m[1, 2] * m[2, 0])
        + m[0, 2] * (m[1, 0] * m[2, 1] - m[1, 1] * m[2, 0])
    )


def psd_eigvals3_cf(B: np.ndarray) -> np.ndarray:
    """Eigenvalues of symmetric positive semi-definite (3, 3, ...) matrices, largest first: (3, ...).

    The largest from the trigonometric solution of the characteristic cubic (Smith [1]_). The
    other two from the invariants: with m2 the sum of the principal 2x2 minors and d the
    determinant, l2 l3 = d / l1 and l2 + l3 = (m2 - d / l1) / l1. The cubic alone keeps only
    half the digits of eigenvalues near a double root, so a rank-1 matrix could show a second
    eigenvalue 1e-9 of the first; this way the small ones stay accurate relative to the largest,
    which is what the rank tests of the least-squares fits compare.

    References
    ----------
    .. [1] O. K. Smith, "Eigenvalues of a symmetric 3 x 3 matrix", Commun. ACM 4(4), 168
           (1961). https://doi.org/10.1145/355578.366316
    """
    q = (B[0, 0] + B[1, 1] + B[2, 2]) / 3
    p1 = B[0, 1] ** 2 + B[0, 2] ** 2 + B[1, 2] ** 2
    p = np.sqrt(((B[0, 0] - q) ** 2 + (B[1, 1] - q) ** 2 + (B[2, 2] - q) ** 2 + 2 * p1) / 6)
    eye = np.eye(3).reshape((3, 3) + (1,) * q.ndim)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.clip(det3_cf((B - q * eye) / p) / 2, -1.0, 1.0)
    l1 = q + 2 * p * np.cos(np.arccos(np.where(p > 0, r, 1.0)) / 3)
    m2 = (
        B[0, 0] * B[1, 1]
        - B[0, 1] * B[1, 0]
        + B[0, 0] * B[2, 2]
        - B[0, 2] * B[2, 0]
        + B[1, 1] * B[2, 2]
        - B[1, 2] * B[2, 1]
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        prod = np.maximum(det3_cf(B), 0.0) / l1  # l2 l3
        total = np.maximum(m2 - prod, 0.0) / l1  # l2 + l3
        l2 = (total + np.sqrt(np.maximum(total * total - 4 * prod, 0.0))) / 2
        l3 = np.minimum(prod / l2, l2)  # d is rounding alone where l2 is: keep l3 <= l2
    positive = l1 > 0
    return np.stack([l1, np.where(positive, l2, 0.0), np.where(positive & (l2 > 0), l3, 0.0)])


def _ill_conditioned(gram_eig: np.ndarray) -> np.ndarray:
    """True where (s2 + s3) < 1e-2 s1 for the singular values s of M, given the eigenvalues
    (3, ...) of M^T M: the top two eigenvalues of Horn's matrix are then too close for its
    closed form (its error grows as (s1 / (s2 + s3))^2), as for the fit of a nearly collinear
    cluster."""
    s = np.sqrt(gram_eig)
    return s[1] + s[2] < 1e-2 * s[0]


def gram_eigvals_cf(M: np.ndarray) -> np.ndarray:
    """Eigenvalues of M^T M (the squared singular values of M), largest first: (3, 3, ...) ->
    (3, ...)."""
    return psd_eigvals3_cf(np.einsum("ki...,kj...->ij...", M, M))


def nearest_rotation_quat_cf(M: np.ndarray, gram_eig: np.ndarray | None = None) -> np.ndarray:
    """Quaternion (w >= 0) of the proper rotation R maximising tr(R^T M), component first:
    (3, 3, ...) -> (4, ...). ``gram_eig``: ``gram_eigvals_cf(M)``, when the caller has it.
    See ``nearest_rotation_quat``.

    The top eigenvector of Horn's matrix [1]_; where det M <= 0 or M is nearly of rank one, the
    SVD solution U diag(1, 1, det(U V^T)) V^T [2]_.

    References
    ----------
    .. [1] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    .. [2] S. Umeyama, "Least-squares estimation of transformation parameters between two
           point patterns", IEEE Trans. Pattern Anal. Mach. Intell. 13(4), 376-380 (1991).
           https://doi.org/10.1109/34.88573
    """
    q = top_eigenvector_cf(_horn_matrix_cf(M))
    # where det M <= 0 the two largest eigenvalues of K are 2 (s2 - s3) apart, and otherwise
    # 2 (s2 + s3): where they nearly coincide the closed form resolves them poorly, and those
    # (rare) matrices take the SVD
    if gram_eig is None:
        gram_eig = gram_eigvals_cf(M)
    det = det3_cf(M)
    mirrored = np.flatnonzero(((det <= 0) | _ill_conditioned(gram_eig)).reshape(-1))  # NaN: no
    if mirrored.size:
        Mf = np.moveaxis(M.reshape(3, 3, -1)[:, :, mirrored], -1, 0)
        U, _, Vt = np.linalg.svd(Mf)
        U[..., :, 2] *= np.sign(np.linalg.det(U @ Vt))[..., None]
        q.reshape(4, -1)[:, mirrored] = quat_from_matrix_cf(_first(U @ Vt, 2))
    return q


def nearest_rotation_quat(M: np.ndarray) -> np.ndarray:
    """Quaternion (w >= 0) of the proper rotation R maximising tr(R^T M): (..., 3, 3) -> (..., 4).

    This is U diag(1, 1, det(U V^T)) V^T of the SVD M = U S V^T (eq. 23's R-hat [1]_; the
    sign correction is Umeyama's [3]_), and the polar rotation of M when det M > 0 (eq. 8): the
    top eigenvector of the Horn matrix K(M) [2]_. The SVD is computed only where det M <= 0 or M
    is nearly of rank one, where the closed form cannot separate K's top eigenvalues.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 8 and 23. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    .. [3] S. Umeyama, "Least-squares estimation of transformation parameters between two
           point patterns", IEEE Trans. Pattern Anal. Mach. Intell. 13(4), 376-380 (1991).
           https://doi.org/10.1109/34.88573

    Examples
    --------
    Twice a rotation by 30 degrees about z: the nearest rotation is that rotation, whose
    quaternion is (cos 15 deg, 0, 0, sin 15 deg).

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import nearest_rotation_quat
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> q = nearest_rotation_quat(2 * np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]))
    >>> np.allclose(q, [np.cos(np.radians(15)), 0, 0, np.sin(np.radians(15))])
    True
    """
    return _last(nearest_rotation_quat_cf(_first(M, 2)), 1)


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The proper rotation nearest M (see ``nearest_rotation_quat``): (..., 3, 3) -> (..., 3, 3).

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 8 and 23. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    .. [3] S. Umeyama, "Least-squares estimation of transformation parameters between two
           point patterns", IEEE Trans. Pattern Anal. Mach. Intell. 13(4), 376-380 (1991).
           https://doi.org/10.1109/34.88573

    Examples
    --------
    With det M < 0 the polar factor of M = diag(3, 2, -1) would be the reflection
    diag(1, 1, -1); the nearest proper rotation is the identity (tr(R^T M) = 3 + 2 - 1):

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import nearest_rotation
    >>> print(np.round(nearest_rotation(np.diag([3.0, 2.0, -1.0])), 6))
    [[1. 0. 0.]
     [0. 1. 0.]
     [0. 0. 1.]]
    """
    return matrix_from_quat(nearest_rotation_quat(M))


def top_eigenvector_cf(K: np.ndarray, *, max_iter: int = 60) -> np.ndarray:
    """Unit eigenvector (first component >= 0) of the largest eigenvalue of symmetric traceless
    4x4 matrices, component first: (4, 4, ...) -> (4, ...). A closed form instead of a batched
    LAPACK call.

    The largest root of the characteristic polynomial by Newton's method from an upper bound
    (monotone for a polynomial with real roots), then the eigenvector as the column of
    adj(K - l I) = c v v^T with the largest diagonal entry.
    """
    K2 = np.einsum("ik...,kj...->ij...", K, K)
    p2 = K2[0, 0] + K2[1, 1] + K2[2, 2] + K2[3, 3]
    p3 = np.einsum("ij...,ij...->...", K2, K)
    p4 = np.einsum("ij...,ij...->...", K2, K2)
    # det(K - l I) = l^4 + c2 l^2 + c1 l + c0 for traceless K (Newton's identities).
    c2, c1, c0 = -p2 / 2, -p3 / 3, (p2 * p2 - 2 * p4) / 8
    lam = np.sqrt(p2)  # >= the largest eigenvalue: the squared eigenvalues sum to p2
    for _ in range(max_iter):
        f = ((lam * lam + c2) * lam + c1) * lam + c0
        df = (4 * lam * lam + 2 * c2) * lam + c1
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(df > 0, f / df, 0.0)
        lam = lam - step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(lam, 1.0)):
            break
    adj = _adjugate4_cf(K - lam * np.eye(4).reshape((4, 4) + (1,) * lam.ndim))
    diag = np.abs(np.stack([adj[i][i] for i in range(4)]))
    k = np.argmax(diag, axis=0)
    columns = np.array([[adj[i][j] for i in range(4)] for j in range(4)])  # (column, row, ...)
    return quat_canonical_cf(np.take_along_axis(columns, k[None, None], axis=0)[0])


def _adjugate4_cf(A: np.ndarray) -> list[list[np.ndarray]]:
    """Adjugate of (4, 4, ...) matrices as nested lists of entries, by Laplace expansion in 2x2
    minors of rows (0, 1) and (2, 3)."""
    a = A
    s0 = a[0, 0] * a[1, 1] - a[1, 0] * a[0, 1]
    s1 = a[0, 0] * a[1, 2] - a[1, 0] * a[0, 2]
    s2 = a[0, 0] * a[1, 3] - a[1, 0] * a[0, 3]
    s3 = a[0, 1] * a[1, 2] - a[1, 1] * a[0, 2]
    s4 = a[0, 1] * a[1, 3] - a[1, 1] * a[0, 3]
    s5 = a[0, 2] * a[1, 3] - a[1, 2] * a[0, 3]
    c5 = a[2, 2] * a[3, 3] - a[3, 2] * a[2, 3]
    c4 = a[2, 1] * a[3, 3] - a[3, 1] * a[2, 3]
    c3 = a[2, 1] * a[3, 2] - a[3, 1] * a[2, 2]
    c2 = a[2, 0] * a[3, 3] - a[3, 0] * a[2, 3]
    c1 = a[2, 0] * a[3, 2] - a[3, 0] * a[2, 2]
    c0 = a[2, 0] * a[3, 1] - a[3, 0] * a[2, 1]
    return [
        [
            a[1, 1] * c5 - a[1, 2] * c4 + a[1, 3] * c3,
            -a[0, 1] * c5 + a[0, 2] * c4 - a[0, 3] * c3,
            a[3, 1] * s5 - a[3, 2] * s4 + a[3, 3] * s3,
            -a[2, 1] * s5 + a[2, 2] * s4 - a[2, 3] * s3,
        ],
        [
            -a[1, 0] * c5 + a[1, 2] * c2 - a[1, 3] * c1,
            a[0, 0] * c5 - a[0, 2] * c2 + a[0, 3] * c1,
            -a[3, 0] * s5 + a[3, 2] * s2 - a[3, 3] * s1,
            a[2, 0] * s5 - a[2, 2] * s2 + a[2, 3] * s1,
        ],
        [
            a[1, 0] * c4 - a[1, 1] * c2 + a[1, 3] * c0,
            -a[0, 0] * c4 + a[0, 1] * c2 - a[0, 3] * c0,
            a[3, 0] * s4 - a[3, 1] * s2 + a[3, 3] * s0,
            -a[2, 0] * s4 + a[2, 1] * s2 - a[2, 3] * s0,
        ],
        [
            -a[1, 0] * c3 + a[1, 1] * c1 - a[1, 2] * c0,
            a[0, 0] * c3 - a[0, 1] * c1 + a[0, 2] * c0,
            -a[3, 0] * s3 + a[3, 1] * s1 - a[3, 2] * s0,
            a[2, 0] * s3 - a[2, 1] * s1 + a[2, 2] * s0,
        ],
    ]


# --------------------------------------------------------------------------- Karcher mean


def _top_eigenvector_psd(S: np.ndarray, *, max_iter: int = 12) -> np.ndarray:
    """Unit top eigenvector (first component >= 0) of symmetric positive semi-definite 4x4
    matrices, component first: (4, 4, ...) -> (4, ...).

    For the chordal mean S = mean_i q_i q_i^T is nearly of rank one (the members are close), so
    power iteration from S's column of largest diagonal entry converges to machine precision in a
    few steps, each a 4x4 product per set. Sets that have not converged after ``max_iter`` steps,
    or whose top eigenvalue is not above 1/2 (the rare widely spread ones), take the closed form
    of ``top_eigenvector_cf``.

    The top eigenvector of mean_i q_i q_i^T is the quaternion average of Markley et al. [1]_.

    References
    ----------
    .. [1] F. L. Markley, Y. Cheng, J. L. Crassidis and Y. Oshman, "Averaging quaternions",
           J. Guid. Control Dyn. 30(4), 1193-1197 (2007). https://doi.org/10.2514/1.28949
    """
    k = np.argmax(np.stack([S[i, i] for i in range(4)]), axis=0)
    v = np.take_along_axis(S, k[None, None], axis=1)[:, 0]
    v /= np.sqrt((v * v).sum(0))
    for _ in range(max_iter):
        u = np.einsum("ij...,j...->i...", S, v)
        u /= np.sqrt((u * u).sum(0))
        change = np.abs(u - v).max(0)
        v = u
        if change.max() <= 1e-15:
            break
    # tr S = 1, so only the top eigenvalue can exceed 1/2: that tells a converged top eigenvector
    # from a start that happened to be another eigenvector
    rayleigh = (v * np.einsum("ij...,j...->i...", S, v)).sum(0)
    slow = np.flatnonzero(((change > 1e-15) | ~(rayleigh > 0.5)).reshape(-1))
    if slow.size:
        Sf = S.reshape(4, 4, -1)[:, :, slow]
        v.reshape(4, -1)[:, slow] = top_eigenvector_cf(4 * Sf - np.eye(4)[:, :, None])
    return quat_canonical_cf(v)


def karcher_mean_cf(
    q: np.ndarray, weights: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic L2 (Karcher) mean of eqs. 18-19 of weighted sets of rotations, members first.

    Parameters
    ----------
    q : (4, n_members, n_sets) ndarray, unit quaternions (either sign), finite everywhere.
    weights : (n_members, n_sets) ndarray, 1 / (set size) for the members of a set, 0 elsewhere;
        every set needs at least one member.
    tol : stop a set when the norm of its update is below this, rad.
    max_iter : iterations at most.

    Returns
    -------
    q_avg : (4, n_sets) ndarray, the means (w >= 0).
    converged : (n_sets,) bool ndarray, False where max_iter was reached first.

    Notes
    -----
    Started from the chordal mean (the members' rotation matrices summed and projected onto SO(3),
    the Euclidean average of [2]_ and [4]_), computed as the top eigenvector of mean_i q_i q_i^T,
    which is the quaternion average of [3]_. Then the fixed point R <- R exp(mean_i log(R^T R_i)):
    the mean of the logs vanishes at the Riemannian (geodesic L2) mean of eqs. 18-19 [1]_, [2]_,
    [4]_. Iterated only for the sets that have not converged; sums over members add whole rows
    of sets.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 18-19. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] I. Sharf, A. Wolf and M. B. Rubin, "Arithmetic and geometric solutions for average
           rigid-body rotation", Mech. Mach. Theory 45(9), 1239-1251 (2010).
           https://doi.org/10.1016/j.mechmachtheory.2010.05.002
    .. [3] F. L. Markley, Y. Cheng, J. L. Crassidis and Y. Oshman, "Averaging quaternions",
           J. Guid. Control Dyn. 30(4), 1193-1197 (2007). https://doi.org/10.2514/1.28949
    .. [4] M. Moakher, "Means and averaging in the group of rotations", SIAM J. Matrix Anal.
           Appl. 24(1), 1-16 (2002). https://doi.org/10.1137/S0895479801383877
    """
    if q.shape[-1] == 0:
        return np.empty((4, 0)), np.empty(0, dtype=bool)
    # chordal mean: mean_i tr(R^T R_i) = 4 q^T S q - 1 with S = mean_i q_i q_i^T (means
    # weighted by `weights`), so the projection of sum_i R_i onto SO(3) is the top eigenvector
    # of S (Markley et al. 2007)
    wq = q * weights
    S = np.empty((4, 4, q.shape[-1]))
    for i in range(4):
        for j in range(i, 4):
            S[i, j] = S[j, i] = np.einsum("ns,ns->s", wq[i], q[j])
    q_avg = _top_eigenvector_psd(S)
    converged = np.zeros(q_avg.shape[-1], dtype=bool)
    # a set that converges is recorded and left out; the arrays are packed again once half of
    # the sets in them are done
    index = np.arange(q_avg.shape[-1])
    avg, w = q_avg.copy(), weights
    live = np.ones(index.size, dtype=bool)
    for _ in range(max_iter):
        step = _mean_log_of_relative(avg, q, w)  # eq. 19 gradient: the mean of the logs
        avg = quat_canonical_cf(quat_multiply_cf(avg, quat_exp_cf(step)))
        done = live & ((step * step).sum(0) < tol * tol)
        if done.any():
            q_avg[:, index[done]] = avg[:, done]
            converged[index[done]] = True
            live &= ~done
            if not live.any():
                break
            if live.sum() <= live.size // 2:
                index, avg, q, w = index[live], avg[:, live], q[..., live], w[:, live]
                live = np.ones(index.size, dtype=bool)
    q_avg[:, index[live]] = avg[:, live]
    return q_avg, converged


def _mean_log_of_relative(avg: np.ndarray, q: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_n weights_n log(conj(avg) q_n): (4, a), (4, n, a), (n, a) -> (3, a), rad.

    With p = avg, conj(p) q_n is the quaternion (c_n, v_n) of R_avg^T R_n, and its log is the
    rotation vector f_n v_n with f_n = 2 arccos(c_n) / |v_n| (the sign of q_n chosen so that
    c_n >= 0).
    Because v_n = p_w q_n,vec - q_n,w p_vec - p_vec x q_n,vec is linear in q_n, the weighted sum
    of the logs is that same map applied to u = sum_n weights_n f_n q_n; per member only the
    scalar c_n = p . q_n is needed, and |v_n| = sqrt(1 - c_n^2). The arccos, the costliest
    step, is taken for the members only (weight above 0): the others' f_n is weighted 0
    whatever it is.
    """
    c = np.einsum("cna,ca->na", q, avg)  # avg . q_n
    abs_c = np.minimum(np.abs(c), 1.0)
    sin_half = np.sqrt((1.0 - abs_c) * (1.0 + abs_c))
    # = atan2(|v|, |c|), half the angle of R_avg^T R_n; 0 for the non-members
    f = np.arccos(abs_c, out=np.zeros_like(abs_c), where=weights > 0)
    # arccos(x) / sqrt(1 - x^2) -> 1 as x -> 1; a member that equals the mean to rounding
    # (|c| = 1, so 0 / 0) takes that limit: adding the tiny number to both sides changes
    # nothing else, since it is far below the last digit of any other value
    f += 1e-300
    sin_half += 1e-300
    f /= sin_half
    np.copysign(f, c, out=f)  # log(-r) = log(r): the member's sign is taken as that of c
    f *= weights
    u = np.einsum("na,cna->ca", f, q)  # the factor 2 of f is applied to the sum, below
    pw, pv, uw, uv = avg[0], avg[1:], u[0], u[1:]
    return 2.0 * (pw * uv - uw * pv - np.cross(pv, uv, axis=0))


def karcher_mean_quat(
    q: np.ndarray, mask: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic L2 (Karcher) mean of eqs. 18-19 of each masked set of rotations.

    Parameters
    ----------
    q : (..., N, 4) ndarray, unit quaternions (either sign); broadcast against mask.
    mask : (..., N) bool ndarray, the members of each set.
    tol : stop a set when the norm of its update is below this, rad.
    max_iter : iterations at most.

    Returns
    -------
    q_avg : (..., 4) ndarray, the mean (w >= 0); NaN for a set without members.
    converged : (...) bool ndarray, False where max_iter was reached first.

    Notes
    -----
    See ``karcher_mean_cf`` for the method.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 18-19. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] I. Sharf, A. Wolf and M. B. Rubin, "Arithmetic and geometric solutions for average
           rigid-body rotation", Mech. Mach. Theory 45(9), 1239-1251 (2010).
           https://doi.org/10.1016/j.mechmachtheory.2010.05.002
    .. [3] F. L. Markley, Y. Cheng, J. L. Crassidis and Y. Oshman, "Averaging quaternions",
           J. Guid. Control Dyn. 30(4), 1193-1197 (2007). https://doi.org/10.2514/1.28949

    Examples
    --------
    Rotations by 10, 20 and 60 degrees about z: the mean of all three is 30 degrees, of the
    first two 15 degrees.

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import quat_exp, karcher_mean_quat
    >>> q = quat_exp(np.radians([[0, 0, 10], [0, 0, 20], [0, 0, 60]]))
    >>> mask = np.array([[True, True, True], [True, True, False]])
    >>> q_avg, converged = karcher_mean_quat(q, mask)
    >>> print(np.round(np.degrees(2 * np.arctan2(q_avg[:, 3], q_avg[:, 0])), 6), converged)
    [30. 15.] [ True  True]
    """
    # each member weighs 1 / (set size): eq. 19's mean, the equally weighted Karcher mean
    return karcher_mean_weighted(q, np.asarray(mask, dtype=np.float64), tol=tol, max_iter=max_iter)


def karcher_mean(
    R: np.ndarray, mask: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Karcher mean of rotation matrices: R (..., N, 3, 3), mask (..., N) -> ((..., 3, 3), converged).

    See ``karcher_mean_quat``; the method is that of ``karcher_mean_cf``.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 18-19. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] I. Sharf, A. Wolf and M. B. Rubin, "Arithmetic and geometric solutions for average
           rigid-body rotation", Mech. Mach. Theory 45(9), 1239-1251 (2010).
           https://doi.org/10.1016/j.mechmachtheory.2010.05.002
    .. [3] F. L. Markley, Y. Cheng, J. L. Crassidis and Y. Oshman, "Averaging quaternions",
           J. Guid. Control Dyn. 30(4), 1193-1197 (2007). https://doi.org/10.2514/1.28949

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import karcher_mean
    >>> def rot_z(deg):
    ...     c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    ...     return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> R = np.stack([rot_z(10), rot_z(20), rot_z(60)])
    >>> R_avg, converged = karcher_mean(R, np.array([True, True, True]))
    >>> print(f"{np.degrees(np.arctan2(R_avg[1, 0], R_avg[0, 0])):.6f}", bool(converged))
    30.000000 True
    """
    q_avg, converged = karcher_mean_quat(quat_from_matrix(R), mask, tol=tol, max_iter=max_iter)
    return matrix_from_quat(q_avg), converged


# --------------------------------------------------------------------------- angle about an axis


def axis_basis(a3: np.ndarray) -> np.ndarray:
    """Right-handed orthonormal basis (a1, a2, a3) as rows, for eq. 12.

    a1 is the lab X axis made normal to a3 (lab Y when |X . a3| > 0.9), a2 = a3 x a1.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eq. 12. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    >>> from tcpe_cli.engine.rotations import axis_basis
    >>> print(axis_basis([0.0, 0.0, 2.0]))
    [[1. 0. 0.]
     [0. 1. 0.]
     [0. 0. 1.]]
    >>> print(axis_basis([1.0, 0.0, 0.0]))  # a3 along lab X: a1 is lab Y
    [[0. 1. 0.]
     [0. 0. 1.]
     [1. 0. 0.]]
    """
    a3 = np.asarray(a3, dtype=np.float64)
    a3 = a3 / np.linalg.norm(a3)
    seed = np.array([1.0, 0.0, 0.0]) if abs(a3[0]) <= 0.9 else np.array([0.0, 1.0, 0.0])
    a1 = seed - (seed @ a3) * a3
    a1 /= np.linalg.norm(a1)
    a2 = np.cross(a3, a1)
    return np.stack([a1, a2, a3])


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into (-pi, pi].

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import wrap_angle
    >>> print(np.round(wrap_angle(np.array([np.pi, -np.pi, 1.5 * np.pi])) / np.pi, 6))
    [ 1.   1.  -0.5]
    """
    return x - 2 * np.pi * np.ceil((x - np.pi) / (2 * np.pi))


def angle_about_axis_cf(q: np.ndarray, a3: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """phi(a3) of eqs. 12-13 of unit quaternions, component first: (4, ...) -> (...), rad.
    See ``angle_about_axis_quat``.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 12-13. https://doi.org/10.1016/j.ijengsci.2014.07.001
    """
    A = axis_basis(a3)
    w = q[0]
    x, y, z = (A[k, 0] * q[1] + A[k, 1] * q[2] + A[k, 2] * q[3] for k in range(3))
    m11 = 1 - 2 * (y * y + z * z)  # b1 . a1, with the vector part in the basis a1, a2, a3
    m21 = 2 * (x * y + w * z)  # b1 . a2
    m12 = 2 * (x * y - w * z)  # b2 . a1
    m22 = 1 - 2 * (x * x + z * z)  # b2 . a2
    phi1 = np.arctan2(m21, m11)  # eq. 13
    phi2 = np.arctan2(-m12, m22)
    # a vanishing projection takes the other's direction (at most one vanishes for a rotation)
    vanishes_1 = m11 * m11 + m21 * m21 < tol * tol
    vanishes_2 = m12 * m12 + m22 * m22 < tol * tol
    if vanishes_1.any() or vanishes_2.any():
        phi1 = np.where(vanishes_1, phi2, phi1)
        phi2 = np.where(vanishes_2, phi1, phi2)
    return wrap_angle(phi1 + wrap_angle(phi2 - phi1) / 2)


def angle_about_axis_quat(q: np.ndarray, a3: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """The average rotation angle phi(a3) of eqs. 12-13 of unit quaternions, rad in (-pi, pi]:
    (..., 4) -> (...). NaN stays NaN.

    Reading of the garbled eq. 12 (the project's, stated in the README): b1 = R a1 and b2 = R a2
    are both projected onto the plane normal to a3 and normalised; only where one projection
    vanishes (norm < tol) is it built from the other (b2-bar = a3 x b1-bar, b1-bar = b2-bar x a3),
    which makes its angle equal to the other's. Eq. 13's mean (phi1 + phi2) / 2 is taken as
    phi1 + wrap(phi2 - phi1) / 2, which is the same except that it does not jump when phi1 and
    phi2 straddle +-pi.

    Notes
    -----
    Only the components of b1 and b2 along a1 and a2 enter, and they are the entries M_11, M_21,
    M_12, M_22 of M = A^T R A with A = [a1 a2 a3]: the rotation of the quaternion whose vector
    part is expressed in the basis (a1, a2, a3). So no matrix is formed.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 12-13. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A rotation by 40 degrees about z is 40 degrees about z and -40 degrees about -z:

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import angle_about_axis_quat, quat_exp
    >>> q = quat_exp(np.radians([0.0, 0.0, 40.0]))
    >>> print(np.round(np.degrees([angle_about_axis_quat(q, [0, 0, 1]),
    ...                            angle_about_axis_quat(q, [0, 0, -1])]), 6))
    [ 40. -40.]
    """
    return angle_about_axis_cf(_first(q, 1), a3, tol=tol)


def angle_about_axis(R: np.ndarray, a3: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """phi(a3) of eqs. 12-13 of rotation matrices, rad: (..., 3, 3) -> (...).
    See ``angle_about_axis_quat``, which this calls with the quaternions of R.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 12-13. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A rotation by 30 degrees about z is 30 degrees about z. A quarter turn about x leaves
    b1 = a1 and turns b2 onto a3: its projection vanishes (eq. 12's second case), so phi2 = phi1
    and phi(z) is 0.

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import angle_about_axis, matrix_from_quat, quat_exp
    >>> R = matrix_from_quat(quat_exp(np.radians([[0.0, 0.0, 30.0], [90.0, 0.0, 0.0]])))
    >>> print(np.round(np.degrees(angle_about_axis(R, [0, 0, 1])), 6))
    [30.  0.]
    """
    return angle_about_axis_quat(quat_from_matrix(R), a3, tol=tol)


# --------------------------------------------------------------------------- weighted Karcher mean


def karcher_mean_weighted(
    q: np.ndarray, weights: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted geodesic L2 (Karcher) mean of each set of rotations: eq. 19 with weights.

    R_avg = argmin over SO(3) of sum_i w_i ||log(R_i^T R)||_F^2, the weights normalised to
    sum to 1 in each set. With the weights 1 (or any one constant) on a set's members and 0
    elsewhere it is ``karcher_mean_quat`` of that mask (which is this, with the mask's weights).

    Parameters
    ----------
    q : (..., N, 4) ndarray, unit quaternions (either sign); broadcast against weights. Only
        the members (weight above 0) are read: the others may be NaN.
    weights : (..., N) ndarray, >= 0; NaN counts as 0. A set whose weights are all 0 has no
        mean.
    tol : stop a set when the norm of its update is below this, rad.
    max_iter : iterations at most.

    Returns
    -------
    q_avg : (..., 4) ndarray, the mean (w >= 0); NaN for a set without weight.
    converged : (...) bool ndarray, False where max_iter was reached first (True for a set
        without weight, which is not iterated).

    Raises
    ------
    ValueError
        A negative weight.

    Notes
    -----
    See ``karcher_mean_cf``: the chordal start is the top eigenvector of sum_i w_i q_i q_i^T
    (Markley et al.'s weighted quaternion average [2]_), the fixed point
    R <- R exp(sum_i w_i log(R^T R_i)) that of [1]_ with weights.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 18-19. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] F. L. Markley, Y. Cheng, J. L. Crassidis and Y. Oshman, "Averaging quaternions",
           J. Guid. Control Dyn. 30(4), 1193-1197 (2007). https://doi.org/10.2514/1.28949
    .. [3] M. Moakher, "Means and averaging in the group of rotations", SIAM J. Matrix Anal.
           Appl. 24(1), 1-16 (2002). https://doi.org/10.1137/S0895479801383877

    Examples
    --------
    Rotations by 0 and 30 degrees about z: weighted 2 : 1 the mean is 10 degrees; equal
    weights give 15, as ``karcher_mean_quat`` does; no weight gives no mean.

    >>> import numpy as np
    >>> from tcpe_cli.engine.rotations import karcher_mean_weighted, quat_exp
    >>> q = quat_exp(np.radians([[0, 0, 0], [0, 0, 30]]))
    >>> q_avg, converged = karcher_mean_weighted(q, np.array([[2.0, 1.0], [1.0, 1.0], [0, 0]]))
    >>> print(np.round(np.degrees(2 * np.arctan2(q_avg[:, 3], q_avg[:, 0])), 6), converged)
    [10. 15. nan] [ True  True  True]
    """
    weights = np.asarray(weights, dtype=np.float64)
    if (weights < 0).any():
        raise ValueError("weights must be >= 0")
    batch, n = weights.shape[:-1], weights.shape[-1]
    w = weights.reshape(-1, n)
    q = np.broadcast_to(q, batch + (n, 4)).reshape(-1, n, 4)
    member = w > 0  # False for NaN
    total = np.where(member, w, 0.0).sum(-1)
    sets = np.flatnonzero(total > 0)
    q_avg = np.full((w.shape[0], 4), np.nan)
    converged = np.ones(w.shape[0], dtype=bool)
    if sets.size:
        member, w = member[sets], w[sets]
        q = np.where(member[..., None], q[sets], [1.0, 0.0, 0.0, 0.0])  # non-members: no part
        w = np.where(member, w, 0.0) / total[sets][:, None]
        avg, ok = karcher_mean_cf(
            np.ascontiguousarray(q.transpose(2, 1, 0)),
            np.ascontiguousarray(w.T),
            tol=tol,
            max_iter=max_iter,
        )
        q_avg[sets], converged[sets] = avg.T, ok
    return q_avg.reshape(batch + (4,)), converged.reshape(batch)
