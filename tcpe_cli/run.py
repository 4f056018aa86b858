"""One trial file -> its outputs: the unit of work of ``tcpe run`` and of every batch worker.

:func:`process_file` reads the file, calls the pipeline, writes every output atomically (the
per-TCPE table streamed while the engine runs, with ``--triangles``) and returns the small
TrialErrors a pooled report is made from, with the trial's own Report.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from .engine import ClusterResult
from .errors import SettingsError
from .files import OutputSet, output_set, sha256_of
from .io import TrialReading, read_trial
from .output.parquet import (
    TriangleTableWriter,
    frame_table,
    joints_table,
    markers_table,
    segments_frame_table,
    write_table,
)
from .output.paths import OutputPaths, output_paths
from .output.report import write_report
from .output.trc import write_trc
from .pipeline import Analysis, Settings, TrialResult, prepare_segments
from .table1 import Report, TrialErrors, trial_errors, trial_report
from .trial import Trial

if TYPE_CHECKING:
    import pyarrow as pa

    from .bodies import JointResult, SegmentPoints
    from .output.figure_data import FigureData

__all__ = [
    "EXPORTS",
    "RunOptions",
    "RunProgress",
    "TrialProducts",
    "poses_asked",
    "process_file",
    "trial_metadata",
    "trial_products",
]

#: The formats --export writes.
EXPORTS = ("c3d", "trc")


@dataclass(frozen=True)
class RunOptions:
    """How files are processed (the same for every file of a batch).

    Attributes
    ----------
    plots : write the figures and the HTML page too.
    parse_timeout : seconds a C3D file may take to parse.
    threads : the engine's threads per trial (``EngineSettings.threads``); None means one per
        core, shared out among a batch's worker processes.
    triangles : write the per-TCPE table ``<stem>.tcpe-triangles.parquet`` too (one row a frame
        and TCPE: 35 rows a frame for 7 markers, 220 for 12).
    static : the static trial whose mean posture is every segment's reference configuration
        (``--static``); None takes it from a frame of each trial.
    export : the STA-compensated formats to write (``--export``): 'c3d', 'trc'.

    Raises
    ------
    SettingsError : threads below 1, or a parse timeout that is not a positive number.
    """

    plots: bool = False
    parse_timeout: float = 60.0
    threads: int | None = None
    triangles: bool = False
    static: Path | None = None
    export: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "export", tuple(dict.fromkeys(self.export)))
        unknown = [e for e in self.export if e not in EXPORTS]
        if unknown:
            raise SettingsError(
                f"--export: {', '.join(unknown)} is not a format; give one or "
                f"more of {', '.join(EXPORTS)}, as 'c3d,trc'"
            )
        if self.threads is not None and self.threads < 1:
            raise SettingsError(f"--threads must be at least 1, got {self.threads}")
        if not self.parse_timeout > 0:
            raise SettingsError(f"--parse-timeout must be more than 0, got {self.parse_timeout}")


class RunProgress(Protocol):
    """What :func:`process_file` tells a caller that shows progress (the CLI on a terminal)."""

    def started(self, analysis: Analysis) -> None:
        """The trial is read and resolved; the engine starts on ``analysis``."""

    def advanced(self, frames_done: int, n_frames: int) -> None:
        """The engine has finished the trial's first ``frames_done`` frames."""


def _each(listeners: list[Callable[[ClusterResult], None]]):
    """One on_chunk callback that calls every listener in turn; None for none."""
    if not listeners:
        return None

    def on_chunk(chunk: ClusterResult) -> None:
        for listen in listeners:
            listen(chunk)

    return on_chunk


