"""Kinematics of triangular Cosserat point elements (Solav, Rubin & Wolf 2014, sec. 2.1-2.2).

A TCPE is a triangle of three cluster markers; its present positions x_0, x_1, x_2 are compared
with their positions X_0, X_1, X_2 in a reference frame. Arrays hold the vertices on the
second-to-last axis: ``x_tri : (..., 3, 3) ndarray, mm`` is (vertex, coordinate).
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from .rotations import _last, quat_from_matrix_cf

__all__ = [
    "DEGENERATE_TOL",
    "deformation_gradients",
    "directors",
    "is_degenerate",
    "kinematics_cf",
    "tcpe_kinematics",
    "triangle_indices",
]

#: A triangle is degenerate where |d1 x d2| < DEGENERATE_TOL * (sum of its squared edge lengths).
DEGENERATE_TOL = 1e-6


def triangle_indices(n_markers: int) -> np.ndarray:
    """All C(n, 3) triangles of a cluster in lexicographic order: (n_tcpes, 3) int ndarray.

    Sec. 2: the TCPEs are all combinations of three markers (35 for the paper's 7 markers).

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           sec. 2. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    >>> from tcpe_cli.engine.tcpe import triangle_indices
    >>> triangle_indices(4).tolist()
    [[0, 1, 2], [0, 1, 3], [0, 2, 3], [1, 2, 3]]
    >>> len(triangle_indices(7))
    35
    """
    return np.array(list(combinations(range(n_markers), 3)), dtype=np.intp).reshape(-1, 3)


def directors(x_tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 5: d1 = x1 - x0, d2 = x2 - x0 and the cross product d1 x d2, each (..., 3).

    ``x_tri`` is (..., 3, 3), (vertex, coordinate); |d1 x d2| is d^{1/2} of eq. 5.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eq. 5. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.tcpe import directors
    >>> d1, d2, n = directors(np.array([[0.0, 0, 0], [2, 0, 0], [0, 3, 0]]))
    >>> d1.tolist(), d2.tolist(), n.tolist()
    ([2.0, 0.0, 0.0], [0.0, 3.0, 0.0], [0.0, 0.0, 6.0])
    """
    d1 = x_tri[..., 1, :] - x_tri[..., 0, :]
    d2 = x_tri[..., 2, :] - x_tri[..., 0, :]
    return d1, d2, np.cross(d1, d2)


def deformation_gradients(x_tri: np.ndarray, X_tri: np.ndarray) -> np.ndarray:
    """Eqs. 5-7: F = d_i (x) D^i of each triangle: (..., 3, 3) -> (..., 3, 3).

    This is the plain form, used by the tests and for F itself; ``tcpe_kinematics`` computes R and
    ||E|| from the equivalent 2x2 closed form.

    Parameters
    ----------
    x_tri : (..., 3, 3) ndarray, mm. Present vertex positions (vertex, coordinate).
    X_tri : (..., 3, 3) ndarray, mm. Reference vertex positions (broadcast against x_tri).

    Returns
    -------
    F : (..., 3, 3) ndarray. Only for non-degenerate triangles: a triangle without a normal
        (see ``is_degenerate``) divides by zero (a RuntimeWarning) and gives NaN.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 5-7. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A triangle in the x-y plane stretched to twice its length along x: F = diag(2, 1, 1), the
    normal direction being mapped to the present unit normal.

    >>> import numpy as np
    >>> from tcpe_cli.engine.tcpe import deformation_gradients
    >>> X = np.array([[0.0, 0, 0], [40, 0, 0], [0, 30, 0]])
    >>> print(np.round(deformation_gradients(X * [2.0, 1, 1], X), 6))
    [[2. 0. 0.]
     [0. 1. 0.]
     [0. 0. 1.]]
    """
    d1, d2, n = directors(x_tri)
    D1, D2, N = directors(X_tri)
    d3 = n / np.linalg.norm(n, axis=-1, keepdims=True)  # eq. 5
    sqrt_D = np.linalg.norm(N, axis=-1, keepdims=True)
    D3 = N / sqrt_D
    D_up1 = np.cross(D2, D3) / sqrt_D  # eq. 6: reciprocal directors, D^i . D_j = delta
    D_up2 = np.cross(D3, D1) / sqrt_D
    D_up3 = D3
    return (  # eq. 7
        d1[..., :, None] * D_up1[..., None, :]
        + d2[..., :, None] * D_up2[..., None, :]
        + d3[..., :, None] * D_up3[..., None, :]
    )


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a . b of component-first vectors (3, ...)."""
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of component-first vectors (3, ...)."""
    return np.stack(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _plane_frames(v0: np.ndarray, v1: np.ndarray, v2: np.ndarray, tol: float = DEGENERATE_TOL):
    """Orthonormal frame (e1, e2, e3) of each triangle's plane, e1 along d1 and e3 = d_3 of eq. 5,
    the triangle's coordinates in it (d1 -> (l1, 0), d2 -> (c2, h2)) and its validity.

    The vertices and the vectors returned are component first, (3, ...): every operation then
    runs on contiguous arrays, which is what makes this fast.
    """
    d1 = v1 - v0  # eq. 5
    d2 = v2 - v0
    n = _cross(d1, d2)
    l1 = np.sqrt(_dot(d1, d1))
    area2 = np.sqrt(_dot(n, n))  # d^{1/2} of eq. 5
    d21 = d2 - d1
    edges = l1 * l1 + _dot(d2, d2) + _dot(d21, d21)
    valid = area2 >= tol * edges  # False for NaN too
    with np.errstate(divide="ignore", invalid="ignore"):
        e1 = d1 / l1
        e3 = n / area2
        return {
            "e1": e1,
            "e2": _cross(e3, e1),
            "e3": e3,
            "l1": l1,
            "c2": _dot(d2, e1),
            "h2": area2 / l1,
            "valid": valid,
        }


def is_degenerate(x_tri: np.ndarray, tol: float = DEGENERATE_TOL) -> np.ndarray:
    """True where a triangle's area is negligible against its edges (or it holds a NaN): (...).

    ``x_tri`` is (..., 3, 3), mm; degenerate where |d1 x d2| < tol * (sum of the squared edge
    lengths), see ``DEGENERATE_TOL``.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.tcpe import is_degenerate
    >>> triangle = [[0.0, 0, 0], [40, 0, 0], [0, 30, 0]]
    >>> collinear = [[0.0, 0, 0], [10, 0, 0], [20, 0, 0]]
    >>> is_degenerate(np.array([triangle, collinear])).tolist()
    [False, True]
    """
    v = np.moveaxis(x_tri, (-2, -1), (0, 1))  # (vertex, coordinate, ...)
    return ~_plane_frames(v[0], v[1], v[2], tol)["valid"]


def kinematics_cf(x: np.ndarray, X: np.ndarray, triangles: np.ndarray) -> dict[str, np.ndarray]:
    """Rotation and strain of each TCPE of a cluster, eqs. 5-10 and 14, in closed form.

    Parameters
    ----------
    x : (3, n_markers, ...) ndarray, mm. Present positions, component first.
    X : (3, n_markers) ndarray, mm. Reference positions.
    triangles : (n_tcpes, 3) int ndarray, the markers of each TCPE.

    Returns
    -------
    dict with ``R`` (3, 3, n_tcpes, ...), ``q`` (4, n_tcpes, ...) (w >= 0), ``E_norm``
    (n_tcpes, ...) and ``valid`` (n_tcpes, ...), as in ``tcpe_kinematics``.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 5-10 and 14. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A cluster of 4 markers (4 TCPEs) in two frames, the second moved rigidly: no strain.

    >>> import numpy as np
    >>> from tcpe_cli.engine.tcpe import kinematics_cf, triangle_indices
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> points = np.stack([X, X @ Q.T + 100.0])  # (n_frames, n_markers, 3)
    >>> kin = kinematics_cf(points.transpose(2, 1, 0), X.T, triangle_indices(4))
    >>> kin["R"].shape, kin["q"].shape, kin["E_norm"].shape
    ((3, 3, 4, 2), (4, 4, 2), (4, 2))
    >>> print(np.round(kin["E_norm"], 6))
    [[0. 0.]
     [0. 0.]
     [0. 0.]
     [0. 0.]]
    """
    extra = (1,) * (x.ndim - 2)
    return _kinematics(
        [x[:, triangles[:, k]] for k in range(3)],
        [X[:, triangles[:, k]].reshape((3, -1) + extra) for k in range(3)],  # once per TCPE
    )


def _kinematics(v: list[np.ndarray], V: list[np.ndarray]) -> dict[str, np.ndarray]:
    """``kinematics_cf`` of triangles given by their vertices, present v and reference V, each
    three (3, ...) arrays (broadcasting)."""
    cur = _plane_frames(v[0], v[1], v[2])
    ref = _plane_frames(V[0], V[1], V[2])
    valid = cur["valid"] & ref["valid"]
    with np.errstate(divide="ignore", invalid="ignore"):
        # f = P Q^-1 with P, Q the upper-triangular coordinate matrices of the two triangles
        f11 = cur["l1"] / ref["l1"]
        f22 = cur["h2"] / ref["h2"]
        f12 = (cur["c2"] - f11 * ref["c2"]) / ref["h2"]
        # the polar angle theta = atan2(-f12, f11 + f22) of f, as its cosine and sine
        radius = np.hypot(f11 + f22, f12)
        c, s = (f11 + f22) / radius, -f12 / radius
        # the rotation of F = R M (eq. 8): R = e1 (x) g1 + e2 (x) g2 + e3 (x) E3, with
        # g1 = c E1 - s E2, g2 = s E1 + c E2
        E1, E2, E3 = ref["e1"], ref["e2"], ref["e3"]
        g1 = c * E1 - s * E2
        g2 = s * E1 + c * E2
        R = (
            cur["e1"][:, None] * g1[None]
            + cur["e2"][:, None] * g2[None]
            + cur["e3"][:, None] * E3[None]
        )
        # E = (f^T f - I) / 2 in the reference plane frame (eq. 9); the normal direction is 0
        E11 = (f11 * f11 - 1) / 2
        E12 = f11 * f12 / 2
        E22 = (f12 * f12 + f22 * f22 - 1) / 2
        E_norm = np.sqrt(E11 * E11 + 2 * E12 * E12 + E22 * E22)  # eq. 14
    R[:, :, ~valid] = np.nan
    E_norm[~valid] = np.nan
    q = quat_from_matrix_cf(R)  # NaN where not valid
    return {"R": R, "q": q, "E_norm": E_norm, "valid": valid}


def tcpe_kinematics(x_tri: np.ndarray, X_tri: np.ndarray) -> dict[str, np.ndarray]:
    """Rotation and strain of each TCPE, eqs. 5-10 and 14, in closed form.

    Parameters
    ----------
    x_tri : (n, ..., 3, 3) ndarray, mm. Present vertex positions; at least one leading axis (a
        single triangle is ``x_tri[None]``).
    X_tri : (n, ..., 3, 3) ndarray, mm. Reference vertex positions, with as many axes as x_tri,
        each of the same length or 1 (one reference for every frame: ``X_tri[None]``).

    Returns
    -------
    dict with
        ``R`` : (..., 3, 3) rotation tensors of F = R M (eq. 8),
        ``q`` : (..., 4) their quaternions (w >= 0),
        ``E_norm`` : (...) the strain norms ||E|| (eq. 14),
        ``valid`` : (...) bool, False where a vertex is not finite or the triangle is degenerate
        in either configuration; R, q and E_norm are NaN there.

    Notes
    -----
    F maps the reference unit normal D_3 to the present unit normal d_3 (eq. 7 with D^3 = D_3), so
    with in-plane orthonormal frames (E_1, E_2, D_3) and (e_1, e_2, d_3), F = Q_x diag(f, 1) Q_X^T
    where f is the 2x2 upper-triangular map of the triangle's coordinates in those frames. Then
    R = Q_x diag(r(theta), 1) Q_X^T with theta = atan2(f21 - f12, f11 + f22) the polar angle of f
    (det f > 0 by construction), and C = F^T F has D_3 as eigenvector of eigenvalue 1, so
    ||E|| = ||(f^T f - I) / 2|| (eqs. 9, 14). Both equal the 3x3 polar decomposition of eq. 8-10.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 5-10 and 14. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A triangle in two frames: moved rigidly (a rotation by 30 degrees about z and a
    translation), and stretched by 10% along x, which gives E_11 = (1.1^2 - 1) / 2 = 0.105 and
    no rotation:

    >>> import numpy as np
    >>> from tcpe_cli.engine.tcpe import tcpe_kinematics
    >>> X = np.array([[0.0, 0, 0], [40, 0, 0], [0, 30, 0]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> kin = tcpe_kinematics(np.stack([X @ Q.T + [5.0, -2, 7], X * [1.1, 1, 1]]), X[None])
    >>> print(np.round(kin["E_norm"], 6), kin["valid"])
    [0.    0.105] [ True  True]
    >>> np.allclose(kin["R"], [Q, np.eye(3)])
    True
    """
    v = np.moveaxis(np.asarray(x_tri, dtype=np.float64), (-2, -1), (0, 1))
    V = np.moveaxis(np.asarray(X_tri, dtype=np.float64), (-2, -1), (0, 1))
    kin = _kinematics([v[k] for k in range(3)], [V[k] for k in range(3)])
    return {
        "R": _last(kin["R"], 2),
        "q": _last(kin["q"], 1),
        "E_norm": kin["E_norm"],
        "valid": kin["valid"],
    }
