"""The whole TCPE analysis of one marker cluster, chunk by chunk over frames.

``iter_chunks`` yields the estimates of consecutive blocks of frames, so the engine's working memory
does not grow with the trial's length; ``analyse_cluster`` gathers them into one result. The blocks
are analysed in ``EngineSettings.threads`` threads and yielded in frame order.

Inside a chunk, arrays are TCPEs (or components) first and frames last, (n_tcpes, n_frames) and
(4, n_tcpes, n_frames): the engine's working layout, in which every step is a pass over contiguous
frames. The results are turned back to frames first.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field, fields

import numpy as np

from ..system.process import available_cores
from .extended import (
    marker_weights,
    relative_translation_norms,
    soft_weights,
    tcpe_soft_mean,
    tcpe_weighted_rigid_fit,
    weighted_translation,
)
from .groups import normalise, relative_rotation_norms, select_group
from .lsq import cluster_fits
from .poses import group_vertices, translation, translations
from .rotations import angle_about_axis_cf, angle_about_axis_quat, karcher_mean_cf, matrix_from_quat
from .tcpe import kinematics_cf, triangle_indices

__all__ = [
    "EXTENDED",
    "GROUP3",
    "GROUPS",
    "METHODS",
    "PER_TCPE_FIELDS",
    "ClusterResult",
    "EngineSettings",
    "analyse_cluster",
    "iter_chunks",
]

#: Every estimate of the rotation, in the order of the outputs: the truth, the paper's six
#: (sec. 2.3-2.4), then the estimates beyond the paper (:mod:`tcpe_cli.engine.extended`).
METHODS = ("true", "all", "combined", "E", "dphi", "HD", "RB", "soft", "wRB", "combined3")
#: The estimates beyond the paper: the soft-weighted Karcher mean of the TCPEs, the rigid fit
#: with each marker weighted by its triangles in the combined group, and the average of the
#: group filtered by three measures, the relative translation between TCPEs the third.
EXTENDED = ("soft", "wRB", "combined3")
#: The soft weights' least scale: a threshold of 0 keeps, softly, only the TCPEs of N = 0.
SOFT_SCALE_MIN = 1e-12
#: The TCPE groups whose rotations are averaged (sec. 2.3 and 3).
GROUPS = ("all", "combined", "E", "dphi")
#: The group beyond the paper: filtered by N_combined3 = (N_E + N_dphi + N_t) / 3.
GROUP3 = "combined3"

#: The per-TCPE arrays of a ClusterResult, (n_frames, n_tcpes) each.
PER_TCPE_FIELDS = (
    "valid",
    "E_norm",
    "phi",
    "dphi_norm",
    "N_E",
    "N_dphi",
    "N_combined",
    "in_E",
    "in_dphi",
    "in_combined",
    "dt_norm",
    "N_t",
    "in_combined3",
)


@dataclass(frozen=True)
class EngineSettings:
    """Settings of the filter and of the average.

    Attributes
    ----------
    threshold : a TCPE is in a group where its N <= threshold (sec. 2.3: 0.1).
    min_group : the least number of TCPEs in a group (sec. 2.3: 3).
    tol : the Karcher iteration stops when its update is below this, rad.
    max_iter : Karcher iterations at most.
    chunk_elements : working-memory budget of one chunk, in float64 elements of its largest
        pairwise array (about 8 bytes each); sets how many frames are processed at once.
    threads : chunks analysed at once, each in a thread (numpy releases the GIL in its loops);
        None means one per core. The results do not depend on it: every chunk is computed alone.
        No more threads are started than the cores this process may use: more would only hold
        two more chunks each in memory and take turns on the same cores (measured: 1000 threads
        on 2 cores took 2 GB and 2.5 times as long).

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           sec. 2.3 (threshold, group size) and eqs. 18-19.
           https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    >>> from tcpe_cli.engine import EngineSettings
    >>> settings = EngineSettings()
    >>> settings.threshold, settings.min_group
    (0.1, 3)
    >>> EngineSettings(threshold=2)
    Traceback (most recent call last):
        ...
    ValueError: threshold must be in [0, 1], got 2
    """

    threshold: float = 0.1
    min_group: int = 3
    tol: float = 1e-12
    max_iter: int = 100
    chunk_elements: int = 2_000_000
    threads: int | None = None

    def __post_init__(self) -> None:
        if not 0 <= self.threshold <= 1:
            raise ValueError(f"threshold must be in [0, 1], got {self.threshold}")
        if self.min_group < 1:
            raise ValueError(f"min_group must be at least 1, got {self.min_group}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"threads must be at least 1, got {self.threads}")

    def chunk_frames(self, n_tcpes: int) -> int:
        per_frame = 64 * n_tcpes  # the per-TCPE arrays and a block of relative rotations
        return max(1, min(8192, self.chunk_elements // max(per_frame, 1)))


@dataclass
class ClusterResult:
    """Estimates for a block of frames (a chunk) or a whole trial.

    Per frame (first axis n_frames; angles in degrees):
    ``quaternions[m]`` (n_frames, 4) with w >= 0 (``rotations[m]``, (n_frames, 3, 3), the same
    as matrices, made on demand) and
    ``angles[m]`` (n_frames,) phi(a3) for every method m of METHODS ('true' only with reference
    markers); NaN where the method has no estimate. ``E_HD`` ||E|| of the homogeneous fit;
    ``n_valid`` valid TCPEs; ``group_size[g]`` TCPEs in group g; ``E_max[g]`` and ``dphi_max[g]``
    (deg) the largest ||E|| and ||dphi|| in group g ('all', 'combined', 'E', 'dphi',
    'combined3'); ``converged`` False where a Karcher mean (a group's, or the soft one's)
    reached max_iter; ``HD_conditioning`` the
    smallest over the largest eigenvalue of sum dX (x) dX over the markers visible in the frame
    (NaN with fewer than 4), how far from planar the homogeneous fit's reference configuration
    is (``lsq.HD_CONDITIONING_LIMIT``); ``translations[m]`` (n_frames, 3), mm, the translation t
    of each estimate's pose x = R X + t (eq. 1), least-squares for its rotation (:mod:`.poses`);
    NaN where the method has no estimate.

    Per frame and TCPE (n_frames, n_tcpes), None when not kept: ``valid``, ``E_norm``,
    ``phi`` (deg), ``dphi_norm`` (deg), ``N_E``, ``N_dphi``, ``N_combined``, ``in_E``,
    ``in_dphi``, ``in_combined``; beyond the paper ``dt_norm`` (mm, the relative translation
    between TCPEs, :func:`~tcpe_cli.engine.extended.relative_translation_norms`), ``N_t`` (its
    eq. 17) and ``in_combined3``.

    Examples
    --------
    A rigid cluster turning about z by 0, 10, ... 40 degrees: every method finds the angles, and
    no TCPE is strained.

    >>> import numpy as np
    >>> from tcpe_cli.engine import analyse_cluster
    >>> X = np.array([[0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30.]])
    >>> c, s = np.cos(np.radians([0, 10, 20, 30, 40])), np.sin(np.radians([0, 10, 20, 30, 40]))
    >>> Q = np.stack([[[ci, -si, 0], [si, ci, 0], [0, 0, 1]] for ci, si in zip(c, s)])
    >>> res = analyse_cluster(np.einsum("fij,mj->fmi", Q, X), X, [0, 0, 1])
    >>> res.n_frames, res.counts["no_tcpe_estimate"], res.E_norm.shape  # 4 TCPEs
    (5, 0, (5, 4))
    >>> print(np.round(res.angles["combined"], 6), np.round(res.angles["RB"], 6))
    [ 0. 10. 20. 30. 40.] [ 0. 10. 20. 30. 40.]
    >>> print(np.round(res.E_max["all"], 6))
    [0. 0. 0. 0. 0.]
    >>> np.allclose(res.rotations["HD"], Q)
    True
    """

    start: int
    stop: int
    triangles: np.ndarray
    quaternions: dict[str, np.ndarray]
    angles: dict[str, np.ndarray]
    E_HD: np.ndarray
    n_valid: np.ndarray
    group_size: dict[str, np.ndarray]
    E_max: dict[str, np.ndarray]
    dphi_max: dict[str, np.ndarray]
    converged: np.ndarray
    HD_conditioning: np.ndarray
    translations: dict[str, np.ndarray]
    valid: np.ndarray | None = None
    E_norm: np.ndarray | None = None
    phi: np.ndarray | None = None
    dphi_norm: np.ndarray | None = None
    N_E: np.ndarray | None = None
    N_dphi: np.ndarray | None = None
    N_combined: np.ndarray | None = None
    in_E: np.ndarray | None = None
    in_dphi: np.ndarray | None = None
    in_combined: np.ndarray | None = None
    dt_norm: np.ndarray | None = None
    N_t: np.ndarray | None = None
    in_combined3: np.ndarray | None = None
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.stop - self.start

    @property
    def rotations(self) -> dict[str, np.ndarray]:
        """Every estimate as (n_frames, 3, 3) rotation matrices (NaN where none)."""
        return {m: matrix_from_quat(q) for m, q in self.quaternions.items()}

    @classmethod
    def concatenate(cls, chunks: list[ClusterResult]) -> ClusterResult:
        """One result from consecutive chunks (counts are recomputed)."""
        return cls.gather(chunks, chunks[-1].stop - chunks[0].start)

    @classmethod
    def gather(cls, chunks: Iterable[ClusterResult], n_frames: int) -> ClusterResult:
        """One result of ``n_frames`` from consecutive chunks, each copied into arrays made
        for the whole trial when the first arrives: the chunks need not be kept until the last
        (a list of them and its concatenation would hold every array twice). Counts are
        recomputed.

        Raises
        ------
        ValueError : no chunk, or chunks that do not cover the ``n_frames`` frames in order.
        """
        merged: dict | None = None
        start = stop = 0
        for chunk in chunks:
            if merged is None:
                start = stop = chunk.start
                merged = {"start": start, "stop": start + n_frames, "triangles": chunk.triangles}
                for f in fields(cls):
                    value = getattr(chunk, f.name)
                    if f.name in merged or f.name == "counts" or value is None:
                        continue
                    if isinstance(value, dict):
                        merged[f.name] = {
                            k: np.empty((n_frames, *v.shape[1:]), v.dtype) for k, v in value.items()
                        }
                    else:
                        merged[f.name] = np.empty((n_frames, *value.shape[1:]), value.dtype)
            if chunk.start != stop:
                raise ValueError(f"chunks out of order: frames {chunk.start}- after {stop}")
            rows = slice(chunk.start - start, chunk.stop - start)
            for name, target in merged.items():
                if isinstance(target, dict):
                    for k, array in target.items():
                        array[rows] = getattr(chunk, name)[k]
                elif isinstance(target, np.ndarray) and name != "triangles":
                    target[rows] = getattr(chunk, name)
            stop = chunk.stop
        if merged is None or stop != start + n_frames:
            raise ValueError(f"chunks of {stop - start} frames for {n_frames}")
        result = cls(**merged)
        result.counts = frame_counts(result)
        return result


def frame_counts(result: ClusterResult) -> dict[str, int]:
    """How many frames lack each estimate (NaN is counted, never raised)."""
    counts = {
        "frames": result.n_frames,
        "no_tcpe_estimate": int(np.isnan(result.angles["all"]).sum()),
        "no_HD": int(np.isnan(result.angles["HD"]).sum()),
        "no_RB": int(np.isnan(result.angles["RB"]).sum()),
        "not_converged": int((~result.converged).sum()),
    }
    if "true" in result.angles:
        counts["no_true"] = int(np.isnan(result.angles["true"]).sum())
    return counts


def iter_chunks(
    points: np.ndarray,
    reference: np.ndarray,
    axis: np.ndarray,
    *,
    true_points: np.ndarray | None = None,
    true_reference: np.ndarray | None = None,
    settings: EngineSettings = EngineSettings(),
    keep_tcpes: bool = True,
) -> Iterator[ClusterResult]:
    """Yield the estimates of consecutive blocks of frames, in order; see ``analyse_cluster``.

    Up to ``settings.threads`` blocks are analysed at once, each alone, so the results do not
    depend on the number of threads; at most two blocks per thread are held in memory.

    Examples
    --------
    With a small working-memory budget, 5 frames of a 4-marker cluster come in blocks of 2; the
    blocks joined give the estimates of ``analyse_cluster`` (to rounding: the blocks differ):

    >>> import numpy as np
    >>> from tcpe_cli.engine import ClusterResult, EngineSettings, analyse_cluster, iter_chunks
    >>> X = np.array([[0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30.]])
    >>> points = X + np.arange(5.0)[:, None, None]  # (5, 4, 3), translated frame by frame
    >>> settings = EngineSettings(chunk_elements=512, threads=1)
    >>> chunks = list(iter_chunks(points, X, [0, 0, 1], settings=settings))
    >>> [(chunk.start, chunk.stop) for chunk in chunks]
    [(0, 2), (2, 4), (4, 5)]
    >>> joined = ClusterResult.concatenate(chunks)
    >>> whole = analyse_cluster(points, X, [0, 0, 1])
    >>> all(np.allclose(joined.quaternions[m], whole.quaternions[m]) for m in whole.quaternions)
    True
    """
    points = np.asarray(points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    n_frames, n_markers, _ = points.shape
    if n_markers < 3:
        raise ValueError(f"a cluster needs at least 3 markers, got {n_markers}")
    if reference.shape != (n_markers, 3):
        raise ValueError(f"reference must be ({n_markers}, 3), got {reference.shape}")
    if (true_points is None) != (true_reference is None):
        raise ValueError("true_points and true_reference go together")
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    triangles = triangle_indices(n_markers)
    step = settings.chunk_frames(len(triangles))

    def chunk(start: int) -> ClusterResult:
        stop = min(start + step, n_frames)
        true_chunk = None if true_points is None else true_points[start:stop]
        return _analyse_chunk(
            points[start:stop],
            reference,
            axis,
            triangles,
            true_chunk,
            true_reference,
            settings,
            keep_tcpes,
            start,
        )

    starts = range(0, n_frames, step)
    threads = min(settings.threads or available_cores(), available_cores(), len(starts))
    if threads <= 1:
        yield from map(chunk, starts)
        return
    # in frame order, with at most two chunks per thread in flight, so memory stays bounded
    with ThreadPoolExecutor(max_workers=threads) as pool:
        pending: deque[Future] = deque()
        for start in starts:
            if len(pending) == 2 * threads:
                yield pending.popleft().result()
            pending.append(pool.submit(chunk, start))
        while pending:
            yield pending.popleft().result()


def analyse_cluster(
    points: np.ndarray,
    reference: np.ndarray,
    axis: np.ndarray,
    *,
    true_points: np.ndarray | None = None,
    true_reference: np.ndarray | None = None,
    settings: EngineSettings = EngineSettings(),
    keep_tcpes: bool = True,
) -> ClusterResult:
    """TCPE, homogeneous-deformation and rigid-body rotations of a cluster, frame by frame.

    The engine beneath :func:`tcpe_cli.analyse`, for marker arrays from any reader
    (kineticstoolkit, pyomeca, a lab's own format): no file, no labels, no selection.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) array_like, mm. The cluster's markers frame by frame
        (frames first, then markers, then x, y, z), at least 3 markers; NaN where a marker is
        missing. A missing marker leaves that frame's TCPEs with it out; the frame has TCPE
        estimates while ``settings.min_group`` TCPEs remain (the fits need 4 markers for HD,
        3 for RB).
    reference : (n_markers, 3) array_like, mm. The same markers in the reference
        configuration, usually one frame of ``points`` (``points[0]``) or a static trial.
    axis : (3,) array_like. The axis a3 of the angles phi(a3), in the lab's frame (normalised
        here): a lab axis (``[0, 0, 1]``) or the direction between two markers.
    true_points : (n_frames, m, 3) array_like, mm, optional. Markers of a rigid body that moves
        with the bone (the ground truth): their rigid-body fit (eq. 23) is the 'true' rotation.
    true_reference : (m, 3) array_like, mm, optional. Those markers in the reference
        configuration; given with ``true_points`` or not at all.
    settings : EngineSettings. The filter (threshold, min_group), the Karcher iteration and the
        threads; the defaults are the paper's.
    keep_tcpes : keep the per-TCPE arrays (n_frames, n_tcpes); False keeps only per-frame ones.

    Millimetres are the unit of every length here and in a :class:`~tcpe_cli.trial.Trial`;
    the rotations, angles and strains do not depend on it (every tolerance of the engine is
    relative to the cluster's size), but points and references must share one unit.

    Returns
    -------
    ClusterResult
        Per frame, for each method m of :data:`METHODS` ('true' only with ``true_points``):
        ``angles[m]`` (n_frames,), deg, phi(a3) of eqs. 12-13; ``quaternions[m]``
        (n_frames, 4), the rotation from the reference configuration, scalar first
        (w, x, y, z, w >= 0; scipy's ``Rotation.from_quat`` takes ``q[:, [1, 2, 3, 0]]``);
        ``rotations[m]`` (n_frames, 3, 3), the same as matrices. NaN where a method has no
        estimate; ``counts`` says how many frames lack each. Also ``E_HD`` (||E|| of the
        homogeneous fit), ``n_valid``, ``group_size``, ``E_max``, ``dphi_max`` (deg),
        ``converged`` and ``HD_conditioning``, (n_frames,) each or a dict of them by group;
        ``triangles`` (n_tcpes, 3), the marker indices of each TCPE; and with ``keep_tcpes``
        the per-TCPE arrays (``E_norm``, ``phi``, ``N_combined``, ``in_combined``...),
        (n_frames, n_tcpes) each.

    Raises
    ------
    ValueError
        Fewer than 3 markers, a reference of the wrong shape, only one of true_points and
        true_reference, or no frame.

    See Also
    --------
    tcpe_cli.analyse : the same analysis of a trial file or a Trial, with the tables and the
        report of ``tcpe run``.
    iter_chunks : the same, block by block of frames, in bounded memory.

    Notes
    -----
    Sec. 2.1 (eqs. 5-10, 14) for each TCPE's rotation and strain, sec. 2.2 (eqs. 15-16) for the
    relative rotations, sec. 2.3 (eq. 17 and the groups) and eqs. 18-19 for the groups' average
    rotations, sec. 2.4 (eqs. 20-23) for the least-squares fits, and eqs. 12-13 for every angle
    phi(a3) [1]_.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           secs. 2.1-2.4, eqs. 5-23. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    A cluster of 4 markers (mm) turning by 0.3 rad about z, one frame:

    >>> import numpy as np
    >>> from tcpe_cli.engine import analyse_cluster
    >>> X = np.array([[0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30.]])
    >>> c, s = np.cos(0.3), np.sin(0.3)
    >>> Q = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    >>> res = analyse_cluster((X @ Q.T)[None], X, [0, 0, 1])
    >>> round(float(res.angles['combined'][0]), 6), round(float(np.degrees(0.3)), 6)
    (17.188734, 17.188734)

    A soft cluster of the sample data (markers 5-11 of a pendulum whose rigid rod, markers
    1-4, gives the true angle), as arrays of (frames, markers, 3) in mm, to a table; the same
    markers in metres give the same angles:

    >>> import tempfile
    >>> import pandas as pd
    >>> import tcpe_cli
    >>> from tcpe_cli.simulate import write_sample_data
    >>> sample = tempfile.TemporaryDirectory()  # the sample data, as 'tcpe simulate' writes them
    >>> path = write_sample_data(sample.name, n_trials=1)[0]  # pendulum_trial1.c3d
    >>> xyz = tcpe_cli.read_trial(path).points  # (1098, 11, 3), mm
    >>> soft, rod = xyz[:, 4:11], xyz[:, :4]
    >>> res = analyse_cluster(soft, soft[0], xyz[0, 1] - xyz[0, 0], true_points=rod,
    ...                       true_reference=rod[0])
    >>> table = pd.DataFrame({f"phi_{m}": a for m, a in res.angles.items()})
    >>> table.shape, res.triangles.shape  # 10 estimates; 35 TCPEs of 7 markers
    ((1098, 10), (35, 3))
    >>> error = table["phi_combined"] - table["phi_true"]
    >>> bool(np.sqrt(np.mean(error**2)) < 0.5)  # RMSE, deg
    True
    >>> in_m = analyse_cluster(soft / 1000, soft[0] / 1000, xyz[0, 1] - xyz[0, 0])
    >>> bool(np.allclose(in_m.angles["combined"], res.angles["combined"], atol=1e-9))
    True
    >>> sample.cleanup()
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim == 3 and points.shape[0] == 0:
        raise ValueError("points hold no frame")
    n_frames = points.shape[0] if points.ndim else 0  # iter_chunks refuses other shapes
    chunks = iter_chunks(
        points,
        reference,
        axis,
        true_points=true_points,
        true_reference=true_reference,
        settings=settings,
        keep_tcpes=keep_tcpes,
    )
    return ClusterResult.gather(chunks, n_frames)


def _analyse_chunk(
    x, X, a3, triangles, y, Y, settings: EngineSettings, keep_tcpes: bool, start: int
) -> ClusterResult:
    n = x.shape[0]
    # sec. 2.1: every TCPE's rotation and strain (eqs. 5-10, 14); TCPEs first, frames last
    x_cf = np.ascontiguousarray(x.transpose(2, 1, 0))  # (3, n_markers, n_frames)
    kin = kinematics_cf(x_cf, X.T, triangles)
    valid, E_norm, q = kin["valid"], kin["E_norm"], kin["q"]
    n_valid = valid.sum(0)
    enough = n_valid >= settings.min_group
    # sec. 2.2: relative rotations (eqs. 15-16)
    dphi_norm = relative_rotation_norms(q, valid)
    # sec. 2.3: normalised measures (eq. 17) and the groups
    take_part = valid & enough
    N_E = normalise(E_norm, take_part)
    N_dphi = normalise(dphi_norm, take_part)
    N_combined = (N_E + N_dphi) / 2
    in_group = {
        "all": take_part,
        "combined": select_group(N_combined, take_part, settings.threshold, settings.min_group),
        "E": select_group(N_E, take_part, settings.threshold, settings.min_group),
        "dphi": select_group(N_dphi, take_part, settings.threshold, settings.min_group),
    }
    # the average rotation of each group (eqs. 18-19), all four at once
    quaternions, ok = _group_means(q, take_part, in_group, GROUPS, enough, settings)
    converged = np.ones(n, dtype=bool)
    converged[enough] = ok
    # sec. 2.4: the least-squares fits of the whole cluster (eqs. 22-23)
    fits = cluster_fits(x, X, y, Y)
    quaternions["HD"], quaternions["RB"] = fits["HD"], fits["RB"]
    if y is not None:
        quaternions = {"true": fits["true"], **quaternions}
    translations = _translations(x, X, y, Y, quaternions, in_group, triangles)
    # beyond the paper: the same TCPEs, weighted smoothly by N_combined (a weighted eq. 19),
    # and a rigid fit (a weighted eq. 23) of the markers weighted by their combined triangles
    # (N_combined is NaN, so the weight 0, for a TCPE that takes no part)
    soft = soft_weights(
        N_combined.T, max(settings.threshold, SOFT_SCALE_MIN), min_group=settings.min_group
    ).T
    quaternions["soft"], soft_converged = tcpe_soft_mean(
        q.transpose(2, 1, 0), soft.T, tol=settings.tol, max_iter=settings.max_iter
    )
    converged &= soft_converged
    translations["soft"] = weighted_translation(
        x, X, quaternions["soft"], marker_weights(soft.T, triangles, len(X))
    )
    weighted = tcpe_weighted_rigid_fit(
        x, X, marker_weights(in_group["combined"].T.astype(np.float64), triangles, len(X))
    )
    quaternions["wRB"], translations["wRB"] = weighted["q"], weighted["t"]
    # a third measure of each TCPE, the relative translation between TCPEs (after Solav et al.
    # 2016), normalised as eq. 17, and the group filtered by the three measures' mean, averaged
    # as eqs. 18-19 (in a call of its own: the paper's four are computed as they always were)
    _, dt_norm = relative_translation_norms(x_cf, X.T, triangles, kin["R"], take_part)
    N_t = normalise(dt_norm, take_part)
    in_group[GROUP3] = select_group(
        (N_E + N_dphi + N_t) / 3, take_part, settings.threshold, settings.min_group
    )
    # (a frame whose group is the combined group's has its mean: only the others are averaged)
    same = (in_group[GROUP3] == in_group["combined"]).all(0)
    averaged = enough & ~same
    q3, ok3 = _group_means(q, take_part, in_group, (GROUP3,), averaged, settings)
    converged[averaged] &= ok3
    q3[GROUP3][same] = quaternions["combined"][same]
    quaternions.update(q3)
    translations.update(_translations(x, X, None, None, q3, in_group, triangles))
    names = list(quaternions)
    all_angles = np.degrees(angle_about_axis_quat(np.stack([quaternions[m] for m in names], 1), a3))
    angles = {m: all_angles[:, k] for k, m in enumerate(names)}
    dphi_deg = np.degrees(dphi_norm)
    group_size, E_max, dphi_max = {}, {}, {}
    for g, mask in in_group.items():
        group_size[g] = mask.sum(0)
        E_max[g] = _masked_max(E_norm, mask)
        dphi_max[g] = _masked_max(dphi_deg, mask)
    result = ClusterResult(
        start=start,
        stop=start + n,
        triangles=triangles,
        quaternions=quaternions,
        angles=angles,
        E_HD=fits["E_HD"],
        n_valid=n_valid,
        group_size=group_size,
        E_max=E_max,
        dphi_max=dphi_max,
        converged=converged,
        HD_conditioning=fits["HD_conditioning"],
        translations=translations,
    )
    if keep_tcpes:  # (n_frames, n_tcpes), as the outputs are
        result.valid = valid.T
        result.E_norm = E_norm.T
        result.phi = np.degrees(angle_about_axis_cf(q, a3)).T
        result.dphi_norm = dphi_deg.T
        result.N_E, result.N_dphi, result.N_combined = N_E.T, N_dphi.T, N_combined.T
        result.in_E, result.in_dphi = in_group["E"].T, in_group["dphi"].T
        result.in_combined = in_group["combined"].T
        result.dt_norm, result.N_t, result.in_combined3 = dt_norm.T, N_t.T, in_group[GROUP3].T
    result.counts = frame_counts(result)
    return result


def _group_means(
    q: np.ndarray,
    take_part: np.ndarray,
    in_group: dict[str, np.ndarray],
    groups: tuple[str, ...],
    enough: np.ndarray,
    settings: EngineSettings,
) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The average rotation (eqs. 18-19) of each of the groups, at once: every frame with an
    estimate (``enough``) is a set of each group, with all TCPEs as members, weighted
    1 / (group size) or 0. Returns each group's (n_frames, 4) quaternions (NaN where not
    enough) and, for the frames with an estimate, whether every group's mean converged."""
    n_tcpes, n = take_part.shape
    frames = slice(None) if enough.all() else np.flatnonzero(enough)
    quaternions = {g: np.full((n, 4), np.nan) for g in groups}
    if not enough.any():
        return quaternions, np.ones(0, dtype=bool)
    members = np.stack([in_group[g][:, frames] for g in groups], axis=1)  # (tcpes, groups, f)
    weights = members * (1.0 / np.maximum(members.sum(0), 1))
    q_members = np.where(take_part[:, frames], q[:, :, frames], 0.0)[:, :, None]
    q_members = np.broadcast_to(q_members, (4,) + members.shape)
    q_avg, ok = karcher_mean_cf(
        q_members.reshape(4, n_tcpes, -1),
        weights.reshape(n_tcpes, -1),
        tol=settings.tol,
        max_iter=settings.max_iter,
    )
    q_avg = q_avg.reshape(4, len(groups), -1)
    for k, g in enumerate(groups):
        quaternions[g][frames] = q_avg[:, k].T
    converged = np.asarray(ok.reshape(len(groups), -1).all(0))
    return quaternions, converged


def _translations(x, X, y, Y, quaternions, in_group, triangles) -> dict[str, np.ndarray]:
    """Each estimate's translation t = c(x) - R c(X) (eq. 20) over the markers it rests on: a
    TCPE group's vertices, the fits' visible markers, the truth's reference markers."""
    cluster = {m: q for m, q in quaternions.items() if m != "true"}
    used = {m: group_vertices(in_group[m], triangles, len(X)) for m in cluster if m in in_group}
    out = translations(x, X, cluster, used)
    if "true" in quaternions:
        out = {"true": translation(y, Y, quaternions["true"]), **out}
    return out


def _masked_max(values: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Largest value of each frame's masked entries; NaN where none."""
    out = np.where(mask, values, -np.inf).max(0)
    return np.where(np.isfinite(out), out, np.nan)
