"""What a trial's figures need of its per-TCPE results, gathered chunk by chunk in bounded memory.

Of the per-TCPE arrays (n_frames, n_tcpes) the figures (:mod:`tcpe_cli.output.figures`) draw only
three things: each TCPE's angle phi over the whole trial at the resolution of a figure (Fig. 4a),
its angle in the window around the most deformed frame (Fig. 4b), and how many frames it was valid
and in the combined group (the selection chart). :class:`FigureSummary` keeps just these while the
engine's chunks arrive (it is an ``on_chunk`` callback of :meth:`tcpe_cli.pipeline.Analysis.run`),
so the trial's per-TCPE arrays are never held whole. Its memory is bounded whatever the trial's
length: at most ``MAX_LINE_POINTS`` points for each of at most ``MAX_TCPE_LINES`` lines, the
window's frames (2 x ``WINDOW_HALF_WIDTH`` s at the trial's rate) for as many lines, and two counts
per TCPE.

No matplotlib here: a run builds the summary while the engine works and imports matplotlib only
to draw it.

References
----------
Solav, D., Rubin, M. B. and Wolf, A. (2014). Soft tissue artifact compensation using triangular
Cosserat point elements (TCPEs). Int. J. Eng. Sci. 85, 1-9, Figure 4 (the angles).
https://doi.org/10.1016/j.ijengsci.2014.07.001
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..engine import ClusterResult
    from ..pipeline.analysis import TrialResult

__all__ = [
    "MAX_LINE_POINTS",
    "MAX_TCPE_LINES",
    "WINDOW_HALF_WIDTH",
    "AngleLines",
    "FigureData",
    "FigureSummary",
    "combined_shares",
    "deformed_window",
    "shares_from_counts",
    "summarise_trial",
    "thin_lines",
]

#: Half the width of Figure 4b's window around the most deformed frame, s.
WINDOW_HALF_WIDTH = 0.5
#: Each single-TCPE line of Figure 4a has at most this many points. A longer trial is cut into
#: MAX_LINE_POINTS / 2 bins of consecutive frames (each narrower than half a pixel of the panel)
#: and the line goes through each bin's lowest and highest angle (the lowest first where the bin
#: ends higher than it starts): at the figure's resolution it covers the pixels of the line
#: through every frame. The per-frame lines of Figures 4-6 are drawn the same way.
MAX_LINE_POINTS = 4000
#: Figure 4 draws a line for at most this many TCPEs (spread evenly over the engine's order);
#: beyond it a band shows the range of all of them. A 14-marker cluster (364 TCPEs) has all.
MAX_TCPE_LINES = 400


@dataclass(frozen=True)
class AngleLines:
    """Single-TCPE angle lines of one panel of Figure 4, ready to draw.

    Attributes
    ----------
    times : (n_points,) ndarray, s.
    phi : (n_points, n_drawn) ndarray, deg; one column a drawn TCPE, NaN where it has no angle.
    band : (n_points, 2) ndarray, deg, or None: the lowest and highest angle of all TCPEs at each
        point, when not every TCPE has a line.
    """

    times: np.ndarray
    phi: np.ndarray
    band: np.ndarray | None = None


@dataclass(frozen=True)
class FigureData:
    """The per-TCPE part of a trial's figures (the rest is drawn from the per-frame results).

    Attributes
    ----------
    n_frames, n_tcpes : the trial's frames and TCPEs.
    drawn : (n_drawn,) int ndarray, the TCPEs with a line in Figure 4, in the engine's order.
    trial_lines : AngleLines of Figure 4a, the whole trial (a point a frame when it has at most
        MAX_LINE_POINTS frames, two a bin of frames otherwise).
    window : (start, stop, peak) of Figure 4b, as :func:`deformed_window` finds them.
    window_lines : AngleLines of Figure 4b, frames ``start:stop``, a point a frame.
    n_valid : (n_tcpes,) int64 ndarray, the frames in which each TCPE was valid.
    n_in_combined : (n_tcpes,) int64 ndarray, the valid frames in which each TCPE was in the
        combined group.
    """

    n_frames: int
    n_tcpes: int
    drawn: np.ndarray
    trial_lines: AngleLines
    window: tuple[int, int, int]
    window_lines: AngleLines
    n_valid: np.ndarray
    n_in_combined: np.ndarray

    @property
    def binned(self) -> bool:
        """Figure 4a's lines go through each bin's extremes, not through every frame."""
        return len(self.trial_lines.times) != self.n_frames

    def combined_shares(self) -> tuple[np.ndarray, np.ndarray]:
        """Each TCPE's share of its valid frames in the combined group, and the order high to
        low: :func:`shares_from_counts` of ``n_in_combined`` and ``n_valid``."""
        return shares_from_counts(self.n_in_combined, self.n_valid)


class FigureSummary:
    """Gathers a trial's :class:`FigureData` from the engine's chunks, in bounded memory.

    Parameters
    ----------
    times : (n_frames,) ndarray, s, increasing: the trial's ``times``.
    n_tcpes : the number of TCPEs.
    half_width : s, Figure 4b's window either side of the most deformed frame.
    max_points : the most points of a line of Figure 4a (at least 2).
    max_lines : the most TCPEs with a line in Figure 4 (at least 1).

    Call :meth:`add` (or the summary itself) with every chunk in frame order, per-TCPE arrays
    included, as ``Analysis.run(on_chunk=...)`` does; then :meth:`result`. The window of the most
    deformed frame is followed as the chunks come: a rolling history of the last frames (as many as
    a window reaches back) holds the frames before a new peak, and the frames after it are added
    as their chunks arrive, so a window may cross any number of chunk borders.

    Examples
    --------
    >>> from tcpe_cli.pipeline import Settings, prepare
    >>> from tcpe_cli.simulate import simulate_trial
    >>> analysis = prepare(simulate_trial(1, n_cycles=1), Settings())
    >>> summary = FigureSummary(analysis.trial.times, len(analysis.tcpe_labels))
    >>> tr = analysis.run(on_chunk=summary)  # the per-TCPE arrays are not kept
    >>> data = summary.result()
    >>> tr.result.phi is None, data.trial_lines.phi.shape == (tr.trial.n_frames, 35)
    (True, True)
    """

    def __init__(
        self,
        times: np.ndarray,
        n_tcpes: int,
        *,
        half_width: float = WINDOW_HALF_WIDTH,
        max_points: int = MAX_LINE_POINTS,
        max_lines: int = MAX_TCPE_LINES,
    ) -> None:
        if max_points < 2 or max_lines < 1:
            raise ValueError(
                f"max_points must be at least 2 and max_lines at least 1, got {max_points} "
                f"and {max_lines}"
            )
        self.times = np.asarray(times, dtype=np.float64)
        self.n_frames = n_frames = len(self.times)
        self.n_tcpes = n_tcpes
        self.half_width = half_width
        if n_tcpes <= max_lines:
            self.drawn = np.arange(n_tcpes)
        else:
            self.drawn = np.unique(np.linspace(0, n_tcpes - 1, max_lines).round().astype(np.intp))
        self._band = len(self.drawn) < n_tcpes
        n_cols = len(self.drawn) + 2 * self._band  # the drawn TCPEs, then the band's low, high
        self._max_points = max_points
        self._lines = _Envelope(self.times, n_cols, max_points, band=self._band)
        self._n_valid = np.zeros(n_tcpes, dtype=np.int64)
        self._n_in = np.zeros(n_tcpes, dtype=np.int64)
        self._next = 0
        # how far back a window reaches from its peak, in frames
        frames = np.arange(n_frames)
        starts = np.searchsorted(self.times, self.times - half_width, side="left")
        self._lookback = int((frames - starts).max()) if n_frames else 0
        self._history = np.empty((0, n_cols))
        # deformed_window's candidates in its order: largest ||E||_HD, largest max ||E||, middle
        self._windows = [_Window(n_cols) for _ in range(3)]

    def __call__(self, chunk: ClusterResult) -> None:
        self.add(chunk)

    def add(self, chunk: ClusterResult) -> None:
        """Take one chunk's per-TCPE angles, validity and selection.

        Raises
        ------
        ValueError : the chunk lacks the per-TCPE arrays, or does not follow the previous one.
        """
        if chunk.phi is None or chunk.valid is None or chunk.in_combined is None:
            raise ValueError("a chunk without its per-TCPE arrays: iter_chunks(keep_tcpes=True)")
        if chunk.start != self._next or chunk.stop > self.n_frames:
            raise ValueError(
                f"chunks must come in frame order within the trial's {self.n_frames} frames: "
                f"expected frames from {self._next}, got {chunk.start}-{chunk.stop}"
            )
        c0, c1 = chunk.start, chunk.stop
        self._next = c1
        valid = chunk.valid
        self._n_valid += valid.sum(0)
        self._n_in += (chunk.in_combined & valid).sum(0)
        phi = chunk.phi
        rows = phi[:, self.drawn]
        if self._band:
            rows = np.column_stack([rows, np.fmin.reduce(phi, axis=1), np.fmax.reduce(phi, axis=1)])
        self._lines.add(c0, rows)
        middle = np.full(c1 - c0, np.nan)
        if c0 <= self.n_frames // 2 < c1:
            middle[self.n_frames // 2 - c0] = 1.0
        for window, measure in zip(self._windows, (chunk.E_HD, chunk.E_max["all"], middle)):
            window.update(
                c0,
                rows,
                np.asarray(measure, dtype=np.float64),
                self._history,
                self.times,
                self.half_width,
            )
        if self._lookback:
            self._history = np.concatenate([self._history, rows])[-self._lookback :]

    def result(self) -> FigureData:
        """The summary of every chunk added.

        Raises
        ------
        ValueError : some of the trial's frames were not added.
        """
        if self._next != self.n_frames:
            raise ValueError(f"frames {self._next}-{self.n_frames} of the trial were not added")
        # deformed_window: the first measure defined (finite) somewhere, else the middle frame
        window = next((w for w in self._windows[:2] if w.finite), self._windows[2])
        start, stop, peak = window.start, window.stop, window.peak
        window_lines = thin_lines(
            self.times[start:stop], window.rows, self._max_points, band=self._band
        )
        return FigureData(
            n_frames=self.n_frames,
            n_tcpes=self.n_tcpes,
            drawn=self.drawn,
            trial_lines=self._lines.lines(),
            window=(start, stop, peak),
            window_lines=window_lines,
            n_valid=self._n_valid.copy(),
            n_in_combined=self._n_in.copy(),
        )


class _Window:
    """One candidate for Figure 4b's window: the first frame of the largest measure so far, and
    the rows of the frames around it seen so far."""

    def __init__(self, n_cols: int) -> None:
        self.best: float | None = None
        self.finite = False
        self.start = self.stop = self.peak = 0
        self.rows = np.empty((0, n_cols))

    def update(
        self,
        c0: int,
        rows: np.ndarray,
        measure: np.ndarray,
        history: np.ndarray,
        times: np.ndarray,
        half: float,
    ) -> None:
        """Take a chunk's rows (from frame c0) and measure; ``history`` holds the rows of the
        frames just before c0, as far back as a window reaches."""
        self._fill(c0, rows)  # the frames after a peak of an earlier chunk
        if np.isnan(measure).all():
            return
        self.finite |= bool(np.isfinite(measure).any())
        k = int(np.nanargmax(measure))  # the first of the chunk's largest, as np.nanargmax
        if self.best is not None and not measure[k] > self.best:
            return
        self.best, self.peak = float(measure[k]), c0 + k
        self.start = int(np.searchsorted(times, times[self.peak] - half, side="left"))
        self.stop = int(np.searchsorted(times, times[self.peak] + half, side="right"))
        self.rows = np.full((self.stop - self.start, rows.shape[1]), np.nan)
        before = c0 - self.start  # frames of earlier chunks, from the history
        if before > 0:
            self.rows[:before] = history[len(history) - before :]
        self._fill(c0, rows)

    def _fill(self, c0: int, rows: np.ndarray) -> None:
        lo, hi = max(self.start, c0), min(self.stop, c0 + len(rows))
        if hi > lo:
            self.rows[lo - self.start : hi - self.start] = rows[lo - c0 : hi - c0]


class _Envelope:
    """Figure 4a's lines: every frame of a short trial, or each bin's extremes and the order the
    line passes them (which of its first and last frames is higher) for a long one."""

    def __init__(self, times: np.ndarray, n_cols: int, max_points: int, *, band: bool) -> None:
        self.times = times
        self.band = band  # the last two columns are the band's low and high
        n_frames = len(times)
        self.exact = n_frames <= max_points
        self.n_bins = n_frames if self.exact else max_points // 2
        # bin b holds frames edges[b]:edges[b + 1]; frame f is in bin f * n_bins // n_frames
        b = np.arange(self.n_bins + 1, dtype=np.int64)
        self.edges = (b * n_frames + self.n_bins - 1) // max(self.n_bins, 1)
        self.low = np.full((self.n_bins, n_cols), np.nan)
        if not self.exact:
            self.high = np.full_like(self.low, np.nan)
            self.first = np.full_like(self.low, np.nan)
            self.last = np.full_like(self.low, np.nan)

    def add(self, c0: int, rows: np.ndarray) -> None:
        if self.exact:
            self.low[c0 : c0 + len(rows)] = rows
            return
        frames = np.arange(c0, c0 + len(rows), dtype=np.int64)
        bins = frames * self.n_bins // len(self.times)
        seg = np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]])  # a segment of each bin
        ends = np.r_[seg[1:], len(rows)]
        b = bins[seg]
        self.low[b] = np.fmin(self.low[b], np.fmin.reduceat(rows, seg, axis=0))
        self.high[b] = np.fmax(self.high[b], np.fmax.reduceat(rows, seg, axis=0))
        opens = frames[seg] == self.edges[b]  # the segment starts its bin
        self.first[b[opens]] = rows[seg[opens]]
        self.last[b] = rows[ends - 1]

    def lines(self) -> AngleLines:
        """The lines of every column added (the band's two last), a point a frame or two a bin."""
        n_lines = self.low.shape[1] - 2 * self.band
        if self.exact:
            band = self.low[:, n_lines:] if self.band else None
            return AngleLines(self.times.copy(), self.low[:, :n_lines], band)
        times = np.stack([self.times[self.edges[:-1]], self.times[self.edges[1:] - 1]], 1)
        low, high = self.low[:, :n_lines], self.high[:, :n_lines]
        rising = (self.first[:, :n_lines] <= self.last[:, :n_lines])[:, None]
        pair = np.where(rising, np.stack([low, high], 1), np.stack([high, low], 1))
        band = None
        if self.band:  # the lowest low and the highest high of each bin, at both its points
            band = np.repeat(np.column_stack([self.low[:, -2], self.high[:, -1]]), 2, axis=0)
        return AngleLines(times.ravel(), pair.reshape(2 * self.n_bins, n_lines), band)


def thin_lines(
    times: np.ndarray, values: np.ndarray, max_points: int = MAX_LINE_POINTS, *, band: bool = False
) -> AngleLines:
    """Lines through ``values`` with at most ``max_points`` points, drawn as Figure 4a's are.

    Parameters
    ----------
    times : (n_frames,) ndarray, s, increasing.
    values : (n_frames, n_cols) ndarray; one column a line, NaN where it has no value.
    max_points : at least 2. A longer series is cut into ``max_points // 2`` bins of consecutive
        frames and its line goes through each bin's lowest and highest value, in the order the
        line passes them (low first where the bin's last frame is higher than its first).
    band : the last two columns are a band's low and high: returned as ``band``, the lowest
        low and highest high of each bin.

    Returns
    -------
    AngleLines : ``times`` (n_points,), ``phi`` (n_points, n_lines) the lines, ``band``.

    Examples
    --------
    >>> t = np.arange(10.0)
    >>> lines = thin_lines(t, np.c_[[0, 5, 1, 2, 3, 4, 9, 5, 6, 7.0]], max_points=4)
    >>> lines.times.tolist(), lines.phi[:, 0].tolist()
    ([0.0, 4.0, 5.0, 9.0], [0.0, 5.0, 4.0, 9.0])
    """
    values = np.asarray(values, dtype=np.float64)
    envelope = _Envelope(
        np.asarray(times, dtype=np.float64), values.shape[1], max_points, band=band
    )
    envelope.add(0, values)
    return envelope.lines()


def deformed_window(
    times: np.ndarray,
    E_HD: np.ndarray,
    fallback: np.ndarray | None = None,
    half_width: float = WINDOW_HALF_WIDTH,
) -> tuple[int, int, int]:
    """Figure 4b's frames: ``half_width`` s either side of the frame of largest ||E||_HD.

    Parameters
    ----------
    times : (n_frames,) ndarray, s.
    E_HD : (n_frames,) ndarray, ||E||_HD, NaN where undefined.
    fallback : (n_frames,) ndarray, used where E_HD is NaN in every frame (max ||E|| of all TCPEs).
    half_width : s.

    Returns
    -------
    (start, stop, peak) : the window is frames ``start:stop`` (clipped to the trial); ``peak`` the
    most deformed frame (the middle frame when no measure is defined anywhere).

    Examples
    --------
    >>> t = np.arange(10) / 4.0
    >>> deformed_window(t, np.array([0, 0, 0, 0, 0, 0, 0, 0, 1, 0.0]))
    (6, 10, 8)
    """
    peak = len(times) // 2
    for measure in (E_HD, fallback):
        if measure is not None and np.isfinite(measure).any():
            peak = int(np.nanargmax(measure))
            break
    if len(times) == 0:
        return 0, 0, 0
    start = int(np.searchsorted(times, times[peak] - half_width, side="left"))
    stop = int(np.searchsorted(times, times[peak] + half_width, side="right"))
    return start, stop, peak


def combined_shares(in_combined: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each TCPE's share of its valid frames in the combined group, and the order high to low.

    Parameters
    ----------
    in_combined, valid : (n_frames, n_tcpes) bool ndarrays.

    Returns
    -------
    share, order : as :func:`shares_from_counts`.

    Examples
    --------
    >>> valid = np.array([[1, 1, 0], [1, 1, 0], [1, 0, 0]], bool)
    >>> share, order = combined_shares(valid & [[1, 1, 0], [0, 1, 0], [0, 0, 0]], valid)
    >>> share.round(3).tolist(), order.tolist()
    ([0.333, 1.0, nan], [1, 0, 2])
    """
    return shares_from_counts((in_combined & valid).sum(0), valid.sum(0))


def shares_from_counts(n_in: np.ndarray, n_valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each TCPE's share of its valid frames in the combined group, and the order high to low.

    Parameters
    ----------
    n_in : (n_tcpes,) int ndarray, the valid frames in which each TCPE was in the combined group.
    n_valid : (n_tcpes,) int ndarray, the frames in which each TCPE was valid.

    Returns
    -------
    share : (n_tcpes,) ndarray in [0, 1]; NaN for a TCPE never valid.
    order : (n_tcpes,) int ndarray, TCPE indices by share, highest first (ties in TCPE order,
        never-valid TCPEs last).

    Examples
    --------
    >>> share, order = shares_from_counts(np.array([1, 2, 0]), np.array([3, 2, 0]))
    >>> share.round(3).tolist(), order.tolist()
    ([0.333, 1.0, nan], [1, 0, 2])
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(n_valid > 0, n_in / np.maximum(n_valid, 1), np.nan)
    order = np.argsort(-np.nan_to_num(share, nan=-1.0), kind="stable")
    return share, order


def summarise_trial(tr: TrialResult, **kwargs) -> FigureData:
    """The FigureData of a trial analysed with its per-TCPE arrays kept, as one chunk.

    Parameters
    ----------
    tr : TrialResult from ``analyse_trial(..., keep_tcpes=True)``.
    **kwargs : FigureSummary's keywords.

    Raises
    ------
    ValueError : the per-TCPE arrays were not kept.
    """
    r = tr.result
    if r.phi is None or r.in_combined is None or r.valid is None:
        raise ValueError(
            "the figures need the per-TCPE arrays: analyse_trial(..., keep_tcpes=True), or a "
            "FigureSummary fed by Analysis.run(on_chunk=...)"
        )
    summary = FigureSummary(tr.trial.times, len(tr.tcpe_labels), **kwargs)
    summary.add(r)
    return summary.result()
