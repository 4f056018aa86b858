"""Benchmark against bone truth: every trial of every STA data-sharing file below a folder, pooled.

    make sta-benchmark DATA=FOLDER [ARGS='--rate 100 --jobs 2 --json out.json']
    python benchmarks/sta_benchmark.py FOLDER [--rate HZ] [--min-group N] [--jobs N] [--json FILE]

Every ``.mat`` and ``.xml`` file below FOLDER (case-insensitive suffixes, in path order) is read
as a file of the STA data-sharing format (Cereatti et al. 2017), its trials listed with
``tcpe_cli.io.sta.read_sta_layout(path).keys``, and every trial analysed as ``tcpe run FILE
--trial KEY`` analyses it: every segment with skin markers and a pose, its truth the bone's pose
in every frame. The numbers are those of each trial's own report
(``segments.<seg>.poses.errors_3d.<method>``: ``angle_rms_deg``, the RMS over frames of the
geodesic angle between the method's orientation and the bone's, and ``frames``, the frames in
which both are known).

One pooled table goes to stdout, in Markdown: a row per segment name (pooled over every trial
and subject that has it) and method (all, combined, E, dphi, HD, RB), with

- ``trials``: the trials that give the segment an error for the method;
- ``frames``: their frames, summed;
- ``RMS [deg]``: the frames-weighted RMS, ``sqrt(sum n_i rms_i^2 / sum n_i)`` over those trials
  (the RMS of every frame's error, as if the trials were one recording);
- ``max [deg]``: the largest error of any frame;
- ``beats RB``: in how many of those trials the method's angle RMS is lower than RB's.

Then, for each method, on how many units it beats RB, over every segment. A unit is one
segment of one trial (segment x trial): each is a recording of one bone, in which every method
and RB were measured on the same markers, so the comparison is paired; pooling by segment name
first would leave only as many comparisons as there are segment names, each dominated by the
longest trials. A method beats RB where its RMS is lower by more than 1e-9 deg (:data:`TIE_DEG`);
closer than that it is a tie (markers rigid on the bone give every method an error of 0 to
rounding, and rounding decides no winner). The frames of a method and of RB may differ (a
method without an estimate in some frames); the report's RMS of each is over its own frames.

Files and trials that cannot be analysed are listed at the end with their one-line error; they
do not stop the run. The run's wall-clock time and the machine are printed last. ``--json FILE``
writes every number: each trial's per-segment errors, the pooled rows, the counts, the
failures, the time and the machine.

The analysis is the package's own: :func:`tcpe_cli.analyse` with ``trial=`` and ``rate=``,
the report ``tcpe run`` writes, in memory.

References
----------
.. [1] Cereatti A, Bonci T, Akbarshahi M, et al. Standardization proposal of soft tissue
   artefact description for data sharing in human motion measurements. J Biomech 62 (2017)
   5-13. doi:10.1016/j.jbiomech.2017.02.004 (the format; sample files of eight labs in the
   GitHub repository STAOpenData/Data, ``documents_and_data/dataSample/``).
.. [2] Solav D, Rubin MB, Wolf A. Soft tissue artifact compensation using triangular Cosserat
   point elements (TCPEs). Int J Eng Sci 85 (2014) 1-9. doi:10.1016/j.ijengsci.2014.07.001
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from bench_engine import machine

from tcpe_cli.errors import SettingsError, TcpeError
from tcpe_cli.io.sta import STA_SUFFIXES, read_sta_layout
from tcpe_cli.pipeline import defaults
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.pipeline.table1 import TABLE_METHODS
from tcpe_cli.system.process import available_cores

#: deg: a method whose angle RMS is within this of RB's neither beats nor loses to it.
TIE_DEG = 1e-9
#: The method every other is compared with: the rigid-body fit of the whole cluster.
BASELINE = "RB"
#: What ``make sta-benchmark`` says without DATA, and where the public data are.
USAGE = (
    "give the folder of STA data-sharing files: make sta-benchmark DATA=FOLDER "
    "(every .mat and .xml below it). The public recordings with bone truth (Cereatti et al. "
    "2017, doi:10.1016/j.jbiomech.2017.02.004) are published in the GitHub repository "
    "STAOpenData/Data (documents_and_data/dataSample/Matlab and XMLdata); they carry no "
    "licence: download them yourself, the project does not redistribute them"
)


@dataclass
class Trial:
    """One trial's numbers: segment -> method -> {'frames', 'angle_rms_deg', 'angle_max_deg'}."""

    file: str
    key: str
    seconds: float
    segments: dict[str, dict[str, dict[str, float]]]
    warnings: list[str] = field(default_factory=list)


