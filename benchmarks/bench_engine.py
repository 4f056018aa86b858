"""Benchmark: frames per second of the whole TCPE engine, and trials per second of a batch.

Run with ``make bench``. Prints a Markdown table for README.md, with the machine it ran on.
Synthetic soft-tissue data: a cluster rotating about an axis while about half its markers move
relative to the others by a smooth artefact of 8 % of the cluster's size, plus 0.2 mm noise.
The engine is timed in one thread and with its default of one thread per core (chunks of frames
analysed at once), both in this one process. The per-frame reference implementation of the tests
(tests/reference_tcpe.py) is timed on a few frames of the same data, in the same run, for the
speed-up of the default engine.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from reference_tcpe import reference_frame

from tcpe_cli.engine import EngineSettings, analyse_cluster
from tcpe_cli.engine.cluster import available_cores

#: (markers, frames for the engine, frames for the reference, target frames/s)
CASES = [(7, 60_000, 60, 25_000), (12, 6_000, 10, 1_000), (20, 600, 2, 50)]


def soft_tissue(n_markers: int, n_frames: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n_markers, 3)) * 40.0
    t = np.arange(n_frames) / 120.0
    angle = 1.2 * np.sin(2 * np.pi * 0.7 * t)
    axis = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
    R = Rotation.from_rotvec(angle[:, None] * axis).as_matrix()
    soft = rng.random(n_markers) < 0.5
    phase = rng.uniform(0, 2 * np.pi, size=(n_markers, 3))
    u = 0.08 * 40.0 * soft[:, None] * np.sin(2 * np.pi * 1.3 * t[:, None, None] + phase)
    x = np.einsum("fij,fnj->fni", R, X + u) + rng.normal(scale=0.2, size=(n_frames, n_markers, 3))
    true_ref = rng.normal(size=(4, 3)) * 80.0
    true = np.einsum("fij,nj->fni", R, true_ref)
    return x, X, axis, true, true_ref


def reference_frames(x, X, axis, y, Y) -> list:
    """The tests' per-frame reference implementation on every frame of x."""
    return [reference_frame(x[f], X, axis, y=y[f], Y=Y) for f in range(len(x))]


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, {platform.system()} {platform.machine()}"
    )


def bench_engine(scale: float, repeat: int) -> None:
    threads = available_cores()
    print(
        f"| markers | TCPEs | frames | engine frames/s, 1 thread | engine frames/s, {threads} "
        "threads | reference frames/s | speed-up | target frames/s | met |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for n, frames, ref_frames, target in CASES:
        frames = max(10, int(frames * scale))
        x, X, axis, y, Y = soft_tissue(n, frames)
        fps = {}
        for t in (1, threads):
            settings = EngineSettings(threads=t)
            fps[t] = frames / best_of(
                partial(
                    analyse_cluster, x, X, axis, true_points=y, true_reference=Y, settings=settings
                ),
                repeat,
            )
        t_ref = best_of(partial(reference_frames, x[:ref_frames], X, axis, y, Y), 1)
        ref_fps, best = ref_frames / t_ref, fps[threads]
        print(
            f"| {n} | {n * (n - 1) * (n - 2) // 6} | {frames} | {fps[1]:,.0f} | {best:,.0f} "
            f"| {ref_fps:.3g} | {best / ref_fps:,.0f}x | {target:,} "
            f"| {'yes' if best >= target else 'no'} |"
        )


def bench_batch(sample: Path) -> None:
    from tcpe_cli.batching.runner import RunOptions, find_trials, run_batch
    from tcpe_cli.pipeline.settings import Settings

    n = len(find_trials([sample]))
    print()
    print("| batch | trials | seconds | trials/s |")
    print("|---|---|---|---|")
    for jobs in (1, 2):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            run_batch([sample], Settings(), out=out, jobs=jobs, options=RunOptions(plots=False))
            dt = time.perf_counter() - t0
        print(
            f"| sample_data, {jobs} worker{'s' if jobs > 1 else ''} | {n} | {dt:.2f} "
            f"| {n / dt:.2f} |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scale", type=float, default=1.0, help="scale the frame counts")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    parser.add_argument("--sample", type=Path, default=ROOT / "sample_data")
    args = parser.parse_args()
    print(f"Machine: {machine()}")
    print()
    bench_engine(args.scale, args.repeat)
    if args.sample.is_dir():
        bench_batch(args.sample)


if __name__ == "__main__":
    main()
