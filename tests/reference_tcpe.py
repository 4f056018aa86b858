"""Plain, per-frame reference implementation of the TCPE method, for the tests only.

Written straight from Solav, Rubin & Wolf (2014), sections 2.1-2.4 (eqs. 5-23), and the
project's specification of the details the paper leaves open (validity of a TCPE, ties,
the Karcher iteration, the reading of eq. 12). It loops over TCPEs and pairs of TCPEs one
at a time and uses scipy for every decomposition, so that it shares as little as possible
with the vectorised engine in ``tcpe_cli.engine`` that it is there to check. Clarity first;
speed is irrelevant.

``reference_frame`` analyses one frame; ``reference_analyse`` loops it over frames and
returns arrays shaped like the engine's result, so that tests can run the same assertions
on both.

References
----------
Solav D, Rubin MB, Wolf A (2014). Soft tissue artifact compensation using triangular Cosserat
point elements (TCPEs). Int J Eng Sci 85:1-9. doi:10.1016/j.ijengsci.2014.07.001
"""

from __future__ import annotations

import itertools
import math
from types import SimpleNamespace

import numpy as np
import scipy.linalg
from scipy.spatial.transform import Rotation

#: Every estimate the method produces, in the order the engine reports them.
METHODS = ("true", "all", "combined", "E", "dphi", "HD", "RB")
#: The estimates that average the rotations of a group of TCPEs.
GROUPS = ("all", "combined", "E", "dphi")

DEGENERATE_TOL = 1e-6  # |d1 x d2| < tol * (|d1|^2 + |d2|^2 + |d2 - d1|^2)
COPLANAR_TOL = 1e-9  # smallest / largest eigenvalue of sum dX (x) dX (eq. 22)
COLLINEAR_TOL = 1e-6  # second / first singular value of centred reference coordinates (eq. 23)
KARCHER_TOL = 1e-12  # rad, norm of the update
KARCHER_MAX_ITER = 100
VANISHING_PROJECTION = 1e-9  # eq. 12: a projection of b_i onto the a1-a2 plane this short is 0

NAN33 = np.full((3, 3), np.nan)


# --------------------------------------------------------------------------- small helpers


def triangles(n_markers: int) -> list[tuple[int, int, int]]:
    """All C(n, 3) TCPEs as marker-index triples, in lexicographic order."""
    return list(itertools.combinations(range(n_markers), 3))


def proper_rotation_from_svd(A: np.ndarray) -> np.ndarray:
    """The rotation closest to A: U diag(1, 1, det(U V^T)) V^T with A = U S V^T."""
    U, _, Vt = np.linalg.svd(A)
    s = np.linalg.det(U @ Vt)
    return U @ np.diag([1.0, 1.0, 1.0 if s >= 0 else -1.0]) @ Vt


def strain_norm(F: np.ndarray) -> float:
    """Eqs. 9 and 14: ||E|| = sqrt(tr(E E^T)) with E = (F^T F - I) / 2."""
    E = 0.5 * (F.T @ F - np.eye(3))
    return math.sqrt(np.trace(E @ E.T))


def wrap(angle: float) -> float:
    """Map an angle in radians into (-pi, pi]."""
    return math.pi - ((math.pi - angle) % (2.0 * math.pi))


