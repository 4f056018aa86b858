"""Rotations: quaternions, log and exp, nearest rotation, the Karcher mean, angle about an axis.

Quaternions are unit 4-vectors ``(w, x, y, z)``, scalar first; every array has the core dimension
last (``(..., 4)``, ``(..., 3, 3)``) and broadcasts over the leading ones. Nothing here loops over
frames. Inputs must be finite: callers mask missing data before they call.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "matrix_from_quat",
    "quat_from_matrix",
    "quat_multiply",
    "quat_conjugate",
    "quat_canonical",
    "quat_log",
    "quat_exp",
    "nearest_rotation_quat",
    "nearest_rotation",
    "karcher_mean",
    "karcher_mean_quat",
    "axis_basis",
    "angle_about_axis",
    "wrap_angle",
]


def quat_canonical(q: np.ndarray) -> np.ndarray:
    """Unit quaternions with w >= 0 (the same rotations: q and -q are one rotation)."""
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def matrix_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices of unit quaternions: (..., 4) -> (..., 3, 3)."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (yy + zz)
    R[..., 0, 1] = 2 * (xy - wz)
    R[..., 0, 2] = 2 * (xz + wy)
    R[..., 1, 0] = 2 * (xy + wz)
    R[..., 1, 1] = 1 - 2 * (xx + zz)
    R[..., 1, 2] = 2 * (yz - wx)
    R[..., 2, 0] = 2 * (xz - wy)
    R[..., 2, 1] = 2 * (yz + wx)
    R[..., 2, 2] = 1 - 2 * (xx + yy)
    return R


def _horn_matrix(M: np.ndarray) -> np.ndarray:
    """The symmetric 4x4 matrix whose top eigenvector is the rotation nearest M.

    For a rotation R = R(q), ``q^T K(M) q = tr(R^T M)`` (Horn 1987, with S = M^T), so the rotation
    maximising tr(R^T M) over SO(3) is the quaternion of K's largest eigenvalue.
    """
    m = M
    K = np.empty(M.shape[:-2] + (4, 4))
    K[..., 0, 0] = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    K[..., 1, 1] = m[..., 0, 0] - m[..., 1, 1] - m[..., 2, 2]
    K[..., 2, 2] = -m[..., 0, 0] + m[..., 1, 1] - m[..., 2, 2]
    K[..., 3, 3] = -m[..., 0, 0] - m[..., 1, 1] + m[..., 2, 2]
    K[..., 0, 1] = K[..., 1, 0] = m[..., 2, 1] - m[..., 1, 2]
    K[..., 0, 2] = K[..., 2, 0] = m[..., 0, 2] - m[..., 2, 0]
    K[..., 0, 3] = K[..., 3, 0] = m[..., 1, 0] - m[..., 0, 1]
    K[..., 1, 2] = K[..., 2, 1] = m[..., 0, 1] + m[..., 1, 0]
    K[..., 1, 3] = K[..., 3, 1] = m[..., 0, 2] + m[..., 2, 0]
    K[..., 2, 3] = K[..., 3, 2] = m[..., 1, 2] + m[..., 2, 1]
    return K


def quat_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternions (w >= 0) of rotation matrices: (..., 3, 3) -> (..., 4). NaN stays NaN.

    Shepperd's method: for a rotation, K(R) + I = 4 q q^T (see ``_horn_matrix``); its column with
    the largest diagonal entry is the best-conditioned multiple of q.
    """
    r = [[R[..., i, j] for j in range(3)] for i in range(3)]
    diag = np.stack([
        1 + r[0][0] + r[1][1] + r[2][2],
        1 + r[0][0] - r[1][1] - r[2][2],
        1 - r[0][0] + r[1][1] - r[2][2],
        1 - r[0][0] - r[1][1] + r[2][2],
    ])  # fmt: skip
    a, b, c = r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1]  # 4 w (x, y, z)
    d, e, f = r[0][1] + r[1][0], r[0][2] + r[2][0], r[1][2] + r[2][1]  # 4 (xy, xz, yz)
    columns = np.stack([
        np.stack([diag[0], a, b, c]),
        np.stack([a, diag[1], d, e]),
        np.stack([b, d, diag[2], f]),
        np.stack([c, e, f, diag[3]]),
    ])  # (column, component, ...)
    k = np.argmax(np.nan_to_num(diag, nan=0.0), axis=0)
    col = np.take_along_axis(columns, k[None, None], axis=0)[0]
    return quat_canonical(np.moveaxis(col, 0, -1))