@dataclass
class Failure:
    """A file (key None) or one trial of it that could not be analysed, and why (one line)."""

    file: str
    key: str | None
    error: str


def find_files(folder: Path) -> list[Path]:
    """Every file below ``folder`` whose suffix is one of the format's (.mat, .xml), sorted."""
    return sorted(p for p in folder.rglob("*") if p.is_file() and p.suffix.lower() in STA_SUFFIXES)


def trial_report(
    path: Path, key: str, rate: float | None, min_group: int, threads: int | None
) -> dict:
    """The report JSON of one trial (``<stem>.tcpe-report.json`` of ``tcpe run PATH --trial
    KEY``) as a dict. Warnings are not shown: the report lists them."""
    import tcpe_cli

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = tcpe_cli.analyse(path, trial=key, rate=rate, min_group=min_group, threads=threads)
    return result.report.to_dict()


def segment_errors(report: dict, segment: str) -> dict[str, dict[str, float]]:
    """method -> {'frames', 'angle_rms_deg', 'angle_max_deg'} of a segment's 3-D errors against
    the bone in a trial's report JSON, in the report's order of methods (whatever they are:
    the paper's, those beyond it, ``joint``); a method without a number is left out.

    Examples
    --------
    >>> report = {"segments": {"R_shank": {"poses": {"errors_3d": {
    ...     "RB": {"frames": 3, "angle_rms_deg": 1.5, "angle_max_deg": 0.0},
    ...     "new": {"frames": 0, "angle_rms_deg": float("nan"), "angle_max_deg": None}}}}}}
    >>> segment_errors(report, "R_shank")
    {'RB': {'frames': 3, 'angle_rms_deg': 1.5, 'angle_max_deg': 0.0}}
    """
    seg = (report.get("segments") or {}).get(segment) or {}
    errors = (seg.get("poses") or {}).get("errors_3d") or {}
    out = {}
    for method, row in errors.items():
        rms, frames = row.get("angle_rms_deg"), row.get("frames") or 0
        if rms is not None and math.isfinite(rms) and frames > 0:
            out[method] = {
                "frames": int(frames),
                "angle_rms_deg": float(rms),
                "angle_max_deg": _or_nan(row.get("angle_max_deg")),
            }
    return out


def trial_errors(report: dict) -> dict[str, dict[str, dict[str, float]]]:
    """segment -> :func:`segment_errors` of a trial's report JSON; segments without a number
    are left out."""
    out = {name: segment_errors(report, name) for name in report.get("segments") or {}}
    return {name: methods for name, methods in out.items() if methods}


def pooled_errors(rows: list[dict[str, float]]) -> dict[str, float]:
    """Units' errors pooled: 'trials', 'frames', the frames-weighted RMS (the RMS of every
    frame's error over the units) and the largest.

    Examples
    --------
    >>> pooled_errors([{"frames": 30, "angle_rms_deg": 1.0, "angle_max_deg": 2.0},
    ...                {"frames": 10, "angle_rms_deg": 3.0, "angle_max_deg": 4.0}])["angle_rms_deg"]
    1.7320508075688772
    """
    frames = sum(r["frames"] for r in rows)
    return {
        "trials": len(rows),
        "frames": frames,
        "angle_rms_deg": math.sqrt(
            sum(r["frames"] * r["angle_rms_deg"] ** 2 for r in rows) / frames
        ),
        "angle_max_deg": max(r["angle_max_deg"] for r in rows),
    }


def _or_nan(value: float | None) -> float:
    """A report's number, NaN for none (null in the JSON); 0 stays 0."""
    return math.nan if value is None else float(value)


def _one_line(error: Exception) -> str:
    """A TcpeError's message (one line, naming the file), or, for any other exception (a bug
    met on some file: listed, and the other files still run), its class and first line.

    Examples
    --------
    >>> from tcpe_cli.errors import InputFileError
    >>> _one_line(InputFileError("expected a MATLAB v5 file", "a.mat"))
    'a.mat: expected a MATLAB v5 file'
    >>> _one_line(KeyError("gRa"))
    "unexpected KeyError: 'gRa'"
    """
    if isinstance(error, TcpeError):
        return str(error)
    return f"unexpected {type(error).__name__}: {error}".splitlines()[0]


def _run_trial(
    path: Path, name: str, key: str, rate: float | None, min_group: int, threads: int | None
) -> Trial | Failure:
    t0 = time.perf_counter()
    try:
        report = trial_report(path, key, rate, min_group, threads)
    except Exception as error:  # noqa: BLE001 - a bug met on one trial must not stop the others
        return Failure(name, key, _one_line(error))
    errors = trial_errors(report)
    if not errors:
        return Failure(name, key, "no segment has errors against the bone in the report")
    return Trial(name, key, time.perf_counter() - t0, errors, list(report.get("warnings") or []))