def process_file(
    path: str | Path,
    out_dir: str | Path | None,
    settings: Settings,
    options: RunOptions = RunOptions(),
    *,
    stem: str | None = None,
    progress: RunProgress | None = None,
    source_name: str | None = None,
    reading: TrialReading | None = None,
) -> tuple[TrialErrors, Report]:
    """Read one trial, analyse it, write its outputs; return its errors and its report.

    Parameters
    ----------
    path : a .c3d or .csv trial.
    out_dir : where the outputs go; None puts them beside the file.
    settings : Settings.
    options : RunOptions.
    stem : what the outputs' names start with, and the trial's name in its report; None is the
        file's stem (``trial1`` for ``trial1.c3d``).
    progress : told when the analysis starts and after each block of frames.
    source_name : the trial's name in the outputs' metadata; None is its file name.
    reading : the reading of ``path`` the caller has started (:func:`~tcpe_cli.io.start_reading`,
        so that a C3D file is parsed while the caller loads this module); None reads it here.

    Returns
    -------
    errors : TrialErrors, what a pooled report is made of.
    report : the trial's Report (its warnings include the earlier outputs this run removed).

    Raises
    ------
    TcpeError : the file cannot be read, the settings do not fit it, or the outputs cannot be
        written. The outputs are one set: every file is written first, in a hidden folder beside
        their places, and moved into place only when all are complete, so a run that fails
        changes none of the earlier outputs. Earlier outputs of the same trial that this run
        does not write (figures and HTML without ``--plots``, the per-TCPE table without
        ``--triangles``) are removed then: they described other results.
    """
    path = Path(path)
    stem = stem if stem is not None else path.stem
    out = Path(out_dir) if out_dir is not None else path.parent
    if options.triangles and len(settings.segments) > 1:
        raise SettingsError(
            "--triangles writes the per-TCPE table of one cluster: analyse one "
            "segment at a time (one --segment, or --cluster) to keep its TCPEs"
        )
    if reading is None:
        trial = read_trial(path, parse_timeout=options.parse_timeout)
    else:
        trial = reading.trial()
    static = None
    if options.static is not None:
        static = _read_static(options.static, options.parse_timeout)
    analyses = prepare_segments(trial, settings, static=static)
    poses = poses_asked(settings, static=static is not None, export=bool(options.export))
    metadata = trial_metadata(
        analyses, static=static, poses=poses, source_sha256=sha256_of(path), source_name=source_name
    )
    done = None
    try:
        with output_set(out) as outputs:
            done = _write_set(outputs, out, stem, analyses, metadata, options, progress, poses)
    except (KeyboardInterrupt, SystemExit) as interrupt:
        # a signal held back while the set moved into place arrives once it is there: the
        # trial is complete, and its caller (a batch worker) can still report it
        if done is not None:
            interrupt.completed = done
        raise
    return done


def _read_static(path: Path, parse_timeout: float) -> Trial:
    """The static trial, read once for the trials of a batch a process runs (again where the
    file changed)."""
    try:
        stat = Path(path).stat()
    except OSError:  # the reader says what is wrong with it
        return read_trial(path, parse_timeout=parse_timeout)
    return _read_static_once(str(path), stat.st_mtime_ns, stat.st_size, parse_timeout)


@lru_cache(maxsize=2)
def _read_static_once(path: str, mtime_ns: int, size: int, parse_timeout: float) -> Trial:
    return read_trial(Path(path), parse_timeout=parse_timeout)


def trial_metadata(
    analyses: tuple[Analysis, ...],
    *,
    static: Trial | None,
    poses: bool,
    source_sha256: str | None,
    source_name: str | None,
) -> dict:
    """The settings and selections the outputs record: one segment's as before segments
    existed; several under 'segments'; the static (its file's name and checksum), the pose
    method and the joints where there are some."""
    first = analyses[0]
    settings = first.settings
    metadata = first.metadata(source_sha256=source_sha256, source_name=source_name)
    if settings.segments:
        for key in first.selection.describe(first.trial):
            metadata.pop(key, None)
        version = metadata.pop("tcpe_cli_version")
        metadata["segments"] = {
            a.selection.segment: a.selection.describe(a.trial) for a in analyses
        }
        metadata["tcpe_cli_version"] = version
    if static is not None:
        source = Path(static.source) if static.source is not None else None
        metadata["static"] = {
            "source": source.name if source is not None else None,
            "source_sha256": sha256_of(source) if source is not None and source.is_file() else None,
            "frames": settings.static_frames,
        }
    if poses:
        metadata["pose_method"] = settings.pose_method
    if settings.joints:
        metadata["joints"] = {
            j.name: {"proximal": j.proximal, "distal": j.distal, "sequence": j.sequence}
            for j in settings.joints
        }
    return metadata


def _is_c3d(trial: Trial) -> bool:
    return trial.source is not None and Path(trial.source).suffix.lower() == ".c3d"


def _c3d_parameters(metadata: dict) -> dict:
    """The exported C3D's TCPE parameter group: the settings that made it."""
    segments = metadata.get("segments") or {"cluster": {"cluster": metadata.get("cluster", [])}}
    params = {
        "version": metadata["tcpe_cli_version"],
        "pose_method": metadata.get("pose_method"),
        "threshold": float(metadata["threshold"]),
        "min_group": int(metadata["min_group"]),
        "deformable_strain": float(metadata["deformable_strain"]),
        "segments": list(segments),
        "static": (metadata.get("static") or {}).get("source"),
        "static_frames": (metadata.get("static") or {}).get("frames"),
        "source": metadata.get("source"),
    }
    for name, described in segments.items():
        params[f"{name}_markers"[:127].upper()] = list(described.get("cluster", []))
    return params


