"""One trial file -> its outputs: the unit of work of ``tcpe run`` and of every batch worker.

:func:`process_file` reads the file, calls the pipeline, writes every output atomically (the
per-TCPE table streamed while the engine runs, with ``--triangles``) and returns the small
TrialErrors a pooled report is made from, with the trial's own Report."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from ..engine import ClusterResult
from ..errors import Parameter, SettingsError, mention
from ..io import TrialReading, read_trial
from ..output.parquet import (
    TriangleTableWriter,
    products_frame_table,
    products_joints_table,
    products_markers_table,
    write_table,
)
from ..output.paths import OutputPaths, output_paths
from ..output.report import write_report
from ..output.trc import write_trc
from ..pipeline import defaults
from ..pipeline.analysis import Analysis, TrialResult
from ..pipeline.settings import Settings
from ..pipeline.table1 import Report, TrialErrors, trial_report
from ..system.files import OutputSet, output_set, sha256_of
from ..system.process import after_work
from ..trial import Trial

if TYPE_CHECKING:
    from ..output.figure_data import FigureData
from ..pipeline.products import TrialPlan, TrialProducts, plan_trial

__all__ = ["EXPORTS", "RunOptions", "RunProgress", "process_file"]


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
    parse_timeout: float = defaults.PARSE_TIMEOUT
    threads: int | None = None
    triangles: bool = False
    static: Path | None = None
    export: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "export", tuple(dict.fromkeys(self.export)))
        unknown = [e for e in self.export if e not in EXPORTS]
        if unknown:
            raise SettingsError(
                f"{', '.join(unknown)} is not a format; give one or "
                f"more of {', '.join(EXPORTS)}, as 'c3d,trc'",
                Parameter("export"),
            )
        if self.threads is not None and self.threads < 1:
            raise SettingsError(f"must be at least 1, got {self.threads}", Parameter("threads"))
        if not self.parse_timeout > 0:
            raise SettingsError(
                f"must be more than 0, got {self.parse_timeout}", Parameter("parse_timeout")
            )


class RunProgress(Protocol):
    """What :func:`process_file` tells a caller that shows progress (the CLI on a terminal)."""

    def started(self, analysis: Analysis) -> None:
        """The trial is read and resolved; the engine starts on ``analysis``."""

    def advanced(self, frames_done: int, n_frames: int) -> None:
        """The engine has finished the trial's first ``frames_done`` frames."""


def _each(
    listeners: list[Callable[[ClusterResult], None]],
) -> Callable[[ClusterResult], None] | None:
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
            "writes the per-TCPE table of one cluster: analyse one segment at a time (one "
            f"segment, or {mention('cluster')}) to keep its TCPEs",
            Parameter("triangles"),
        )
    if reading is None:
        trial = read_trial(path, parse_timeout=options.parse_timeout)
    else:
        trial = reading.trial()
    static = None
    if options.static is not None:
        static = _read_static(options.static, options.parse_timeout)
    plan = plan_trial(
        trial,
        settings,
        stem=stem,
        static=static,
        export=bool(options.export),
        source_sha256=sha256_of(path),
        source_name=source_name,
    )
    done = None
    try:
        with output_set(out) as outputs:
            staged, final = _paths(plan.analyses, plan.stem, outputs.stage, out)
            products, summaries = _run_streaming(plan, staged, options, progress)
            done = write_products(outputs, staged, final, products, summaries, options)
    except (KeyboardInterrupt, SystemExit) as interrupt:
        # a signal held back while the set moved into place arrives once it is there: the
        # trial is complete, and its caller (a batch worker) can still report it
        stop = None if done is None else after_work(interrupt, done)
        if stop is None:
            raise
        raise stop from interrupt
    return done


