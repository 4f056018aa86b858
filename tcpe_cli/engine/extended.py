"""Pose estimates beyond the paper, built on what the TCPE engine computes per frame and TCPE.

Solav, Rubin & Wolf (2014) keep a TCPE or leave it out by a hard threshold on N (eq. 17) and
average the kept rotations (eqs. 18-19); the rigid-body fit (eq. 23) weights every marker
alike. The functions here are the steps beyond: a third measure of each TCPE, the relative
translation between TCPEs that Solav et al. (2016) found among the parameters that correlate
with the bone's pose error (:func:`tcpe_translations`); weights that fall smoothly with N
(:func:`soft_weights`) for a weighted Karcher mean (:func:`tcpe_soft_mean`) or a robust
geodesic median (:func:`tcpe_geodesic_median`); a rigid fit whose markers are weighted by
their TCPEs (:func:`marker_weights`, :func:`tcpe_weighted_rigid_fit`,
:func:`weighted_translation`); and a choice between candidate poses of two adjacent
segments by how well they agree at the joint (:func:`joint_consistent_poses`).

Every function is exact on a rigid cluster, takes arrays frames first, as
:class:`~tcpe_cli.engine.ClusterResult`'s per-TCPE arrays are, (n_frames, n_tcpes) and
(n_frames, n_tcpes, 4), and loops over no frame. The per-TCPE rotations, which a
ClusterResult does not keep, are :func:`tcpe_quaternions` (the engine's own
``kinematics_cf``), or ``q.transpose(2, 1, 0)`` of the engine's working array.

References
----------
.. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
       triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014).
       https://doi.org/10.1016/j.ijengsci.2014.07.001
.. [2] D. Solav, M. B. Rubin, A. Cereatti, V. Camomilla and A. Wolf, "Bone pose estimation
       in the presence of soft tissue artifact using triangular Cosserat point elements",
       Ann. Biomed. Eng. 44(4), 1181-1190 (2016). https://doi.org/10.1007/s10439-015-1384-6
"""

from __future__ import annotations

import numpy as np

from .groups import normalise, pair_sums
from .lsq import COLLINEAR_TOL
from .poses import incidence, rotate
from .rotations import (
    _mean_log_of_relative,
    gram_eigvals_cf,
    karcher_mean_weighted,
    matrix_from_quat,
    nearest_rotation_quat_cf,
    psd_eigvals3_cf,
    quat_canonical_cf,
    quat_exp_cf,
    quat_multiply_cf,
)
from .tcpe import kinematics_cf

__all__ = [
    "SOFT_KINDS",
    "joint_consistent_poses",
    "marker_weights",
    "relative_translation_norms",
    "rotate",
    "soft_weights",
    "tcpe_geodesic_median",
    "tcpe_quaternions",
    "tcpe_soft_mean",
    "tcpe_translations",
    "tcpe_weighted_rigid_fit",
    "weighted_translation",
]

#: The shapes of :func:`soft_weights`.
SOFT_KINDS = ("gaussian", "tukey")


