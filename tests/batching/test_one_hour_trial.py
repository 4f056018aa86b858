"""A one-hour trial at 120 Hz runs end to end in bounded memory: the engine works in chunks and
the per-TCPE table (--triangles) is streamed to Parquet, so only the per-frame results grow with
the trial."""

import subprocess
import sys

import pyarrow.parquet as pq
import pytest

ONE_HOUR = 120 * 3600

# Both steps run in child processes: a child's peak resident memory (ru_maxrss) starts from its
# parent's size when it forks, so the test's own process must stay small.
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


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="ru_maxrss is in kB on Linux")
def test_one_hour_of_seven_markers_stays_under_1_gb(tmp_path):
    path, out = tmp_path / "hour.csv", tmp_path / "out"
    subprocess.run(
        [sys.executable, "-c", MAKE.format(n=ONE_HOUR), str(path)], check=True, timeout=600
    )
    done = subprocess.run(
        [sys.executable, "-c", RUN, str(path), str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    peak_kb = int(done.stdout.split()[-1])
    print(f"peak resident memory {peak_kb / 1024:.0f} MB")
    assert peak_kb < 1024 * 1024, f"peak resident memory {peak_kb / 1024:.0f} MB"
    assert pq.read_metadata(out / "hour.tcpe.parquet").num_rows == ONE_HOUR
    assert pq.read_metadata(out / "hour.tcpe-triangles.parquet").num_rows == ONE_HOUR * 35