def quaternion(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) with w >= 0 of a rotation matrix; NaN for a NaN matrix."""
    if not np.all(np.isfinite(R)):
        return np.full(4, np.nan)
    q = Rotation.from_matrix(R).as_quat(scalar_first=True)
    return -q if q[0] < 0 else q


# --------------------------------------------------------------------------- eqs. 5-10


def directors(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray):
    """Eq. 5: d1, d2, the unit normal d3 and d^(1/2) = |d1 x d2| of one triangle."""
    d1 = p1 - p0
    d2 = p2 - p0
    cross = np.cross(d1, d2)
    area2 = float(np.linalg.norm(cross))  # d^(1/2)
    return d1, d2, cross / area2, area2


def is_degenerate(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> bool:
    """|d1 x d2| < 1e-6 (|d1|^2 + |d2|^2 + |d2 - d1|^2), or three coincident points."""
    d1 = p1 - p0
    d2 = p2 - p0
    area2 = float(np.linalg.norm(np.cross(d1, d2)))
    scale = float(d1 @ d1 + d2 @ d2 + (d2 - d1) @ (d2 - d1))
    # The specification's strict inequality leaves 0 < 0 (all three points equal) valid;
    # such a triangle has no normal, so it is degenerate here too.
    return area2 < DEGENERATE_TOL * scale or area2 == 0.0


def deformation_gradient(x_tri: np.ndarray, X_tri: np.ndarray) -> np.ndarray:
    """Eqs. 5-7: F = d_i (x) D^i for one triangle, vertices as rows of (3, 3) arrays."""
    d1, d2, d3, _ = directors(*x_tri)
    D1, D2, D3, D_half = directors(*X_tri)
    # eq. 6: reciprocal directors, D^i . D_j = delta_ij
    Dr1 = np.cross(D2, D3) / D_half
    Dr2 = np.cross(D3, D1) / D_half
    Dr3 = D3
    return np.outer(d1, Dr1) + np.outer(d2, Dr2) + np.outer(d3, Dr3)


def polar(F: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 8: F = R M with R proper orthogonal and M symmetric positive definite."""
    R, M = scipy.linalg.polar(F, side="right")
    if np.linalg.det(R) <= 0:  # cannot happen for a TCPE: F D3 = d3, det F = d^(1/2)/D^(1/2)
        raise ValueError(f"polar rotation is improper (det F = {np.linalg.det(F)})")
    return R, M


# --------------------------------------------------------------------------- eqs. 12-13