def tcpe_quaternions(
    points: np.ndarray, reference: np.ndarray, triangles: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Every TCPE's rotation R_I of F = R M (eqs. 5-10), frames first, as the engine computes it.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.
    triangles : (n_tcpes, 3) int ndarray, ``ClusterResult.triangles``.

    Returns
    -------
    q : (n_frames, n_tcpes, 4) ndarray, unit quaternions (w >= 0); NaN where not valid.
    valid : (n_frames, n_tcpes) bool ndarray, ``ClusterResult.valid``.

    Examples
    --------
    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import tcpe_quaternions
    >>> from tcpe_cli.engine.tcpe import triangle_indices
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> q, valid = tcpe_quaternions(X[None] + 5.0, X, triangle_indices(4))
    >>> q.shape, bool(valid.all()), bool(np.allclose(q, [1, 0, 0, 0]))
    ((1, 4, 4), True, True)
    """
    points = np.asarray(points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    kin = kinematics_cf(np.ascontiguousarray(points.transpose(2, 1, 0)), reference.T, triangles)
    return kin["q"].transpose(2, 1, 0), kin["valid"].T


def relative_translation_norms(
    x: np.ndarray,
    X: np.ndarray,
    triangles: np.ndarray,
    R: np.ndarray,
    valid: np.ndarray,
    *,
    point: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """||dt||_I, the relative translation between TCPEs, in the engine's layout (component and
    TCPEs first).

    The measure of :func:`tcpe_translations` (which see) for the arrays of the engine's
    working layout: x (3, n_markers, n_frames) and X (3, n_markers), mm, the present and
    reference markers; triangles (n_tcpes, 3); R (3, 3, n_tcpes, n_frames) each TCPE's
    rotation (``kinematics_cf``'s); valid (n_tcpes, n_frames). Returns ``p``
    (3, n_tcpes, n_frames), mm, where each TCPE puts the point P (NaN where not valid), and
    ``dt_norm`` (n_tcpes, n_frames), mm (NaN where not valid or where fewer than 2 take part).
    The sums over pairs are eq. 16's relative rotations' (:func:`~tcpe_cli.engine.groups.pair_sums`,
    in blocks, each distance taken once a pair).
    """
    valid = np.asarray(valid, dtype=bool)
    if point is None:
        point = X[:, np.isfinite(X).all(0)].mean(1)
    point = np.asarray(point, dtype=np.float64)
    # eq. 20 on each triangle: its vertices' centroids, present (3, t, f) and reference (3, t);
    # p_I = c_I(x) + R_I (P - c_I(X))
    c_x = (x[:, triangles[:, 0]] + x[:, triangles[:, 1]] + x[:, triangles[:, 2]]) / 3
    arm = point[:, None] - X[:, triangles].mean(2)  # (3, t)
    p = c_x + R[:, 0] * arm[0, :, None] + R[:, 1] * arm[1, :, None] + R[:, 2] * arm[2, :, None]
    coordinates = np.ascontiguousarray(np.where(valid, p, 0.0).transpose(0, 2, 1))  # (3, f, t)
    p[:, ~valid] = np.nan
    ok = valid.T  # (frames, tcpes)
    n_tri = valid.sum(0)

    def distances(above: np.ndarray, g: slice, rows: slice, cols: slice) -> np.ndarray:
        # |p_I - p_J| of the block, (frames, rows, cols), a coordinate at a time
        dx, dy, dz = (c[g, rows, None] - c[g, None, cols] for c in coordinates)
        dx *= dx
        dy *= dy
        dz *= dz
        dx += dy
        dx += dz
        np.sqrt(dx, out=dx)
        dx *= above
        return dx

    sums = pair_sums(ok, distances)
    with np.errstate(divide="ignore", invalid="ignore"):
        dt_norm = sums.T / (n_tri - 1)  # eq. 16's form
    return p, np.where(valid & (n_tri >= 2), dt_norm, np.nan)


def tcpe_translations(
    points: np.ndarray,
    reference: np.ndarray,
    triangles: np.ndarray,
    q: np.ndarray,
    valid: np.ndarray,
    *,
    point: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """The relative translation between TCPEs, a third measure of each TCPE beside ||E|| and
    ||dphi|| (after Solav et al. 2016).

    Each TCPE's pose is x = R_I X + t_I with its own rotation R_I and the least-squares
    translation over its three vertices, t_I = c_I(x) - R_I c_I(X) (eq. 20 on the triangle,
    c_I the centroid of its vertices). Where it puts the point P, in the reference
    configuration (by default the centroid of the cluster's reference markers), is

        p_I = c_I(x) + R_I (P - c_I(X)),

    and, as eqs. 15-17 do for the rotations,

        dt_I/J = |p_I - p_J|,    ||dt||_I = sum_J dt_I/J / (N_tri - 1),
        N_t = (||dt||_I - ||dt||_min) / (||dt||_max - ||dt||_min).

    Taken at one point P, dt_I/J does not depend on the lab's origin (t_I - t_J alone would,
    where R_I != R_J), and it is the distance between the places where the two TCPEs put
    the same body point: 0 for every pair on a rigid cluster. Solav et al. (2016) define three
    parameters, the strain of each TCPE and the relative rotation and translation between
    pairs of TCPEs, and found some of them correlated with the femur's pose error [2]_; this
    reading of the relative translation is the project's (their formula is not reproduced).
    A combined measure of all three is ``(N_E + N_dphi + N_t) / 3``.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.
    triangles : (n_tcpes, 3) int ndarray, ``ClusterResult.triangles``.
    q : (n_frames, n_tcpes, 4) ndarray, each TCPE's rotation (:func:`tcpe_quaternions`).
    valid : (n_frames, n_tcpes) bool ndarray, the TCPEs that take part. For N_t on the same
        TCPEs as the engine's N_E, pass ``np.isfinite(result.N_E)`` (valid, in frames with
        at least ``min_group`` valid TCPEs).
    point : (3,) ndarray, mm, optional. P in the reference configuration: a landmark, or
        None for the centroid of the reference's finite markers.

    Returns
    -------
    dict with ``p`` (n_frames, n_tcpes, 3), mm, where each TCPE puts P; ``dt_norm``
    (n_frames, n_tcpes), mm, ||dt||_I (NaN where not valid or where fewer than 2 take part);
    ``N_t`` (n_frames, n_tcpes), eq. 17's normalisation of ``dt_norm`` (0 where all are
    equal, NaN where not valid).

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 15-17 and 20. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] D. Solav, M. B. Rubin, A. Cereatti, V. Camomilla and A. Wolf, "Bone pose
           estimation in the presence of soft tissue artifact using triangular Cosserat point
           elements", Ann. Biomed. Eng. 44(4), 1181-1190 (2016).
           https://doi.org/10.1007/s10439-015-1384-6

    Examples
    --------
    Seven markers moved rigidly, then with marker 6 slid by 6 mm along x: the 20 TCPEs
    without marker 6 put the centroid at one place (N_t = 0), the 15 with it elsewhere.

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import tcpe_quaternions, tcpe_translations
    >>> from tcpe_cli.engine.tcpe import triangle_indices
    >>> X = np.array([[0.0, 0, 0], [60, 0, 0], [0, 50, 0], [10, 10, 40], [40, 40, 20],
    ...               [70, 30, 10], [20, 60, 30]])
    >>> x = np.stack([X, X]) + [100.0, 0, 0]
    >>> x[1, 6, 0] += 6.0
    >>> triangles = triangle_indices(7)
    >>> q, valid = tcpe_quaternions(x, X, triangles)
    >>> out = tcpe_translations(x, X, triangles, q, valid)
    >>> bool(np.nanmax(out["dt_norm"][0]) < 1e-9)  # rigid: every TCPE agrees
    True
    >>> has_6 = (triangles == 6).any(1)
    >>> print(np.round(out["N_t"][1, ~has_6].max(), 9) + 0.0, bool(out["N_t"][1, has_6].min() > 0.1))
    0.0 True
    """
    points = np.asarray(points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    R = matrix_from_quat(np.where(valid[..., None], q, np.nan)).transpose(2, 3, 1, 0)
    p, dt_norm = relative_translation_norms(
        points.transpose(2, 1, 0), reference.T, triangles, R, valid.T, point=point
    )
    N_t = normalise(dt_norm, valid.T)  # eq. 17's form
    return {"p": p.transpose(2, 1, 0), "dt_norm": dt_norm.T, "N_t": N_t.T}


def soft_weights(
    N: np.ndarray,
    threshold: float = 0.1,
    *,
    min_group: int | None = 3,
    kind: str = "gaussian",
) -> np.ndarray:
    """Weights of the TCPEs that fall smoothly with N, instead of eq. 17's hard threshold.

    With the scale s = max(threshold, N_(k)) of each frame, N_(k) its k-th smallest N
    (k = ``min_group``),

        gaussian:  w = exp(-(N / s)^2),
        tukey:     w = (1 - (N / (2 s))^2)^2 where N < 2 s, else 0  (Tukey's biweight).

    Why: the hard threshold makes the average jump whenever a TCPE's N crosses 0.1, and
    treats N = 0.09 and N = 0 alike; a weight that falls with N keeps the estimate continuous
    in time and lets the cleanest TCPEs count most. The scale keeps the paper's two rules in
    a soft form: a TCPE at the threshold weighs e^-1 = 0.37 (gaussian) or 0.56 (tukey), and
    where fewer than k TCPEs pass the threshold (the paper then takes the k smallest N), s
    grows until the k smallest weigh at least that much, so that with ``min_group`` the k
    smallest never all vanish (N_combined, a mean of two normalised measures, need not have a
    0; without ``min_group`` Tukey's weights of a frame whose every N is beyond 2 s are all
    0, and that frame has no soft estimate). The gaussian
    never excludes a TCPE; Tukey's biweight, the classic redescending weight of robust
    regression [2]_, excludes those beyond 2 s, as the filter does, but smoothly.

    Parameters
    ----------
    N : (n_frames, n_tcpes) ndarray, eq. 17's N_E, N_dphi, N_combined or N_t; NaN for the
        TCPEs that take no part (weight 0).
    threshold : the paper's threshold (sec. 2.3: 0.1), > 0.
    min_group : k above, or None for the scale ``threshold`` in every frame.
    kind : 'gaussian' or 'tukey'.

    Returns
    -------
    (n_frames, n_tcpes) ndarray in [0, 1].

    Raises
    ------
    ValueError
        A threshold that is not above 0, a min_group below 1, or another kind.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           sec. 2.3 and eq. 17. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] A. E. Beaton and J. W. Tukey, "The fitting of power series, meaning polynomials,
           illustrated on band-spectroscopic data", Technometrics 16(2), 147-185 (1974).

    Examples
    --------
    Five TCPEs of one frame: at N = 0.1 a weight of e^-1; in the second frame only one
    TCPE is below 0.1, so the scale grows to the third smallest N, 0.4.

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import soft_weights
    >>> N = np.array([[0.0, 0.05, 0.1, 0.5, np.nan], [0.0, 0.3, 0.4, 1.0, 0.9]])
    >>> print(np.round(soft_weights(N), 3))
    [[1.    0.779 0.368 0.    0.   ]
     [1.    0.57  0.368 0.002 0.006]]
    >>> print(np.round(soft_weights(N, kind="tukey"), 3))
    [[1.    0.879 0.562 0.    0.   ]
     [1.    0.739 0.562 0.    0.   ]]
    """
    if not threshold > 0:
        raise ValueError(f"threshold must be above 0, got {threshold}")
    if min_group is not None and min_group < 1:
        raise ValueError(f"min_group must be at least 1, got {min_group}")
    if kind not in SOFT_KINDS:
        raise ValueError(f"kind must be one of {', '.join(SOFT_KINDS)}, got {kind!r}")
    N = np.asarray(N, dtype=np.float64)
    finite = np.isfinite(N)
    scale = np.full(N.shape[:-1] + (1,), float(threshold))
    if min_group is not None and N.shape[-1]:
        k = min(min_group, N.shape[-1]) - 1
        kth = np.partition(np.where(finite, N, np.inf), k, axis=-1)[..., k : k + 1]
        scale = np.where(np.isfinite(kth), np.maximum(scale, kth), scale)
    u = np.where(finite, N, np.inf) / scale
    if kind == "gaussian":
        w = np.exp(-(u * u))
    else:
        v = u / 2
        w = np.where(v < 1, (1 - np.minimum(v, 1) ** 2) ** 2, 0.0)
    return np.where(finite, w, 0.0)


def tcpe_soft_mean(
    q: np.ndarray, weights: np.ndarray, *, tol: float = 1e-12, max_iter: int = 100
) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's weighted Karcher mean of its TCPEs' rotations (eq. 19 with weights).

    R_soft = argmin over SO(3) of sum_I w_I ||log(R_I^T R)||_F^2, w_I from
    :func:`soft_weights`. With the weights 1 on a group's TCPEs and 0 elsewhere (the
    ``in_combined`` of a ClusterResult, as float) it is the paper's average of that group.

    Parameters
    ----------
    q : (n_frames, n_tcpes, 4) ndarray, each TCPE's rotation; NaN where weighted 0.
    weights : (n_frames, n_tcpes) ndarray, >= 0.
    tol, max_iter : the Karcher iteration's, as ``EngineSettings``.

    Returns
    -------
    q_soft : (n_frames, 4) ndarray (w >= 0); NaN in frames without weight.
    converged : (n_frames,) bool ndarray.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 17-19. https://doi.org/10.1016/j.ijengsci.2014.07.001

    Examples
    --------
    Three TCPEs at 0, 2 and 40 degrees about z, weighted by N = 0, 0.05, 1: the outlier
    weighs e^-100, the second e^-0.25 = 0.78, and the mean is 2 * 0.78 / 1.78 = 0.88 degrees.

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import soft_weights, tcpe_soft_mean
    >>> from tcpe_cli.engine.rotations import quat_exp
    >>> q = quat_exp(np.radians([[[0, 0, 0], [0, 0, 2], [0, 0, 40]]]))  # (1, 3, 4)
    >>> w = soft_weights(np.array([[0.0, 0.05, 1.0]]), min_group=None)
    >>> q_soft, converged = tcpe_soft_mean(q, w)
    >>> print(np.round(np.degrees(2 * np.arctan2(q_soft[:, 3], q_soft[:, 0])), 4), converged)
    [0.8756] [ True]
    """
    return karcher_mean_weighted(q, weights, tol=tol, max_iter=max_iter)


