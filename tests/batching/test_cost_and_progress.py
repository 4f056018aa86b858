"""Long work says so: a cluster whose cost will be large is announced before the engine starts,
progress reaches the caller chunk by chunk, and threads beyond the cores are not started."""

from pathlib import Path

import numpy as np
import pytest
from _shared import runner

from tcpe_cli.batching.work import RunOptions, process_file
from tcpe_cli.cli import app
from tcpe_cli.engine import EngineSettings, analyse_cluster, cost
from tcpe_cli.io import write_c3d
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.simulate import simulate_trial
from tcpe_cli.system.process import available_cores


@pytest.fixture(scope="module")
def trial(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("trial") / "swing.c3d"
    write_c3d(simulate_trial(32, n_cycles=1), path)
    return path


def test_the_estimate_reproduces_the_benchmark_rates():
    # make bench, one thread: 7 markers 22,620 frames/s, 12 markers 2,829, 20 markers 242
    for markers, rate in ((7, 22_620), (12, 2_829), (20, 242)):
        assert cost.estimate_seconds(markers, rate) == pytest.approx(1.0, rel=0.05)


def test_a_costly_cluster_is_announced_before_the_engine_starts(trial, tmp_path, monkeypatch):
    monkeypatch.setattr(cost, "SECONDS_PER_TCPE", 1.0)  # as if each TCPE took a second a frame
    result = runner.invoke(app, ["run", str(trial), "--out", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0, result.output
    notes = [line for line in result.output.splitlines() if line.startswith("tcpe: note:")]
    assert len(notes) == 1
    assert "a 7-marker cluster has 35 TCPEs" in notes[0] and "estimated" in notes[0]
    assert result.output.index("tcpe: note:") < result.output.index("| method |")


def test_an_ordinary_run_says_nothing_of_its_cost(trial, tmp_path):
    result = runner.invoke(app, ["run", str(trial), "--out", str(tmp_path), "--no-plots"])
    assert result.exit_code == 0 and "tcpe: note:" not in result.output


def test_progress_reaches_the_caller_after_every_chunk(trial, tmp_path):
    seen = []

    class Progress:
        def started(self, analysis):
            seen.append(("started", analysis.trial.n_frames))

        def advanced(self, done, total):
            seen.append((done, total))

    process_file(trial, tmp_path, Settings(), RunOptions(), progress=Progress())
    n = seen[0][1]
    assert seen[0] == ("started", n) and seen[-1] == (n, n)
    done = [d for d, _ in seen[1:]]
    assert done == sorted(done) and len(done) >= 1


@pytest.mark.slow
def test_threads_beyond_the_cores_are_not_started(monkeypatch):
    from tcpe_cli.engine import cluster

    started = []
    real = cluster.ThreadPoolExecutor

    def counting(max_workers):
        started.append(max_workers)
        return real(max_workers)

    monkeypatch.setattr(cluster, "ThreadPoolExecutor", counting)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(5, 3)) * 40
    points = X + rng.normal(size=(400, 5, 3))
    settings = EngineSettings(threads=1000, chunk_elements=2_000)
    many = analyse_cluster(points, X, [0, 0, 1], settings=settings)
    one = analyse_cluster(
        points, X, [0, 0, 1], settings=EngineSettings(threads=1, chunk_elements=2_000)
    )
    assert started == ([] if available_cores() == 1 else [available_cores()])
    np.testing.assert_array_equal(many.angles["combined"], one.angles["combined"])


def test_too_many_threads_is_said_once(trial, tmp_path):
    result = runner.invoke(
        app, ["run", str(trial), "--out", str(tmp_path), "--no-plots", "--threads", "1000"]
    )
    assert result.exit_code == 0, result.output
    notes = [line for line in result.output.splitlines() if "--threads 1000" in line]
    assert len(notes) == 1 and f"may use {available_cores()} core" in notes[0]


def test_progress_alone_does_not_make_the_engine_build_per_tcpe_arrays(
    trial, tmp_path, monkeypatch
):
    from tcpe_cli.pipeline import analysis as pipeline

    asked = []
    real = pipeline.iter_chunks

    def recording(*args, **kwargs):
        asked.append(kwargs["keep_tcpes"])
        return real(*args, **kwargs)

    class Quiet:
        def started(self, analysis):
            pass

        def advanced(self, done, total):
            pass

    monkeypatch.setattr(pipeline, "iter_chunks", recording)
    process_file(trial, tmp_path, Settings(), RunOptions(), progress=Quiet())
    process_file(trial, tmp_path, Settings(), RunOptions(triangles=True), progress=Quiet())
    assert asked == [False, True]


def test_a_terminal_shows_frames_done_rate_and_time_left(trial, tmp_path):
    import io

    from rich.console import Console

    from tcpe_cli.cli.run import RunProgress

    screen = io.StringIO()
    console = Console(file=screen, force_terminal=True, width=120)
    with RunProgress(trial, None, console=console) as progress:
        process_file(trial, tmp_path, Settings(), RunOptions(), progress=progress)
    shown = screen.getvalue()
    n = len(simulate_trial(32, n_cycles=1).points)
    assert f"{n}/{n}" in shown and "frames/s" in shown and "frames" in shown
