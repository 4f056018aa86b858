"""What a trial's analysis says about itself: the reference's rigidity, methods not available,
the homogeneous fit's conditioning, shares of frames without an estimate."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..engine import ClusterResult
from ..engine.cluster import METHODS
from ..engine.lsq import COPLANAR_TOL, HD_CONDITIONING_LIMIT, cluster_fits
from ..trial import Trial
from .selection import Selection

__all__ = ["Rigidity", "reference_rigidity"]


#: The reference markers are rigid where no pair's distance varies over the trial (1st to 99th
#: percentile) by more than the larger of RIGID_SPREAD_MM and RIGID_SPREAD_SHARE of it; see
#: :func:`reference_rigidity` and the README for the measurements behind them.
RIGID_SPREAD_MM = 1.0


RIGID_SPREAD_SHARE = 0.01


#: A warning is given where more than this share of the frames lack an estimate.
SHARE_WARNING = 0.1


@dataclass(frozen=True)
class Rigidity:
    """How near the reference markers are to a rigid body: the pair of them whose distance
    varies the most over the trial, against what a rigid body's may.

    Attributes
    ----------
    pair : the two markers' labels.
    spread : mm, the span of their distance between its 1st and 99th percentiles over the frames
        where both are visible.
    distance : mm, the median of their distance.
    limit : mm, the most a rigid body's pair may vary: the larger of :data:`RIGID_SPREAD_MM` and
        :data:`RIGID_SPREAD_SHARE` of the distance.
    """

    pair: tuple[str, str]
    spread: float
    distance: float
    limit: float

    @property
    def rigid(self) -> bool:
        return bool(self.spread <= self.limit)

    def describe(self) -> str:
        a, b = self.pair
        return (
            f"the distance between {a} and {b} (median {self.distance:.1f} mm) varies by "
            f"{self.spread:.1f} mm over the trial (1st to 99th percentile), where a rigid body's "
            "may vary by "
            f"{self.limit:.1f} mm ({RIGID_SPREAD_MM:g} mm or {RIGID_SPREAD_SHARE:.0%} of the "
            "distance, the larger)"
        )


def reference_rigidity(trial: Trial, markers: Sequence[int]) -> Rigidity | None:
    """How rigid a set of markers is over a trial: of every pair, the span of its distance
    between the 1st and the 99th percentile, against the larger of RIGID_SPREAD_MM and
    RIGID_SPREAD_SHARE of its median; the pair furthest beyond (or nearest to) that limit.

    Parameters
    ----------
    trial : Trial.
    markers : marker indices (0-based), at least 2.

    Returns
    -------
    Rigidity, or None where no pair is visible together in any frame.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.trial import Trial
    >>> X = np.array([[0.0, 0, 0], [100, 0, 0], [0, 100, 0]])
    >>> stretch = np.linspace(0, 5, 50)[:, None, None] * [[0, 0, 0], [1, 0, 0], [0, 0, 0]]
    >>> rigidity = reference_rigidity(Trial(("A", "B", "C"), X + stretch, 100.0), [0, 1, 2])
    >>> rigidity.pair, round(rigidity.spread, 2), rigidity.rigid
    (('A', 'B'), 4.9, False)
    """
    points = trial.points[:, list(markers)]
    i, j = np.triu_indices(len(markers), 1)
    d = np.linalg.norm(points[:, i] - points[:, j], axis=-1)  # (n_frames, n_pairs), mm
    seen = np.flatnonzero(np.isfinite(d).any(0))
    if seen.size == 0:
        return None
    lo, mid, hi = np.nanpercentile(d[:, seen], [1, 50, 99], axis=0)
    spread = hi - lo
    limit = np.maximum(RIGID_SPREAD_MM, RIGID_SPREAD_SHARE * mid)
    k = int(np.argmax(spread / limit))
    pair = (trial.labels[markers[i[seen[k]]]], trial.labels[markers[j[seen[k]]]])
    return Rigidity(pair, float(spread[k]), float(mid[k]), float(limit[k]))


#: The frame counts of a method's missing estimates, and the method they belong to.
_COUNT_METHODS = {"no_tcpe_estimate": "all", "no_HD": "HD", "no_RB": "RB"}


def _unavailable_methods(selection: Selection, result: ClusterResult) -> dict[str, str]:
    """Each method that cannot be estimated for this cluster, with why."""
    out: dict[str, str] = {}
    n_markers = len(selection.cluster)
    if n_markers < 4:
        out["HD"] = (
            f"the homogeneous fit (eq. 22) needs at least 4 cluster markers; this "
            f"cluster has {n_markers}"
        )
    else:
        ratio = _reference_conditioning(selection, result)
        if not ratio > COPLANAR_TOL:
            where = "frame" if selection.ref_index is not None else "configuration (the static)"
            out["HD"] = (
                f"the cluster's markers are coplanar in the reference {where} (smallest/largest "
                f"eigenvalue of sum dX (x) dX {ratio:.1e}, not above {COPLANAR_TOL:g}): the "
                "homogeneous fit (eq. 22) has no solution"
            )
    for m in METHODS:
        if m != "true" and m not in out and not np.isfinite(result.angles[m]).any():
            out[m] = "it has an estimate in no frame of the trial"
    return out


def _reference_conditioning(selection: Selection, result: ClusterResult) -> float:
    """The homogeneous fit's conditioning in the reference configuration (NaN where unknown)."""
    if selection.ref_index is not None:
        return float(result.HD_conditioning[selection.ref_index])
    X = selection.configuration
    assert X is not None, "a Selection always has its configuration (see select)"
    return float(cluster_fits(X[None], X)["HD_conditioning"][0])


