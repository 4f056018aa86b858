"""The ``tcpe`` command line: Typer commands that parse, call the library and format.

Commands raise the library's errors; the command group turns each into one line on stderr and
the exit status of :data:`EXIT_STATUS` (0 success, 1 a file could not be processed, 2 wrong
usage), and :func:`entry` does the same for usage errors and interrupts.
``--debug`` shows the traceback.
"""

from __future__ import annotations

import os
import sys
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, cast

import typer

from .. import __version__
from ..errors import SelectionError, SettingsError, TcpeError
from ..pipeline import defaults

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID
    from typer._click.exceptions import UsageError

    from ..pipeline.settings import Markers, Settings

#: The exit status of each error class, the first that matches: wrong usage (a selection or
#: setting that does not fit) is 2; a file that cannot be read or written is 1.
EXIT_STATUS: tuple[tuple[type[TcpeError], int], ...] = (
    (SelectionError, 2),
    (SettingsError, 2),
    (TcpeError, 1),
)


def exit_status(exc: TcpeError) -> int:
    """The exit status for an error (:data:`EXIT_STATUS`)."""
    return next(code for cls, code in EXIT_STATUS if isinstance(exc, cls))


class _Commands(typer.core.TyperGroup):
    """The commands, with every error the library raises turned, in this one place, into one
    line on stderr and the exit status of :data:`EXIT_STATUS`."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except TcpeError as exc:
            if _state["debug"]:
                traceback.print_exception(exc, file=sys.stderr)
            typer.echo(f"tcpe: error: {exc.render('cli')}", err=True)
            raise typer.Exit(exit_status(exc)) from None


app = typer.Typer(
    cls=_Commands,
    name="tcpe",
    help="Soft-tissue-artefact compensation with triangular Cosserat point elements "
    "(Solav, Rubin & Wolf 2014).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

_state = {"debug": False}


def _version(value: bool) -> None:
    if value:
        typer.echo(f"tcpe-cli {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks of errors.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Show the version.")
    ] = False,
) -> None:
    _state["debug"] = debug
    from ..system.process import exit_on_sigterm

    exit_on_sigterm()  # a killed run removes what it was writing, as Ctrl-C does
    _file_warnings_as_lines()


def _file_warnings_as_lines() -> None:
    """Let no reader's InputFileWarning through as a Python warning (with its source line): the
    commands print each trial's warnings, kept in ``Trial.warnings`` and its report, once each,
    as ``tcpe: warning: FILE: message``. (Batch workers do the same in ``batching._work``.)"""
    import warnings

    from ..errors import InputFileWarning

    warnings.filterwarnings("ignore", category=InputFileWarning)


@contextmanager
def _about(file: Path) -> Iterator[None]:
    """Name the file in a selection or settings error raised within (the settings that do not
    fit the trial; they name no file)."""
    try:
        yield
    except (SelectionError, SettingsError) as exc:
        exc.about(file)
        raise


# options shared by run and batch
AxisOpt = Annotated[
    str | None,
    typer.Option(
        "--axis",
        help="Two markers (first -> second), x, y, z or a vector '0,1,0' (default: markers1-2; y with segments).",
    ),
]
ReferenceOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--reference",
        help="Rigid reference markers, or 'none' (the default markers1-4 is used only where it is rigid); with --segment, SEGMENT=SELECTION, repeatable (default none).",
    ),
]
SegmentOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--segment",
        help="NAME=SELECTION: one body segment's cluster markers, repeatable (--cluster is the one-segment form, named 'cluster').",
    ),
]
SegmentsFileOpt = Annotated[
    Path | None,
    typer.Option(
        "--segments",
        help="A TOML file of segment.NAME tables (markers, landmarks, reference) and joint.NAME tables (proximal, distal, sequence).",
    ),
]
StaticOpt = Annotated[
    Path | None,
    typer.Option(
        "--static",
        help="A static trial: each segment's reference configuration is its mean posture there.",
    ),
]
StaticFramesOpt = Annotated[
    str | None,
    typer.Option(
        "--static-frames",
        help="A:B, the static's frames to average (file frame numbers, both included).",
    ),
]
LandmarkOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--landmark",
        help="SEGMENT=SELECTION: points rigidly attached to that segment's bone, measured in the static (or the reference frame); repeatable.",
    ),
]
JointOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--joint",
        help="NAME=PROXIMAL:DISTAL[:SEQUENCE]: R_proximal^T R_distal and its intrinsic angles (default sequence YXZ); repeatable.",
    ),
]
PoseMethodOpt = Annotated[
    str,
    typer.Option(
        "--pose-method",
        help="The estimate that reconstructs landmarks and exported markers: all, combined, E, dphi, HD or RB.",
    ),
]
ExportOpt = Annotated[
    str | None, typer.Option("--export", help="STA-compensated trial formats: c3d, trc or c3d,trc.")
]
ClusterOpt = Annotated[
    str | None,
    typer.Option("--cluster", help="Cluster markers (default: every marker not in the reference)."),
]
RefFrameOpt = Annotated[
    int | None,
    typer.Option(
        "--ref-frame",
        help="Reference frame, a file frame number (default: the first with every selected marker visible).",
    ),
]
ThresholdOpt = Annotated[
    float, typer.Option("--threshold", help="A TCPE is in a group where its N <= threshold.")
]
MinGroupOpt = Annotated[
    int, typer.Option("--min-group", help="The least number of TCPEs in a group.")
]
DeformableOpt = Annotated[
    float,
    typer.Option("--deformable-strain", help="A frame is deformable where ||E||_HD exceeds this."),
]
TimeoutOpt = Annotated[
    float, typer.Option("--parse-timeout", help="Seconds the C3D parser may take per file.")
]
OutOpt = Annotated[Path | None, typer.Option("--out", help="Output folder.")]
TrianglesOpt = Annotated[
    bool,
    typer.Option(
        "--triangles",
        help="Also write the per-TCPE table <stem>.tcpe-triangles.parquet (one row a frame and TCPE).",
    ),
]
ThreadsOpt = Annotated[
    int | None,
    typer.Option(
        "--threads",
        help="Engine threads per trial (default: one per core, shared among a batch's workers).",
    ),
]


def _pair(text: str, option: str, form: str) -> tuple[str, str]:
    """'NAME=VALUE' split at its first '='."""
    name, eq, value = text.partition("=")
    if not eq or not name.strip() or not value.strip():
        raise SettingsError(f"{option}: expected {form}, got '{text}'")
    return name.strip(), value.strip()


def _segments_file(path: Path) -> tuple[dict[str, dict[str, Any]], dict[str, tuple]]:
    """The segments and joints of a --segments TOML file, as the Python values of
    ``segments`` and ``joints``."""
    import tomllib

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SettingsError(f"--segments: cannot read {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"--segments: {path} is not a TOML file: {exc}") from None
    unknown = sorted(set(data) - {"segment", "joint"})
    if unknown:
        raise SettingsError(
            f"--segments: {path}: unknown table {', '.join(unknown)}; the file "
            "holds [segment.NAME] and [joint.NAME] tables"
        )

    def selection(value: Any, where: str) -> str | list[str]:
        if isinstance(value, str):
            return value
        if (
            isinstance(value, list)
            and value
            and all(isinstance(v, str) and "," not in v for v in value)
        ):
            return value
        raise SettingsError(
            f"--segments: {path}: {where} is a list of marker labels (without "
            f"',') or a selection such as 'markers5-9', got {value!r}"
        )

    segments = {}
    for name, table in (data.get("segment") or {}).items():
        keys = set(table) - {"markers", "landmarks", "reference"}
        if keys or "markers" not in table:
            raise SettingsError(
                f"--segments: {path}: [segment.{name}] has markers (required), "
                "landmarks and reference" + (f", not {', '.join(sorted(keys))}" if keys else "")
            )
        segments[name] = {k: selection(v, f"[segment.{name}] {k}") for k, v in table.items()}
    joints = {}
    for name, table in (data.get("joint") or {}).items():
        keys = set(table) - {"proximal", "distal", "sequence"}
        if keys or not {"proximal", "distal"} <= set(table):
            raise SettingsError(
                f"--segments: {path}: [joint.{name}] has proximal and distal "
                "(required) and sequence" + (f", not {', '.join(sorted(keys))}" if keys else "")
            )
        joints[name] = (table["proximal"], table["distal"], table.get("sequence"))
    return segments, joints


def _settings(
    axis: str | None,
    reference: list[str] | None,
    cluster: str | None,
    ref_frame: int | None,
    threshold: float,
    min_group: int,
    deformable: float,
    segment: list[str] | None = None,
    segments_file: Path | None = None,
    landmark: list[str] | None = None,
    joint: list[str] | None = None,
    pose_method: str = defaults.POSE_METHOD,
    static_frames: str | None = None,
) -> Settings:
    """The options' text as the Python values of :class:`~tcpe_cli.pipeline.settings.Settings`
    (the one builder of settings, which the Python API calls with its arguments)."""
    from ..pipeline.settings import PAPER_REFERENCE, Settings

    segments: dict[str, dict[str, Any]] = {}
    joints: dict[str, Any] = {}
    if segments_file is not None:
        segments, joints = _segments_file(segments_file)
    for text in segment or []:
        name, markers = _pair(text, "--segment", "NAME=SELECTION")
        if name in segments:
            raise SettingsError(f"--segment {name} is given twice")
        segments[name] = {"markers": markers}
    landmarks: dict[str, list[str]] = {}
    for text in landmark or []:
        name, value = _pair(text, "--landmark", "SEGMENT=SELECTION")
        landmarks.setdefault(name, []).append(value)
    for text in joint or []:
        name, value = _pair(text, "--joint", "NAME=PROXIMAL:DISTAL[:SEQUENCE]")
        parts = value.split(":")
        if len(parts) not in (2, 3) or not all(parts):
            raise SettingsError(f"--joint: expected NAME=PROXIMAL:DISTAL[:SEQUENCE], got '{text}'")
        if name in joints:
            raise SettingsError(f"--joint {name} is given twice")
        joints[name] = value
    references = list(reference or [])
    # the default reference must prove rigid; one typed on the command line is the user's
    ref: str | Markers | None = PAPER_REFERENCE
    if segments:
        for text in references:
            if text.strip().lower() == "none":
                continue
            name, value = _pair(text, "--reference", "SEGMENT=SELECTION or none (with --segment)")
            if name not in segments:
                raise SettingsError(
                    f"--reference {text}: no segment '{name}' (segments: {', '.join(segments)})"
                )
            if segments[name].get("reference"):
                raise SettingsError(f"--reference: segment {name}'s truth markers are given twice")
            segments[name]["reference"] = value
    elif len(references) > 1:
        raise SettingsError(
            "--reference is given more than once: without --segment, the "
            "rigid reference is one selection (or none)"
        )
    elif references:
        ref = references[0]
    return Settings(
        axis=axis,
        reference=ref,
        cluster=cluster,
        ref_frame=ref_frame,
        threshold=threshold,
        min_group=min_group,
        deformable_strain=deformable,
        segments=segments,
        landmarks={name: ",".join(values) for name, values in landmarks.items()} or None,
        joints=joints,
        pose_method=pose_method,
        static_frames=static_frames,
    )


def _exports(export: str | None) -> tuple[str, ...]:
    if export is None:
        return ()
    formats = tuple(e.strip().lower() for e in export.split(","))
    if not all(formats):
        raise SettingsError(
            f"--export: formats separated by single commas, as 'c3d,trc', got '{export}'"
        )
    return formats


@app.command()
def info(
    file: Annotated[Path, typer.Argument(help="A .c3d or .csv trial.")],
    parse_timeout: TimeoutOpt = defaults.PARSE_TIMEOUT,
) -> None:
    """Rate, frames, units and every marker with its number and share of missing frames.

    Modelled (virtual) markers are marked so; points that are not markers (angles, forces,
    moments, powers, scalars the file stores as points) are listed apart, without numbers.
    """
    import textwrap

    import numpy as np

    from ..io import read_trial

    trial = read_trial(file, parse_timeout=parse_timeout)
    missing = trial.missing.mean(0) * 100 if trial.n_frames else np.zeros(trial.n_markers)
    typer.echo(f"file:        {file}")
    typer.echo(f"rate:        {trial.rate:g} Hz")
    typer.echo(f"frames:      {trial.n_frames}")
    typer.echo(f"first frame: {trial.first_frame}")
    typer.echo(f"units:       {trial.units} (points are reported in mm)")
    modelled = f" ({len(trial.modelled)} modelled, marked so)" if trial.modelled else ""
    typer.echo(f"markers:     {trial.n_markers}{modelled}")
    width = max((len(lab) for lab in trial.labels), default=5)
    typer.echo(f"  {'#':>3}  {'label':<{width}}  missing")
    for k, (lab, m) in enumerate(zip(trial.labels, missing), start=1):
        mark = "  modelled" if lab in trial.modelled else ""
        typer.echo(f"  {k:>3}  {lab:<{width}}  {m:5.1f} %{mark}")
    if trial.other_points:
        declared = file.suffix.lower() != ".csv"  # a CSV's are known by their names only
        n_other = sum(map(len, trial.other_points.values()))
        how = "the file declares" if declared else "known by their names"
        typer.echo(
            f"not markers: {n_other} model output{'s' * (n_other != 1)} {how} "
            "(not numbered, not selectable):"
        )
        for kind, labels in trial.other_points.items():
            head = f"  {kind} ({f'POINT:{kind.upper()}, ' if declared else ''}{len(labels)}): "
            typer.echo(
                textwrap.fill(
                    ", ".join(labels),
                    width=100,
                    initial_indent=head,
                    subsequent_indent="    ",
                    break_long_words=False,
                    break_on_hyphens=False,
                )
            )
    for w in trial.warnings:
        typer.echo(f"tcpe: warning: {file}: {w}", err=True)


@app.command()
def run(
    file: Annotated[Path, typer.Argument(help="A .c3d or .csv trial.")],
    axis: AxisOpt = None,
    reference: ReferenceOpt = None,
    cluster: ClusterOpt = None,
    ref_frame: RefFrameOpt = None,
    threshold: ThresholdOpt = defaults.THRESHOLD,
    min_group: MinGroupOpt = defaults.MIN_GROUP,
    deformable_strain: DeformableOpt = defaults.DEFORMABLE_STRAIN,
    segment: SegmentOpt = None,
    segments: SegmentsFileOpt = None,
    static: StaticOpt = None,
    static_frames: StaticFramesOpt = None,
    landmark: LandmarkOpt = None,
    joint: JointOpt = None,
    pose_method: PoseMethodOpt = defaults.POSE_METHOD,
    export: ExportOpt = None,
    out: OutOpt = None,
    plots: Annotated[
        bool, typer.Option("--plots/--no-plots", help="Write the figures and the HTML report.")
    ] = True,
    triangles: TrianglesOpt = False,
    parse_timeout: TimeoutOpt = defaults.PARSE_TIMEOUT,
    threads: ThreadsOpt = None,
) -> None:
    """Analyse one trial; write its Parquet table and report; print its Table 1.

    With --segment (or --segments FILE.toml), each body segment is analysed; --static takes
    their reference configurations from a static trial; --landmark, --joint and --export add
    reconstructed landmarks, joint angles and an STA-compensated C3D or TRC.
    """
    from ..io import start_reading

    # a C3D file is parsed in a child process: started first, it runs while the rest loads
    with start_reading(file, parse_timeout=parse_timeout) as reading, _about(file):
        from ..batching.work import RunOptions, process_file

        settings = _settings(
            axis,
            reference,
            cluster,
            ref_frame,
            threshold,
            min_group,
            deformable_strain,
            segment,
            segments,
            landmark,
            joint,
            pose_method,
            static_frames,
        )
        options = RunOptions(plots, parse_timeout, threads, triangles, static, _exports(export))
        _note_threads(threads)
        with _RunProgress(file, threads) as progress:
            _, report = process_file(
                file, out, settings, options, progress=progress, reading=reading
            )
    for w in _all_warnings(report.warnings, report.segments or {}):
        typer.echo(f"tcpe: warning: {file}: {w}", err=True)
    _print_report(report)


#: A run the engine will take longer than this (estimated) is announced before it starts, s.
LONG_RUN_SECONDS = 30.0


def _note_threads(threads: int | None) -> None:
    from ..system.process import available_cores

    cores = available_cores()
    if threads is not None and threads > cores:
        typer.echo(
            f"tcpe: note: --threads {threads}: this process may use {cores} "
            f"core{'s' * (cores != 1)}, so {cores} engine thread{'s' * (cores != 1)} "
            "run (more only take memory)",
            err=True,
        )


class _RunProgress:
    """A long run's cost said before it starts, and a progress bar on a terminal (stderr)."""

    def __init__(self, file: Path, threads: int | None, console=None):
        self.file, self.threads = file, threads
        self.console = console  # None: rich's console on stderr, where stderr is a terminal
        self.bar: Progress | None = None
        self.task: TaskID | None = None

    def __enter__(self):
        return self

    def started(self, analysis) -> None:
        from ..engine.cost import estimate_seconds
        from ..system.process import available_cores

        n_markers, n_frames = len(analysis.selection.cluster), analysis.trial.n_frames
        threads = min(self.threads or available_cores(), available_cores())
        seconds = estimate_seconds(n_markers, n_frames, threads)
        if seconds > LONG_RUN_SECONDS:
            n = len(analysis.tcpe_labels)
            typer.echo(
                f"tcpe: note: {self.file}: a {n_markers}-marker cluster has {n:,} TCPEs; "
                f"the engine will take about {_duration(seconds)} for {n_frames:,} "
                "frames (estimated from the benchmark's rates)",
                err=True,
            )
        if self.console is None and not sys.stderr.isatty():
            return  # rich only where there is a terminal to draw on
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

        self.bar = Progress(
            "frames",
            BarColumn(),
            MofNCompleteColumn(),
            _FramesPerSecond(),
            TimeRemainingColumn(),
            console=self.console or Console(stderr=True),
            transient=True,
        )
        self.bar.start()
        self.task = self.bar.add_task("frames", total=n_frames)

    def advanced(self, frames_done: int, n_frames: int) -> None:
        if self.bar is not None:
            assert self.task is not None  # added with the bar
            self.bar.update(self.task, completed=frames_done)

    def __exit__(self, *exc) -> None:
        if self.bar is not None:
            self.bar.stop()


