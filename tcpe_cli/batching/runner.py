"""Many trial files with the same settings: found, planned, processed in parallel processes (or
on a Dask cluster) by :func:`tcpe_cli.batching.work.process_file`, and pooled into one report.

A file of the STA data-sharing format (``.mat``, ``.xml``; :mod:`tcpe_cli.io.sta`) holds many
trials: it is planned as one item a trial, each run on its own (``process_file(...,
sta_trial=key)``), its outputs named ``<stem>.<subject>.<trial>.*`` and its name in the pooled
report ``<path>:<subject>.<trial>``.

A batch holds a lock on the folders it writes into (:mod:`tcpe_cli.locks`), so a second batch
into the same folder refuses at once. It honours interrupts as ``make`` does: the first Ctrl-C
(SIGINT) starts no new trial and lets the running ones finish; a second one, or a SIGTERM,
stops the running ones too (each removes what it was writing); either way the pooled report of
the finished trials is written, marked partial, and :class:`BatchInterrupted` is raised.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import warnings
from collections import defaultdict
from collections.abc import Callable, Iterable
from contextlib import ExitStack
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import InputFileError, InputFileWarning, SettingsError, TcpeError, mention
from ..io.common import STA_SUFFIXES
from ..output.paths import output_paths
from ..output.report import write_report
from ..pipeline.settings import Settings
from ..pipeline.table1 import Report, TrialErrors, pooled_report, segment_errors
from ..system.files import output_set
from ..system.process import AfterWork, Interrupts, Terminated, available_cores
from .locks import folder_lock
from .pool import run_in_workers
from .work import RunOptions, TrialOutputs, process_file

__all__ = [
    "TRIAL_SUFFIXES",
    "BatchInterrupted",
    "BatchItem",
    "BatchRun",
    "find_trials",
    "run_batch",
]

#: The files a folder is searched for: trials (C3D, CSV) and files of the STA data-sharing format.
TRIAL_SUFFIXES = (".c3d", ".csv", *STA_SUFFIXES)
#: The most folders a batch without --out locks one by one (see _lock_folders).
MAX_LOCKS = 64


def find_trials(paths: Iterable[str | os.PathLike[str]]) -> list[tuple[Path, Path]]:
    """Trial files under the given files and folders: (file, the folder it is relative to).

    Folders are searched recursively for .c3d, .csv, .mat and .xml files
    (:data:`TRIAL_SUFFIXES`, any case), in sorted order.
    Hidden files and folders (a name starting with '.') below a given folder are skipped, as a
    shell's ``*`` does; a file or folder given by name is used whatever its name.

    Raises
    ------
    InputFileError : a path that does not exist, or a file of another kind given by name.
    """
    found: list[tuple[Path, Path]] = []
    seen: set[Path] = set()
    for p in map(Path, paths):
        if p.is_dir():
            candidates = [(f, p) for f in _trial_files(p)]
        elif p.is_file():
            candidates = [(p, p.parent)]
        else:
            raise InputFileError("no such file or folder", p)
        for f, root in candidates:  # a file named twice (or inside a folder named too) runs once
            if f.resolve() not in seen:
                seen.add(f.resolve())
                found.append((f, root))
    return found


def _trial_files(folder: Path) -> list[Path]:
    """The trial files below ``folder``, not descending into hidden folders (nor symlinked ones)."""
    files = []
    for top, dirs, names in os.walk(folder):
        dirs[:] = [d for d in dirs if not d.startswith(".")]
        files += [
            Path(top, n)
            for n in names
            if not n.startswith(".") and os.path.splitext(n)[1].lower() in TRIAL_SUFFIXES
        ]
    return sorted(f for f in files if f.is_file())


@dataclass
class BatchItem:
    """One trial of a batch and what became of it.

    Attributes
    ----------
    path : the file, as found.
    out_dir : the folder its outputs go in.
    rel : its path relative to the batch's root (POSIX form), as the pooled report names it;
        for a trial of an STA data-sharing file, with its key: ``data/leg.mat:subj01.trial01``.
    stem : what its outputs' names start with: the file's stem, or its whole name where another
        trial in the same output folder has the same stem (then ``note`` says so); for a trial
        of an STA file, followed by its key (``leg.subj01.trial01``, ``leg.mat.subj01.trial01``).
    sta_trial : the key of its trial in an STA data-sharing file ('subj01.trial01'), or None
        for a C3D or CSV trial.
    note : a note for the user about this trial, or None.
    errors : its TrialErrors once processed.
    error : its error if it failed (it names the file: ``error.path``).
    stopped : True if it was running when the batch was told to stop now.
    written : the files its run wrote, every one (:attr:`TrialOutputs.written`).
    kept : the earlier outputs its run left in place, since they describe the same input and
        settings (:attr:`TrialOutputs.kept`).
    left_out : why the pooled report leaves it out (the CSV of a trial whose C3D, of the same
        stem in the same output folder, is pooled), or None.
    """

    path: Path
    out_dir: Path
    rel: str = ""
    stem: str = ""
    sta_trial: str | None = None
    note: str | None = None
    errors: TrialErrors | None = None
    error: TcpeError | None = None
    stopped: bool = False
    written: list[Path] = field(default_factory=list)
    kept: list[Path] = field(default_factory=list)
    left_out: str | None = None

    def __post_init__(self) -> None:
        key = "" if self.sta_trial is None else f".{self.sta_trial}"
        self.rel = self.rel or self.path.name + key.replace(".", ":", 1)
        self.stem = self.stem or self.path.stem + key

    @property
    def file_rel(self) -> str:
        """Its file's path relative to the batch's root: ``rel`` without the trial's key."""
        if self.sta_trial is None:
            return self.rel
        return self.rel.removesuffix(f":{self.sta_trial}")

    @property
    def where(self) -> str:
        """The trial as a message names it: its file, with the key of a trial of an STA file
        (``data/leg.mat:subj01.trial01``)."""
        return str(self.path) + ("" if self.sta_trial is None else f":{self.sta_trial}")

    @property
    def done(self) -> bool:
        """Processed, successfully or not."""
        return self.errors is not None or self.error is not None