def compare(rms: float, baseline: float) -> int:
    """1 where ``rms`` is lower than ``baseline`` by more than :data:`TIE_DEG`, -1 where higher
    by more, 0 for a tie.

    Examples
    --------
    >>> compare(1.0, 1.5), compare(1.5, 1.0), compare(2e-12, 5e-12)
    (1, -1, 0)
    """
    if rms < baseline - TIE_DEG:
        return 1
    if rms > baseline + TIE_DEG:
        return -1
    return 0


def pool(trials: list[Trial]) -> tuple[list[dict], dict[str, dict[str, int]]]:
    """The pooled rows (a segment name and method each, in the trials' order of segments and
    :data:`~tcpe_cli.pipeline.table1.TABLE_METHODS`' order of methods) and, per method, its
    units (segment x trial) compared with RB: 'beats', 'ties', 'loses', 'compared'.

    Examples
    --------
    >>> a = Trial("a.mat", "subj01.trial01", 0.0, {"thigh": {
    ...     "E": {"frames": 30, "angle_rms_deg": 1.0, "angle_max_deg": 2.0},
    ...     "RB": {"frames": 30, "angle_rms_deg": 2.0, "angle_max_deg": 3.0}}})
    >>> b = Trial("a.mat", "subj02.trial01", 0.0, {"thigh": {
    ...     "E": {"frames": 10, "angle_rms_deg": 3.0, "angle_max_deg": 4.0},
    ...     "RB": {"frames": 10, "angle_rms_deg": 3.0, "angle_max_deg": 5.0}}})
    >>> rows, counts = pool([a, b])
    >>> e = rows[0]
    >>> e["method"], e["trials"], e["frames"], round(e["angle_rms_deg"], 4), e["beats_rb"]
    ('E', 2, 40, 1.7321, 1)
    >>> counts["E"]
    {'beats': 1, 'ties': 1, 'loses': 0, 'compared': 2}
    """
    segments = list(dict.fromkeys(s for t in trials for s in t.segments))
    counts = {
        m: {"beats": 0, "ties": 0, "loses": 0, "compared": 0}
        for m in TABLE_METHODS
        if m != BASELINE
    }
    rows = []
    for segment in segments:
        units = [t.segments[segment] for t in trials if segment in t.segments]
        for method in TABLE_METHODS:
            have = [u[method] for u in units if method in u]
            if not have:
                continue
            row = {"segment": segment, "method": method, **pooled_errors(have)}
            if method != BASELINE:
                paired = [u for u in units if method in u and BASELINE in u]
                results = [
                    compare(u[method]["angle_rms_deg"], u[BASELINE]["angle_rms_deg"])
                    for u in paired
                ]
                row.update(
                    beats_rb=results.count(1),
                    ties_rb=results.count(0),
                    loses_rb=results.count(-1),
                    compared_rb=len(results),
                )
                for name, value in (("beats", 1), ("ties", 0), ("loses", -1)):
                    counts[method][name] += results.count(value)
                counts[method]["compared"] += len(results)
            rows.append(row)
    return rows, counts


def _number(value: float) -> str:
    """Four significant digits; a value below 0.001 in exponent form (rigid markers give 1e-12)."""
    return f"{value:.2e}" if 0 < abs(value) < 1e-3 else f"{value:.4g}"