def _FramesPerSecond():
    """A progress column with the engine's rate, frames/s (rich imported only when drawn)."""
    from rich.progress import ProgressColumn
    from rich.text import Text

    class FramesPerSecond(ProgressColumn):
        def render(self, task) -> Text:  # the mean rate since the engine started
            if not (task.elapsed and task.completed):
                return Text("")
            return Text(f"{task.completed / task.elapsed:,.0f} frames/s")

    return FramesPerSecond()


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _all_warnings(warnings, segments) -> list[str]:
    """A trial's warnings, then each segment's own, named (segments: name -> a Report or
    TrialErrors)."""
    return list(warnings or []) + [
        f"segment {name}: {w}" for name, seg in segments.items() for w in seg.warnings or []
    ]


def _print_report(report) -> None:
    from ..output.report import summary_line, table_markdown
    from ..pipeline.table1 import ReportKind

    if report.kind is ReportKind.SEGMENTS:
        for name, segment in (report.segments or {}).items():
            _echo(f"segment {name}: {summary_line(segment)}")
            _echo(table_markdown(segment))
        poses: dict[str, Any] = next(
            (seg.poses for seg in (report.segments or {}).values() if seg.poses), {}
        )
        pose_method = poses.get("pose_method", "combined")
        for name, j in (report.joints or {}).items():
            rows = j["methods"]
            method = pose_method if pose_method in rows else next(iter(rows), None)
            shown = rows.get(method)
            if shown is not None:
                ranges = ", ".join(
                    f"{j['sequence'][k - 1]} {shown[f'angle_{k}_min']:.1f} to "
                    f"{shown[f'angle_{k}_max']:.1f}"
                    for k in (1, 2, 3)
                )
                _echo(f"joint {name} ({j['sequence']}, {method}): {ranges} deg")
        return
    _echo(summary_line(report))
    if report.kind is not ReportKind.EMPTY:
        _echo(table_markdown(report))


