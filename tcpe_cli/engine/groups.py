"""Deformation measures across TCPEs and the filtered groups (sec. 2.2-2.3, eqs. 15-17).

Arrays are (n_frames, n_tcpes); ``valid`` marks the TCPEs that take part in a frame. Invalid
TCPEs enter no sum, no minimum or maximum and no group.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import scipy.sparse

__all__ = ["relative_rotation_norms", "normalise", "select_group"]


@lru_cache(maxsize=8)
def _pairs(n_tcpes: int):
    """Upper-triangle pairs (I < J): flat indices into (T, T) and the (T, P) incidence matrix."""
    i, j = np.triu_indices(n_tcpes, k=1)
    n_pairs = i.size
    incidence = scipy.sparse.csr_matrix(
        (np.ones(2 * n_pairs), (np.concatenate([i, j]), np.tile(np.arange(n_pairs), 2))),
        shape=(n_tcpes, n_pairs),
    )
    return i, j, i * n_tcpes + j, incidence


def relative_rotation_norms(R: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """||dphi||_I of eq. 16, rad: R (n_frames, n_tcpes, 3, 3), valid (n_frames, n_tcpes).

    dphi_I/J = arccos((tr(R_I R_J^T) - 1) / 2) (eq. 15) for every valid pair; it is symmetric, so
    it is computed once per pair I < J and added to both rows. N_tri is the number of valid TCPEs
    of the frame; the norm is NaN for invalid TCPEs and where N_tri < 2.
    """
    n_frames, n_tcpes = valid.shape
    i, j, flat, incidence = _pairs(n_tcpes)
    G = np.where(valid[..., None, None], R, 0.0).reshape(n_frames, n_tcpes, 9)
    traces = (G @ np.swapaxes(G, -1, -2)).reshape(n_frames, -1)  # tr(R_I R_J^T)
    c = traces[:, flat]
    c -= 1.0
    c *= 0.5
    np.clip(c, -1.0, 1.0, out=c)
    dphi = np.arccos(c, out=c)  # eq. 15
    if not valid.all():
        dphi *= valid[:, i] & valid[:, j]
    sums = np.asarray((incidence @ dphi.T).T)
    n_tri = valid.sum(-1, keepdims=True)
    with np.errstate(divide="ignore", invalid="ignore"):
        norms = sums / (n_tri - 1)  # eq. 16
    return np.where(valid & (n_tri >= 2), norms, np.nan)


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
