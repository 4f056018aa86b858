"""A straightforward numpy implementation of the TCPE method, end to end: the yardstick of the
whole-run benchmark (issue #10: ``tcpe run`` must be at least 10 times faster than this).

    python benchmarks/straightforward.py TRIAL.c3d --out FOLDER

reads the C3D with ezc3d, computes for every frame what ``tcpe run`` computes for its per-frame
table, and writes ``FOLDER/<stem>.straightforward.parquet`` with the columns of
``<stem>.tcpe.parquet`` (frame, time_s, phi_<m> and q_<m>_<wxyz> for m in true, all, combined,
E, dphi, HD, RB, E_max_all, E_max_combined, E_HD, dphi_max_all, dphi_max_combined, n_tcpe, n_E,
n_dphi, n_combined, deformable). It does not import tcpe_cli.

It is what a researcher would write from the paper (Solav, Rubin & Wolf 2014, sec. 2.1-2.4) in
an afternoon, vectorized over frames with broadcasting, einsum and batched np.linalg.svd, with
no closed forms and no tricks:

* sec. 2.1: each TCPE's F = d_i (x) D^i (eqs. 5-7), a 3x3 matrix; its rotation R = U V^T from
  the SVD F = U S V^T (the polar decomposition, eq. 8; det F > 0 by construction); its strain
  E = (F^T F - I) / 2 (eq. 9) and ||E|| (eq. 14).
* sec. 2.2: dphi_I/J = arccos((tr(R_I R_J^T) - 1) / 2) for every pair (eq. 15), one
  (frames, TCPEs, TCPEs) array; ||dphi||_I their sum over J / (N_tri - 1) (eq. 16).
* sec. 2.3: N_E, N_dphi, N_combined (eq. 17, 0 where max == min); the E, dphi and combined
  groups, N <= 0.1 or else the 3 TCPEs of smallest N; the Karcher mean of each group's
  rotations (eqs. 18-19) by the plain fixed-point iteration R <- R exp(mean_i log(R^T R_i)),
  with the matrix log and exp of SO(3) (arccos of the trace, Rodrigues), started from the
  group's mean matrix projected on SO(3) by SVD and iterated over all frames at once until
  every frame's update is below 1e-12 rad (at most 100 iterations).
* sec. 2.4: the homogeneous-deformation fit F-bar = A B^-1 (eq. 22) with its polar rotation and
  ||E||, the rigid-body fit (eq. 23, Kabsch: U diag(1, 1, det U V^T) V^T) of the cluster, and
  the same rigid-body fit of the reference markers for the true rotation.
* eqs. 12-13: the angle about the axis, as the project reads them (README; the engine's
  docstrings): b1 = R a1 and b2 = R a2 each projected on the plane normal to a3, phi1 and phi2
  by atan2, phi = phi1 + wrap(phi2 - phi1) / 2; a1 is lab X made normal to a3 (lab Y when
  |X . a3| > 0.9), a2 = a3 x a1.
* Quaternions (for the table's q columns) from the rotation matrices by the textbook formula
  w = sqrt(1 + tr R) / 2 (the rotations here are far from 180 degrees).

The same selections as ``tcpe run``'s defaults: reference markers 1-4, the cluster every other
marker, the axis from marker 1 to marker 2 (the mean over the frames of the unit vector), the
reference configuration the first frame. The frames are processed in blocks (``--block``;
by default as many frames as keep a block's pairwise array at 4 million entries, 32 MB: 3265
frames for 35 TCPEs, 82 for 220): the pairwise array of a 12-marker cluster over a whole
5-minute trial would be 14 GB, and a researcher would split the frames after the first
MemoryError. Each block is fully vectorized. (Blocks of 1000 frames are about 25 % slower for
12 markers; one block of the whole trial about the same for 7.)

What it leaves out that ``tcpe run`` does: gaps (it refuses a file with a missing marker),
degenerate triangles, the rank tests of the fits, the report, the per-TCPE table and the plots.
"""

from __future__ import annotations

import argparse
import sys
import time
from itertools import combinations
from pathlib import Path

import ezc3d
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