def markdown(
    rows: list[dict],
    counts: dict[str, dict[str, int]],
    trials: list[Trial],
    failures: list[Failure],
    n_files: int,
    seconds: float,
    machine_text: str,
) -> str:
    """The pooled table, the counts, the failures, the time and the machine, as Markdown."""
    n_units = sum(len(t.segments) for t in trials)
    failed = f"; {len(failures)} failed, listed below" if failures else ""
    lines = [
        (
            f"Orientation error against the bone: {len(trials)} trials, {n_units} segment x "
            f"trial units, of {n_files} files found{failed}."
        ),
        "",
        "| segment | method | trials | frames | RMS [deg] | max [deg] | beats RB |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        beats = "" if r["method"] == BASELINE else f"{r['beats_rb']} of {r['compared_rb']}"
        lines.append(
            f"| {r['segment']} | {r['method']} | {r['trials']} | {r['frames']} "
            f"| {_number(r['angle_rms_deg'])} | {_number(r['angle_max_deg'])} | {beats} |"
        )
    lines += [
        "",
        (
            "Units (a segment of a trial) in which each method's angle RMS is lower than RB's "
            f"by more than {TIE_DEG:g} deg (within that, a tie):"
        ),
        "",
        "| method | beats RB | ties | loses | units |",
        "|---|---:|---:|---:|---:|",
    ]
    for method, c in counts.items():
        lines.append(f"| {method} | {c['beats']} | {c['ties']} | {c['loses']} | {c['compared']} |")
    warned = sum(1 for t in trials if t.warnings)
    if warned:
        lines += ["", f"{warned} of {len(trials)} trials have warnings in their report (--json)."]
    if failures:
        lines += ["", f"Failed ({len(failures)}):", ""]
        lines += [f"- {f.file}{'' if f.key is None else ' ' + f.key}: {f.error}" for f in failures]
    lines += ["", f"{seconds:.1f} s on {machine_text}"]
    return "\n".join(lines)


def run(
    folder: Path,
    *,
    rate: float | None = None,
    min_group: int = defaults.MIN_GROUP,
    jobs: int = 1,
    progress=None,
) -> tuple[list[Trial], list[Failure], int]:
    """Analyse every trial of every file below ``folder``: the trials (in the files' and the
    trials' order), the failures (files first that could not be listed) and the files found."""
    files = find_files(folder)
    work: list[tuple[Path, str, str]] = []
    failures: list[Failure] = []
    for path in files:
        name = path.relative_to(folder).as_posix()
        try:
            keys = read_sta_layout(path).keys
        except Exception as error:  # noqa: BLE001 - nor one met on a file
            failures.append(Failure(name, None, _one_line(error)))
            continue
        work += [(path, name, key) for key in keys]
    # each trial's engine gets its share of the cores
    threads = None if jobs == 1 else max(1, available_cores() // jobs)
    outcomes: list[Trial | Failure] = []
    if jobs == 1:
        for i, (path, name, key) in enumerate(work, start=1):
            outcomes.append(_run_trial(path, name, key, rate, min_group, threads))
            if progress is not None:
                progress(i, len(work), outcomes[-1])
    else:
        # spawned workers: no fork of a process whose threads may hold locks
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as executor:
            futures = [
                executor.submit(_run_trial, path, name, key, rate, min_group, threads)
                for path, name, key in work
            ]
            for i, future in enumerate(futures, start=1):
                outcomes.append(future.result())
                if progress is not None:
                    progress(i, len(work), outcomes[-1])
    trials = [o for o in outcomes if isinstance(o, Trial)]
    failures += [o for o in outcomes if isinstance(o, Failure)]
    return trials, failures, len(files)


def _progress(i: int, n: int, outcome: Trial | Failure) -> None:
    what = f"{outcome.seconds:.1f} s" if isinstance(outcome, Trial) else "failed"
    print(f"[{i}/{n}] {outcome.file} {outcome.key}: {what}", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0], epilog="Without FOLDER: " + USAGE
    )
    parser.add_argument("folder", type=Path, nargs="?", help="searched for .mat and .xml files")
    parser.add_argument(
        "--rate", type=float, help="Hz, every file's rate (default: read from its free text)"
    )
    parser.add_argument(
        "--min-group",
        type=int,
        default=defaults.MIN_GROUP,
        help=f"the least number of TCPEs in a group (default {defaults.MIN_GROUP})",
    )
    parser.add_argument("--jobs", type=int, default=1, help="trials analysed at once")
    parser.add_argument("--json", type=Path, help="write every number to this JSON file")
    args = parser.parse_args(argv)
    if args.folder is None:
        parser.error(USAGE)
    if not args.folder.is_dir():
        parser.error(f"{args.folder} is not a folder")
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    if args.rate is not None and not (math.isfinite(args.rate) and args.rate > 0):
        parser.error(f"--rate must be a positive number of Hz, got {args.rate}")
    try:
        Settings(min_group=args.min_group)
    except SettingsError as error:
        parser.error(f"--min-group: {error}")

    t0 = time.perf_counter()
    trials, failures, n_files = run(
        args.folder, rate=args.rate, min_group=args.min_group, jobs=args.jobs, progress=_progress
    )
    seconds = time.perf_counter() - t0
    rows, counts = pool(trials)
    machine_text = machine()
    print(markdown(rows, counts, trials, failures, n_files, seconds, machine_text))
    if args.json is not None:
        numbers = {
            "folder": str(args.folder),
            "rate": args.rate,
            "min_group": args.min_group,
            "jobs": args.jobs,
            "tie_deg": TIE_DEG,
            "seconds": seconds,
            "machine": machine_text,
            "files": n_files,
            "trials": [vars(t) for t in trials],
            "pooled": rows,
            "beats_rb": counts,
            "failed": [vars(f) for f in failures],
        }
        args.json.write_text(json.dumps(numbers, indent=2) + "\n")
    if n_files == 0:
        print(f"no .mat or .xml file below {args.folder}", file=sys.stderr)
    return 0 if trials else 1


if __name__ == "__main__":
    sys.exit(main())
