"""Benchmark: the peak resident memory of a whole run (``tcpe run --triangles --no-plots``) on
long trials at 120 Hz, 7 cluster markers: 5 minutes, 20 minutes and one hour.

Run with ``make bench``. The engine works in chunks and the per-TCPE table is streamed to
Parquet, so only the per-frame results grow with the trial: the one-hour trial (432,000 frames,
15 million TCPE rows) must stay under 1 GB. Each step runs in a child process of its own: a
child's peak (ru_maxrss) starts from its parent's size when it forks, so this process stays
small. It also measures what the figures add to the first trial's run (drawn from the chunks'
summaries, not the trial's per-TCPE arrays): less than 150 MB. These are memory targets, so
they are checked here, not in ``make test``; the suite tests the streaming they rest on (the
per-TCPE table written chunk by chunk, the figures' data summarised from the chunks).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Frames a minute at 120 Hz.
MINUTE = 120 * 60
#: The limit of a whole run's peak resident memory, kB.
LIMIT_KB = 1024 * 1024

MAKE = """
import sys
import numpy as np
from tcpe_cli.io import write_vicon_csv
from tcpe_cli.simulate import simulate_trial
from tcpe_cli.trial import Trial
base = simulate_trial(5, n_cycles=2)
reps = -(-{n} // base.n_frames)
points = np.tile(base.points, (reps, 1, 1))[:{n}]
# CSV: a C3D header counts frames in 16 bits (at most 65535), and so does ezc3d
write_vicon_csv(Trial(base.labels, points, 120.0), sys.argv[1], subject="Pendulum")
"""
#: The most the figures may add to a run's peak, kB: matplotlib and bounded drawing, not the
#: trial's per-TCPE arrays (which took 350 MB more with figures than without on 30,000 frames
#: before the figures were drawn from the chunks' summaries).
FIGURES_LIMIT_KB = 150 * 1024
RUN = """
import resource, sys
from tcpe_cli.batching.work import RunOptions, process_file
from tcpe_cli.pipeline import Settings
plots, triangles = sys.argv[3] == "plots", sys.argv[3] == "triangles"
process_file(sys.argv[1], sys.argv[2], Settings(), RunOptions(plots=plots, triangles=triangles))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def write_long_trial(n_frames: int, path: Path) -> None:
    """A trial of ``n_frames`` (the sample pendulum's, tiled) as a Vicon CSV, in a child."""
    subprocess.run(
        [sys.executable, "-c", MAKE.format(n=n_frames), str(path)], check=True, timeout=600
    )


def run_peak(path: Path, out: Path, outputs: str = "triangles") -> int:
    """A whole run of ``path`` into ``out`` in a child process, its peak resident memory, kB
    (Linux's ru_maxrss); ``outputs``: 'triangles' (``--triangles --no-plots``), 'plots'
    (figures, no per-TCPE table) or 'tables' (neither)."""
    done = subprocess.run(
        [sys.executable, "-c", RUN, str(path), str(out), outputs],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    return int(done.stdout.split()[-1])


def peak_memory(n_frames: int, folder: Path) -> tuple[int, Path]:
    """Write a trial of ``n_frames`` into ``folder`` and run it with ``--triangles
    --no-plots``, each in a child process; the run's peak (kB) and its output folder."""
    path, out = folder / "long.csv", folder / "out"
    write_long_trial(n_frames, path)
    return run_peak(path, out), out


def _short_tables(out: Path, n_frames: int) -> str | None:
    """What is missing from a long run's tables, or None: every frame in the results table,
    and every frame's 35 TCPEs (7 markers) in the per-TCPE table."""
    import pyarrow.parquet as pq

    rows = {
        "long.tcpe.parquet": n_frames,
        "long.tcpe-triangles.parquet": n_frames * 35,
    }
    for name, expected in rows.items():
        got = pq.read_metadata(out / name).num_rows
        if got != expected:
            return f"{name} holds {got:,} rows, not {expected:,}"
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=int, nargs="+", default=[5, 20, 60])
    args = parser.parse_args()
    print("| trial | frames | peak resident memory [MB] | whole run [s] |")
    print("|---|---|---|---|")
    worst = 0
    for minutes in args.minutes:
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            peak_kb, out = peak_memory(minutes * MINUTE, Path(folder))
            seconds = time.perf_counter() - start
            short = _short_tables(out, minutes * MINUTE)
        if short:  # a run in bounded memory that lost frames would be no result
            print(f"{minutes} min: {short}")
            return 1
        worst = max(worst, peak_kb)
        print(f"| {minutes} min | {minutes * MINUTE:,} | {peak_kb / 1024:.0f} | {seconds:.1f} |")
    # what the figures add to a run, on the first trial length
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "long.csv"
        write_long_trial(args.minutes[0] * MINUTE, path)
        without = run_peak(path, Path(folder) / "tables", "tables")
        start = time.perf_counter()
        with_plots = run_peak(path, Path(folder) / "plots", "plots")
        seconds = time.perf_counter() - start
        if not (Path(folder) / "plots" / "long.tcpe-fig-angles.png").is_file():
            print("the run with figures wrote no figure")
            return 1
    extra = with_plots - without
    print(
        f"| {args.minutes[0]} min, with figures (no per-TCPE table) | "
        f"{args.minutes[0] * MINUTE:,} | {with_plots / 1024:.0f} "
        f"({extra / 1024:+.0f} against none) | {seconds:.1f} |"
    )
    failed = 0
    if worst >= LIMIT_KB:
        print(f"a run took {worst / 1024:.0f} MB, over the limit of {LIMIT_KB / 1024:.0f} MB")
        failed = 1
    if extra >= FIGURES_LIMIT_KB:
        print(
            f"the figures added {extra / 1024:.0f} MB, over the limit of "
            f"{FIGURES_LIMIT_KB / 1024:.0f} MB"
        )
        failed = 1
    return failed


if __name__ == "__main__":
    sys.exit(main())