def poses_asked(settings: Settings, *, static: bool, export: bool) -> bool:
    """Whether a run is about segments' poses, not only their rotations: it then writes the
    markers table (and the joints', with joints) and its report says how far each marker is
    from its reconstruction. So are runs with segments, landmarks, joints, a static trial or an
    export."""
    return bool(settings.segments or settings.landmarks or settings.joints or static or export)


@dataclass
class TrialProducts:
    """What one trial's outputs are made of, computed, not yet written: what ``tcpe run``
    writes and :func:`tcpe_cli.analyse` hands to Python.

    Attributes
    ----------
    results : each segment's TrialResult, in the settings' order (one without segments).
    errors : the TrialErrors of a pooled report (with segments, each segment's inside).
    points : each segment's markers and landmarks reconstructed by the pose method, where
        poses were asked for (:func:`poses_asked`); None otherwise.
    joints : the joints' rotations and angles.
    metadata : the settings and selections the tables record.
    """

    results: list[TrialResult]
    errors: TrialErrors
    points: list[SegmentPoints] | None
    joints: list[JointResult]
    metadata: dict

    @property
    def segmented(self) -> bool:
        return bool(self.results[0].settings.segments)

    def frames_table(self) -> pa.Table:
        """``<stem>.tcpe.parquet``: one row a frame (and segment)."""
        if not self.segmented:
            return frame_table(self.results[0], self.metadata)
        # a column's metadata is one for all segments: each one's flag is its own
        metadata = {
            **self.metadata,
            "segments": {
                name: {**described, "deformable_unreliable": tr.deformable_unreliable}
                for (name, described), tr in zip(self.metadata["segments"].items(), self.results)
            },
        }
        return segments_frame_table(self.results, metadata)

    def markers_table(self) -> pa.Table:
        """``<stem>.tcpe-markers.parquet``: one row a frame and point."""
        trial = self.results[0].trial
        return markers_table(self.points, trial.frames, trial.times, self.metadata)

    def joints_table(self) -> pa.Table:
        """``<stem>.tcpe-joints.parquet``: one row a frame, joint and method."""
        trial = self.results[0].trial
        return joints_table(self.joints, trial.frames, trial.times, self.metadata)


def trial_products(
    results: list[TrialResult], metadata: dict, stem: str, *, poses: bool
) -> TrialProducts:
    """A trial's errors, reconstructed points and joints from its segments' results.

    Parameters
    ----------
    results : each segment's TrialResult.
    metadata : the tables' metadata (:func:`trial_metadata`).
    stem : the trial's name in its report.
    poses : reconstruct the markers and landmarks (and the joints): :func:`poses_asked`.
    """
    trial, settings = results[0].trial, results[0].settings
    errors = [trial_errors(tr, stem) for tr in results]
    points, joints = None, []
    if poses:
        from .bodies import joint_results, joint_summary, pose_summary, segment_points

        points = [segment_points(tr, settings.pose_method) for tr in results]
        for e, tr, p in zip(errors, results, points):
            e.poses = pose_summary(tr, p)
            e.warnings += _pose_gaps(p, len(tr.selection.cluster))
        if settings.joints:
            joints = joint_results({tr.selection.segment: tr for tr in results}, settings.joints)
    if not settings.segments:
        return TrialProducts(results, errors[0], points, joints, metadata)
    for e, tr in zip(errors, results):  # a segment's own notes go in its section
        e.segment = tr.selection.segment
        e.warnings = [w for w in e.warnings if w not in trial.warnings]
        e.reader_warnings = 0
    container = TrialErrors(
        trial=stem,
        frames=trial.n_frames,
        errors={},
        deformable=errors[0].deformable[:0],
        angle_min={},
        angle_max={},
        deformation={},
        counts={},
        has_reference=False,
        deformable_rule=errors[0].deformable_rule,
        warnings=list(trial.warnings),
        reader_warnings=len(trial.warnings),
        segments=errors,
        joints=joint_summary(joints) if joints else None,
    )
    return TrialProducts(results, container, points, joints, metadata)


def _pose_gaps(points: SegmentPoints, n_markers: int) -> list[str]:
    """A note where the pose method leaves gaps in frames whose markers were measured: there
    the reconstruction (and an exported marker) is missing, never the measurement instead."""
    measured = np.isfinite(points.measured[:, :n_markers]).all(-1).any(-1)
    lost = int((measured & ~np.isfinite(points.reconstructed[:, 0]).all(-1)).sum())
    if not lost:
        return []
    return [
        (
            f"{lost} of {int(measured.sum())} frames with markers measured have no "
            f"{points.method} pose: the reconstructed markers and landmarks (and an exported "
            "marker) are gaps there; --pose-method RB or a smaller --min-group gives a pose in "
            "more frames"
        )
    ]


