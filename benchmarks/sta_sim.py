"""Benchmark on the gait STA test bed: every method against the bone pins, and oracles that knew the bone.

    make sta-sim [ARGS='--subjects 3 --trials 2 --seed 20 --json sta-sim.json']
    python benchmarks/sta_sim.py [--folder DIR] [--subjects N] [--trials N] [--duration S]
                                 [--seed N] [--json FILE]

The gait set of ``tcpe simulate --gait`` (:mod:`tcpe_cli.simulate_gait`: a right leg walking,
skin clusters of 4 to 12 markers on the thigh and the shank, bone pins as truth markers) is
simulated and written into a temporary folder (or ``--folder DIR``, kept), and every walking
trial is analysed as ``tcpe run subjNN/walkNN.c3d --static subjNN/static.c3d --segments
subjNN/segments.toml`` analyses it: :func:`tcpe_cli.analyse` with the TOML's segments
(markers, landmarks, the pins as ``reference``), anatomical frames and joints. Each method's
number is its trial's own report's (``segments.<seg>.poses.errors_3d.<method>``:
``angle_rms_deg``, the RMS over frames of the geodesic angle between the method's orientation
and the pins', and ``frames``); the methods are whatever the report holds, so an estimate added
to the engine appears here by itself.

Beside them, three oracles that knew the bone, from the same markers and the same reference
configuration (the static), their error measured as the report measures a method's:

- ``oracle: best TCPE each frame``: in each frame, the one TCPE whose rotation R_I (F = R M,
  eqs. 5-10 of [1]_, :func:`tcpe_cli.engine.extended.tcpe_quaternions`) is nearest the truth.
  What a filter that picks one triangle a frame could do at best.
- ``oracle: best TCPE for the trial``: the one TCPE, kept for the whole trial, whose RMS error
  is the lowest. What choosing one triangle once (a good cluster design) could do at best.
- ``oracle: best marker weights for the trial``: the rigid fit with constant marker weights
  (weighted Horn, :func:`tcpe_cli.engine.extended.tcpe_weighted_rigid_fit`; weights 1 are RB)
  whose weights minimise the trial's RMS error, found by L-BFGS-B from two starts (RB's equal
  weights and the best trial TCPE's three markers), so never worse than RB: a local optimum,
  so an upper bound of what any constant weighting can do.

The oracles are not methods: they use the truth to choose. They show how much room the markers
leave: where an oracle is far below RB, a better choice among the markers would pay; where it
is not, the error is the artefact that carries the whole cluster rigidly over the bone (the
test bed's ``rigid_share``), which no choice among the markers can remove. An average of TCPEs
can in principle come below the best single one (its errors may cancel); that the per-frame
oracle is below every method is a measured property of this test bed, not a theorem.

The truth is checked twice: the report's ``true`` rotation (the pins' rigid fit) must agree
with the bone poses the simulator made (:func:`tcpe_cli.simulate_gait.simulate_gait_set`)
within :data:`TRUTH_TOLERANCE_DEG` (the C3D stores coordinates as float32).

Printed, in Markdown: per segment one table, a row per method and oracle with its trials,
frames, frames-weighted RMS over the trials (``sqrt(sum n_i rms_i^2 / sum n_i)``, as
``make sta-benchmark``), largest error, pooled error relative to RB's over the same trials, and
on how many trials it beats RB by more than 1e-9 deg; then the same over every segment x trial
unit; the run's time and the machine last. ``--json FILE`` writes every number: each unit's
errors, the oracles' choices (the TCPE kept, the weights), the pooled rows and counts.

References
----------
.. [1] D. Solav, M. B. Rubin and A. Wolf, "Soft tissue artifact compensation using
       triangular Cosserat point elements (TCPEs)", Int. J. Eng. Sci. 85, 1-9 (2014).
       https://doi.org/10.1016/j.ijengsci.2014.07.001
.. [2] D. Solav, M. B. Rubin, A. Cereatti, V. Camomilla and A. Wolf, "Bone pose estimation
       in the presence of soft tissue artifact using triangular Cosserat point elements",
       Ann. Biomed. Eng. 44(4), 1181-1190 (2016). https://doi.org/10.1007/s10439-015-1384-6
       (at every instant some TCPE subsets beat the rigid fit: the per-frame oracle).
.. [3] B. K. P. Horn, "Closed-form solution of absolute orientation using unit quaternions",
       J. Opt. Soc. Am. A 4(4), 629-642 (1987). https://doi.org/10.1364/JOSAA.4.000629
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
import tomllib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_engine import machine
from sta_benchmark import BASELINE, TIE_DEG, _number, compare, pooled_errors, segment_errors

import tcpe_cli
from tcpe_cli.engine.extended import tcpe_quaternions, tcpe_weighted_rigid_fit
from tcpe_cli.engine.rotations import matrix_from_quat, quat_from_matrix
from tcpe_cli.errors import TcpeError
from tcpe_cli.kinematics.poses import geodesic_angle, rms_and_max
from tcpe_cli.simulate_gait import ArtefactModel, GaitSet, simulate_gait_set, write_gait_set

#: The oracles, in the order printed: key -> what it knew and chose.
ORACLES = {
    "oracle_tcpe_frame": "oracle: best TCPE each frame",
    "oracle_tcpe_trial": "oracle: best TCPE for the trial",
    "oracle_weights": "oracle: best marker weights for the trial",
}
#: deg: how far the report's truth (the pins' rigid fit, from float32 C3D coordinates) may be
#: from the simulator's bone pose.
TRUTH_TOLERANCE_DEG = 1e-3
#: L-BFGS-B's iterations at most, per start, for the marker-weights oracle.
WEIGHTS_MAX_ITER = 200
#: The least weight of a marker in the marker-weights oracle: every marker keeps a say, so
#: the fit never rests on fewer than three.
WEIGHT_FLOOR = 1e-3


@dataclass
class Unit:
    """One segment of one trial: each method's and oracle's errors against the pins.

    ``errors``: estimate -> {'frames', 'angle_rms_deg', 'angle_max_deg'} (the methods in the
    report's order, then the oracles); ``chosen``: what the oracles chose (the TCPE kept for the
    trial, the marker weights); ``truth_gap_deg``: the largest angle between the report's truth
    and the simulator's bone pose.
    """

    subject: str
    trial: str
    segment: str
    n_markers: int
    errors: dict[str, dict[str, float]]
    chosen: dict[str, object] = field(default_factory=dict)
    truth_gap_deg: float = 0.0


def read_segments_toml(path: Path) -> dict:
    """The keyword arguments of :func:`tcpe_cli.analyse` that ``--segments PATH`` stands for:
    ``segments`` (markers, landmarks, reference), ``frames`` and ``joints``.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> folder = tempfile.TemporaryDirectory()
    >>> toml = Path(folder.name) / "segments.toml"
    >>> _ = toml.write_text('''
    ... [segment.R_thigh]
    ... markers = ["T1", "T2", "T3"]
    ... reference = ["P1", "P2", "P3"]
    ... [segment.R_thigh.frame]
    ... origin = "LE+ME"
    ... [joint.knee]
    ... proximal = "R_thigh"
    ... distal = "R_shank"
    ... ''')
    >>> kwargs = read_segments_toml(toml)
    >>> kwargs["segments"], kwargs["frames"], kwargs["joints"]
    ({'R_thigh': {'markers': ['T1', 'T2', 'T3'], 'reference': ['P1', 'P2', 'P3']}}, \
{'R_thigh': {'origin': 'LE+ME'}}, {'knee': ('R_thigh', 'R_shank')})
    >>> folder.cleanup()
    """
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    segments, frames = {}, {}
    for name, table in (data.get("segment") or {}).items():
        segments[name] = {
            k: v for k, v in table.items() if k in ("markers", "landmarks", "reference")
        }
        if "frame" in table:
            frames[name] = table["frame"]
    joints = {
        name: tuple(table[k] for k in ("proximal", "distal", "sequence") if k in table)
        for name, table in (data.get("joint") or {}).items()
    }
    return {"segments": segments, "frames": frames, "joints": joints}


def analyse_trial(trial: Path, static: Path, toml: Path) -> tcpe_cli.Result:
    """``tcpe run TRIAL --static STATIC --segments TOML --pose-method joint``'s analysis, in
    memory: every method's errors as with any pose method, and the joint-consistent pose's
    ('joint') beside them. Warnings (a nearly planar 4-marker cluster's HD) are not shown: the
    report lists them."""
    settings = read_segments_toml(toml)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pose = {"pose_method": "joint"} if settings["joints"] else {}
        return tcpe_cli.analyse(trial, static=static, **settings, **pose)


def _row(angles: np.ndarray) -> dict[str, float]:
    """{'frames', 'angle_rms_deg', 'angle_max_deg'} of (n_frames,) errors, deg, NaN left out."""
    rms, largest = rms_and_max(angles)
    return {
        "frames": int(np.isfinite(angles).sum()),
        "angle_rms_deg": float(rms),
        "angle_max_deg": float(largest),
    }


def fit_error_and_gradient(
    points: np.ndarray, reference: np.ndarray, weights: np.ndarray, R_true: np.ndarray
) -> tuple[float, np.ndarray]:
    """The RMS over frames of the orientation error (deg) of the rigid fit with constant
    marker weights, and its gradient with respect to the weights, in closed form.

    The fit: F_w = sum_i w_i (x_i - c_w(x)) (X_i - c_w(X))^T = U S V^T and R = U D V^T, D =
    diag(1, 1, det U V^T) (Umeyama's sign, [3]_; U D and S D written U and S below). Its
    derivative: dF_w / dw_i = (x_i - c_w(x)) (X_i - c_w(X))^T (the centroids' own derivatives
    cancel, as sum_i w_i (x_i - c_w(x)) = 0), and the polar factor's, U^T dR V = Omega with
    Omega_jk = (C_jk - C_kj) / (s_j + s_k), C = U^T dF V; the angle theta of R_true^T R from
    cos theta = (tr(R_true^T R) - 1) / 2.

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; every marker visible.
    reference : (n_markers, 3) ndarray, mm.
    weights : (n_markers,) ndarray, > 0.
    R_true : (n_frames, 3, 3) ndarray, the truth's rotations.

    Returns
    -------
    rms : float, deg.
    gradient : (n_markers,) ndarray, deg per unit of weight.

    Examples
    --------
    The gradient against forward differences, on markers moved by noise:

    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> X = rng.normal(size=(5, 3)) * 50
    >>> x = X + rng.normal(size=(10, 5, 3)) * 2
    >>> R = np.broadcast_to(np.eye(3), (10, 3, 3))
    >>> w = rng.uniform(0.5, 1, 5)
    >>> rms, g = fit_error_and_gradient(x, X, w, R)
    >>> h = 1e-6
    >>> fd = [(fit_error_and_gradient(x, X, w + h * e, R)[0] - rms) / h for e in np.eye(5)]
    >>> bool(np.allclose(g, fd, rtol=1e-4, atol=1e-7))
    True
    """
    total = weights.sum()
    dx = points - (np.einsum("n,fni->fi", weights, points) / total)[:, None, :]
    dX = reference - weights @ reference / total
    F = np.einsum("n,fni,nj->fij", weights, dx, dX)
    U, S, Vt = np.linalg.svd(F)
    d = np.sign(np.linalg.det(U @ Vt))  # det R = +1
    U[..., :, 2] *= d[:, None]
    S[..., 2] *= d
    R = U @ Vt
    # the angle, exact for small ones: |R - R_true|_F = sqrt 8 sin(theta / 2)
    distance = np.linalg.norm(R - R_true, axis=(-2, -1))
    theta = 2 * np.arcsin(np.minimum(distance / math.sqrt(8.0), 1.0))
    rms = math.sqrt(float(np.mean(theta**2)))
    a = np.einsum("fki,fnk->fni", U, dx)  # U^T dx_i
    b = np.einsum("fjk,nk->fnj", Vt, dX)  # V^T dX_i: C_i = a_i b_i^T
    C = a[..., :, None] * b[..., None, :]
    Omega = (C - np.swapaxes(C, -1, -2)) / (S[:, None, :, None] + S[:, None, None, :] + 1e-300)
    G = np.einsum("fki,fkl,fjl->fij", U, R_true, Vt)  # U^T R_true V
    dtrace = np.einsum("fij,fnij->fn", G, Omega)  # d tr(R_true^T R) / dw_i
    dtheta = -dtrace / np.maximum(2 * np.sin(theta), 1e-12)[:, None]
    gradient = np.mean(theta[:, None] * dtheta, axis=0) / max(rms, 1e-300)
    return math.degrees(rms), np.degrees(gradient)


def best_marker_weights(
    points: np.ndarray, reference: np.ndarray, q_true: np.ndarray, starts: list[np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """The constant marker weights in [WEIGHT_FLOOR, 1] of a weighted rigid fit whose
    orientation error against the truth has the lowest RMS over the trial (L-BFGS-B from each
    start with :func:`fit_error_and_gradient`'s gradient, the best kept), and the
    errors of that fit as the engine computes it
    (:func:`tcpe_cli.engine.extended.tcpe_weighted_rigid_fit`).

    Parameters
    ----------
    points : (n_frames, n_markers, 3) ndarray, mm; every marker visible.
    reference : (n_markers, 3) ndarray, mm.
    q_true : (n_frames, 4) ndarray, the truth's rotation; NaN where unknown.
    starts : (n_markers,) weights to start from; the result is never worse than the best start.

    Returns
    -------
    weights : (n_markers,) ndarray, the largest 1.
    angles : (n_frames,) ndarray, deg, the fit's error; NaN where the truth is unknown.

    Examples
    --------
    Four markers turned by 30 degrees about z, the fourth moved 20 mm by the skin: the oracle
    finds that the fourth should not count.

    >>> import numpy as np
    >>> X = np.array([[0.0, 0, 0], [50, 0, 0], [0, 40, 0], [10, 10, 30]])
    >>> c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    >>> x = X @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T
    >>> x[3] += [20.0, 0, 0]
    >>> q = np.array([[np.cos(np.radians(15)), 0, 0, np.sin(np.radians(15))]])
    >>> w, angles = best_marker_weights(x[None], X, q, [np.ones(4)])
    >>> bool(angles[0] < 0.05), bool(w[3] < 0.01)
    (True, True)
    """
    known = np.isfinite(q_true).all(-1)
    x, R_true = points[known], matrix_from_quat(q_true[known])
    n_markers = points.shape[1]

    def cost_and_gradient(w: np.ndarray) -> tuple[float, np.ndarray]:
        return fit_error_and_gradient(x, reference, w, R_true)

    bounds = [(WEIGHT_FLOOR, 1.0)] * n_markers
    best_w, best_cost = np.ones(n_markers), math.inf
    for start in starts:
        start = np.clip(np.asarray(start, dtype=np.float64), WEIGHT_FLOOR, 1.0)
        found = minimize(
            cost_and_gradient,
            start,
            jac=True,
            method="L-BFGS-B",
            bounds=bounds,
            options={"maxiter": WEIGHTS_MAX_ITER},
        )
        for w in (start, found.x):
            c = cost_and_gradient(w)[0]
            if c < best_cost:
                best_w, best_cost = np.array(w, dtype=np.float64), c
    best_w = best_w / best_w.max()
    fit = tcpe_weighted_rigid_fit(points, reference, best_w)
    return best_w, np.where(known, geodesic_angle(fit["q"], q_true), np.nan)


def tcpe_errors(tr) -> np.ndarray:
    """(n_frames, n_tcpes) deg: the geodesic angle between each TCPE's rotation R_I (eqs.
    5-10, as the engine computes it) and the truth, in one segment's
    :class:`~tcpe_cli.pipeline.TrialResult`; NaN where the TCPE is not valid or the truth
    unknown."""
    r, sel = tr.result, tr.selection
    q_true = r.quaternions["true"]
    q, valid = tcpe_quaternions(tr.trial.points[:, sel.cluster], sel.configuration, r.triangles)
    known = np.isfinite(q_true).all(-1)
    return np.where(valid & known[:, None], geodesic_angle(q, q_true[:, None, :]), np.nan)


def unit_oracles(tr, labels: list[str]) -> tuple[dict[str, dict[str, float]], dict[str, object]]:
    """The oracles' errors of one segment's :class:`~tcpe_cli.pipeline.TrialResult` and what
    they chose ('tcpe': the TCPE kept for the trial, 'weights': marker label -> weight).

    ``labels`` are the trial's labels of the cluster's markers, in the selection's order."""
    r, sel = tr.result, tr.selection
    points = tr.trial.points[:, sel.cluster]
    q_true = r.quaternions["true"]
    known = np.isfinite(q_true).all(-1)
    angles = tcpe_errors(tr)
    # (a) per frame, the TCPE nearest the truth
    any_valid = np.isfinite(angles).any(-1)
    per_frame = np.full(len(angles), np.nan)
    per_frame[any_valid] = np.nanmin(angles[any_valid], axis=-1)
    # (b) one TCPE for the trial: the lowest RMS among those valid wherever the truth is known
    complete = np.isfinite(angles[known]).all(0)
    trial_rms = np.where(complete, np.sqrt(np.mean(angles[known] ** 2, axis=0)), np.inf)
    kept = int(np.argmin(trial_rms))
    # (c) constant marker weights of a weighted rigid fit, from RB's and from the kept TCPE's
    triangle = np.full(len(sel.cluster), WEIGHT_FLOOR)
    triangle[r.triangles[kept]] = 1.0
    weights, weighted = best_marker_weights(
        points, sel.configuration, q_true, [np.ones(len(sel.cluster)), triangle]
    )
    errors = {
        "oracle_tcpe_frame": _row(per_frame),
        "oracle_tcpe_trial": _row(angles[:, kept]),
        "oracle_weights": _row(weighted),
    }
    chosen = {
        "tcpe": "-".join(labels[k] for k in r.triangles[kept]),
        "weights": {label: round(float(w), 4) for label, w in zip(labels, weights, strict=True)},
    }
    return errors, chosen


def truth_gap(tr, R_bone: np.ndarray) -> float:
    """deg: the largest angle between the report's truth (the pins' rigid fit from the static)
    and the simulator's bone rotation, both from the static's posture (where the bone's is I)."""
    q_true = tr.result.quaternions["true"]
    return float(np.nanmax(geodesic_angle(q_true, quat_from_matrix(R_bone))))


def run(
    folder: Path,
    *,
    n_subjects: int = 3,
    n_trials: int = 2,
    duration_s: float = 3.0,
    seed: int = 20,
    model: ArtefactModel | None = None,
    progress=None,
) -> tuple[GaitSet, list[Unit]]:
    """Simulate the gait set, write it into ``folder`` as ``tcpe simulate --gait`` does, and
    analyse every walking trial: the set and its units (subject, trial, then segment order).

    Raises
    ------
    RuntimeError
        The report's truth and the simulator's bone pose disagree by more than
        :data:`TRUTH_TOLERANCE_DEG`.
    """
    gait = simulate_gait_set(
        n_subjects=n_subjects, n_trials=n_trials, duration_s=duration_s, seed=seed, model=model
    )
    write_gait_set(folder, gait)
    units: list[Unit] = []
    walks = [(s, w) for s in gait.subjects for w in gait.trials[s.name][1:]]
    for i, (subject, walk) in enumerate(walks, start=1):
        where = folder / subject.name
        t0 = time.perf_counter()
        result = analyse_trial(
            where / f"{walk.name}.c3d", where / "static.c3d", where / "segments.toml"
        )
        report = result.report.to_dict()
        for segment, tr in result.segments.items():
            labels = [tr.trial.labels[k] for k in tr.selection.cluster]
            errors = segment_errors(report, segment)
            oracles, chosen = unit_oracles(tr, labels)
            gap = truth_gap(tr, walk.poses[segment][0])
            if not gap <= TRUTH_TOLERANCE_DEG:
                raise RuntimeError(
                    f"{subject.name}/{walk.name} {segment}: the report's truth is {gap:.3g} deg "
                    f"from the simulated bone's pose, expected below {TRUTH_TOLERANCE_DEG:g}"
                )
            units.append(
                Unit(
                    subject.name,
                    walk.name,
                    segment,
                    len(labels),
                    {**errors, **oracles},
                    chosen,
                    gap,
                )
            )
        if progress is not None:
            progress(i, len(walks), f"{subject.name}/{walk.name}", time.perf_counter() - t0)
    return gait, units


def pool(units: list[Unit], segment: str | None = None) -> list[dict]:
    """A row per estimate (the methods in the reports' order, then the oracles) pooled over the
    units of ``segment`` (every unit for None): 'trials', 'frames', 'angle_rms_deg' (frames-
    weighted RMS), 'angle_max_deg', and against RB over the units that have both:
    'vs_rb_percent' (pooled RMS relative to RB's pooled over the same units), 'beats_rb',
    'ties_rb', 'loses_rb', 'compared_rb' (units whose RMS is lower than RB's by more than
    :data:`TIE_DEG`, within it, higher).

    Examples
    --------
    >>> def u(trial, rb, e, frames):
    ...     return Unit("subj01", trial, "R_thigh", 4, {
    ...         "RB": {"frames": frames, "angle_rms_deg": rb, "angle_max_deg": rb},
    ...         "E": {"frames": frames, "angle_rms_deg": e, "angle_max_deg": e}})
    >>> rows = pool([u("walk01", 2.0, 1.0, 30), u("walk02", 3.0, 3.0, 10)])
    >>> [r["estimate"] for r in rows]
    ['RB', 'E']
    >>> e = rows[1]
    >>> round(e["angle_rms_deg"], 4), round(e["vs_rb_percent"], 2), e["beats_rb"], e["ties_rb"]
    (1.7321, -24.41, 1, 1)
    """
    units = [u for u in units if segment is None or u.segment == segment]
    methods = list(dict.fromkeys(m for u in units for m in u.errors if m not in ORACLES))
    rows = []
    for estimate in methods + [o for o in ORACLES if any(o in u.errors for u in units)]:
        have = [u for u in units if estimate in u.errors]
        row = {"estimate": estimate, **pooled_errors([u.errors[estimate] for u in have])}
        paired = [u for u in have if BASELINE in u.errors]
        if estimate != BASELINE and paired:
            results = [
                compare(u.errors[estimate]["angle_rms_deg"], u.errors[BASELINE]["angle_rms_deg"])
                for u in paired
            ]
            mine = pooled_errors([u.errors[estimate] for u in paired])["angle_rms_deg"]
            rb = pooled_errors([u.errors[BASELINE] for u in paired])["angle_rms_deg"]
            row.update(
                vs_rb_percent=100.0 * (mine / rb - 1.0) if rb > 0 else math.nan,
                beats_rb=results.count(1),
                ties_rb=results.count(0),
                loses_rb=results.count(-1),
                compared_rb=len(results),
            )
        rows.append(row)
    return rows


def _percent(value: float | None) -> str:
    """'+12.3 %', '-45.0 %'; empty for RB itself, 'n/a' where RB's error is 0.

    Examples
    --------
    >>> _percent(12.34), _percent(-45.0), _percent(None), _percent(float("nan"))
    ('+12.3 %', '-45.0 %', '', 'n/a')
    """
    if value is None:
        return ""
    return "n/a" if not math.isfinite(value) else f"{value:+.1f} %"


def _table(rows: list[dict], first: str) -> list[str]:
    lines = [
        f"| {first} | trials | frames | RMS [deg] | max [deg] | vs RB | beats RB |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        name = ORACLES.get(r["estimate"], r["estimate"])
        beats = f"{r['beats_rb']} of {r['compared_rb']}" if "compared_rb" in r else ""
        lines.append(
            f"| {name} | {r['trials']} | {r['frames']} | {_number(r['angle_rms_deg'])} "
            f"| {_number(r['angle_max_deg'])} | {_percent(r.get('vs_rb_percent'))} | {beats} |"
        )
    return lines


def markdown(units: list[Unit], seconds: float, machine_text: str, about: str) -> str:
    """Per segment a table of every method and oracle, then every unit pooled, the time and the
    machine, as Markdown."""
    lines = [about, ""]
    for segment in dict.fromkeys(u.segment for u in units):
        mine = [u for u in units if u.segment == segment]
        sizes = sorted({u.n_markers for u in mine})
        lines += [
            f"### {segment}: {len(mine)} trials, clusters of {', '.join(map(str, sizes))} markers",
            "",
            *_table(pool(units, segment), "estimate"),
            "",
        ]
    lines += [
        f"### Every segment x trial unit ({len(units)})",
        "",
        *_table(pool(units), "estimate"),
        "",
        (
            f"vs RB: the pooled RMS relative to RB's over the same units; beats RB: units whose RMS "
            f"is lower than RB's by more than {TIE_DEG:g} deg. The oracles knew the bone."
        ),
        "",
        f"{seconds:.1f} s on {machine_text}",
    ]
    return "\n".join(lines)


def _progress(i: int, n: int, name: str, seconds: float) -> None:
    print(f"[{i}/{n}] {name}: {seconds:.1f} s", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--folder", type=Path, help="write the gait set here and keep it")
    parser.add_argument("--subjects", type=int, default=3, help="subjects (default 3)")
    parser.add_argument(
        "--trials", type=int, default=2, help="walking trials a subject (default 2)"
    )
    parser.add_argument("--duration", type=float, default=3.0, help="a trial's duration, s (3)")
    parser.add_argument("--seed", type=int, default=20, help="the set's seed (default 20)")
    parser.add_argument("--json", type=Path, help="write every number to this JSON file")
    args = parser.parse_args(argv)
    if args.subjects < 1 or args.trials < 1:
        parser.error(
            f"--subjects and --trials must be at least 1, got {args.subjects}, {args.trials}"
        )
    if not (math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--duration must be a positive number of seconds, got {args.duration}")
    if args.folder is not None and args.folder.exists() and not args.folder.is_dir():
        parser.error(f"--folder {args.folder} is a file")

    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(temporary) if args.folder is None else args.folder
        try:
            gait, units = run(
                folder,
                n_subjects=args.subjects,
                n_trials=args.trials,
                duration_s=args.duration,
                seed=args.seed,
                progress=_progress,
            )
        except (RuntimeError, TcpeError) as error:  # the truth disagrees, or a trial fails
            print(f"sta_sim: {error}", file=sys.stderr)
            return 1
    seconds = time.perf_counter() - t0
    machine_text = machine()
    sizes = {s.name: {k: len(v.skin) for k, v in s.segments.items()} for s in gait.subjects}
    about = (
        f"Orientation error against the bone pins on the gait STA test bed (seed {args.seed}): "
        f"subjects {args.subjects}, walking trials {args.trials} each of {args.duration:g} s, "
        f"{len(units)} segment x trial units."
    )
    print(markdown(units, seconds, machine_text, about))
    if args.json is not None:
        numbers = {
            "seed": args.seed,
            "subjects": args.subjects,
            "trials": args.trials,
            "duration_s": args.duration,
            "folder": None if args.folder is None else str(args.folder),
            "clusters": sizes,
            "tie_deg": TIE_DEG,
            "seconds": seconds,
            "machine": machine_text,
            "units": [vars(u) for u in units],
            "pooled": {
                **{s: pool(units, s) for s in dict.fromkeys(u.segment for u in units)},
                "all": pool(units),
            },
        }
        args.json.write_text(json.dumps(numbers, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