def nearest_rotation_quat(M: np.ndarray) -> np.ndarray:
    """Quaternion (w >= 0) of the proper rotation R maximising tr(R^T M): (..., 3, 3) -> (..., 4).

    This is U diag(1, 1, det(U V^T)) V^T of the SVD M = U S V^T (eq. 23's R-hat), and the polar
    rotation of M when det M > 0 (eq. 8): the top eigenvector of the Horn matrix K(M).
    """
    q = _top_eigenvector(_horn_matrix(M))
    # where det M <= 0 the two largest eigenvalues of K are 2 (s2 - s3) apart and may nearly
    # coincide, which the closed form resolves poorly: those (rare) matrices take the SVD
    mirrored = np.flatnonzero(~(_det3(M) > 0).reshape(-1))
    if mirrored.size:
        Mf = M.reshape(-1, 3, 3)[mirrored]
        U, _, Vt = np.linalg.svd(Mf)
        U[..., :, 2] *= np.sign(_det3(U @ Vt))[..., None]
        q.reshape(-1, 4)[mirrored] = quat_from_matrix(U @ Vt)
    return q


def _det3(m: np.ndarray) -> np.ndarray:
    """Determinants of (..., 3, 3) matrices (the rule of Sarrus; LAPACK per matrix is slower)."""
    return (m[..., 0, :] * np.cross(m[..., 1, :], m[..., 2, :])).sum(-1)


def _top_eigenvector(K: np.ndarray, *, max_iter: int = 60) -> np.ndarray:
    """Unit eigenvector (first component >= 0) of the largest eigenvalue of symmetric traceless
    (..., 4, 4) matrices, in closed form instead of a batched LAPACK call.

    The largest root of the characteristic polynomial by Newton's method from an upper bound
    (monotone for a polynomial with real roots), then the eigenvector as the column of
    adj(K - l I) = c v v^T with the largest diagonal entry.
    """
    K2 = K @ K
    p2 = np.trace(K2, axis1=-2, axis2=-1)
    p3 = np.einsum("...ij,...ij->...", K2, K)
    p4 = np.einsum("...ij,...ij->...", K2, K2)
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
    adj = _adjugate4(K - lam[..., None, None] * np.eye(4))
    k = np.argmax(np.abs(np.diagonal(adj, axis1=-2, axis2=-1)), axis=-1)
    col = np.take_along_axis(adj, k[..., None, None], axis=-1)[..., 0]
    return quat_canonical(col)


def _adjugate4(A: np.ndarray) -> np.ndarray:
    """Adjugate of (..., 4, 4) matrices, by Laplace expansion in 2x2 minors of rows (0, 1) and (2, 3)."""
    a = [[A[..., i, j] for j in range(4)] for i in range(4)]
    s0 = a[0][0] * a[1][1] - a[1][0] * a[0][1]
    s1 = a[0][0] * a[1][2] - a[1][0] * a[0][2]
    s2 = a[0][0] * a[1][3] - a[1][0] * a[0][3]
    s3 = a[0][1] * a[1][2] - a[1][1] * a[0][2]
    s4 = a[0][1] * a[1][3] - a[1][1] * a[0][3]
    s5 = a[0][2] * a[1][3] - a[1][2] * a[0][3]
    c5 = a[2][2] * a[3][3] - a[3][2] * a[2][3]
    c4 = a[2][1] * a[3][3] - a[3][1] * a[2][3]
    c3 = a[2][1] * a[3][2] - a[3][1] * a[2][2]
    c2 = a[2][0] * a[3][3] - a[3][0] * a[2][3]
    c1 = a[2][0] * a[3][2] - a[3][0] * a[2][2]
    c0 = a[2][0] * a[3][1] - a[3][0] * a[2][1]
    adj = np.empty(A.shape)
    adj[..., 0, 0] = a[1][1] * c5 - a[1][2] * c4 + a[1][3] * c3
    adj[..., 0, 1] = -a[0][1] * c5 + a[0][2] * c4 - a[0][3] * c3
    adj[..., 0, 2] = a[3][1] * s5 - a[3][2] * s4 + a[3][3] * s3
    adj[..., 0, 3] = -a[2][1] * s5 + a[2][2] * s4 - a[2][3] * s3
    adj[..., 1, 0] = -a[1][0] * c5 + a[1][2] * c2 - a[1][3] * c1
    adj[..., 1, 1] = a[0][0] * c5 - a[0][2] * c2 + a[0][3] * c1
    adj[..., 1, 2] = -a[3][0] * s5 + a[3][2] * s2 - a[3][3] * s1
    adj[..., 1, 3] = a[2][0] * s5 - a[2][2] * s2 + a[2][3] * s1
    adj[..., 2, 0] = a[1][0] * c4 - a[1][1] * c2 + a[1][3] * c0
    adj[..., 2, 1] = -a[0][0] * c4 + a[0][1] * c2 - a[0][3] * c0
    adj[..., 2, 2] = a[3][0] * s4 - a[3][1] * s2 + a[3][3] * s0
    adj[..., 2, 3] = -a[2][0] * s4 + a[2][1] * s2 - a[2][3] * s0
    adj[..., 3, 0] = -a[1][0] * c3 + a[1][1] * c1 - a[1][2] * c0
    adj[..., 3, 1] = a[0][0] * c3 - a[0][1] * c1 + a[0][2] * c0
    adj[..., 3, 2] = -a[3][0] * s3 + a[3][1] * s1 - a[3][2] * s0
    adj[..., 3, 3] = a[2][0] * s3 - a[2][1] * s1 + a[2][2] * s0
    return adj