METHODS = ("true", "all", "combined", "E", "dphi", "HD", "RB")
GROUPS = ("all", "combined", "E", "dphi")
THRESHOLD = 0.1
MIN_GROUP = 3
TOL = 1e-12
MAX_ITER = 100
DEFORMABLE_STRAIN = 0.1
UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


def read_c3d(path: Path):
    """labels, points (n_frames, n_markers, 3) in mm, rate, first frame."""
    c3d = ezc3d.c3d(str(path))
    point = c3d["parameters"]["POINT"]
    labels = [s.strip() for s in point["LABELS"]["value"]]
    rate = float(point["RATE"]["value"][0])
    units = point["UNITS"]["value"][0].strip().lower() if point["UNITS"]["value"] else "mm"
    points = np.asarray(c3d["data"]["points"][:3], dtype=np.float64).transpose(2, 1, 0)
    residuals = c3d["data"]["meta_points"]["residuals"][0].T
    missing = ~np.isfinite(points).all(-1) | (residuals < 0) | (points == 0).all(-1)
    if missing.any():
        sys.exit(f"{path}: {missing.sum()} missing marker samples: not handled by this script")
    first_frame = int(c3d["header"]["points"]["first_frame"]) + 1
    return labels, np.ascontiguousarray(points) * UNIT_TO_MM[units], rate, first_frame


# ------------------------------------------------------------------------------- rotations


def polar_rotation(F):
    """The rotation of the polar decomposition F = R M (det F > 0): (..., 3, 3)."""
    U, _, Vt = np.linalg.svd(F)
    return U @ Vt


def nearest_rotation(A):
    """argmax tr(R^T A) over SO(3) (Kabsch): U diag(1, 1, det U V^T) V^T, (..., 3, 3)."""
    U, _, Vt = np.linalg.svd(A)
    d = np.linalg.det(U @ Vt)
    U[..., :, 2] *= d[..., None]
    return U @ Vt


def log_so3(R):
    """Rotation vectors (..., 3) of rotations (..., 3, 3): theta / (2 sin theta) (R - R^T)."""
    cos = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1.0, 1.0)
    theta = np.arccos(cos)
    sin = np.sin(theta)
    factor = np.where(sin > 1e-12, theta / (2 * np.where(sin > 1e-12, sin, 1.0)), 0.5)
    w = np.stack(
        [R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]],
        axis=-1,
    )
    return factor[..., None] * w