def _write_products(
    products: TrialProducts, staged: OutputPaths, final: OutputPaths, options: RunOptions
) -> list[Path]:
    """Write the tables and exports into ``staged``; return their ``final`` paths."""
    trial = products.results[0].trial
    write_table(products.frames_table(), staged.frames)
    written = [final.frames]
    if products.points is not None:
        write_table(products.markers_table(), staged.markers)
        written.append(final.markers)
    if products.joints:
        write_table(products.joints_table(), staged.joints)
        written.append(final.joints)
    if options.export:
        from .bodies import export_points

        exported = export_points(trial, products.points)
    if "c3d" in options.export:
        from .output.c3d_export import write_c3d_export  # ezc3d only when exporting

        write_c3d_export(
            staged.c3d,
            source=trial.source if _is_c3d(trial) else None,
            labels=trial.labels,
            points=trial.points,
            rate=trial.rate,
            first_frame=trial.first_frame,
            replaced=exported.replaced,
            added=exported.added,
            parameters=_c3d_parameters(products.metadata),
        )
        written.append(final.c3d)
    if "trc" in options.export:
        labels, xyz = exported.trc_points(trial)
        write_trc(
            staged.trc, labels=labels, points=xyz, rate=trial.rate, first_frame=trial.first_frame
        )
        written.append(final.trc)
    return written


def _write_set(
    outputs: OutputSet,
    out: Path,
    stem: str,
    analyses: tuple[Analysis, ...],
    metadata: dict,
    options: RunOptions,
    progress: RunProgress | None,
    poses: bool,
) -> tuple[TrialErrors, Report]:
    """Run the engine on every segment and write every output of the trial into ``outputs``
    (with ``poses``, the reconstructed points: :func:`poses_asked`); then commit it."""
    settings = analyses[0].settings
    names = [a.selection.segment for a in analyses] if settings.segments else None
    staged = output_paths(outputs.stage, stem, names, bool(settings.joints))
    final = output_paths(out, stem, names, bool(settings.joints))
    results, summaries = [], []
    if progress is not None:
        progress.started(analyses[0])
    for k, analysis in enumerate(analyses):
        tr, summary = _run_segment(analysis, staged, metadata, options, progress, k, len(analyses))
        results.append(tr)
        summaries.append(summary)
    products = trial_products(results, metadata, stem, poses=poses)
    written = _write_products(products, staged, final, options)
    written += [final.report_md, final.report_json]
    written += [final.triangles] if options.triangles else []
    written += final.plots() if options.plots else []
    errors = products.errors
    stale = [p for p in final.every_output() if p not in written]
    if stale:
        errors.warnings.append(
            "removed outputs of an earlier run that this run does not write, since they "
            "described other results: " + ", ".join(p.name for p in stale)
        )
    report = trial_report(errors, stem, warnings=errors.warnings)
    write_report(report, staged.report_md, staged.report_json)
    if options.plots:
        from .output.figures import write_segment_figures, write_trial_figures

        if products.segmented:
            write_segment_figures(results, summaries, products.joints, report, staged)
        else:
            write_trial_figures(results[0], report, staged, summaries[0])
    outputs.commit(stale)
    return errors, report


def _run_segment(
    analysis: Analysis,
    staged: OutputPaths,
    metadata: dict,
    options: RunOptions,
    progress: RunProgress | None,
    k: int,
    n_segments: int,
) -> tuple[TrialResult, FigureData | None]:
    """Run the engine on one segment, streaming what its chunks feed: the per-TCPE table (one
    segment only), the progress, the figures' summary."""
    trial = analysis.trial
    triangles = options.triangles
    with ExitStack() as stack:
        listeners = []
        if triangles:  # streamed chunk by chunk while the engine runs
            listeners.append(
                stack.enter_context(
                    TriangleTableWriter(
                        staged.triangles, analysis.tcpe_labels, trial.first_frame, metadata
                    )
                ).write
            )
        if progress is not None:
            done = k * trial.n_frames
            total = n_segments * trial.n_frames
            listeners.append(lambda chunk: progress.advanced(done + chunk.stop, total))
        summary = None
        if options.plots:  # what the figures need per TCPE, in bounded memory
            from .output.figure_data import FigureSummary

            summary = FigureSummary(trial.times, len(analysis.tcpe_labels))
            listeners.append(summary.add)
        tr = analysis.run(
            on_chunk=_each(listeners),
            keep_tcpes=False,
            threads=options.threads,
            chunk_tcpes=triangles or options.plots,
        )
    return tr, None if summary is None else summary.result()