def _hd_conditioning(selection: Selection, result: ClusterResult) -> dict[str, float]:
    """The conditioning of the homogeneous fit (see :attr:`TrialResult.hd_conditioning`)."""
    cond = result.HD_conditioning
    with_hd = np.isfinite(result.angles["HD"]) & np.isfinite(cond)
    return {
        "limit": HD_CONDITIONING_LIMIT,
        "reference_frame": _reference_conditioning(selection, result),
        "min": float(cond[with_hd].min()) if with_hd.any() else float("nan"),
        "frames_ill_conditioned": int((cond[with_hd] < HD_CONDITIONING_LIMIT).sum()),
        "frames_with_HD": int(with_hd.sum()),
    }


def _share_warnings(
    result: ClusterResult,
    unavailable: dict[str, str] | None = None,
    few_reference: int | None = None,
) -> list[str]:
    """Warnings for estimates missing in a large share of the frames (methods not available
    are said so elsewhere); ``few_reference``: frames with fewer than 3 reference markers."""
    counts, n = result.counts, result.n_frames
    unavailable = unavailable or {}
    no_true = "had no true angle"
    if counts.get("no_true", 0):
        few = counts["no_true"] if few_reference is None else min(few_reference, counts["no_true"])
        rest = counts["no_true"] - few
        parts = [f"{few} with fewer than 3 reference markers visible"] if few else []
        parts += [f"{rest} with the visible reference markers collinear"] if rest else []
        no_true += (
            f" ({', '.join(parts)})"
            if len(parts) > 1
            else (
                " (fewer than 3 reference markers visible)"
                if few
                else " (the visible reference markers collinear)"
            )
        )
    what = {
        "no_tcpe_estimate": "had no TCPE estimate (fewer than min_group valid TCPEs)",
        "no_HD": "had no homogeneous-deformation estimate",
        "no_RB": "had no rigid-body estimate",
        "no_true": no_true,
        "not_converged": "had a Karcher mean that did not converge",
    }
    return [
        f"{counts[k]} of {n} frames {text}"
        for k, text in what.items()
        if _COUNT_METHODS.get(k) not in unavailable
        and (counts.get(k, 0) > SHARE_WARNING * n or (k == "not_converged" and counts.get(k, 0)))
    ]