@app.command()
def batch(
    paths: Annotated[
        list[Path],
        typer.Argument(
            help="Trial files and folders (searched recursively; below a folder, hidden files and folders, named '.*', are skipped)."
        ),
    ],
    jobs: Annotated[
        int | None, typer.Option("--jobs", "-j", help="Worker processes (default: all cores).")
    ] = None,
    axis: AxisOpt = None,
    reference: ReferenceOpt = None,
    cluster: ClusterOpt = None,
    ref_frame: RefFrameOpt = None,
    threshold: ThresholdOpt = defaults.THRESHOLD,
    min_group: MinGroupOpt = defaults.MIN_GROUP,
    deformable_strain: DeformableOpt = defaults.DEFORMABLE_STRAIN,
    segment: SegmentOpt = None,
    segments: SegmentsFileOpt = None,
    static: StaticOpt = None,
    static_frames: StaticFramesOpt = None,
    landmark: LandmarkOpt = None,
    joint: JointOpt = None,
    pose_method: PoseMethodOpt = defaults.POSE_METHOD,
    export: ExportOpt = None,
    out: OutOpt = None,
    plots: Annotated[
        bool, typer.Option("--plots/--no-plots", help="Write figures and HTML reports.")
    ] = False,
    triangles: TrianglesOpt = False,
    parse_timeout: TimeoutOpt = defaults.PARSE_TIMEOUT,
    compare_paper: Annotated[
        bool,
        typer.Option("--compare-paper", help="Print the paper's Table 1 beside the pooled one."),
    ] = False,
    scheduler: Annotated[
        str | None,
        typer.Option(
            "--scheduler",
            help="Run on an existing Dask cluster: its scheduler's address (tcp://host:8786).",
        ),
    ] = None,
    threads: ThreadsOpt = None,
) -> None:
    """Analyse many trials in parallel with the same settings; write a pooled report.

    The output folder is locked while the batch runs (a second batch into it refuses). Ctrl-C
    starts no new trial and lets the running ones finish; a second Ctrl-C, or SIGTERM, stops
    them; the pooled report of the finished trials is then written, marked partial.
    """
    from ..batching.runner import BatchInterrupted, run_batch
    from ..batching.work import RunOptions

    settings = _settings(
        axis,
        reference,
        cluster,
        ref_frame,
        threshold,
        min_group,
        deformable_strain,
        segment,
        segments,
        landmark,
        joint,
        pose_method,
        static_frames,
    )
    options = RunOptions(plots, parse_timeout, threads, triangles, static, _exports(export))
    _note_threads(threads)
    if compare_paper and settings.reference is None:
        typer.echo(
            "tcpe: warning: --compare-paper is ignored with --reference none: the paper's "
            "Table 1 holds errors against a ground truth",
            err=True,
        )
    try:
        result = _with_progress(
            lambda progress: run_batch(
                paths,
                settings,
                out=out,
                jobs=jobs,
                options=options,
                progress=progress,
                scheduler=scheduler,
                notify=lambda note: typer.echo(f"tcpe: {note}", err=True),
            )
        )
    except BatchInterrupted as stop:  # what was done and what was not, in one line
        r, failed = stop.result, len(stop.result.failures)
        typer.echo(
            f"tcpe: interrupted ({stop.signal_name}): {len(r.finished)} of {len(r.items)} "
            "trials done"
            + (f", {failed} failed" if failed else "")
            + f", {len(r.stopped)} stopped, {len(r.not_started)} not started; "
            f"partial pooled report: {r.report_path}",
            err=True,
        )
        _state["interrupt_told"] = True
        raise typer.Exit(stop.exit_status) from None
    report = result.report
    _print_report(report)
    if compare_paper and report.has_errors:
        from ..output.report import paper_comparison_markdown

        typer.echo("")
        _echo(paper_comparison_markdown(report))
    elif compare_paper and settings.reference is not None:
        typer.echo(
            "tcpe: warning: --compare-paper: no frame was compared with the ground truth, "
            "so there is no Table 1 to set beside the paper's",
            err=True,
        )
    for item in result.items:  # each trial's warnings once, after the progress lines
        errors = item.errors
        by_segment = {} if errors is None else {e.segment: e for e in errors.segments or []}
        for w in _all_warnings(errors.warnings, by_segment) if errors is not None else []:
            typer.echo(f"tcpe: warning: {item.path}: {w}", err=True)
    for item in result.failures:
        typer.echo(
            f"tcpe: error: {item.error.render('cli')}",
            err=True,
        )
    if result.failures:
        typer.echo(f"tcpe: {len(result.failures)} of {len(result.items)} files failed", err=True)
        raise typer.Exit(1)