@dataclass
class BatchRun:
    """A batch's trials, its pooled report and where that was written.

    ``interrupted`` is the signal (SIGINT, SIGTERM) that stopped the batch early, or None.
    ``report_files`` are the pooled report's files written (``tcpe-report.md``, ``.json`` and,
    with plots, ``.html``).
    """

    items: list[BatchItem] = field(default_factory=list)
    report: Report | None = None
    report_path: Path | None = None
    interrupted: int | None = None
    report_files: list[Path] = field(default_factory=list)

    @property
    def failures(self) -> list[BatchItem]:
        return [i for i in self.items if i.error is not None]

    @property
    def finished(self) -> list[BatchItem]:
        return [i for i in self.items if i.errors is not None]

    @property
    def stopped(self) -> list[BatchItem]:
        return [i for i in self.items if i.stopped]

    @property
    def not_started(self) -> list[BatchItem]:
        return [i for i in self.items if not i.done and not i.stopped]


class BatchInterrupted(KeyboardInterrupt):
    """A batch stopped early by SIGINT or SIGTERM; the pooled report of the trials finished
    before is written, marked partial.

    Attributes
    ----------
    result : the BatchRun, with what was done and what was not.
    signum : the signal.
    signal_name : 'SIGINT' or 'SIGTERM'.
    exit_status : 128 + signum (130 for SIGINT, 143 for SIGTERM).
    """

    def __init__(self, result: BatchRun, signum: int):
        super().__init__(f"interrupted by {signal.Signals(signum).name}")
        self.result = result
        self.signum = signum
        self.signal_name = signal.Signals(signum).name
        self.exit_status = 128 + signum

    #: Set by :func:`tcpe_cli.api.batch` before it re-raises: its BatchResult (a higher layer's
    #: type, which this module may not name).
    batch_result: Any


