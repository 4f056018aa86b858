"""Check benchmarks/straightforward.py against ``tcpe run``: the largest difference per column.

    python benchmarks/check_straightforward.py [TRIAL.c3d ...]   (default: sample_data trial 1)

Runs ``tcpe run TRIAL --no-plots`` and the straightforward script, each as a process, and prints,
for every column of ``<stem>.tcpe.parquet``, the largest absolute difference over all frames and
over all frames but the first (the reference frame, where every strain and relative rotation is
0 exactly in the engine and rounding noise, 1e-16 and 1e-8 rad, in the SVD and arccos of the
straightforward script: its normalised N and so its groups are noise there, while its rotations
are all the identity either way). Exits 1 if an angle phi_* differs by more than 1e-6 degrees.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

HERE = Path(__file__).resolve().parent
TCPE = Path(sys.executable).parent / "tcpe"
ANGLE_TOL = 1e-6  # degrees


def compare(trial: Path) -> bool:
    """Print the table of differences for one trial; True if every angle agrees."""
    with tempfile.TemporaryDirectory(prefix="tcpe-check-") as tmp:
        out = Path(tmp)
        subprocess.run(
            [str(TCPE), "run", str(trial), "--no-plots", "--out", str(out / "tcpe")],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        subprocess.run(
            [
                sys.executable,
                str(HERE / "straightforward.py"),
                str(trial),
                "--out",
                str(out / "sf"),
                "--quiet",
            ],
            check=True,
        )
        a = pq.read_table(out / "tcpe" / f"{trial.stem}.tcpe.parquet")
        b = pq.read_table(out / "sf" / f"{trial.stem}.straightforward.parquet")
    if a.column_names != b.column_names or a.num_rows != b.num_rows:
        print(f"{trial.name}: the tables differ in shape or columns")
        return False
    print(f"{trial.name}: {a.num_rows} frames")
    print("| column | max abs difference | frames after the first |")
    print("|---|---|---|")
    ok = True
    for name in a.column_names:
        d = np.abs(a[name].to_numpy().astype(float) - b[name].to_numpy().astype(float))
        rest = np.nanmax(d[1:]) if len(d) > 1 else 0.0
        print(f"| {name} | {np.nanmax(d):.3g} | {rest:.3g} |")
        if name.startswith("phi_") and not np.nanmax(d) <= ANGLE_TOL:
            ok = False
    print()
    return ok


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "trials",
        type=Path,
        nargs="*",
        default=[HERE.parent / "sample_data" / "pendulum_trial1.c3d"],
    )
    args = parser.parse_args(argv)
    results = [compare(t) for t in args.trials]
    sys.exit(0 if all(results) else 1)


if __name__ == "__main__":
    main()