def tcpe_geodesic_median(
    q: np.ndarray,
    weights: np.ndarray,
    *,
    tol: float = 1e-10,
    max_iter: int = 200,
    eps: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    """Each frame's weighted geodesic L1 mean (median) of its TCPEs' rotations, by Weiszfeld.

    R_med = argmin over SO(3) of sum_I w_I d(R_I, R), d the geodesic angle (eq. 18), by
    Hartley et al.'s Weiszfeld iteration in the tangent space [2]_:

        v_I = log(R^T R_I),   R <- R exp( sum_I (w_I / |v_I|) v_I / sum_I (w_I / |v_I|) ),

    started from the weighted Karcher mean, |v_I| held above ``eps`` so that a TCPE on the
    estimate does not divide by 0. The median is often one of the rotations, which the
    iteration nears only slowly; the one nearest the estimate is taken where it satisfies
    the optimality condition at a data point, |sum_{I != J} w_I v_I / |v_I|| <= w_J (v_I
    taken from R_J), so that the result is that rotation exactly. Near a member that is not
    quite the median the iteration stays slow: on a 10-minute synthetic trial of 7 markers
    (72,000 frames) 0.6 % of frames reached 200 iterations, each within 0.001 degrees of the
    median that 5,000 iterations reach. A TCPE far from the others pulls the L2 mean by its
    angle, the median only by a bounded amount; with one deformed marker among seven, 15 of
    the 35 TCPEs are such outliers together, and the median follows the 20 others.

    Parameters
    ----------
    q : (n_frames, n_tcpes, 4) ndarray, each TCPE's rotation; NaN where weighted 0.
    weights : (n_frames, n_tcpes) ndarray, >= 0: 1 for every valid TCPE, a group's
        membership, or :func:`soft_weights`.
    tol : stop a frame when its update is below this, rad.
    max_iter : Weiszfeld iterations at most.
    eps : the least |v_I|, rad.

    Returns
    -------
    q_med : (n_frames, 4) ndarray (w >= 0); NaN in frames without weight.
    converged : (n_frames,) bool ndarray, False where max_iter was reached first.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 18-19. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] R. Hartley, K. Aftab and J. Trumpf, "L1 rotation averaging using the Weiszfeld
           algorithm", IEEE Conf. Computer Vision and Pattern Recognition (CVPR) 2011.

    Examples
    --------
    Rotations by 0, 1, 2 and 60 degrees about z: the L2 mean is pulled to 15.75 degrees,
    the median stays between 1 and 2.

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import tcpe_geodesic_median, tcpe_soft_mean
    >>> from tcpe_cli.engine.rotations import quat_exp
    >>> q = quat_exp(np.radians([[[0, 0, 0], [0, 0, 1], [0, 0, 2], [0, 0, 60]]]))
    >>> w = np.ones((1, 4))
    >>> angle = lambda r: np.round(np.degrees(2 * np.arctan2(r[:, 3], r[:, 0])), 4)
    >>> print(angle(tcpe_soft_mean(q, w)[0]), bool(1 <= angle(tcpe_geodesic_median(q, w)[0])[0] <= 2))
    [15.75] True
    """
    q = np.asarray(q, dtype=np.float64)
    weights = np.asarray(weights, dtype=np.float64)
    q_med, converged = karcher_mean_weighted(q, weights)
    sets = np.flatnonzero(np.isfinite(q_med[:, 0]))
    converged[sets] = False
    if not sets.size:
        return q_med, converged
    member = weights[sets] > 0
    w_all = np.where(member, weights[sets], 0.0).T  # (tcpes, sets)
    q_all = np.where(member[..., None], q[sets], [1.0, 0.0, 0.0, 0.0]).transpose(2, 1, 0)
    q_all = np.ascontiguousarray(q_all)  # (4, tcpes, sets)
    avg, qm, w = np.ascontiguousarray(q_med[sets].T), q_all, w_all
    index = np.arange(sets.size)
    for iteration in range(max_iter):
        w_i = w / np.maximum(_angles(qm, avg), eps)
        w_i /= w_i.sum(0)
        step = _mean_log_of_relative(avg, qm, w_i)
        avg = quat_canonical_cf(quat_multiply_cf(avg, quat_exp_cf(step)))
        done = (step * step).sum(0) < tol * tol
        if iteration % 8 == 7:  # now and then, the sets whose median is a member
            snap, q_j = _median_at_member(qm, w, avg, eps)
            avg[:, snap] = q_j[:, snap]
            done |= snap
        q_med[sets[index[done]]] = avg[:, done].T
        converged[sets[index[done]]] = True
        if done.all():
            break
        live = ~done
        index, avg, qm, w = index[live], avg[:, live], qm[..., live], w[:, live]
    else:
        q_med[sets[index]] = avg.T
    snap, q_j = _median_at_member(q_all, w_all, np.ascontiguousarray(q_med[sets].T), eps)
    q_med[sets[snap]] = q_j[:, snap].T
    converged[sets[snap]] = True
    return q_med, converged


def _median_at_member(
    q: np.ndarray, w: np.ndarray, estimate: np.ndarray, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """Where the geodesic median of each set is its member nearest the estimate: the median
    often is a member, which the Weiszfeld iteration nears only slowly. A member J is the
    median where the others' pull there, |sum_{I != J} w_I v_I / |v_I||, is at most w_J (the
    optimality condition at a data point). q (4, n, a), w (n, a), estimate (4, a) ->
    (a,) bool, and the nearest members (4, a)."""
    cos = np.abs(np.einsum("cna,ca->na", q, estimate))
    nearest = np.argmax(np.where(w > 0, cos, -1.0), axis=0)
    columns = np.arange(q.shape[-1])
    q_j = quat_canonical_cf(np.ascontiguousarray(q[:, nearest, columns]))
    pull = w / np.maximum(_angles(q, q_j), eps)
    pull[nearest, columns] = 0.0
    g = _mean_log_of_relative(q_j, q, pull)
    return np.sqrt((g * g).sum(0)) <= w[nearest, columns], q_j


def _angles(q: np.ndarray, avg: np.ndarray) -> np.ndarray:
    """The geodesic angle of R(avg)^T R(q_n), rad: (4, n, a), (4, a) -> (n, a)."""
    return 2 * np.arccos(np.minimum(np.abs(np.einsum("cna,ca->na", q, avg)), 1.0))


def marker_weights(tcpe_weights: np.ndarray, triangles: np.ndarray, n_markers: int) -> np.ndarray:
    """Each marker's weight as the sum of its TCPEs' weights: w_i = sum_{I contains i} w_I.

    With a group's membership (``ClusterResult.in_combined``) this is how many of the
    marker's triangles are in the group; with :func:`soft_weights`, their soft weights.

    Parameters
    ----------
    tcpe_weights : (n_frames, n_tcpes) ndarray (bool or float, >= 0; NaN counts as 0).
    triangles : (n_tcpes, 3) int ndarray.
    n_markers : the cluster's markers.

    Returns
    -------
    (n_frames, n_markers) ndarray.

    Examples
    --------
    Of the four TCPEs of four markers, 0-1-2 and 0-1-3 are in the group:

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import marker_weights
    >>> from tcpe_cli.engine.tcpe import triangle_indices
    >>> print(marker_weights(np.array([[True, True, False, False]]), triangle_indices(4), 4))
    [[2. 2. 1. 1.]]
    """
    w = np.asarray(tcpe_weights, dtype=np.float64)
    return np.dot(np.where(np.isfinite(w), w, 0.0), incidence(triangles, n_markers))


def _weighted_centroids(points, reference, weights):
    """The weights of the visible markers (finite in the frame and the reference), zeroed
    elsewhere, their sums, and the weighted centroids of eq. 20."""
    points = np.asarray(points, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    w = np.broadcast_to(np.asarray(weights, dtype=np.float64), points.shape[:2])
    visible = np.isfinite(points).all(-1) & np.isfinite(reference).all(-1)
    if (w[visible] < 0).any():
        raise ValueError("marker weights must be >= 0")
    W = np.where(visible & (w > 0), w, 0.0)
    total = W.sum(-1)
    x0 = np.where(W[..., None] > 0, points, 0.0)
    X0 = np.where(W[..., None] > 0, reference, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        c_x = np.einsum("fm,fmi->fi", W, x0) / total[:, None]
        c_X = np.einsum("fm,fmi->fi", W, X0) / total[:, None]
    return W, total, x0, X0, c_x, c_X


def weighted_translation(
    points: np.ndarray, reference: np.ndarray, q: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """The translation of a pose for its rotation, least squares with marker weights:
    t = c_w(x) - R c_w(X), c_w(x) = sum_i w_i x_i / sum_i w_i (eq. 20 weighted).

    With weights 1 on the markers an estimate rests on it is ``poses.translation`` with
    those markers ``used``.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.
    q : (n_frames, 4) ndarray, the rotation; NaN where none.
    weights : (n_frames, n_markers) or (n_markers,) ndarray, >= 0 (:func:`marker_weights`).

    Returns
    -------
    (n_frames, 3) ndarray, mm; NaN where q is NaN or no visible marker has weight.

    Examples
    --------
    A quarter turn about z and a move by (100, 0, 0) of three markers, the third weighted 0:

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import weighted_translation
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0]])
    >>> x = (X @ np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]).T + [100, 0, 0])[None]
    >>> q = np.array([[np.sqrt(0.5), 0, 0, np.sqrt(0.5)]])
    >>> print(np.round(weighted_translation(x, X, q, [1.0, 3.0, 0.0]), 9) + 0.0)
    [[100.   0.   0.]]
    """
    _, total, _, _, c_x, c_X = _weighted_centroids(points, reference, weights)
    t = c_x - rotate(np.asarray(q, dtype=np.float64), c_X)
    return np.where((total > 0)[:, None], t, np.nan)


def tcpe_weighted_rigid_fit(
    points: np.ndarray, reference: np.ndarray, weights: np.ndarray
) -> dict[str, np.ndarray]:
    """Rigid-body fit with marker weights: eq. 23 weighted (weighted Kabsch/Horn, closed form).

    R and t minimise sum_i w_i |x_i - R X_i - t|^2 over proper rotations: with the weighted
    centroids c_w(x), c_w(X) (eq. 20 weighted),

        F_w = sum_i w_i (x_i - c_w(x)) (x) (X_i - c_w(X)) = R_w M_w,   t_w = c_w(x) - R_w c_w(X),

    R_w the rotation nearest F_w, the top eigenvector of Horn's matrix [2]_ (the SVD with
    Umeyama's sign where det F_w <= 0 or F_w is nearly of rank one, [3]_). Weights 1 give
    eq. 23's RB. With :func:`marker_weights` of ``ClusterResult.in_combined``, each marker
    counts as often as its triangles are in the combined group: a marker the filter left out
    of every triangle has no say.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; NaN where missing.
    reference : (n_markers, 3) ndarray, mm.
    weights : (n_frames, n_markers) or (n_markers,) ndarray, >= 0.

    Returns
    -------
    dict with ``q`` (n_frames, 4), ``t`` (n_frames, 3), mm, and ``valid`` (n_frames,) bool:
    at least 3 visible markers of weight above 0, not collinear (as RB's test,
    ``lsq.COLLINEAR_TOL``) in the reference nor in the frame; q and t are NaN where not valid.

    Raises
    ------
    ValueError
        A negative weight of a visible marker.

    References
    ----------
    .. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
           triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014),
           eqs. 20 and 23. https://doi.org/10.1016/j.ijengsci.2014.07.001
    .. [2] B. K. P. Horn, "Closed-form solution of absolute orientation using unit
           quaternions", J. Opt. Soc. Am. A 4(4), 629-642 (1987).
           https://doi.org/10.1364/JOSAA.4.000629
    .. [3] S. Umeyama, "Least-squares estimation of transformation parameters between two
           point patterns", IEEE Trans. Pattern Anal. Mach. Intell. 13(4), 376-380 (1991).
           https://doi.org/10.1109/34.88573

    Examples
    --------
    Four markers turned by 30 degrees about z, the fourth moved 20 mm off by the skin: weighted
    0, it leaves the rotation exact; weighted 1 (RB), it does not.

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import tcpe_weighted_rigid_fit
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> x = X @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    >>> x[3] += [20.0, 0, 0]
    >>> fit = tcpe_weighted_rigid_fit(x[None], X, [1.0, 1.0, 1.0, 0.0])
    >>> angle = lambda q: np.round(np.degrees(2 * np.arctan2(q[0, 3], q[0, 0])), 6)
    >>> print(angle(fit["q"]), fit["valid"], angle(tcpe_weighted_rigid_fit(x[None], X, 1.0)["q"]))
    30.0 [ True] 31.45016
    """
    W, total, x0, X0, c_x, c_X = _weighted_centroids(points, reference, weights)
    has = total > 0
    c_x0 = np.where(has[:, None], c_x, 0.0)
    c_X0 = np.where(has[:, None], c_X, 0.0)
    dx = np.where(W[..., None] > 0, x0 - c_x0[:, None], 0.0)
    dX = np.where(W[..., None] > 0, X0 - c_X0[:, None], 0.0)
    Wdx = W[..., None] * dx
    F = np.einsum("fmi,fmj->ijf", Wdx, dX)  # (3, 3, f), component first
    B = np.einsum("fmi,fmj->ijf", W[..., None] * dX, dX)
    eig_B = psd_eigvals3_cf(B)
    gram = gram_eigvals_cf(F)
    valid = (W > 0).sum(-1) >= 3
    valid &= eig_B[1] > COLLINEAR_TOL**2 * eig_B[0]
    valid &= gram[1] > COLLINEAR_TOL**2 * gram[0]
    eye = np.eye(3)[:, :, None]
    F = np.where(valid, F, eye)
    q = nearest_rotation_quat_cf(F, np.where(valid, gram, 1.0)).T  # eq. 23, weighted
    q = np.where(valid[:, None], q, np.nan)
    t = np.where(valid[:, None], c_x - rotate(q, c_X), np.nan)
    return {"q": q, "t": t, "valid": valid}


def joint_consistent_poses(
    q_proximal: np.ndarray,
    t_proximal: np.ndarray,
    landmarks_proximal: np.ndarray,
    q_distal: np.ndarray,
    t_distal: np.ndarray,
    landmarks_distal: np.ndarray,
    *,
    tolerance: float = 0.0,
    block_elements: int = 1 << 20,
) -> dict[str, np.ndarray]:
    """Per frame, the pair of candidate poses of two adjacent segments that agree best at the
    joint: where the proximal's pose puts the joint's landmarks against where the distal's does.

    Each segment has K candidate poses x = R_a X + t_a (say RB, the paper's combined, the soft
    mean, the weighted fit), and the joint's L landmarks (the knee centre, or the epicondyles)
    are known in each segment's reference configuration, L_p and L_d. For the pair (a, b),

        g_ab = sqrt( mean_l |R_a L_p,l + t_a - R_b L_d,l - t_b|^2 ),

    and the pair of the smallest g is chosen. The bones meet at the joint; a soft-tissue
    artefact moves each cluster's estimate of it on its own, so the pair that agrees best is
    the more likely to be right. Ties, and any pair within ``tolerance`` of the best, go to
    the first in candidate order (a first, then b): put the preferred estimate first, and a
    tolerance keeps it unless another pair agrees clearly better. On rigid clusters every
    candidate is the bone's pose and the choice is exact.

    Parameters
    ----------
    q_proximal, q_distal : (n_frames, K_p, 4) and (n_frames, K_d, 4) ndarrays, each
        candidate's rotation; NaN where a candidate has no estimate.
    t_proximal, t_distal : (n_frames, K_p, 3) and (n_frames, K_d, 3) ndarrays, mm, their
        translations (``ClusterResult.translations``).
    landmarks_proximal, landmarks_distal : (L, 3) or (3,) ndarrays, mm, the same joint
        landmarks in each segment's reference configuration.
    tolerance : mm, >= 0.
    block_elements : working memory of the pairwise gaps, in float64 elements about.

    Returns
    -------
    dict with ``proximal`` and ``distal`` (n_frames,) int, the chosen candidates (-1 where no
    pair has both estimates); ``q_proximal``, ``q_distal`` (n_frames, 4) and ``t_proximal``,
    ``t_distal`` (n_frames, 3), their poses (NaN where none); ``gap`` (n_frames,), mm, the
    chosen pair's g.

    Raises
    ------
    ValueError
        Landmarks of different counts, candidates of mismatched shapes or none, a negative
        tolerance.

    Examples
    --------
    A knee at (0, 0, 0) in both reference configurations; the thigh's first candidate is off
    by 10 mm at the knee, its second exact; the shank's one candidate is exact:

    >>> import numpy as np
    >>> from tcpe_cli.engine.extended import joint_consistent_poses
    >>> identity = np.array([1.0, 0, 0, 0])
    >>> q_thigh = np.stack([identity, identity])[None]  # (1 frame, 2 candidates, 4)
    >>> t_thigh = np.array([[[10.0, 0, 0], [0.0, 0, 0]]])
    >>> out = joint_consistent_poses(q_thigh, t_thigh, [0.0, 0, 0],
    ...                              identity[None, None], np.zeros((1, 1, 3)), [0.0, 0, 0])
    >>> out["proximal"].tolist(), out["distal"].tolist(), out["gap"].tolist()
    ([1], [0], [0.0])
    """
    q_p, t_p = np.asarray(q_proximal, dtype=np.float64), np.asarray(t_proximal, dtype=np.float64)
    q_d, t_d = np.asarray(q_distal, dtype=np.float64), np.asarray(t_distal, dtype=np.float64)
    L_p = np.atleast_2d(np.asarray(landmarks_proximal, dtype=np.float64))
    L_d = np.atleast_2d(np.asarray(landmarks_distal, dtype=np.float64))
    if L_p.shape != L_d.shape or L_p.shape[-1] != 3:
        raise ValueError(f"landmarks must be (L, 3) both, got {L_p.shape} and {L_d.shape}")
    n_frames = q_p.shape[0]
    for name, q, t in (("proximal", q_p, t_p), ("distal", q_d, t_d)):
        if (
            q.ndim != 3
            or q.shape[0] != n_frames
            or q.shape[2] != 4
            or t.shape != q.shape[:2] + (3,)
        ):
            raise ValueError(
                f"{name} candidates must be (n_frames, K, 4) and (n_frames, K, 3), got "
                f"{q.shape} and {t.shape}"
            )
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0, got {tolerance}")
    k_p, k_d = q_p.shape[1], q_d.shape[1]
    if not (k_p and k_d):
        raise ValueError(f"each segment needs a candidate, got {k_p} and {k_d}")
    # where each candidate puts each landmark: (f, K, L, 3)
    P = rotate(q_p[:, :, None], L_p) + t_p[:, :, None]
    D = rotate(q_d[:, :, None], L_d) + t_d[:, :, None]
    gap = np.empty((n_frames, k_p, k_d))
    step = max(1, block_elements // (k_p * k_d * L_p.size))
    for start in range(0, n_frames, step):
        block = slice(start, start + step)
        diff = P[block, :, None] - D[block, None, :]  # (f, K_p, K_d, L, 3)
        gap[block] = np.sqrt(np.einsum("fabli,fabli->fab", diff, diff) / len(L_p))
    flat = np.where(np.isfinite(gap), gap, np.inf).reshape(n_frames, -1)
    best = flat.min(-1)
    found = np.isfinite(best)
    choice = np.argmax(flat <= (best + tolerance)[:, None], axis=-1)  # the first eligible pair
    a, b = np.divmod(choice, k_d)
    frames = np.arange(n_frames)
    ok = found[:, None]
    return {
        "proximal": np.where(found, a, -1),
        "distal": np.where(found, b, -1),
        "q_proximal": np.where(ok, q_p[frames, a], np.nan),
        "t_proximal": np.where(ok, t_p[frames, a], np.nan),
        "q_distal": np.where(ok, q_d[frames, b], np.nan),
        "t_distal": np.where(ok, t_d[frames, b], np.nan),
        "gap": np.where(found, flat[frames, choice], np.nan),
    }
