"""Deformation measures across TCPEs and the filtered groups (sec. 2.2-2.3, eqs. 15-17).

Arrays are (n_frames, n_tcpes); ``valid`` marks the TCPEs that take part in a frame. Invalid
TCPEs enter no sum, no minimum or maximum and no group.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["relative_rotation_norms", "normalise", "select_group"]


def relative_rotation_norms(
    R: np.ndarray, valid: np.ndarray, *, block_elements: int = 1 << 18
) -> np.ndarray:
    """||dphi||_I of eq. 16, rad: R (n_frames, n_tcpes, 3, 3), valid (n_frames, n_tcpes).

    dphi_I/J = arccos((tr(R_I R_J^T) - 1) / 2) (eq. 15) for every valid pair; N_tri is the number
    of valid TCPEs of the frame; the norm is NaN for invalid TCPEs and where N_tri < 2.

    dphi is symmetric, so it is computed once per pair I < J and added to the sums of both. The
    pairs are taken in blocks of rows I (a loop over blocks, not over TCPEs): each block is the
    traces tr(R_I R_J^T) = vec(R_I) . vec(R_J) for J >= the block's first row, one matrix product
    of about ``block_elements`` entries, so the work stays in cache and no (T, T) array is made.
    """
    n_frames, n_tcpes = valid.shape
    G = np.where(valid[..., None, None], R, 0.0).reshape(n_frames, n_tcpes, 9)
    sums = np.zeros((n_frames, n_tcpes))
    partial = not valid.all()
    rows = max(32, block_elements // max(1, n_frames * n_tcpes))
    for a in range(0, n_tcpes, rows):
        b = min(a + rows, n_tcpes)
        c = G[:, a:b] @ np.swapaxes(G[:, a:], -1, -2)  # (frames, I in [a, b), J >= a)
        c -= 1.0
        c *= 0.5
        np.clip(c, -1.0, 1.0, out=c)
        dphi = np.arccos(c, out=c)  # eq. 15
        dphi[:, :, : b - a] *= _strict_upper(b - a)  # keep J > I only
        if partial:
            dphi *= valid[:, a:b, None] & valid[:, None, a:]
        sums[:, a:b] += dphi.sum(-1)  # row I: the pairs (I, J > I)
        sums[:, a:] += dphi.sum(-2)  # column J: the pairs (I < J, J)
    n_tri = valid.sum(-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        norms = sums / (n_tri - 1)  # eq. 16
    return np.where(valid & (n_tri >= 2), norms, np.nan)


@lru_cache(maxsize=16)
def _strict_upper(n: int) -> np.ndarray:
    return np.triu(np.ones((n, n)), k=1)


def normalise(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Eq. 17: (v - min) / (max - min) over the valid TCPEs of each frame; 0 where max == min.

    NaN for invalid TCPEs and frames without any valid TCPE.
    """
    vmin = np.where(valid, values, np.inf).min(-1, keepdims=True)
    vmax = np.where(valid, values, -np.inf).max(-1, keepdims=True)
    span = vmax - vmin
    with np.errstate(divide="ignore", invalid="ignore"):
        N = np.where(span > 0, (values - vmin) / span, 0.0)
    return np.where(valid, N, np.nan)


def select_group(N: np.ndarray, valid: np.ndarray, threshold: float, min_group: int) -> np.ndarray:
    """The filtered group of sec. 2.3: bool (n_frames, n_tcpes).

    The valid TCPEs with N <= threshold, or, in frames where fewer than min_group pass, the
    min_group valid TCPEs of smallest N (ties broken by TCPE order). Frames with fewer than
    min_group valid TCPEs get no group.
    """
    passing = valid & (N <= threshold)
    key = np.where(valid, N, np.inf)
    order = np.argsort(key, axis=-1, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(N.shape[-1])[None, :], axis=-1)
    smallest = valid & (rank < min_group)
    enough_pass = passing.sum(-1, keepdims=True) >= min_group
    enough_valid = valid.sum(-1, keepdims=True) >= min_group
    return np.where(enough_pass, passing, smallest) & enough_valid