def _plan(trials: list[tuple[Path, Path]], out: Path | None) -> list[BatchItem]:
    """Each trial's output folder, its path relative to the batch's root and its output stem.

    Outputs go beside each trial, or with ``out`` mirror its folder relative to its root; with
    several roots, relative to the roots' common folder (``a/x`` and ``b/x`` give ``a/x/...``
    and ``b/x/...``). A file of the STA data-sharing format is one item a trial it holds
    (:func:`~tcpe_cli.io.sta.read_sta_layout`, read here: it is quick), its outputs named
    ``<stem>.<subject>.<trial>.*``; one that cannot be listed is one failed item. Trials whose
    stems are the same in one output folder (``trial.c3d`` and ``trial.csv``, ``leg.mat`` and
    ``leg.xml``) name their outputs from their whole file names (``trial.c3d.tcpe.parquet``,
    ``leg.mat.subj01.trial01.tcpe.parquet``); two that would still write the same outputs are
    marked failed, the others run.
    """
    roots = list(dict.fromkeys(root for _, root in trials))
    base: Path | None = None
    if len(roots) > 1:
        try:
            base = Path(os.path.commonpath([r.resolve() for r in roots]))
        except ValueError:  # Windows: roots on different drives
            base = None
    items = []
    for f, root in trials:
        rel_dir = f.parent.relative_to(root)
        if len(roots) > 1:
            first = root.resolve().relative_to(base) if base is not None else Path(root.name)
            rel_dir = first / rel_dir
        target = f.parent if out is None else out / rel_dir
        rel = (rel_dir / f.name).as_posix()
        if f.suffix.lower() not in STA_SUFFIXES:
            items.append(BatchItem(f, target, rel=rel))
            continue
        try:
            from ..io.sta import read_sta_layout  # only where a batch holds such files

            keys = read_sta_layout(f).keys
        except TcpeError as exc:  # not a file of the format: one failure, as any unreadable file
            items.append(BatchItem(f, target, rel=rel, error=exc.about(f)))
            continue
        items += [BatchItem(f, target, rel=f"{rel}:{key}", sta_trial=key) for key in keys]
    by_stem: dict[tuple[Path, str], list[BatchItem]] = defaultdict(list)
    for item in items:  # folded case: on macOS and Windows trial.c3d and Trial.csv clash too
        by_stem[(item.out_dir.resolve(), item.stem.casefold())].append(item)
    for group in by_stem.values():
        if len(group) > 1:
            for item in group:
                trial_key = "" if item.sta_trial is None else f".{item.sta_trial}"
                item.stem = item.path.name + trial_key
                others = ", ".join(dict.fromkeys(i.path.name for i in group if i is not item))
                named = item.path.name + (".<subject>.<trial>" if trial_key else "")
                item.note = (
                    f"note: {item.file_rel}: outputs named {named}.tcpe.* "
                    f"({others} has the same stem)"
                )
    by_name: dict[tuple[Path, str], BatchItem] = {}
    for item in items:
        key = (item.out_dir.resolve(), item.stem.casefold())
        if key in by_name:
            item.error = TcpeError(
                f"would write the same outputs as {by_name[key].where} in "
                f"{item.out_dir}; rename one of them",
                path=item.path,
            )
        else:
            by_name[key] = item
    return items


def _work(
    path: Path,
    out_dir: Path,
    settings: Settings,
    options: RunOptions,
    stem: str,
    rel: str | None = None,
    sta_trial: str | None = None,
) -> tuple[TrialOutputs | None, TcpeError | None]:
    """A batch task: the file's outputs (its errors and files), or the file's error (naming
    it); never raises for a bad file, so that a task that raises means the worker itself
    failed. A reader's warnings are kept in the TrialErrors (printed once by the command line),
    not shown as Python warnings. ``rel`` is the file's name in the outputs; ``sta_trial`` the
    trial of an STA data-sharing file (the outputs then name it ``rel:sta_trial``)."""
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", category=InputFileWarning)
            done = process_file(
                path, out_dir, settings, options, stem=stem, source_name=rel, sta_trial=sta_trial
            )
            return done, None
    except AfterWork as interrupt:  # the outputs were in place before the signal
        interrupt.completed = (interrupt.completed, None)
        raise
    except TcpeError as exc:
        return None, exc.about(path)
    except Exception as exc:  # noqa: BLE001 - a bug must not stop the batch: it is this file's error
        return None, TcpeError(f"unexpected {type(exc).__name__}: {exc}", path=path)