def axis_basis(a3: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """a1 = lab X made normal to a3 (lab Y when |X . a3| > 0.9), a2 = a3 x a1."""
    a3 = np.asarray(a3, dtype=float)
    a3 = a3 / np.linalg.norm(a3)
    lab = np.array([1.0, 0.0, 0.0])
    if abs(lab @ a3) > 0.9:
        lab = np.array([0.0, 1.0, 0.0])
    a1 = lab - (lab @ a3) * a3
    a1 = a1 / np.linalg.norm(a1)
    a2 = np.cross(a3, a1)
    return a1, a2, a3


def angle_about_axis(R: np.ndarray, a3: np.ndarray) -> float:
    """Eqs. 12-13 (project's reading): the average angle of R about a3, in radians."""
    if not np.all(np.isfinite(R)):
        return math.nan
    a1, a2, a3 = axis_basis(a3)
    b1 = R @ a1
    b2 = R @ a2
    p1 = b1 - (b1 @ a3) * a3
    p2 = b2 - (b2 @ a3) * a3
    n1 = float(np.linalg.norm(p1))
    n2 = float(np.linalg.norm(p2))
    if n1 < VANISHING_PROJECTION:
        b2bar = p2 / n2
        b1bar = np.cross(b2bar, a3)
    elif n2 < VANISHING_PROJECTION:
        b1bar = p1 / n1
        b2bar = np.cross(a3, b1bar)
    else:
        b1bar = p1 / n1
        b2bar = p2 / n2
    phi1 = math.atan2(a2 @ b1bar, a1 @ b1bar)
    phi2 = math.atan2(-(a1 @ b2bar), a2 @ b2bar)
    # (phi1 + phi2)/2, taken along the short arc so that it does not jump at +-180 deg
    return wrap(phi1 + wrap(phi2 - phi1) / 2.0)


# --------------------------------------------------------------------------- eqs. 18-19


def chordal_mean(Rs: list[np.ndarray]) -> np.ndarray:
    """Sum of the rotation matrices projected onto SO(3)."""
    return proper_rotation_from_svd(sum(Rs))


def karcher_mean(Rs: list[np.ndarray]) -> tuple[np.ndarray, bool, int]:
    """Eqs. 18-19: the geodesic L2 mean of rotations, by fixed-point iteration.

    Started from the chordal mean; R <- R exp(mean_i log(R^T R_i)) until the update is
    shorter than 1e-12 rad, at most 100 times. Returns (R_avg, converged, n_iterations).
    """
    group = Rotation.from_matrix(np.array(Rs))
    R = chordal_mean(Rs)
    for iteration in range(1, KARCHER_MAX_ITER + 1):
        logs = (Rotation.from_matrix(R).inv() * group).as_rotvec()  # log(R^T R_i)
        update = logs.mean(axis=0)
        R = R @ Rotation.from_rotvec(update).as_matrix()
        if np.linalg.norm(update) < KARCHER_TOL:
            return R, True, iteration
    return R, False, KARCHER_MAX_ITER


# --------------------------------------------------------------------------- eqs. 20-23


def visible_pairs(x: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The markers finite both in this frame and in the reference."""
    keep = np.all(np.isfinite(x), axis=1) & np.all(np.isfinite(X), axis=1)
    return x[keep], X[keep]


def homogeneous_deformation(x: np.ndarray, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 20-22: (Fbar, Rbar) over the visible markers; NaN unless >= 4 and not coplanar."""
    x, X = visible_pairs(x, X)
    if len(x) < 4:
        return NAN33, NAN33
    dx = x - x.mean(axis=0)  # eq. 20
    dX = X - X.mean(axis=0)
    A = sum(np.outer(dXi, dXi) for dXi in dX)
    B = sum(np.outer(dxi, dXi) for dxi, dXi in zip(dx, dX))
    eig = np.linalg.eigvalsh(A)
    if not eig[0] > COPLANAR_TOL * eig[-1]:
        return NAN33, NAN33
    if not present_rank2(B):
        return NAN33, NAN33
    Fbar = B @ np.linalg.inv(A)  # eq. 22
    # The polar rotation U V^T of Fbar = U S V^T where det Fbar > 0, else the nearest proper
    # rotation; one formula covers both, and stays proper where Fbar is (nearly) singular and
    # the sign of det Fbar is rounding (scipy.linalg.polar would then return a reflection).
    Rbar = proper_rotation_from_svd(Fbar)
    return Fbar, Rbar


def rigid_body(x: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Eq. 23: the least-squares rotation of the visible markers (>= 3, not collinear), else NaN."""
    x, X = visible_pairs(x, X)
    if len(x) < 3:
        return NAN33
    dx = x - x.mean(axis=0)
    dX = X - X.mean(axis=0)
    sv = np.linalg.svd(dX, compute_uv=False)
    if not sv[1] > COLLINEAR_TOL * sv[0]:
        return NAN33
    Fhat = sum(np.outer(dxi, dXi) for dxi, dXi in zip(dx, dX))
    if not present_rank2(Fhat):
        return NAN33
    return proper_rotation_from_svd(Fhat)


def present_rank2(Fhat: np.ndarray) -> bool:
    """The rotation nearest sum dx (x) dX is unique: its second singular value exceeds
    COLLINEAR_TOL times the first (the present markers are not collinear)."""
    sv = np.linalg.svd(Fhat, compute_uv=False)
    return bool(sv[1] > COLLINEAR_TOL * sv[0])


# --------------------------------------------------------------------------- eqs. 14-17


def normalised(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Eq. 17: (v - min) / (max - min) over the valid TCPEs; 0 everywhere when max == min.

    A lone valid TCPE (possible only with min_group = 1) is its own min and max, so its N
    is 0, even though its ||dphi|| is undefined (NaN).
    """
    out = np.full(len(values), np.nan)
    ids = np.flatnonzero(valid)
    if len(ids) == 1:
        out[ids] = 0.0
        return out
    vmin = min(values[ids])
    vmax = max(values[ids])
    for i in ids:
        out[i] = 0.0 if vmax == vmin else (values[i] - vmin) / (vmax - vmin)
    return out


def select_group(N: np.ndarray, valid: np.ndarray, threshold: float, min_group: int) -> np.ndarray:
    """The TCPEs with N <= threshold, or the min_group smallest N (stable) if too few pass."""
    members = np.zeros(len(N), dtype=bool)
    passing = [i for i in np.flatnonzero(valid) if N[i] <= threshold]
    if len(passing) >= min_group:
        members[passing] = True
    else:
        ranked = sorted(np.flatnonzero(valid), key=lambda i: N[i])  # sorted() is stable
        members[ranked[:min_group]] = True
    return members


def group_max(values: np.ndarray, members: np.ndarray) -> float:
    """The largest value over a group's TCPEs; NaN for an empty group."""
    return float(max(values[members])) if members.any() else math.nan


# --------------------------------------------------------------------------- one frame


def reference_frame(
    x: np.ndarray,
    X: np.ndarray,
    a3: np.ndarray,
    threshold: float = 0.1,
    min_group: int = 3,
    y: np.ndarray | None = None,
    Y: np.ndarray | None = None,
) -> dict:
    """The whole TCPE analysis of one frame.

    Parameters
    ----------
    x, X : (n, 3) ndarray
        Cluster marker positions in this frame and in the reference; NaN = missing.
    a3 : (3,) ndarray
        The axis for the angles phi(a3) (normalised here).
    threshold, min_group
        The filter of section 2.3.
    y, Y : (m, 3) ndarray, optional
        Rigid ("true") markers in this frame and in the reference.

    Returns
    -------
    dict
        'valid', 'E_norm', 'phi' (deg), 'dphi_norm' (deg), 'N_E', 'N_dphi', 'N_combined',
        'in_E', 'in_dphi', 'in_combined' : (T,) per TCPE;
        'R', 'quat', 'angle' (deg), 'converged' : dicts keyed by method;
        'group_size', 'E_max', 'dphi_max' (deg) : dicts keyed by group ('all', 'combined',
        'E', 'dphi'), the size of the group and the largest ||E||, ||dphi|| in it (NaN if empty);
        'E_HD', 'n_valid'; and per-TCPE 'F', 'R_tcpe', 'M_tcpe' (T, 3, 3) for further checks.
    """
    x = np.asarray(x, dtype=float)
    X = np.asarray(X, dtype=float)
    tris = triangles(len(X))
    n_tcpes = len(tris)

    valid = np.zeros(n_tcpes, dtype=bool)
    F_all = np.full((n_tcpes, 3, 3), np.nan)
    R_all = np.full((n_tcpes, 3, 3), np.nan)
    M_all = np.full((n_tcpes, 3, 3), np.nan)
    E_norm = np.full(n_tcpes, np.nan)
    phi = np.full(n_tcpes, np.nan)

    # eqs. 5-14, one TCPE at a time
    for I, tri in enumerate(tris):
        x_tri = x[list(tri)]
        X_tri = X[list(tri)]
        if not (np.all(np.isfinite(x_tri)) and np.all(np.isfinite(X_tri))):
            continue
        if is_degenerate(*x_tri) or is_degenerate(*X_tri):
            continue
        valid[I] = True
        F = deformation_gradient(x_tri, X_tri)
        R, M = polar(F)
        F_all[I], R_all[I], M_all[I] = F, R, M
        E_norm[I] = strain_norm(F)
        phi[I] = math.degrees(angle_about_axis(R, a3))

    valid_ids = list(np.flatnonzero(valid))
    n_valid = len(valid_ids)

    # eqs. 15-16: mean relative rotation to every other valid TCPE
    dphi_norm = np.full(n_tcpes, np.nan)
    if n_valid >= 2:
        for I in valid_ids:
            total = 0.0
            for J in valid_ids:
                if J == I:
                    continue
                c = (np.trace(R_all[I] @ R_all[J].T) - 1.0) / 2.0
                total += math.acos(min(1.0, max(-1.0, c)))
            dphi_norm[I] = math.degrees(total / (n_valid - 1))

    # eq. 17 and the groups of section 2.3
    N_E = np.full(n_tcpes, np.nan)
    N_dphi = np.full(n_tcpes, np.nan)
    N_combined = np.full(n_tcpes, np.nan)
    in_group = {name: np.zeros(n_tcpes, dtype=bool) for name in ("E", "dphi", "combined")}
    R_est = {name: NAN33 for name in METHODS}
    converged = {name: True for name in METHODS}
    members = {name: np.zeros(n_tcpes, dtype=bool) for name in GROUPS}
    if n_valid >= min_group:
        N_E = normalised(E_norm, valid)
        N_dphi = normalised(dphi_norm, valid)
        N_combined = np.where(valid, (N_E + N_dphi) / 2.0, np.nan)
        for name, N in (("E", N_E), ("dphi", N_dphi), ("combined", N_combined)):
            in_group[name] = select_group(N, valid, threshold, min_group)
        members = {"all": valid, **in_group}
        for name in GROUPS:
            R_est[name], converged[name], _ = karcher_mean(list(R_all[members[name]]))

    # eqs. 20-23 over the whole cluster, and the true rotation
    Fbar, R_est["HD"] = homogeneous_deformation(x, X)
    E_HD = strain_norm(Fbar) if np.all(np.isfinite(Fbar)) else math.nan
    R_est["RB"] = rigid_body(x, X)
    if y is not None and Y is not None:
        R_est["true"] = rigid_body(np.asarray(y, dtype=float), np.asarray(Y, dtype=float))

    return {
        "valid": valid,
        "n_valid": n_valid,
        "E_norm": E_norm,
        "phi": phi,
        "dphi_norm": dphi_norm,
        "N_E": N_E,
        "N_dphi": N_dphi,
        "N_combined": N_combined,
        "in_E": in_group["E"],
        "in_dphi": in_group["dphi"],
        "in_combined": in_group["combined"],
        "R": R_est,
        "quat": {name: quaternion(R) for name, R in R_est.items()},
        "angle": {name: math.degrees(angle_about_axis(R, a3)) for name, R in R_est.items()},
        "converged": converged,
        "group_size": {g: int(m.sum()) for g, m in members.items()},
        "E_max": {g: group_max(E_norm, m) for g, m in members.items()},
        "dphi_max": {g: group_max(dphi_norm, m) for g, m in members.items()},
        "E_HD": E_HD,
        "F": F_all,
        "R_tcpe": R_all,
        "M_tcpe": M_all,
    }


# --------------------------------------------------------------------------- all frames

_PER_TCPE = (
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
    "F",
    "R_tcpe",
    "M_tcpe",
)


def reference_analyse(
    points: np.ndarray,
    reference: np.ndarray,
    axis: np.ndarray,
    *,
    true_points: np.ndarray | None = None,
    true_reference: np.ndarray | None = None,
    threshold: float = 0.1,
    min_group: int = 3,
) -> SimpleNamespace:
    """``reference_frame`` for every frame, stacked like the engine's result.

    points : (n_frames, n_markers, 3); reference : (n_markers, 3); true_points :
    (n_frames, m, 3); true_reference : (m, 3). Attributes match ``analyse_cluster``'s result
    (triangles, valid, E_norm, ..., rotations, quaternions, angles, group_size, E_max,
    dphi_max, converged, E_HD, n_valid, counts) plus the per-TCPE F, R_tcpe, M_tcpe.
    """
    points = np.asarray(points, dtype=float)
    frames = []
    for f in range(len(points)):
        y = None if true_points is None else true_points[f]
        frames.append(
            reference_frame(points[f], reference, axis, threshold, min_group, y, true_reference)
        )
    out = SimpleNamespace(triangles=np.array(triangles(len(reference)), dtype=int).reshape(-1, 3))
    for key in _PER_TCPE:
        setattr(out, key, np.array([fr[key] for fr in frames]))
    out.rotations = {m: np.array([fr["R"][m] for fr in frames]) for m in METHODS}
    out.quaternions = {m: np.array([fr["quat"][m] for fr in frames]) for m in METHODS}
    out.angles = {m: np.array([fr["angle"][m] for fr in frames]) for m in METHODS}
    # one flag per frame, as the engine: every group's Karcher iteration converged
    out.converged = np.array([all(fr["converged"].values()) for fr in frames])
    for key in ("group_size", "E_max", "dphi_max"):
        setattr(out, key, {g: np.array([fr[key][g] for fr in frames]) for g in GROUPS})
    out.counts = {
        "frames": len(frames),
        "no_tcpe_estimate": int(np.isnan(out.angles["all"]).sum()),
        "no_HD": int(np.isnan(out.angles["HD"]).sum()),
        "no_RB": int(np.isnan(out.angles["RB"]).sum()),
        "not_converged": int((~out.converged).sum()),
    }
    if true_points is not None:
        out.counts["no_true"] = int(np.isnan(out.angles["true"]).sum())
    out.E_HD = np.array([fr["E_HD"] for fr in frames])
    out.n_valid = np.array([fr["n_valid"] for fr in frames], dtype=int)
    return out