def nearest_rotation(M: np.ndarray) -> np.ndarray:
    """The proper rotation nearest M (see ``nearest_rotation_quat``): (..., 3, 3) -> (..., 3, 3)."""
    return matrix_from_quat(nearest_rotation_quat(M))


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p q of (..., 4) quaternions (broadcasting); R(p q) = R(p) R(q)."""
    pw, px, py, pz = np.moveaxis(p, -1, 0)
    qw, qx, qy, qz = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def quat_log(q: np.ndarray) -> np.ndarray:
    """Rotation vectors (axis times angle in [0, pi], rad) of unit quaternions: (..., 4) -> (..., 3).

    The matrix logarithm of eq. 18 is the skew matrix of this vector, and
    ||log R||_F = sqrt(2) |rotvec|.
    """
    w = q[..., 0]
    v = np.where((w < 0)[..., None], -q[..., 1:], q[..., 1:])
    w = np.abs(w)
    s = np.linalg.norm(v, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(s > 0, 2.0 * np.arctan2(s, w) / s, 2.0 / w)
    return v * factor[..., None]


def quat_exp(r: np.ndarray) -> np.ndarray:
    """Unit quaternions of rotation vectors (rad): (..., 3) -> (..., 4)."""
    theta = np.linalg.norm(r, axis=-1)
    half_sinc = 0.5 * np.sinc(theta / (2 * np.pi))  # sin(theta/2) / theta, also at theta = 0
    return np.concatenate([np.cos(theta / 2)[..., None], r * half_sinc[..., None]], axis=-1)


_IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def karcher_mean_quat(
    q: np.ndarray, mask: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Geodesic L2 (Karcher) mean of eqs. 18-19 of each masked set of rotations.

    Parameters
    ----------
    q : (..., N, 4) ndarray, unit quaternions (either sign); broadcast against mask.
    mask : (..., N) bool ndarray, the members of each set; every set needs at least one.
    tol : stop a set when the norm of its update is below this, rad.
    max_iter : iterations at most.

    Returns
    -------
    q_avg : (..., 4) ndarray, the mean (w >= 0).
    converged : (...) bool ndarray, False where max_iter was reached first.

    Notes
    -----
    Started from the chordal mean (the members' rotation matrices summed and projected onto SO(3)),
    then the fixed point R <- R exp(mean_i log(R^T R_i)) (Sharf, Wolf & Rubin 2010), iterated
    only for the sets that have not converged. Members are first packed to the front of each set,
    so small groups cost little.
    """
    batch, n = mask.shape[:-1], mask.shape[-1]
    mask = mask.reshape(-1, n)
    q = np.broadcast_to(q, batch + (n, 4)).reshape(-1, n, 4)
    q = np.where(mask[..., None], q, _IDENTITY)  # what is outside a set takes no part, NaN or not
    size = mask.sum(-1)
    k = max(int(size.max(initial=0)), 1)
    if k < 0.75 * n:  # pack the members of each set into its first k slots, when it pays
        order = np.argsort(~mask, axis=-1, kind="stable")[:, :k]
        q = np.take_along_axis(q, order[..., None], axis=1)
        mask = np.take_along_axis(mask, order, axis=1)
    weights = mask / np.maximum(size, 1)[:, None]
    # chordal mean: sum_i tr(R^T R_i) = 4 q^T S q - 1 with S = mean_i q_i q_i^T, so the
    # projection of sum_i R_i onto SO(3) is the top eigenvector of S (of traceless 4 S - I)
    S = np.swapaxes(q * weights[..., None], -1, -2) @ q
    q_avg = _top_eigenvector(4 * S - np.eye(4))
    converged = np.zeros(q_avg.shape[0], dtype=bool)
    # iterate component first, (4, sets, members); a set that converges is recorded and left
    # out, and the arrays are packed again once half of the sets in them are done
    index = np.arange(q_avg.shape[0])
    members = np.ascontiguousarray(np.moveaxis(q, -1, 0))
    avg = np.ascontiguousarray(q_avg.T)
    w = weights
    live = np.ones(index.size, dtype=bool)
    for _ in range(max_iter):
        step = _mean_log_of_relative(avg, members, w)  # eq. 19 gradient: the mean of the logs
        avg = _compose_with_exp(avg, step)
        done = live & ((step * step).sum(0) < tol * tol)
        if done.any():
            q_avg[index[done]] = avg[:, done].T
            converged[index[done]] = True
            live &= ~done
            if not live.any():
                break
            if live.sum() <= live.size // 2:
                index, members, avg, w = index[live], members[:, live], avg[:, live], w[live]
                live = np.ones(index.size, dtype=bool)
    q_avg[index[live]] = avg[:, live].T
    return q_avg.reshape(batch + (4,)), converged.reshape(batch)