def _with_progress(job):
    """Run job(progress_callback) with a progress bar on stderr (plain lines when not a tty)."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    console = Console(stderr=True)
    if not console.is_terminal:

        def plain(item, done, total):
            status = "failed" if item.error else "ok"
            console.print(f"[{done}/{total}] {item.path} {status}", highlight=False, markup=False)

        return job(plain)
    with Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task("trials", total=None)

        def update(item, done, total):
            bar.update(task, completed=done, total=total, description=item.path.name)

        return job(update)


@app.command()
def simulate(
    folder: Annotated[Path, typer.Argument(help="Where to write the five sample trials.")],
    n_trials: Annotated[int, typer.Option("--trials", help="How many trials.")] = 5,
) -> None:
    """Write the simulated pendulum trials of the sample data (deterministic)."""
    from ..simulate import write_sample_data

    written = write_sample_data(folder, n_trials=n_trials)
    for p in written:
        typer.echo(str(p))


# click's UsageError, whichever click typer carries: the base of typer.BadParameter
_UsageError = cast("type[UsageError]", typer.BadParameter.__mro__[1])


#: What the reports' few non-ASCII characters become where the terminal cannot show them.
_PLAIN = str.maketrans({"–": "-", "‖": "||"})


def _plain_text_where_needed() -> None:
    """Print the en dash and double bar of the tables as ASCII where stdout's encoding lacks
    them, and anything else it lacks as '?', rather than fail after the outputs are written."""
    for stream in (sys.stdout, sys.stderr):
        try:
            "–‖".encode(stream.encoding or "ascii")
        except (UnicodeEncodeError, LookupError):
            if hasattr(stream, "reconfigure"):
                stream.reconfigure(errors="replace")
            _state["plain"] = True


def _echo(text: str) -> None:
    """Print a report's text on stdout (see :func:`_plain_text_where_needed`)."""
    typer.echo(text.translate(_PLAIN) if _state.get("plain") else text)


