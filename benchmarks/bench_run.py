"""Benchmark: the whole ``tcpe run`` process on 5-minute trials, against a straightforward numpy
implementation run end to end, and the size of what ``tcpe run`` writes (issue #10).

    python benchmarks/bench_run.py [--repeat 3] [--full] [--data DIR]

The trials are benchmarks/long_trial.py's: 36,000 frames at 120 Hz, a cluster of 7 markers (11
in the file) and of 12 (16 in the file), written once into ``--data`` (default
benchmarks/.data/<hash>/, reused while long_trial.py, tcpe_cli/simulate.py and ezc3d's version
are unchanged; about 25 s to write).

For each trial, as whole processes, alternately (A B A B ..., so that a machine whose speed
drifts slows both alike):

* ``tcpe run TRIAL --no-plots --out TMP`` (the ``tcpe`` script beside this Python), and
* ``python benchmarks/straightforward.py TRIAL --out TMP``,

``--repeat`` times each; the table gives the best and the median seconds, the speed-up (median
over median, and the median of the run-by-run ratios) and whether it reaches 10 times.

The straightforward script takes about 2 minutes a run on the 12-marker trial, so by default
its time there is estimated, not measured: it is run on the same file with ``--frames 3600``
(the first 30 s analysed, the whole file read) and with ``--frames 1`` (start-up, imports, the
read and the write: the part that does not grow with the frames), and the estimate is
``t(1) + (t(3600) - t(1)) * 36000 / 3600`` from the medians (its work per frame is the same
throughout: blocks of the same size). ``--full`` times it on the whole trial instead (about 7
more minutes with ``--repeat 3``).

Sizes: every file ``tcpe run --no-plots`` wrote, and every file one ``tcpe run`` with its
default plots wrote (timed once, in the last column), as MB (10^6 bytes) and as a multiple of
the C3D's size; the size target is 3 times the C3D for the default outputs (with plots). The
per-TCPE table ``<stem>.tcpe-triangles.parquet`` is given on its own: where ``tcpe run`` writes
it by default it is inside both totals; where it is written only with ``--triangles`` (a
``tcpe run --help`` that lists the option), one more run with ``--no-plots --triangles`` gives
its size.

Another tcpe_cli can be timed with PYTHONPATH (the ``tcpe`` script then imports it): every
command inherits this process's environment.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import long_trial
from bench_engine import machine

TCPE = Path(sys.executable).parent / "tcpe"
STRAIGHTFORWARD = HERE / "straightforward.py"
TRIANGLES_SUFFIX = ".tcpe-triangles.parquet"
SPEED_TARGET = 10.0
SIZE_TARGET = 3.0
SHORT_FRAMES = 3_600  # frames the straightforward script analyses for an estimate


@dataclass
class Row:
    trial: Path
    markers: int
    frames: int
    tcpe: list[float] = field(default_factory=list)
    straightforward: list[float] = field(default_factory=list)
    sizes: dict[str, int] = field(default_factory=dict)
    seconds: dict[str, float] = field(default_factory=dict)  # the runs timed once
    short: list[float] = field(default_factory=list)  # the straightforward, SHORT_FRAMES frames
    fixed: list[float] = field(default_factory=list)  # the straightforward, 1 frame

    def estimate(self) -> float | None:
        """The straightforward script's estimated time on all frames, from short and fixed."""
        if not self.short:
            return None
        a, t = statistics.median(self.fixed), statistics.median(self.short)
        return a + (t - a) * self.frames / SHORT_FRAMES


def load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def data_folder(base: Path | None) -> Path:
    """Where the trials are kept: a folder named by a hash of what makes them (the generator,
    the simulator and the ezc3d that writes them)."""
    if base is not None:
        return base
    import ezc3d

    import tcpe_cli.simulate

    h = hashlib.sha256()
    for f in (Path(long_trial.__file__), Path(tcpe_cli.simulate.__file__)):
        h.update(f.read_bytes())
    h.update(getattr(ezc3d, "__version__", "").encode())
    folder = HERE / ".data" / h.hexdigest()[:12]
    if folder.parent.is_dir():  # trials of an earlier generator are stale
        for old in folder.parent.iterdir():
            if old.is_dir() and old != folder:
                shutil.rmtree(old)
    return folder