def _mean_log_of_relative(avg: np.ndarray, q: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_n weights_n log(conj(avg) q_n), component first: (4, a), (4, a, n), (a, n) -> (3, a).

    conj(avg) q_n is the quaternion of R_avg^T R_n; its log is a rotation vector (``quat_log``).
    """
    pw, px, py, pz = (c[:, None] for c in avg)
    qw, qx, qy, qz = q
    rw = pw * qw + px * qx + py * qy + pz * qz  # conj(p) q, Hamilton product
    rx = pw * qx - px * qw - py * qz + pz * qy
    ry = pw * qy + px * qz - py * qw - pz * qx
    rz = pw * qz - px * qy + py * qx - pz * qw
    s = np.sqrt(rx * rx + ry * ry + rz * rz)
    aw = np.abs(rw)
    with np.errstate(divide="ignore", invalid="ignore"):
        factor = np.where(s > 0, 2.0 * np.arctan2(s, aw) / s, 2.0 / aw)
    factor *= np.where(rw < 0, -weights, weights)
    return np.stack([(factor * rx).sum(-1), (factor * ry).sum(-1), (factor * rz).sum(-1)])


def _compose_with_exp(avg: np.ndarray, step: np.ndarray) -> np.ndarray:
    """avg exp(step), w >= 0, component first: (4, a), (3, a) -> (4, a)."""
    q = quat_multiply(avg.T, quat_exp(step.T))
    return np.ascontiguousarray(quat_canonical(q).T)


def karcher_mean(
    R: np.ndarray, mask: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Karcher mean of rotation matrices: R (..., N, 3, 3), mask (..., N) -> ((..., 3, 3), converged).

    See ``karcher_mean_quat``.
    """
    q_avg, converged = karcher_mean_quat(quat_from_matrix(R), mask, tol=tol, max_iter=max_iter)
    return matrix_from_quat(q_avg), converged


def axis_basis(a3: np.ndarray) -> np.ndarray:
    """Right-handed orthonormal basis (a1, a2, a3) as rows, for eq. 12.

    a1 is the lab X axis made normal to a3 (lab Y when |X . a3| > 0.9), a2 = a3 x a1.
    """
    a3 = np.asarray(a3, dtype=np.float64)
    a3 = a3 / np.linalg.norm(a3)
    seed = np.array([1.0, 0.0, 0.0]) if abs(a3[0]) <= 0.9 else np.array([0.0, 1.0, 0.0])
    a1 = seed - (seed @ a3) * a3
    a1 /= np.linalg.norm(a1)
    a2 = np.cross(a3, a1)
    return np.stack([a1, a2, a3])


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angles (rad) wrapped into (-pi, pi]."""
    return x - 2 * np.pi * np.ceil((x - np.pi) / (2 * np.pi))


def angle_about_axis(R: np.ndarray, a3: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """The average rotation angle phi(a3) of eqs. 12-13, rad in (-pi, pi]: (..., 3, 3) -> (...).

    Reading of the garbled eq. 12 (the project's, stated in the README): b1 = R a1 and b2 = R a2
    are both projected onto the plane normal to a3 and normalised; only where one projection
    vanishes (norm < tol) is it built from the other (b2-bar = a3 x b1-bar, b1-bar = b2-bar x a3).
    Eq. 13's mean (phi1 + phi2) / 2 is taken as phi1 + wrap(phi2 - phi1) / 2, which is the same
    except that it does not jump when phi1 and phi2 straddle +-pi.
    """
    a1, a2, a3 = axis_basis(a3)
    b1 = R @ a1  # eq. 12: b_i = R a_i
    b2 = R @ a2
    p1 = b1 - (b1 @ a3)[..., None] * a3
    p2 = b2 - (b2 @ a3)[..., None] * a3
    n1 = np.linalg.norm(p1, axis=-1, keepdims=True)
    n2 = np.linalg.norm(p2, axis=-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        u1 = p1 / n1
        u2 = p2 / n2
    b1_bar = np.where(n1 >= tol, u1, np.cross(u2, a3))
    b2_bar = np.where(n2 >= tol, u2, np.cross(a3, b1_bar))
    phi1 = np.arctan2(b1_bar @ a2, b1_bar @ a1)  # eq. 13
    phi2 = np.arctan2(-(b2_bar @ a1), b2_bar @ a2)
    return wrap_angle(phi1 + wrap_angle(phi2 - phi1) / 2)
