"""Deterministic 5-minute, 120 Hz pendulum trials (36,000 frames) for the whole-run benchmark.

Run ``python benchmarks/long_trial.py OUT_DIR`` to write both trials of the benchmark:

``pendulum_5min_7soft.c3d``
    The simulator's trial ``tcpe_cli.simulate.simulate_trial(5, n_cycles=n)`` with enough cycles
    for 5 minutes (about 1.4 s a cycle), cut to its first 36,000 frames: 11 markers, AXIS1,
    AXIS2, ROD1, ROD2 (the rigid reference) and SOFT1 ... SOFT7 (the cluster). About 6.3 MB.
``pendulum_5min_12soft.c3d``
    The same 11 markers and five more soft markers, SOFT8 ... SOFT12: 16 markers, a cluster of 12
    (220 TCPEs). About 9.2 MB.

How the five extra soft markers are made
----------------------------------------
The rig has seven soft markers, placed on the implant by ``PendulumRig.layout_seed`` (33). The
extra ones come from rigs that differ only in ``layout_seed`` (34, 35, ... in turn): each such
rig's seven markers are taken in their order, and a marker is kept if it is at least
``PendulumRig.marker_spacing`` (18 mm) from every marker kept so far (the seven of the default
rig first), until five are kept. With the default rig that is markers 1, 3, 4, 5 and 6 of
``layout_seed=34``. The trial is simulated again with that rig and the same trial seed, which
gives the same swing (the pendulum's motion does not depend on the layout: the implant's
reaction on it is neglected), and with ``noise_mm=0``; those markers then get their own
Gaussian noise of the same size (0.2 mm root-mean-square in 3D) from a generator seeded with
``NOISE_SEED``, so their noise is independent of the first seven's. They are springs of the same
implant with their own natural frequencies, so the 12-marker cluster deforms as the 7-marker one
does, and no three of its markers are collinear.

Simulated or tiled
------------------
By default the whole 5 minutes are simulated (about 7 s a simulation, two for the 12-marker
trial): every frame is new, as in a real recording. ``tile=True`` (``--tile``) instead repeats
a 2-cycle trial of 583 frames, as benchmarks/bench_memory.py does, which is quicker to make but
unlike a recording: the same 583 frames of values come back 62 times, so Parquet's dictionary
encoding shrinks the outputs and sizes measured on it are too small (7 markers: the per-frame
table 1.2 MB instead of 14.8, the per-TCPE table 54 MB instead of 74). The engine's time is
about the same on both.

Everything is seeded: the same call writes the same bytes.
"""

from __future__ import annotations

import argparse
import functools
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from tcpe_cli.io import write_c3d
from tcpe_cli.simulate import RIGID_LABELS, SOFT_LABELS, PendulumRig, simulate_trial
from tcpe_cli.trial import Trial

__all__ = [
    "FRAMES",
    "NOISE_SEED",
    "RATE",
    "SEED",
    "extra_soft_sources",
    "long_trial",
    "trial_name",
    "write_long_trial",
]

RATE = 120.0
FRAMES = 36_000  # 5 minutes at 120 Hz
SEED = 5  # the trial seed of benchmarks/bench_memory.py
TILE_CYCLES = 2  # the tiled trial's cycles, as benchmarks/bench_memory.py
NOISE_SEED = 20_140_085  # the extra markers' noise
SOFT_COUNTS = (7, 12)


def trial_name(n_soft: int, n_frames: int = FRAMES, tile: bool = False) -> str:
    """File name of the benchmark trial with ``n_soft`` cluster markers: pendulum_5min_7soft.c3d,
    pendulum_3600f_12soft.c3d (another length), ..._tiled.c3d (tiled)."""
    length = "5min" if n_frames == FRAMES else f"{n_frames}f"
    return f"pendulum_{length}_{n_soft}soft{'_tiled' if tile else ''}.c3d"


def extra_soft_sources(n_extra: int, rig: PendulumRig | None = None) -> list[tuple[int, int]]:
    """(layout_seed, marker index) of each extra soft marker (the module docstring's rule)."""
    rig = PendulumRig() if rig is None else rig
    kept = list(rig.soft_positions())
    sources: list[tuple[int, int]] = []
    layout_seed = rig.layout_seed
    while len(sources) < n_extra:
        layout_seed += 1
        if layout_seed > rig.layout_seed + 1000:
            raise ValueError(f"cannot place {n_extra} more soft markers on the implant")
        for k, p in enumerate(replace(rig, layout_seed=layout_seed).soft_positions()):
            if all(np.linalg.norm(p - q) >= rig.marker_spacing for q in kept):
                kept.append(p)
                sources.append((layout_seed, k))
                if len(sources) == n_extra:
                    break
    return sources