def trial(folder: Path, n_soft: int, n_frames: int = long_trial.FRAMES) -> Path:
    path = folder / long_trial.trial_name(n_soft, n_frames)
    if not path.exists():
        t0 = time.perf_counter()
        long_trial.write_long_trial(folder, n_soft, n_frames=n_frames)
        print(f"wrote {path.name} in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return path


def timed(command: list[str]) -> float:
    t0 = time.perf_counter()
    done = subprocess.run(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        check=False,
    )
    seconds = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(
            f"failed ({done.returncode}): {' '.join(command)}\n"
            f"{done.stderr.decode(errors='replace')[-2000:]}"
        )
    return seconds


def tcpe_command(path: Path, out: Path, plots: bool = False) -> list[str]:
    return [str(TCPE), "run", str(path), "--out", str(out)] + ([] if plots else ["--no-plots"])


def straightforward_command(path: Path, out: Path, frames: int | None = None) -> list[str]:
    command = [sys.executable, str(STRAIGHTFORWARD), str(path), "--out", str(out), "--quiet"]
    return command + ([] if frames is None else ["--frames", str(frames)])


def folder_bytes(folder: Path) -> tuple[int, int]:
    """(every file, the per-TCPE table alone, 0 if not written) in bytes."""
    files = [f for f in folder.rglob("*") if f.is_file()]
    triangles = sum(f.stat().st_size for f in files if f.name.endswith(TRIANGLES_SUFFIX))
    return sum(f.stat().st_size for f in files), triangles


def has_triangles_option() -> bool:
    """Whether this tcpe writes the per-TCPE table only when asked (``--triangles``)."""
    done = subprocess.run(
        [str(TCPE), "run", "--help"],
        capture_output=True,
        text=True,
        check=False,
        env={**os.environ, "COLUMNS": "200"},
    )
    return "--triangles" in done.stdout


def measure(row: Row, repeat: int, estimate: bool, scratch: Path, triangles_opt: bool) -> Row:
    """Time the row's trial: tcpe and the straightforward script alternately, then tcpe with
    plots once (and with --triangles once where that option exists, for the per-TCPE table's
    size); ``estimate``: the straightforward script on SHORT_FRAMES and on 1 frame."""
    what = (
        f"{repeat} x straightforward on {SHORT_FRAMES} and on 1 frame"
        if estimate
        else f"{repeat} x straightforward"
    )
    print(
        f"timing {row.trial.name} ({row.markers} markers): {repeat} x tcpe run, {what}, "
        f"1 x tcpe run with plots{', 1 x with --triangles' * triangles_opt}",
        file=sys.stderr,
    )
    for k in range(repeat):
        out = scratch / f"tcpe-{k}"
        row.tcpe.append(timed(tcpe_command(row.trial, out)))
        if k == 0:
            row.sizes["no-plots"], row.sizes["no-plots-tri"] = folder_bytes(out)
        shutil.rmtree(out)
        out = scratch / f"straightforward-{k}"
        if estimate:
            row.short.append(timed(straightforward_command(row.trial, out, SHORT_FRAMES)))
            row.fixed.append(timed(straightforward_command(row.trial, out, 1)))
        else:
            row.straightforward.append(timed(straightforward_command(row.trial, out)))
        shutil.rmtree(out)
    out = scratch / "plots"
    row.seconds["plots"] = timed(tcpe_command(row.trial, out, plots=True))
    row.sizes["plots"], row.sizes["plots-tri"] = folder_bytes(out)
    shutil.rmtree(out)
    if triangles_opt:
        out = scratch / "triangles"
        row.seconds["triangles"] = timed(tcpe_command(row.trial, out) + ["--triangles"])
        row.sizes["triangles-opt"] = folder_bytes(out)[1]
        shutil.rmtree(out)
    return row


def _s(values: list[float]) -> str:
    if not values:
        return "-"
    return f"{min(values):.2f} / {statistics.median(values):.2f}"


def _mb(n: int, c3d: int) -> str:
    return f"{n / 1e6:.1f} ({n / c3d:.1f}x)"


def table(rows: list[Row]) -> str:
    header = (
        "| trial | markers | frames | C3D MB | tcpe run --no-plots s, best / median | "
        "straightforward s, best / median | speed-up, medians (run by run) | 10x met? | "
        "--no-plots MB (x C3D) | with plots (default) MB (x C3D) | 3x met? | "
        "per-TCPE table MB (x C3D) | tcpe run s, with plots / --no-plots --triangles |"
    )
    lines = [header, "|---" * 13 + "|"]
    for r in rows:
        c3d = r.trial.stat().st_size
        if r.straightforward:
            ratio = statistics.median(r.straightforward) / statistics.median(r.tcpe)
            paired = statistics.median(s / t for s, t in zip(r.straightforward, r.tcpe))
            baseline, speed = _s(r.straightforward), f"{ratio:.1f}x ({paired:.1f}x)"
            met = "yes" if min(ratio, paired) >= SPEED_TARGET else "no"
        else:
            estimate = r.estimate()
            ratio = estimate / statistics.median(r.tcpe)
            baseline, speed = f"~{estimate:.1f} (estimated)", f"~{ratio:.1f}x"
            met = ("yes" if ratio >= SPEED_TARGET else "no") + " (estimated)"
        size_met = "yes" if r.sizes["plots"] <= SIZE_TARGET * c3d else "no"
        if r.sizes["plots-tri"]:
            tri = f"{_mb(r.sizes['plots-tri'], c3d)}, written by default (in the totals)"
        elif "triangles-opt" in r.sizes:
            tri = f"{_mb(r.sizes['triangles-opt'], c3d)}, only with --triangles"
        else:
            tri = "not written"
        triangles_s = f"{r.seconds['triangles']:.2f}" if "triangles" in r.seconds else "-"
        lines.append(
            f"| {r.trial.name} | {r.markers} | {r.frames:,} | {c3d / 1e6:.2f} | {_s(r.tcpe)} | "
            f"{baseline} | {speed} | {met} | {_mb(r.sizes['no-plots'], c3d)} | "
            f"{_mb(r.sizes['plots'], c3d)} | {size_met} | {tri} | "
            f"{r.seconds['plots']:.2f} / {triangles_s} |"
        )
    return "\n".join(lines)


def bench_run(repeat: int = 3, full: bool = False, data: Path | None = None) -> str:
    """Run the benchmark; return its Markdown (machine line, table, notes)."""
    folder = data_folder(data)
    folder.mkdir(parents=True, exist_ok=True)
    t7, t12 = trial(folder, 7), trial(folder, 12)
    started, load_before = time.perf_counter(), load()
    with tempfile.TemporaryDirectory(prefix="tcpe-bench-") as tmp:
        scratch = Path(tmp)
        sample = HERE.parent / "sample_data" / "pendulum_trial1.c3d"
        if sample.exists():  # warm-up, not timed: byte-compiled modules, file caches
            timed(tcpe_command(sample, scratch / "warm"))
            timed(straightforward_command(sample, scratch / "warm"))
        opt = has_triangles_option()
        rows = [
            measure(Row(t7, 7, long_trial.FRAMES), repeat, False, scratch, opt),
            measure(Row(t12, 12, long_trial.FRAMES), repeat, not full, scratch, opt),
        ]
    elapsed = time.perf_counter() - started
    head = (
        f"Machine: {machine()}; load average {load_before} before, {load()} after; "
        f"{elapsed:.0f} s in all."
    )
    how = (
        f"Whole processes, {repeat} run{'s' * (repeat > 1)} each (tcpe run and the "
        "straightforward script alternately); the speed-up is the median time of the "
        "straightforward script over tcpe run's, and in parentheses the median of the "
        "run-by-run ratios; 10x met needs both. Sizes (MB = 10^6 bytes) are every file "
        "written by the first --no-plots run and by one run with plots (tcpe run's default); "
        "3x met compares the latter with 3 times the C3D. The per-TCPE table is "
        "<stem>.tcpe-triangles.parquet: where it is written by default it is in both totals, "
        "else its size is from one more run with --triangles."
    )
    notes = [head, "", table(rows), "", how]
    for r in rows:
        if r.short:
            notes.append(
                f"{r.trial.name}: the straightforward script's time is estimated from its runs "
                f"on the first {SHORT_FRAMES:,} frames (best / median {_s(r.short)} s) and on "
                f"1 frame ({_s(r.fixed)} s), scaled to {r.frames:,} frames; --full measures it."
            )
    return "\n".join(notes)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Whole-process benchmark of tcpe run against a straightforward numpy "
        "script, and output sizes (issue #10)."
    )
    parser.add_argument("--repeat", type=int, default=3, help="runs of each command (3)")
    parser.add_argument(
        "--full",
        action="store_true",
        help="time the straightforward script on the 5-minute 12-marker trial",
    )
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        help="where the trials are written (default benchmarks/.data/...)",
    )
    args = parser.parse_args(argv)
    if args.repeat < 1:
        parser.error("--repeat must be at least 1")
    print(bench_run(args.repeat, args.full, args.data))


if __name__ == "__main__":
    main()
