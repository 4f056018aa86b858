"""Benchmark: the peak resident memory of a whole run (``tcpe run --triangles --no-plots``) on
long trials at 120 Hz, 7 cluster markers: 5 minutes, 20 minutes and one hour.

Run with ``make bench``. The engine works in chunks and the per-TCPE table is streamed to
Parquet, so only the per-frame results grow with the trial: the one-hour trial (432,000 frames,
15 million TCPE rows) must stay under 1 GB. Each step runs in a child process of its own: a
child's peak (ru_maxrss) starts from its parent's size when it forks, so this process stays
small. The test suite runs a 5-minute trial (tests/batching/test_one_hour_trial.py); the
hour is here, where its 30-odd seconds do not weigh on ``make test``.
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
RUN = """
import resource, sys
from tcpe_cli.batching.work import RunOptions, process_file
from tcpe_cli.pipeline import Settings
process_file(sys.argv[1], sys.argv[2], Settings(), RunOptions(plots=False, triangles=True))
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_memory(n_frames: int, folder: Path) -> tuple[int, Path]:
    """Write a trial of ``n_frames`` into ``folder`` and run it, each in a child process;
    return the run's peak resident memory (kB, Linux's ru_maxrss) and its output folder."""
    path, out = folder / "long.csv", folder / "out"
    subprocess.run(
        [sys.executable, "-c", MAKE.format(n=n_frames), str(path)], check=True, timeout=600
    )
    done = subprocess.run(
        [sys.executable, "-c", RUN, str(path), str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(done.stderr)
    return int(done.stdout.split()[-1]), out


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
            peak_kb, _ = peak_memory(minutes * MINUTE, Path(folder))
            seconds = time.perf_counter() - start
        worst = max(worst, peak_kb)
        print(f"| {minutes} min | {minutes * MINUTE:,} | {peak_kb / 1024:.0f} | {seconds:.1f} |")
    if worst >= LIMIT_KB:
        print(f"a run took {worst / 1024:.0f} MB, over the limit of {LIMIT_KB / 1024:.0f} MB")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