@functools.lru_cache(maxsize=4)
def _simulate(seed: int, n_cycles: int, layout_seed: int, noise_mm: float = 0.2) -> Trial:
    """simulate_trial, kept: the 12-marker trial starts from the 7-marker one."""
    rig = replace(PendulumRig(), layout_seed=layout_seed)
    return simulate_trial(seed, n_cycles=n_cycles, rate=RATE, noise_mm=noise_mm, rig=rig)


def _tile(points: np.ndarray, n_frames: int) -> np.ndarray:
    reps = -(-n_frames // len(points))
    return np.tile(points, (reps, 1, 1))[:n_frames]


def _cycles(n_frames: int, tile: bool) -> int:
    """Cycles to simulate: 2 to tile, else enough for n_frames (a cycle is about 1.4 s)."""
    return TILE_CYCLES if tile else math.ceil(n_frames / (1.35 * RATE)) + 3


def long_trial(
    n_soft: int = 7, *, n_frames: int = FRAMES, seed: int = SEED, tile: bool = False
) -> Trial:
    """The benchmark trial with ``n_soft`` (7 or more) cluster markers, ``n_frames`` frames.

    Labels AXIS1, AXIS2, ROD1, ROD2, SOFT1 ... SOFT<n_soft>; points in mm; rate 120 Hz; first
    frame 1. ``tile``: repeat a short trial instead of simulating the whole. See the module
    docstring.
    """
    if n_soft < len(SOFT_LABELS):
        raise ValueError(f"expected at least {len(SOFT_LABELS)} soft markers, got {n_soft}")
    rig = PendulumRig()
    n_cycles = _cycles(n_frames, tile)
    while True:
        base = _simulate(seed, n_cycles, rig.layout_seed)
        if tile or base.n_frames >= n_frames:
            break
        n_cycles += n_cycles // 10 + 1  # not reached with the defaults
    points = [base.points]
    sources = extra_soft_sources(n_soft - len(SOFT_LABELS), rig)
    extra = []
    for layout_seed in sorted({s for s, _ in sources}):
        other = _simulate(seed, n_cycles, layout_seed, noise_mm=0.0)
        if other.n_frames != base.n_frames:  # the same swing: the same frames
            raise RuntimeError("the swing depends on the layout: cannot combine the trials")
        for s, k in sources:
            if s == layout_seed:
                extra.append((sources.index((s, k)), other.points[:, len(RIGID_LABELS) + k]))
    if extra:
        soft = np.stack([p for _, p in sorted(extra, key=lambda e: e[0])], axis=1)
        noise = np.random.default_rng(NOISE_SEED).normal(0.0, 0.2 / math.sqrt(3.0), soft.shape)
        points.append(soft + noise)
    labels = RIGID_LABELS + tuple(f"SOFT{k}" for k in range(1, n_soft + 1))
    points = np.concatenate(points, axis=1)
    points = _tile(points, n_frames) if tile else points[:n_frames]
    return Trial(labels, points, RATE, first_frame=1)


def write_long_trial(
    folder: str | Path, n_soft: int = 7, *, n_frames: int = FRAMES, tile: bool = False
) -> Path:
    """Write ``long_trial(...)`` as ``folder/trial_name(...)``; return the path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / trial_name(n_soft, n_frames, tile)
    write_c3d(long_trial(n_soft, n_frames=n_frames, tile=tile), path)
    return path


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description="Write the deterministic 5-minute 120 Hz pendulum trials of the whole-run "
        "benchmark."
    )
    parser.add_argument("folder", type=Path, help="where to write the trials")
    parser.add_argument(
        "--soft",
        type=int,
        nargs="+",
        default=list(SOFT_COUNTS),
        help="cluster sizes to write (default: 7 12)",
    )
    parser.add_argument("--frames", type=int, default=FRAMES, help="frames (default: 36000)")
    parser.add_argument(
        "--tile",
        action="store_true",
        help="repeat a 583-frame trial instead of simulating 5 minutes",
    )
    args = parser.parse_args(argv)
    for n in args.soft:
        path = write_long_trial(args.folder, n, n_frames=args.frames, tile=args.tile)
        print(f"{path}  {path.stat().st_size / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