def _mp_context():
    """Worker processes that do not inherit this one's threads (a progress bar's) nor its open
    files (the folder locks): forkserver, preloaded with the package so each worker starts
    without importing it again; else spawn."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload([__name__, "tcpe_cli.batching.pool"])
    return context


def _lock_folders(
    trials: list[tuple[Path, Path]], out: Path | None, report_dir: Path
) -> list[Path]:
    """The folders a batch locks: ``out``; without it, the pooled report's folder and each root
    (the outputs go beside the trials below it), or, for more than :data:`MAX_LOCKS` roots (a
    shell's ``*/*.c3d``: each file's folder is a root), the roots' common folder (a lock holds a
    file descriptor)."""
    if out is not None:
        return [out]
    roots: dict[Path, Path | None] = {root.resolve(): root for _, root in trials}
    if len(roots) > MAX_LOCKS:
        try:
            roots = {Path(os.path.commonpath(list(roots))): None}
        except ValueError:  # Windows: roots on different drives
            roots = {}
    unique = {report_dir.resolve(): report_dir}
    for resolved, root in roots.items():
        unique.setdefault(resolved, root if root is not None else resolved)
    return list(unique.values())


def run_batch(
    paths: Iterable[str | os.PathLike[str]],
    settings: Settings,
    *,
    out: str | os.PathLike[str] | None = None,
    jobs: int | None = None,
    options: RunOptions | None = None,
    progress: Callable[[BatchItem, int, int], None] | None = None,
    scheduler: str | None = None,
    notify: Callable[[str], None] | None = None,
) -> BatchRun:
    """Process many trials in parallel, then write the pooled report.

    Parameters
    ----------
    paths : files and folders (searched recursively for .c3d, .csv, .mat and .xml; hidden files
        and folders skipped). A .mat or .xml file of the STA data-sharing format runs every trial
        it holds, each an item of the batch (a file that is not of the format is one failure).
    settings : Settings, the same for every trial.
    out : the output folder; each trial's folder relative to the path it was found under is
        mirrored inside it. None writes beside each file and the pooled report in the current
        folder.
    jobs : local worker processes (default: all cores); 1 runs in this process.
    options : RunOptions; None for the defaults.
    progress : called after each file with (item, done, total).
    scheduler : address of a running Dask distributed scheduler ('tcp://host:8786'); the tasks
        then run on its workers instead of local processes (needs ``tcpe-cli[dask]``; the workers
        must see the same file paths: they are given absolute ones).
    notify : called with each note for the user: a trial whose outputs are named from its whole
        file name, an interrupt being honoured.

    Returns
    -------
    BatchRun; a file that fails is recorded with its error and skipped.

    Raises
    ------
    BatchInterrupted
        On SIGINT or SIGTERM (in the main thread), after the pooled report of the trials
        finished is written, marked partial. The first SIGINT starts no new trial and lets the
        running ones finish; a second, or a SIGTERM, stops them (on a Dask cluster, tasks
        already running finish on their workers).
    OutputError
        If another batch holds the lock on the output folder (:mod:`tcpe_cli.locks`).
    """
    if jobs is not None and jobs < 1:
        raise SettingsError(f"must be at least 1, got {jobs}", "jobs")
    if scheduler is not None:
        from .distributed import check_address

        check_address(scheduler)
    paths = list(paths)
    trials = find_trials(paths)
    if not trials:
        raise InputFileError(
            "no .c3d or .csv trial found, nor a .mat or .xml file of the STA data-sharing format",
            ", ".join(map(str, paths)),
        )
    out_path = Path(out) if out is not None else None
    if out_path is not None:  # one line before any trial runs, not one failure per trial
        from ..system.files import check_output_folder

        check_output_folder(out_path)
    options = options or RunOptions()
    if options.static is not None:  # a static that cannot be read is one error, not one a trial
        from ..io import read_trial

        read_trial(options.static, parse_timeout=options.parse_timeout)
        static = Path(options.static).resolve()
        if any(file.resolve() == static for file, _ in trials):  # a session folder holds it
            trials = [(file, root) for file, root in trials if file.resolve() != static]
            if notify is not None:
                notify(
                    f"note: {options.static} is the static trial (--static): it is not "
                    "analysed as a trial"
                )
            if not trials:
                raise InputFileError(
                    f"no trial found besides the static trial ({mention('static')})",
                    ", ".join(map(str, paths)),
                )
    items = _plan(trials, out_path)
    if settings.segments and all(item.sta_trial is None for item in items):
        # every trial's segments are the given ones: a joint between others is said once,
        # before any trial (an STA file's trials add their own segments: checked in each)
        settings.check_joint_segments()
    report_dir = out_path if out_path is not None else Path.cwd()
    result = BatchRun(items, report_path=report_dir / "tcpe-report.md")
    with ExitStack() as locks:
        for folder in _lock_folders(trials, out_path, report_dir):
            locks.enter_context(folder_lock(folder))
        if notify is not None:  # an STA file's note once, not once a trial
            for note in dict.fromkeys(i.note for i in items if i.note is not None):
                notify(note)
        try:
            _process(items, settings, options, jobs, progress, scheduler, notify)
        except _Stopped as stop:
            result.interrupted = stop.signum
        _write_pooled(result, settings, options, report_dir, notify)
    if result.interrupted is not None:
        raise BatchInterrupted(result, result.interrupted)
    return result


class _Stopped(Exception):
    def __init__(self, signum: int):
        self.signum = signum


def _process(items, settings, options, jobs, progress, scheduler, notify) -> None:
    """Process the items, filling in each one's outcome; raise _Stopped on an interrupt."""
    todo = [i for i in items if i.error is None]
    total = len(items)
    done = 0

    def finish(item: BatchItem, outcome: tuple[TrialOutputs | None, TcpeError | None]) -> None:
        nonlocal done
        outputs, item.error = outcome
        if outputs is not None:
            item.errors, item.written, item.kept = outputs.errors, outputs.written, outputs.kept
        if item.error is not None:
            item.error.about(item.path)  # every failure names its file
        done += 1
        if progress is not None:
            progress(item, done, total)

    for item in items:
        if item.error is not None:  # refused by the plan
            finish(item, (None, item.error))
    jobs = jobs or available_cores()
    if scheduler is not None:
        from .distributed import run_on_dask  # dask only when asked for

        # a Dask worker runs as many tasks at once as it has threads; it may run in another
        # folder: every path is made absolute here
        args = (settings, replace(options, threads=options.threads or 1))
        tasks = [
            (i, (i.path.absolute(), i.out_dir.absolute(), *args, i.stem, i.file_rel, i.sta_trial))
            for i in todo
        ]
        try:
            run_on_dask(scheduler, tasks, _work, finish)
        except KeyboardInterrupt:
            raise _Stopped(signal.SIGINT) from None
        except Terminated:
            raise _Stopped(signal.SIGTERM) from None
    elif jobs == 1 or len(todo) <= 1:
        with Interrupts(raise_on_hard=True) as interrupts:
            running = None
            try:
                for item in todo:
                    if interrupts.signals:
                        break
                    running = item
                    outcome = _work(
                        item.path,
                        item.out_dir,
                        settings,
                        options,
                        item.stem,
                        item.file_rel,
                        item.sta_trial,
                    )
                    running = None
                    if interrupts.signals and outcome[1] is not None:
                        item.stopped = True  # the C3D parser, in this process group, got it too
                        break
                    finish(item, outcome)
            except (KeyboardInterrupt, Terminated) as interrupt:
                if not interrupts.signals:
                    raise
                if running is not None and isinstance(interrupt, AfterWork):
                    finish(running, interrupt.completed)  # its outputs were in place already
                elif running is not None:
                    running.stopped = True
            if (first := interrupts.first) is not None:
                raise _Stopped(first)
    else:
        workers = min(jobs, len(todo))
        threads = options.threads or max(1, available_cores() // workers)
        args = (settings, replace(options, threads=threads))

        def soon(n_running: int) -> None:
            if notify is not None:
                notify(
                    f"stopping: no new trial starts; waiting for the {n_running} running "
                    "(Ctrl-C again stops them now)"
                )

        with Interrupts() as interrupts:
            run = run_in_workers(
                [(i, (i.path, i.out_dir, *args, i.stem, i.file_rel, i.sta_trial)) for i in todo],
                _work,
                finish,
                n_workers=workers,
                context=_mp_context(),
                interrupts=interrupts,
                lost=lambda message: (None, TcpeError(message)),
                on_stop_soon=soon,
            )
        for item in run.stopped:
            item.stopped = True
        if (first := interrupts.first) is not None:
            raise _Stopped(first)


def _left_out(items: list[BatchItem]) -> None:
    """Mark the items left out of the pooled report, where one recording is there twice in the
    same output folder, under the same stem: the CSV of a trial whose C3D finished (Vicon,
    pyCGM export both), pooled once, from its C3D (the recording itself, at full precision); a
    trial of an STA file's XML form whose MAT form finished (the format is published in both),
    pooled once, from its MAT. Both keep their outputs."""
    first: dict[tuple[Path, str, str | None], BatchItem] = {}
    for item in items:
        if item.errors is not None and item.path.suffix.lower() in (".c3d", ".mat"):
            key = (item.out_dir.resolve(), item.path.stem.casefold(), item.sta_trial)
            first.setdefault(key, item)
    twins = {".csv": ".c3d", ".xml": ".mat"}
    for item in items:
        twin = first.get((item.out_dir.resolve(), item.path.stem.casefold(), item.sta_trial))
        suffix = item.path.suffix.lower()
        if item.errors is None or twin is None or twins.get(suffix) != twin.path.suffix.lower():
            continue
        twice, form = ("exported twice", "C3D") if suffix == ".csv" else ("its MAT and XML", "MAT")
        item.left_out = (
            f"{item.rel} is not pooled: the same trial as {twin.rel} (same stem, {twice}), "
            f"pooled once, from its {form}; its own outputs are {item.stem}.tcpe.*"
        )


def _write_pooled(
    result: BatchRun,
    settings: Settings,
    options: RunOptions,
    report_dir: Path,
    notify: Callable[[str], None] | None = None,
) -> None:
    """The pooled report of the finished trials, with their paths and the settings; marked
    partial with the trials not processed when the batch was interrupted.

    Its files are one set (:func:`~tcpe_cli.system.files.output_set`). Without plots, the
    pooled HTML page of an earlier batch is removed unless that batch's pooled report is the
    same as this one (the page then still shows it)."""
    items = result.items
    _left_out(items)
    ok = [i for i in items if i.errors is not None and i.left_out is None]
    # the report names settings as the command line does, whichever door wrote it
    failures = [(i.where, i.error.render("cli")) for i in items if i.error is not None]
    report = pooled_report([i.errors for i in ok if i.errors is not None], failures)
    assert report.trials is not None  # pooled_report lists the trials of each report it makes
    for trial, item in zip(report.trials, ok, strict=True):
        trial.path = item.rel
    for name, segment in (report.segments or {}).items():  # each pooled segment's: its trials
        assert segment.trials is not None
        having = [i for i in ok if i.errors and name in dict(segment_errors(i.errors))]
        for trial, item in zip(segment.trials, having, strict=True):
            trial.path = item.rel
    report.settings = settings.record()
    if options.static is not None or options.export:  # what else made the trials' outputs
        report.settings["static"] = None if options.static is None else str(options.static)
        report.settings["export"] = list(options.export)
    if result.interrupted is not None:
        report.interrupted = signal.Signals(result.interrupted).name
        report.unfinished = [i.rel for i in items if not i.done]
    notes = [i.left_out for i in items if i.left_out is not None]
    if notes:
        report.warnings = [*(report.warnings or []), *notes]
    result.report = report
    md, js, html = (report_dir / f"tcpe-report{suffix}" for suffix in (".md", ".json", ".html"))
    with output_set(report_dir) as outputs:
        write_report(report, outputs.stage / md.name, outputs.stage / js.name)
        stale = []
        if options.plots:
            from ..output.html import write_batch_html

            pages = [(i.rel, _page_href(i, report_dir)) for i in items if i.left_out is None]
            write_batch_html(report, pages, outputs.stage / html.name)
        elif html.is_file() and not _same_bytes(js, outputs.stage / js.name):
            stale = [html]
        committed = outputs.commit(stale)
    result.report_files = committed.moved
    if notify is not None:
        for note in notes:
            notify(f"note: {note}")
        for removed in committed.removed:
            notify(
                f"note: removed {removed}: the pooled page of an earlier batch, whose pooled "
                "report differs from this one (this batch writes no HTML without --plots)"
            )


def _page_href(item: BatchItem, report_dir: Path) -> str | None:
    """The link from the pooled page to a trial's page, where its run wrote or kept one."""
    page = output_paths(item.out_dir, item.stem).report_html
    if page not in item.written and page not in item.kept:
        return None
    return Path(os.path.relpath(page, report_dir)).as_posix()


def _same_bytes(a: Path, b: Path) -> bool:
    """The two files hold the same bytes (False where one cannot be read)."""
    try:
        return a.read_bytes() == b.read_bytes()
    except OSError:
        return False
