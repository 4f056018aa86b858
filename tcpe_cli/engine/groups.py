"""Deformation measures across TCPEs and the filtered groups (sec. 2.2-2.3, eqs. 15-17).

Arrays are TCPEs first, (n_tcpes, n_frames), the engine's working layout: the sums, minima and
maxima over a frame's TCPEs then add whole rows. ``valid`` marks the TCPEs that take part in a
frame. Invalid TCPEs enter no sum, no minimum or maximum and no group.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["normalise", "pair_sums", "relative_rotation_norms", "select_group"]


def relative_rotation_norms(
    q: np.ndarray, valid: np.ndarray, *, block_elements: int = 1 << 16
) -> np.ndarray:
    """||dphi||_I of eq. 16, rad: q (4, n_tcpes, n_frames) quaternions, valid (n_tcpes, n_frames).

    dphi_I/J = arccos((tr(R_I R_J^T) - 1) / 2) (eq. 15) for every valid pair; N_tri is the number
    of valid TCPEs of the frame; the norm is NaN for invalid TCPEs and where N_tri < 2.

    With unit quaternions, (tr(R_I R_J^T) - 1) / 2 = 2 (q_I . q_J)^2 - 1, so eq. 15 is
    dphi_I/J = 2 arccos|q_I . q_J|, and a frame's dot products are one small matrix product
    (:func:`pair_sums`, in blocks; the arccos is taken once a pair).

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 15-16. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    Three TCPEs of one frame, turned by 0, 10 and 20 degrees about z: the first is 10 and 20
    degrees from the others, (10 + 20) / 2 = 15 degrees on average; the second 10 from each.

    >>> import numpy as np
    >>> from tcpe_cli.engine.groups import relative_rotation_norms
    >>> from tcpe_cli.engine.rotations import quat_exp
    >>> q = quat_exp(np.radians([[0, 0, 0], [0, 0, 10], [0, 0, 20]])).T[:, :, None]  # (4, 3, 1)
    >>> dphi = relative_rotation_norms(q, np.ones((3, 1), dtype=bool))
    >>> print(np.round(np.degrees(dphi[:, 0]), 6))
    [15. 10. 15.]
    """
    Q = np.ascontiguousarray(np.where(valid, q, 0.0).transpose(2, 1, 0))  # (frames, tcpes, 4)

    def half_angles(above: np.ndarray, g: slice, rows: slice, cols: slice) -> np.ndarray:
        c = Q[g, rows] @ np.swapaxes(Q[g, cols], -1, -2)  # q_I . q_J
        np.abs(c, out=c)
        np.minimum(c, 1.0, out=c)
        return np.arccos(c, out=np.zeros_like(c), where=above)  # dphi / 2 (eq. 15)

    sums = pair_sums(valid.T, half_angles, block_elements=block_elements)
    n_tri = valid.sum(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        norms = 2 * sums.T / (n_tri - 1)  # eq. 16
    return np.where(valid & (n_tri >= 2), norms, np.nan)


def pair_sums(
    ok: np.ndarray,
    pair: Callable[[np.ndarray, slice, slice, slice], np.ndarray],
    *,
    block_elements: int = 1 << 16,
) -> np.ndarray:
    """sum over the valid J of a pair measure m(I, J) for every valid TCPE I: (n_frames, n_tcpes).

    The kernel of eq. 16's sums over pairs (and of the relative translations beyond the paper,
    :func:`tcpe_cli.engine.extended.relative_translation_norms`); ok (n_frames, n_tcpes) bool,
    the TCPEs that take part. ``pair(above, frames, rows, cols)`` gives m(I, J) for a block of
    frames, I in rows and J in cols (slices of the TCPE axis), (frames, rows, cols), 0 where
    ``above`` is False: it is asked only for J > I (the measure is symmetric, and 0 for I = J).

    The work is done in blocks of frames and of rows I (a loop over blocks, not over frames or
    TCPEs): each block is the pairs of rows [a, b) with the TCPEs J >= a, about
    ``block_elements`` entries, so that it stays in cache. The measure, most of the work, is
    taken once a pair, for J > I: a pair with both TCPEs in the block is mirrored into the
    other's row, and a pair (I, J >= b) is added to the sums of I and of J. A cluster of up to
    64 TCPEs is one block of rows.
    """
    n_frames, n_tcpes = ok.shape
    partial = not ok.all()
    sums = np.zeros((n_frames, n_tcpes))
    rows = min(n_tcpes, 64)
    frames = max(1, block_elements // (rows * n_tcpes))
    for f in range(0, n_frames, frames):
        g = slice(f, f + frames)
        for a in range(0, n_tcpes, rows):
            b = min(a + rows, n_tcpes)
            # the pairs J > I of I in [a, b), J >= a; 0 on the diagonal and, until mirrored,
            # below it
            above = np.triu(np.ones((b - a, n_tcpes - a), dtype=bool), 1)
            half = pair(above, g, slice(a, b), slice(a, None))
            square = half[:, :, : b - a]
            square += np.swapaxes(square, -1, -2)  # symmetric: J/I = I/J
            if partial:
                half *= ok[g, a:b, None] & ok[g, None, a:]
            sums[g, a:b] += half.sum(-1)
            sums[g, b:] += half[:, :, b - a :].sum(-2)
    return sums


def normalise(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Eq. 17: (v - min) / (max - min) over the valid TCPEs of each frame; 0 where max == min.

    values, valid (n_tcpes, n_frames); NaN for invalid TCPEs and frames without any valid TCPE.
    The paper leaves max == min (0 / 0) undefined; 0 puts every TCPE of such a frame in a group.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eq. 17. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.groups import normalise
    >>> values = np.array([[1.0], [3.0], [2.0], [9.0]])
    >>> valid = np.array([[True], [True], [True], [False]])
    >>> print(normalise(values, valid)[:, 0])
    [0.  1.  0.5 nan]
    """
    vmin = np.where(valid, values, np.inf).min(0)
    vmax = np.where(valid, values, -np.inf).max(0)
    span = vmax - vmin
    with np.errstate(divide="ignore", invalid="ignore"):
        N = np.where(span > 0, (values - vmin) / span, 0.0)
    return np.where(valid, N, np.nan)


