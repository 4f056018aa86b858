"""One trial file -> its outputs: the unit of work of ``tcpe run`` and of every batch worker.

:func:`process_file` reads the file, calls the pipeline, writes every output atomically (the
per-TCPE table streamed while the engine runs, with ``--triangles``) and returns the small
TrialErrors a pooled report is made from, with the trial's own Report.
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from .engine import ClusterResult
from .errors import SettingsError
from .files import OutputSet, output_set, sha256_of
from .io import TrialReading, read_trial
from .output.parquet import TriangleTableWriter, write_frames
from .output.paths import output_paths
from .output.report import write_report
from .pipeline import Analysis, Settings, prepare
from .table1 import Report, TrialErrors, table1, trial_errors

__all__ = ["RunOptions", "RunProgress", "process_file"]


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

    Raises
    ------
    SettingsError : threads below 1, or a parse timeout that is not a positive number.
    """

    plots: bool = False
    parse_timeout: float = 60.0
    threads: int | None = None
    triangles: bool = False

    def __post_init__(self) -> None:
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
    if reading is None:
        trial = read_trial(path, parse_timeout=options.parse_timeout)
    else:
        trial = reading.trial()
    analysis = prepare(trial, settings)
    metadata = analysis.metadata(source_sha256=sha256_of(path), source_name=source_name)
    done = None
    try:
        with output_set(out) as outputs:
            done = _write_set(outputs, out, stem, analysis, metadata, options, progress)
    except (KeyboardInterrupt, SystemExit) as interrupt:
        # a signal held back while the set moved into place arrives once it is there: the
        # trial is complete, and its caller (a batch worker) can still report it
        if done is not None:
            interrupt.completed = done
        raise
    return done


def _write_set(
    outputs: OutputSet, out: Path, stem: str, analysis: Analysis, metadata: dict,
    options: RunOptions, progress: RunProgress | None,
) -> tuple[TrialErrors, Report]:  # fmt: skip
    """Run the engine and write every output of the trial into ``outputs``; then commit it."""
    trial = analysis.trial
    staged = output_paths(outputs.stage, stem)
    with ExitStack() as stack:
        listeners = []
        if options.triangles:  # streamed chunk by chunk while the engine runs
            listeners.append(stack.enter_context(TriangleTableWriter(
                staged.triangles, analysis.tcpe_labels, trial.first_frame, metadata)).write)  # fmt: skip
        if progress is not None:
            progress.started(analysis)
            listeners.append(lambda chunk: progress.advanced(chunk.stop, trial.n_frames))
        summary = None
        if options.plots:  # what the figures need per TCPE, in bounded memory
            from .output.figure_data import FigureSummary

            summary = FigureSummary(trial.times, len(analysis.tcpe_labels))
            listeners.append(summary.add)
        tr = analysis.run(on_chunk=_each(listeners), keep_tcpes=False,
                          threads=options.threads,
                          chunk_tcpes=options.triangles or options.plots)  # fmt: skip
    write_frames(tr, staged.frames, metadata)
    errors = trial_errors(tr, stem)
    final = output_paths(out, stem)  # earlier outputs this run does not write are stale
    unwritten = ([] if options.triangles else [final.triangles]) + (
        [] if options.plots else final.plots())
    stale = [p for p in unwritten if p.is_file()]
    if stale:
        errors.warnings.append(
            "removed outputs of an earlier run that this run does not write, since they "
            "described other results: " + ", ".join(p.name for p in stale)
        )
    report = table1([errors], stem, warnings=errors.warnings)
    write_report(report, staged.report_md, staged.report_json)
    if options.plots:
        from .output.figures import write_trial_figures  # matplotlib only when plotting

        write_trial_figures(tr, report, staged, summary.result())
    outputs.commit(stale)
    return errors, report