def exp_so3(v):
    """Rotations (..., 3, 3) of rotation vectors (..., 3), Rodrigues' formula."""
    theta = np.linalg.norm(v, axis=-1)
    k = v / np.where(theta > 0, theta, 1.0)[..., None]
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    s, c = np.sin(theta)[..., None, None], np.cos(theta)[..., None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def karcher_mean(R, members):
    """Karcher mean of each frame's member rotations: R (f, T, 3, 3), members (f, T) bool."""
    w = members / members.sum(-1, keepdims=True)
    R_avg = nearest_rotation(np.einsum("ft,ftij->fij", w, R))  # the chordal start
    for _ in range(MAX_ITER):
        rel = np.einsum("fki,ftkj->ftij", R_avg, R)  # R_avg^T R_i
        step = np.einsum("ft,ftk->fk", w, log_so3(rel))
        R_avg = R_avg @ exp_so3(step)
        if np.linalg.norm(step, axis=-1).max() < TOL:
            break
    return R_avg


def axis_basis(a3):
    seed = np.array([1.0, 0.0, 0.0]) if abs(a3[0]) <= 0.9 else np.array([0.0, 1.0, 0.0])
    a1 = seed - (seed @ a3) * a3
    a1 /= np.linalg.norm(a1)
    return a1, np.cross(a3, a1), a3


def wrap(x):
    return x - 2 * np.pi * np.ceil((x - np.pi) / (2 * np.pi))


def angle_about_axis(R, a3):
    """phi(a3) of eqs. 12-13, degrees: (..., 3, 3) -> (...)."""
    a1, a2, a3 = axis_basis(a3)
    b1, b2 = R @ a1, R @ a2
    b1 = b1 - (b1 @ a3)[..., None] * a3
    b2 = b2 - (b2 @ a3)[..., None] * a3
    b1 /= np.linalg.norm(b1, axis=-1, keepdims=True)
    b2 /= np.linalg.norm(b2, axis=-1, keepdims=True)
    phi1 = np.arctan2(b1 @ a2, b1 @ a1)
    phi2 = np.arctan2(-(b2 @ a1), b2 @ a2)
    return np.degrees(wrap(phi1 + wrap(phi2 - phi1) / 2))


def quaternion(R):
    """(w, x, y, z), w >= 0, of rotations (..., 3, 3) far from 180 degrees."""
    w = np.sqrt(np.maximum(1 + np.trace(R, axis1=-2, axis2=-1), 0.0)) / 2
    x = (R[..., 2, 1] - R[..., 1, 2]) / (4 * w)
    y = (R[..., 0, 2] - R[..., 2, 0]) / (4 * w)
    z = (R[..., 1, 0] - R[..., 0, 1]) / (4 * w)
    return np.stack([w, x, y, z], axis=-1)


# ------------------------------------------------------------------------------- the method


def deformation_gradients(x, X):
    """Eqs. 5-7: F of each triangle, x (..., 3 vertices, 3), X (..., 3, 3) -> (..., 3, 3)."""
    d1, d2 = x[..., 1, :] - x[..., 0, :], x[..., 2, :] - x[..., 0, :]
    n = np.cross(d1, d2)
    d3 = n / np.linalg.norm(n, axis=-1, keepdims=True)
    D1, D2 = X[..., 1, :] - X[..., 0, :], X[..., 2, :] - X[..., 0, :]
    N = np.cross(D1, D2)
    sqrt_D = np.linalg.norm(N, axis=-1, keepdims=True)
    D3 = N / sqrt_D
    Dup1, Dup2 = np.cross(D2, D3) / sqrt_D, np.cross(D3, D1) / sqrt_D
    return (
        np.einsum("...i,...j->...ij", d1, Dup1)
        + np.einsum("...i,...j->...ij", d2, Dup2)
        + np.einsum("...i,...j->...ij", d3, D3)
    )


def normalise(v):
    vmin, vmax = v.min(-1, keepdims=True), v.max(-1, keepdims=True)
    span = vmax - vmin
    return np.where(span > 0, (v - vmin) / np.where(span > 0, span, 1.0), 0.0)


def group(N):
    """N <= threshold, or the MIN_GROUP smallest N where fewer pass: (f, T) bool."""
    members = N <= THRESHOLD
    short = members.sum(-1) < MIN_GROUP
    if short.any():
        order = np.argsort(N[short], axis=-1, kind="stable")[:, :MIN_GROUP]
        smallest = np.zeros((short.sum(), N.shape[-1]), dtype=bool)
        np.put_along_axis(smallest, order, True, axis=-1)
        members[short] = smallest
    return members


def least_squares(x, X):
    """Eqs. 20-23: F-bar (f, 3, 3) and F-hat (f, 3, 3) of x (f, n, 3) against X (n, 3)."""
    dx = x - x.mean(-2, keepdims=True)
    dX = X - X.mean(-2, keepdims=True)
    A = np.einsum("fni,nj->fij", dx, dX)
    B = np.einsum("ni,nj->ij", dX, dX)
    return A @ np.linalg.inv(B), A


def analyse_block(x, X, y, Y, a3, triangles):
    """Every per-frame column for a block of frames: x (f, n, 3) cluster, y (f, m, 3) reference."""
    T = len(triangles)
    F = deformation_gradients(x[:, triangles], X[triangles])  # (f, T, 3, 3)
    R = polar_rotation(F)
    E = (np.einsum("...ki,...kj->...ij", F, F) - np.eye(3)) / 2
    E_norm = np.sqrt((E * E).sum((-2, -1)))  # (f, T)
    trace = np.einsum("fiab,fjab->fij", R, R)  # tr(R_I R_J^T)
    dphi = np.arccos(np.clip((trace - 1) / 2, -1.0, 1.0))
    dphi[:, np.arange(T), np.arange(T)] = 0.0
    dphi_norm = dphi.sum(-1) / (T - 1)  # (f, T), rad
    N_E, N_dphi = normalise(E_norm), normalise(dphi_norm)
    N_combined = (N_E + N_dphi) / 2
    members = {
        "all": np.ones_like(N_E, dtype=bool),
        "combined": group(N_combined),
        "E": group(N_E),
        "dphi": group(N_dphi),
    }
    rotations = {g: karcher_mean(R, members[g]) for g in GROUPS}
    F_bar, F_hat = least_squares(x, X)
    rotations["HD"] = nearest_rotation(F_bar)
    rotations["RB"] = nearest_rotation(F_hat)
    rotations["true"] = nearest_rotation(least_squares(y, Y)[1])
    E_bar = (np.einsum("fki,fkj->fij", F_bar, F_bar) - np.eye(3)) / 2
    E_HD = np.sqrt((E_bar * E_bar).sum((-2, -1)))
    dphi_deg = np.degrees(dphi_norm)
    cols = {f"phi_{m}": angle_about_axis(rotations[m], a3) for m in METHODS}
    for m in METHODS:
        q = quaternion(rotations[m])
        for k, c in enumerate("wxyz"):
            cols[f"q_{m}_{c}"] = q[:, k]
    cols["E_max_all"] = E_norm.max(-1)
    cols["E_max_combined"] = np.where(members["combined"], E_norm, -np.inf).max(-1)
    cols["E_HD"] = E_HD
    cols["dphi_max_all"] = dphi_deg.max(-1)
    cols["dphi_max_combined"] = np.where(members["combined"], dphi_deg, -np.inf).max(-1)
    cols["n_tcpe"] = np.full(len(x), T, dtype=np.int32)
    for g in ("E", "dphi", "combined"):
        cols[f"n_{g}"] = members[g].sum(-1).astype(np.int32)
    cols["deformable"] = E_HD > DEFORMABLE_STRAIN
    return cols


#: Entries of a block's (frames, TCPEs, TCPEs) array of relative rotations.
BLOCK_ENTRIES = 4_000_000


def run(path: Path, out: Path, block: int | None = None, frames: int | None = None) -> Path:
    labels, points, rate, first_frame = read_c3d(path)
    points = points[:frames]  # all of them by default
    n_frames = len(points)
    reference, cluster = [0, 1, 2, 3], list(range(4, len(labels)))
    d = points[:, 1] - points[:, 0]
    a3 = (d / np.linalg.norm(d, axis=-1, keepdims=True)).mean(0)
    a3 /= np.linalg.norm(a3)
    x, y = points[:, cluster], points[:, reference]
    X, Y = x[0], y[0]
    triangles = np.array(list(combinations(range(len(cluster)), 3)))
    block = block or max(1, BLOCK_ENTRIES // len(triangles) ** 2)
    blocks = [
        analyse_block(x[s : s + block], X, y[s : s + block], Y, a3, triangles)
        for s in range(0, n_frames, block)
    ]
    cols = {
        "frame": first_frame + np.arange(n_frames, dtype=np.int64),
        "time_s": np.arange(n_frames) / rate,
    }
    cols.update({k: np.concatenate([b[k] for b in blocks]) for k in blocks[0]})
    out.mkdir(parents=True, exist_ok=True)
    target = out / f"{path.stem}.straightforward.parquet"
    pq.write_table(pa.table(cols), target)
    return target


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="A straightforward numpy implementation of the TCPE method, end to end "
        "(the yardstick of benchmarks/bench_run.py)."
    )
    parser.add_argument("trial", type=Path, help="a C3D file")
    parser.add_argument("--out", type=Path, required=True, help="output folder")
    parser.add_argument(
        "--block",
        type=int,
        default=None,
        help="frames processed at once (default: from a memory budget)",
    )
    parser.add_argument(
        "--frames",
        type=int,
        default=None,
        help="analyse only the first FRAMES frames (the whole file is read)",
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    target = run(args.trial, args.out, args.block, args.frames)
    if not args.quiet:
        print(f"{target}  {time.perf_counter() - t0:.2f} s")


if __name__ == "__main__":
    main()