def select_group(N: np.ndarray, valid: np.ndarray, threshold: float, min_group: int) -> np.ndarray:
    """The filtered group of sec. 2.3: bool (n_tcpes, n_frames).

    The valid TCPEs with N <= threshold, or, in frames where fewer than min_group pass, the
    min_group valid TCPEs of smallest N (ties broken by TCPE order). Frames with fewer than
    min_group valid TCPEs get no group.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           sec. 2.3 (after eq. 17). https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    Five TCPEs in two frames, threshold 0.1, at least 3: in the first frame three pass; in the
    second only TCPE 0 does, so the three smallest N are taken.

    >>> import numpy as np
    >>> from tcpe_cli.engine.groups import select_group
    >>> N = np.array([[0.0, 0.0], [0.05, 0.6], [0.5, 0.4], [1.0, 1.0], [0.08, 0.2]])
    >>> group = select_group(N, np.ones(N.shape, dtype=bool), threshold=0.1, min_group=3)
    >>> [np.flatnonzero(group[:, frame]).tolist() for frame in range(2)]
    [[0, 1, 4], [0, 2, 4]]
    """
    group = valid & (N <= threshold)
    enough_valid = valid.sum(0) >= min_group
    group &= enough_valid
    short = np.flatnonzero(enough_valid & (group.sum(0) < min_group))
    if short.size:  # only these frames need the ranks
        key = np.where(valid[:, short], N[:, short], np.inf).T
        order = np.argsort(key, axis=-1, kind="stable")[:, :min_group]
        smallest = np.zeros(key.shape, dtype=bool)
        np.put_along_axis(smallest, order, True, axis=-1)
        group[:, short] = smallest.T & valid[:, short]
    return group