def save_products(
    products: TrialProducts, folder: str | Path, stem: str, options: RunOptions
) -> tuple[TrialErrors, Report]:
    """Write what :func:`process_file` writes from products already computed with their
    per-TCPE arrays kept (:meth:`tcpe_cli.Result.save`): nothing is read or analysed again.

    Raises
    ------
    SettingsError : the per-TCPE table asked for a trial of several segments.
    OutputError : the outputs cannot be written.
    """
    out = Path(folder)
    if options.triangles and len(products.results) > 1:
        raise SettingsError(
            "the per-TCPE table is written for one cluster: analyse one segment at a time "
            "to keep its TCPEs",
            Parameter("triangles"),
        )
    # saving adds its own notes (outputs it removed) to a copy, not to the caller's products
    products = replace(
        products, errors=replace(products.errors, warnings=list(products.errors.warnings))
    )
    summaries: list[FigureData | None] = [None] * len(products.results)
    if options.plots:
        from ..output.figure_data import summarise_trial

        summaries = [summarise_trial(tr) for tr in products.results]
    with output_set(out) as outputs:
        staged, final = _paths(products.results, stem, outputs.stage, out)
        if options.triangles:
            tr = products.results[0]
            with TriangleTableWriter(
                staged.triangles, tr.tcpe_labels, tr.trial.first_frame, products.metadata
            ) as writer:
                writer.write(tr.result)
        return write_products(outputs, staged, final, products, summaries, options)


def _paths(
    segments: Sequence[Analysis] | Sequence[TrialResult], stem: str, stage: Path, out: Path
) -> tuple[OutputPaths, OutputPaths]:
    """Where the outputs of a trial's segments (analysed or to be) are staged, and where they
    go."""
    settings = segments[0].settings
    names = [s.selection.segment for s in segments] if settings.segments else None
    staged = output_paths(stage, stem, names, bool(settings.joints))
    final = output_paths(out, stem, names, bool(settings.joints))
    return staged, final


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


def _write_products(
    products: TrialProducts, staged: OutputPaths, final: OutputPaths, options: RunOptions
) -> list[Path]:
    """Write the tables and exports into ``staged``; return their ``final`` paths."""
    trial = products.results[0].trial
    write_table(products_frame_table(products), staged.frames)
    written = [final.frames]
    if products.points is not None:
        write_table(products_markers_table(products), staged.markers)
        written.append(final.markers)
    if products.joints:
        write_table(products_joints_table(products), staged.joints)
        written.append(final.joints)
    if options.export:
        from ..pipeline.bodies import export_points

        # an export asks for the poses (poses_asked), so the points were reconstructed
        assert products.points is not None
        exported = export_points(trial, products.points)
    if "c3d" in options.export:
        from ..output.c3d_export import write_c3d_export  # ezc3d only when exporting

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


def _run_streaming(
    plan: TrialPlan, staged: OutputPaths, options: RunOptions, progress: RunProgress | None
) -> tuple[TrialProducts, list[FigureData | None]]:
    """Run the engine on every segment, streaming what its chunks feed (the per-TCPE table,
    the progress, the figures' summaries) in bounded memory; the trial's products."""
    results, summaries = [], []
    if progress is not None:
        progress.started(plan.analyses[0])
    for k, analysis in enumerate(plan.analyses):
        tr, summary = _run_segment(
            analysis, staged, plan.metadata, options, progress, k, len(plan.analyses)
        )
        results.append(tr)
        summaries.append(summary)
    return plan.products(results), summaries


def write_products(
    outputs: OutputSet,
    staged: OutputPaths,
    final: OutputPaths,
    products: TrialProducts,
    summaries: list[FigureData | None],
    options: RunOptions,
) -> tuple[TrialErrors, Report]:
    """Write every output of a trial's products into ``outputs`` (the per-TCPE table is
    already staged where asked for), then commit the set; the trial's errors and report."""
    stem = products.errors.trial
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
        from ..output.figures import write_segment_figures, write_trial_figures

        results = products.results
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
        listeners: list[Callable[[ClusterResult], None]] = []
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
            from ..output.figure_data import FigureSummary

            summary = FigureSummary(trial.times, len(analysis.tcpe_labels))
            listeners.append(summary.add)
        tr = analysis.run(
            on_chunk=_each(listeners),
            keep_tcpes=False,
            threads=options.threads,
            chunk_tcpes=triangles or options.plots,
        )
    return tr, None if summary is None else summary.result()
