"""The pose of every estimate: the translation that completes each rotation.

The paper estimates rotations; a pose x = R X + t (eq. 1) also needs t. For a given R the
least-squares t is c(x) - R c(X), with c the centroid of the markers the estimate rests on
(eq. 20): the homogeneous and rigid-body fits' markers, the truth's reference markers, and for a
TCPE group the markers that are a vertex of at least one of its TCPEs in that frame.

References
----------
.. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
       triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
       eqs. 1, 20-23. https://doi.org/10.1016/j.ijengsci.2014.07.001
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["group_vertices", "incidence", "rotate", "translation", "translations"]


def _visible(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(n_frames, n_markers) bool: finite in the frame and in the reference (a sum of the
    three coordinates is finite where all three are: a tenth of the time of ``.all(-1)``)."""

    def finite(p: np.ndarray) -> np.ndarray:
        return np.isfinite(p[..., 0] + p[..., 1] + p[..., 2])

    return finite(points) & finite(reference)


def translation(
    points: np.ndarray,
    reference: np.ndarray,
    q: np.ndarray,
    *,
    used: np.ndarray | None = None,
) -> np.ndarray:
    """The least-squares translation of a pose for its rotation: t = c(x) - R c(X).

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where a marker is missing.
    reference : (n_markers, 3) ndarray, mm, the reference configuration X.
    q : (n_frames, 4) ndarray, the rotation R of each frame as a unit quaternion (w, x, y, z);
        NaN where the estimate has none.
    used : (n_frames, n_markers) bool ndarray, optional: the markers the estimate used in each
        frame; they count where they are also visible. None means every visible marker.

    Returns
    -------
    (n_frames, 3) ndarray, mm; NaN where R is NaN or no marker counts.

    Notes
    -----
    For a given R, sum_i |x_i - R X_i - t|^2 is least at t = c(x) - R c(X), with c the centroid
    (eq. 20 of [1]_) over the markers that count: the translation of the homogeneous and
    rigid-body fits (eqs. 21-23), here taken for every estimate, the TCPE ones included, over
    the markers visible in the frame and in the reference unless ``used`` says otherwise. The
    paper gives a TCPE group a rotation only; its translation is this one for that rotation.
    The engine counts, for a TCPE group, only the markers that are a vertex of a TCPE of the
    group in that frame (:func:`group_vertices`): where the filter leaves a marker out, the
    two differ (by a few mm on real thigh clusters), and both are the least-squares
    translation over their markers.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 1, 20-23. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A cluster turned 90 degrees about z and moved by (100, 0, 0); a missing marker changes
    nothing for a rigid motion, a missing rotation gives no translation:

    >>> import numpy as np
    >>> from tcpe_cli.engine.poses import translation
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> R = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    >>> x = np.stack([X @ R.T + [100, 0, 0]] * 3)
    >>> x[1, 0] = np.nan
    >>> q = np.array([[np.sqrt(0.5), 0, 0, np.sqrt(0.5)]] * 2 + [[np.nan] * 4])
    >>> print(np.round(translation(x, X, q), 9) + 0.0)
    [[100.   0.   0.]
     [100.   0.   0.]
     [ nan  nan  nan]]
    """
    points = np.asarray(points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if points.ndim != 3 or reference.shape != points.shape[1:]:
        raise ValueError(
            f"expected points (n_frames, n_markers, 3) and reference (n_markers, 3), got "
            f"{points.shape} and {reference.shape}"
        )
    if q.shape != (points.shape[0], 4):
        raise ValueError(f"expected q ({points.shape[0]}, 4), got {q.shape}")
    if used is not None:
        used = np.asarray(used, dtype=bool)
        if used.shape != points.shape[:2]:
            raise ValueError(f"expected used {points.shape[:2]}, got {used.shape}")
    return translations(points, reference, {"": q}, {"": used})[""]


def translations(
    points: np.ndarray,
    reference: np.ndarray,
    quaternions: dict[str, np.ndarray],
    used: Mapping[str, np.ndarray | None],
) -> dict[str, np.ndarray]:
    """:func:`translation` of several rotations of one cluster at once: the points with their
    gaps zeroed are made once for all, and where two estimates count the same markers (the
    fits') their centroids once.

    Parameters
    ----------
    points, reference : as :func:`translation`.
    quaternions : name -> (n_frames, 4) unit quaternions.
    used : name -> (n_frames, n_markers) bool, or None for every visible marker.

    Returns
    -------
    dict, name -> (n_frames, 3) ndarray, mm.
    """
    visible = _visible(points, reference)
    x0 = np.where(visible[..., None], points, 0.0)
    X0 = np.where(np.isfinite(reference), reference, 0.0)
    centroids: dict[str | None, tuple] = {}  # by estimate; None: every visible marker
    out = {}
    for name, q in quaternions.items():
        mask = used.get(name)
        key = None if mask is None else name
        if key not in centroids:
            counted = visible if mask is None else visible & mask
            n = counted.sum(-1)
            w = counted / np.maximum(n, 1)[:, None]  # (n_frames, n_markers) centroid weights
            # eq. 20; np.dot, not @: numpy's matmul of (n, 7) by (7, 3) is 20 times slower
            centroids[key] = (np.einsum("fm,fmi->fi", w, x0), np.dot(w, X0), n == 0)
        c_x, c_X, none = centroids[key]
        t = c_x - rotate(q, c_X)
        t[none] = np.nan
        out[name] = t
    return out


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of (..., 3) arrays (np.cross converts its inputs first, at twice the cost)."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R(q) v of (..., 4) unit quaternions and (..., 3) vectors (broadcasting): (..., 3).

    v + 2 w (u x v) + 2 u x (u x v) for q = (w, u), without forming the matrices.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.poses import rotate
    >>> quarter_z = np.array([np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    >>> print(np.round(rotate(quarter_z, np.array([1.0, 0, 0])), 12) + 0.0)
    [0. 1. 0.]
    """
    w, u = q[..., :1], q[..., 1:]
    u, v = np.broadcast_arrays(u, v)
    uv = _cross(u, v)
    return v + 2.0 * (w * uv + _cross(u, uv))


def incidence(triangles: np.ndarray, n_markers: int) -> np.ndarray:
    """(n_tcpes, n_markers) float: 1 where the marker is a vertex of the TCPE, else 0."""
    out = np.zeros((len(triangles), n_markers))
    np.put_along_axis(out, np.asarray(triangles), 1.0, axis=1)
    return out


def group_vertices(members: np.ndarray, triangles: np.ndarray, n_markers: int) -> np.ndarray:
    """The markers that are a vertex of at least one member TCPE, frame by frame.

    Parameters
    ----------
    members : (n_tcpes, n_frames) bool ndarray, a group's TCPEs in each frame (the engine's
        working layout).
    triangles : (n_tcpes, 3) int ndarray, each TCPE's markers.
    n_markers : the cluster's markers.

    Returns
    -------
    (n_frames, n_markers) bool ndarray.

    Examples
    --------
    Of the four TCPEs of four markers, only 0-1-2 is a member in the first frame, 0-1-3 and
    1-2-3 in the second:

    >>> import numpy as np
    >>> from tcpe_cli.engine.poses import group_vertices
    >>> from tcpe_cli.engine.tcpe import triangle_indices
    >>> members = np.array([[True, False], [False, True], [False, False], [False, True]])
    >>> group_vertices(members, triangle_indices(4), 4).astype(int).tolist()
    [[1, 1, 1, 0], [1, 1, 1, 1]]
    """
    # (markers, TCPEs) by (TCPEs, frames): both operands contiguous, one BLAS product
    return (np.dot(incidence(triangles, n_markers).T, members.astype(np.float64)) > 0).T