def _stdout_failed(exc: OSError) -> None:
    """Standard output cannot be written (a full disk, /dev/full): one line on stderr, exit 1."""
    try:  # nothing more is written there, not even at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass
    typer.echo(f"tcpe: error: cannot write to standard output: {exc.strerror or exc}", err=True)
    sys.exit(1)


def entry() -> None:
    """The console script: the app, with usage errors as one line on stderr and exit status 2,
    an interrupt as one line and 130 (SIGINT) or 143 (SIGTERM) (the library's errors are turned
    into lines and statuses where the commands are invoked, by :data:`EXIT_STATUS`)."""
    from ..system.process import Terminated

    _plain_text_where_needed()
    try:
        code = app(standalone_mode=False)
        sys.stdout.flush()
    except OSError as exc:  # the terminal or file we print to: a full disk, a closed pipe
        _stdout_failed(exc)
    except _UsageError as exc:
        where = exc.ctx.command_path if exc.ctx is not None else "tcpe"
        typer.echo(f"tcpe: error: {exc.format_message()} (see '{where} --help')", err=True)
        sys.exit(2)
    except (typer.Abort, KeyboardInterrupt):
        typer.echo("tcpe: interrupted", err=True)
        sys.exit(130)
    except Terminated as exc:  # SIGTERM (tcpe_cli.system.process.exit_on_sigterm)
        typer.echo("tcpe: terminated (SIGTERM)", err=True)
        sys.exit(exc.code)
    if code == 130 and not _state.get("interrupt_told"):  # typer returns Ctrl-C as 130
        typer.echo("tcpe: interrupted", err=True)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":  # pragma: no cover
    entry()
