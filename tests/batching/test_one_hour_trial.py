"""A long trial at 120 Hz runs end to end in bounded memory: the engine works in chunks and the
per-TCPE table (--triangles) is streamed to Parquet, so only the per-frame results grow with
the trial. The suite runs 5 minutes (36,000 frames); ``make bench`` runs the hour
(benchmarks/bench_memory.py, the same steps)."""

import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

from bench_memory import LIMIT_KB, MINUTE, peak_memory


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss is in kB on Linux")
def test_a_long_trial_of_seven_markers_stays_under_1_gb(tmp_path):
    n_frames = 5 * MINUTE
    peak_kb, out = peak_memory(n_frames, tmp_path)
    print(f"peak resident memory {peak_kb / 1024:.0f} MB")
    assert peak_kb < LIMIT_KB, f"peak resident memory {peak_kb / 1024:.0f} MB"
    assert pq.read_metadata(out / "long.tcpe.parquet").num_rows == n_frames
    assert pq.read_metadata(out / "long.tcpe-triangles.parquet").num_rows == n_frames * 35
