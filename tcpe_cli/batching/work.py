"""One trial file -> its outputs: the unit of work of ``tcpe run`` and of every batch worker.

:func:`process_file` reads the file, calls the pipeline, writes every output atomically (the
per-TCPE table streamed while the engine runs, with ``--triangles``) and returns the small
TrialErrors a pooled report is made from, with the trial's own Report."""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

from ..engine import ClusterResult
from ..errors import Parameter, SettingsError, mention
from ..io import TrialReading, read_trial
from ..io.common import STA_SUFFIXES
from ..output.parquet import (
    METADATA_KEY,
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
from ..pipeline.products import TrialPlan, TrialProducts, plan_trial, pose_metadata

__all__ = [
    "EXPORTS",
    "RunOptions",
    "RunProgress",
    "StaInput",
    "TrialOutputs",
    "process_file",
    "read_sta_input",
    "save_products",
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
    rate : Hz, the rate of a file of the STA data-sharing format (``--rate``); None reads it
        from the file's free text (with a note).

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
    rate: float | None = None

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


@dataclass(frozen=True)
class TrialOutputs:
    """What one trial's run wrote and found: its errors and report, and its files.

    Attributes
    ----------
    errors : TrialErrors, what a pooled report is made of.
    report : the trial's Report (its warnings include the earlier outputs this run removed).
    written : the files this run moved into place, every one (their final paths): the tables,
        exports, reports, then the figures and the HTML page.
    kept : earlier outputs of the trial that this run did not write and left in place, since
        they describe the same input and settings (the figures of a run with plots, the exports
        of a run with ``--export``...).
    removed : earlier outputs of the trial that this run removed, since they no longer describe
        this input and these settings.
    """

    errors: TrialErrors
    report: Report
    written: list[Path] = field(default_factory=list)
    kept: list[Path] = field(default_factory=list)
    removed: list[Path] = field(default_factory=list)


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


@dataclass(frozen=True)
class StaInput:
    """A trial of an STA data-sharing file made ready for the pipeline (:func:`read_sta_input`).

    Attributes
    ----------
    trial : the Trial of the file's trial (:func:`tcpe_cli.io.sta.read_sta_trial`), ``notes``
        added to its ``warnings`` after the reader's.
    settings : the caller's settings with the file's segments
        (:func:`~tcpe_cli.pipeline.sta.sta_settings`).
    key : the trial's key, 'subj01.trial01' (the first subject's first where none was asked
        for).
    notes : what the segments' making noticed (segments left out, clusters cut).
    source_name : the trial's name in the outputs' metadata: the file's name and the key,
        ``leg.mat:subj01.trial01``.
    """

    trial: Trial
    settings: Settings
    key: str
    notes: tuple[str, ...]
    source_name: str


def read_sta_input(
    path: str | Path,
    key: str | None,
    settings: Settings,
    *,
    rate: float | None = None,
    source_name: str | None = None,
) -> StaInput:
    """Read a trial of an STA data-sharing file and make its segments: what ``tcpe run``,
    ``tcpe batch`` (:func:`process_file`) and :func:`tcpe_cli.analyse` analyse of such a file.

    Parameters
    ----------
    path : a .mat or .xml file of the format (:mod:`tcpe_cli.io.sta`).
    key : its trial, 'subj01.trial01'; None: its first subject's first.
    settings : the caller's settings; its segments, where given, choose the file's segments'
        markers.
    rate : Hz (``--rate``); None reads it from the file's free text, with a warning.
    source_name : the file's name in the outputs; None is its file name.

    Returns
    -------
    StaInput

    Raises
    ------
    InputFileError : the file is not of the format, or holds no trial ``key``.
    SettingsError : a rate that is not a positive number, a segment the trial does not hold, or
        a trial with no segment to analyse.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> import scipy.io
    >>> marker = lambda x: np.array([[x, 0.0, 0.0], [x, 0.0, 0.0]])
    >>> thigh = {"mrk": {"M01": marker(1.0), "M02": marker(2.0), "M03": [[0.0, 5, 0]] * 2},
    ...          "gRa": np.tile(np.eye(3).ravel(), (2, 1)), "gta": np.zeros((2, 3))}
    >>> path = Path(tempfile.mkdtemp()) / "knee.mat"
    >>> scipy.io.savemat(path, {"knee": {"subj01": {"trial01": {"R_thigh": thigh}}}})
    >>> sta = read_sta_input(path, None, Settings(), rate=100.0)
    >>> sta.key, sta.source_name, [s.name for s in sta.settings.segments]
    ('subj01.trial01', 'knee.mat:subj01.trial01', ['R_thigh'])
    """
    from ..io.sta import read_sta_trial
    from ..pipeline.sta import sta_settings

    path = Path(path)
    sta = read_sta_trial(path, key, rate=rate)
    settings, notes = sta_settings(settings, sta)
    trial = replace(sta.trial, warnings=(*sta.trial.warnings, *notes))
    return StaInput(trial, settings, sta.key, tuple(notes), f"{source_name or path.name}:{sta.key}")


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
    sta_trial: str | None = None,
) -> TrialOutputs:
    """Read one trial, analyse it, write its outputs; return its errors, report and files.

    Parameters
    ----------
    path : a .c3d or .csv trial, or a .mat or .xml file of the STA data-sharing format (then
        the trial ``sta_trial`` of it, its segments and the bones' poses as their truth:
        :func:`~tcpe_cli.pipeline.sta.sta_settings`).
    out_dir : where the outputs go; None puts them beside the file.
    settings : Settings.
    options : RunOptions.
    stem : what the outputs' names start with, and the trial's name in its report; None is the
        file's stem (``trial1`` for ``trial1.c3d``), and for a trial of an STA file the stem
        and the trial (``legs.subj01.trial01``), as a batch and ``Result.save`` name it.
    progress : told when the analysis starts and after each block of frames.
    source_name : the trial's name in the outputs' metadata; None is its file name.
    reading : the reading of ``path`` the caller has started (:func:`~tcpe_cli.io.start_reading`,
        so that a C3D file is parsed while the caller loads this module); None reads it here.
    sta_trial : the trial of an STA file, 'subj01.trial01'; None: its first subject's first
        (:func:`read_sta_input`). Given for another file, a SettingsError.

    Returns
    -------
    TrialOutputs : the trial's errors (what a pooled report is made of), its report and the
        files written, kept and removed.

    Raises
    ------
    TcpeError : the file cannot be read, the settings do not fit it, or the outputs cannot be
        written. The outputs are one set: every file is written first, in a hidden folder beside
        their places, and moved into place only when all are complete, so a run that fails
        changes none of the earlier outputs. Earlier outputs of the same trial that this run
        does not write (figures and HTML without ``--plots``, the per-TCPE table without
        ``--triangles``, the exports without ``--export``) stay where they still describe this
        input and these settings, as the results table they were written with records them;
        where they do not, they are removed then, and the report says why.
    """
    path = Path(path)
    given_stem = stem
    stem = stem if stem is not None else path.stem
    out = Path(out_dir) if out_dir is not None else path.parent
    if options.triangles and len(settings.segments) > 1:
        raise SettingsError(
            "writes the per-TCPE table of one cluster: analyse one segment at a time (one "
            f"segment, or {mention('cluster')}) to keep its TCPEs",
            Parameter("triangles"),
        )
    if path.suffix.lower() in STA_SUFFIXES:
        sta = read_sta_input(path, sta_trial, settings, rate=options.rate, source_name=source_name)
        trial, settings, source_name = sta.trial, sta.settings, sta.source_name
        if given_stem is None:  # one file, several trials: each trial's outputs its own
            stem = f"{path.stem}.{sta.key}"
    elif sta_trial is not None:
        raise SettingsError(
            f"picks a trial of a .mat or .xml file of the STA data-sharing format; {path.name} "
            "is one trial",
            Parameter("trial"),
        )
    elif reading is None:
        trial = read_trial(path, parse_timeout=options.parse_timeout)
    else:
        trial = reading.trial()
    static = None
    if options.static is not None:
        static = _read_static(options.static, options.parse_timeout)
    source_sha256 = sha256_of(path)
    plan = plan_trial(
        trial,
        settings,
        stem=stem,
        static=static,
        export=bool(options.export),
        source_sha256=source_sha256,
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
) -> TrialOutputs:
    """Write what :func:`process_file` writes from products already computed with their
    per-TCPE arrays kept (:meth:`tcpe_cli.Result.save`): nothing is read or analysed again.

    Returns
    -------
    TrialOutputs : as :func:`process_file`; its ``written`` are the files written.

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
) -> TrialOutputs:
    """Write every output of a trial's products into ``outputs`` (the per-TCPE table is
    already staged where asked for), then commit the set; the trial's errors, report and files.

    Earlier outputs of the trial that this set does not write stay where the table they were
    written with records the same input and settings as this run's; else they are removed, and
    the report says why (:func:`earlier_outputs_changed`). A table records itself; the exports,
    the markers table they were made with; the figures and HTML page, the results table. An
    earlier run's poses are checked against what a run that makes poses records with these
    settings (:func:`~tcpe_cli.pipeline.products.pose_metadata`), also when this one makes none.
    """
    stem = products.errors.trial
    planned = _write_products(products, staged, final, options)
    planned += [final.report_md, final.report_json]
    planned += [final.triangles] if options.triangles else []
    planned += final.plots() if options.plots else []
    errors = products.errors
    earlier = [p for p in final.every_output() if p not in planned]
    by_table: dict[Path, list[Path]] = {}
    for p in earlier:
        by_table.setdefault(_table_of(p, final), []).append(p)
    recorded_now = {  # what this run's tables record (the results table adds to the settings)
        "frames": _recorded(staged.frames),
        "tables": json.loads(json.dumps(products.metadata)),
    }
    pose_record = pose_metadata(products.results[0].settings)
    stale = []
    for table, files in by_table.items():
        now = recorded_now["frames" if table == final.frames else "tables"]
        changed = earlier_outputs_changed(table, now, pose_record)
        if changed is not None:
            stale += files
            errors.warnings.append(
                f"removed outputs of an earlier run that {changed}: "
                + ", ".join(p.name for p in files)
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
    committed = outputs.commit(stale)
    moved = set(committed.moved)
    written = [p for p in planned if p in moved]
    written += [p for p in committed.moved if p not in planned]
    kept = [p for p in earlier if p not in stale]
    return TrialOutputs(errors, report, written, kept, committed.removed)


def _table_of(output: Path, paths: OutputPaths) -> Path:
    """The table whose metadata records what ``output`` was made from: a table itself; an
    export, the markers table of its poses; a figure or an HTML page, the results table."""
    if output in (paths.c3d, paths.trc):
        return paths.markers
    if output.name.endswith(".parquet"):
        return output
    return paths.frames


#: A key the tables' metadata records that names the trial, not what it is: ignored when an
#: earlier run's outputs are compared with this run's.
_NAME_KEYS = ("source",)


def _recorded(frames: Path) -> dict | None:
    """What a results table (``<stem>.tcpe.parquet``) records about the input and settings it
    was made from; None if there is none, or it cannot be read."""
    import pyarrow.parquet as pq  # type: ignore[import-untyped]  # pyarrow ships no stubs

    if not frames.is_file():
        return None
    try:
        metadata = pq.read_schema(frames).metadata or {}
        recorded = json.loads(metadata[METADATA_KEY])
    except (OSError, ValueError, KeyError, TypeError):  # not a table, or not one of tcpe's
        return None
    return recorded if isinstance(recorded, dict) else None


def earlier_outputs_changed(
    earlier_table: Path, now: dict | None, pose_record: dict | None = None
) -> str | None:
    """Why an earlier run's outputs no longer describe this run's input and settings, or None
    if they still do.

    Parameters
    ----------
    earlier_table : the table an earlier run's outputs were written with (``<stem>.tcpe.parquet``,
        ``<stem>.tcpe-markers.parquet``...): its metadata says what input and settings they
        were made from.
    now : the metadata this run's table of that kind records.
    pose_record : the metadata's pose keys as a run that makes poses records them with this
        run's settings (``pose_method``...). An earlier run that made poses (markers, joints,
        exports) is compared with them where this run makes none; an earlier run that made
        none is compared without them (its outputs do not depend on them). None: compared as
        recorded.

    Returns
    -------
    str or None : the reason, as the words after 'outputs of an earlier run that', or None.
    The trial's name (``source``: a batch records its path in the batch) is not compared.

    Examples
    --------
    >>> earlier = Path("nowhere") / "trial1.tcpe.parquet"
    >>> earlier_outputs_changed(earlier, {"threshold": 0.1})
    'no table records what they describe (trial1.tcpe.parquet is missing or unreadable)'
    """
    earlier = _recorded(earlier_table)
    if earlier is None or now is None:
        return (
            f"no table records what they describe ({earlier_table.name} is missing or unreadable)"
        )
    now = dict(now)
    if pose_record:
        made_here = all(k in now for k in pose_record)
        made_then = all(k in earlier for k in pose_record)
        if made_then and not made_here:  # the poses this run would make
            now.update(json.loads(json.dumps(pose_record)))
        elif made_here and not any(k in earlier for k in pose_record):
            for k in pose_record:
                now.pop(k, None)
    for k in _NAME_KEYS:
        earlier.pop(k, None)
        now.pop(k, None)
    missing = object()
    keys = [
        k for k in dict.fromkeys([*earlier, *now]) if earlier.get(k, missing) != now.get(k, missing)
    ]
    if not keys:
        return None
    return "no longer describe this trial (" + "; ".join(_changes(keys, earlier, now)) + ")"


def _changes(keys: list[str], earlier: dict, now: dict) -> list[str]:
    """What changed, in words: the input, the version, the static trial, the settings (those
    the file resolves, such as the axis, change with the file: a changed file says only that)."""
    out = []
    if "source_sha256" in keys:
        out.append("the trial file has changed: its SHA-256 differs")
    if "tcpe_cli_version" in keys:
        out.append(
            f"written by tcpe-cli {earlier.get('tcpe_cli_version')}, "
            f"this is {now.get('tcpe_cli_version')}"
        )
    if "static" in keys:
        before, after = earlier.get("static"), now.get("static")
        if before is None or after is None:
            out.append(
                "made with a static trial" if after is None else "made without a static trial"
            )
        elif (before.get("source"), before.get("source_sha256")) != (
            after.get("source"),
            after.get("source_sha256"),
        ):
            out.append(f"made with another static trial ({before.get('source')})")
        else:
            out.append("made with other static frames")
    settings = [k for k in keys if k not in ("source_sha256", "tcpe_cli_version", "static")]
    if settings and "source_sha256" not in keys:  # else what the file gives changed with it
        out.append("other settings: " + ", ".join(_change(k, earlier, now) for k in settings))
    return out


def _change(key: str, earlier: dict, now: dict) -> str:
    """``threshold 0.1 -> 0.3`` for a plain value; the key alone for a structured one."""
    plain = (str, int, float, bool, type(None))
    before, after = earlier.get(key), now.get(key)
    if isinstance(before, plain) and isinstance(after, plain):
        said = [json.dumps(d[key]) if key in d else "none" for d in (earlier, now)]
        return f"{key} {said[0]} -> {said[1]}"
    return key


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
