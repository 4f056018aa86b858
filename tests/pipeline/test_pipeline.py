"""Trial + settings -> results: the selection's defaults and refusals, the estimates, streamed
chunks, and the Table-1 report (the Parquet tables: output/test_parquet_tables.py)."""

import numpy as np
import pytest
from _synthetic import pendulum

from tcpe_cli.errors import SelectionError, SettingsError
from tcpe_cli.pipeline.analysis import analyse_trial
from tcpe_cli.pipeline.selection import select
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.pipeline.table1 import pooled_report, table1, trial_errors
from tcpe_cli.trial import Trial


def test_defaults_follow_the_papers_layout():
    trial, _ = pendulum()
    sel = select(trial, Settings())
    assert sel.reference == [0, 1, 2, 3] and sel.cluster == [4, 5, 6, 7, 8, 9]
    assert sel.axis_markers == [0, 1] and np.allclose(sel.axis, [1, 0, 0], atol=1e-3)
    assert sel.ref_index == 0 and sel.ref_frame == 10


def test_reference_frame_defaults_to_first_complete_frame():
    trial, _ = pendulum()
    pts = trial.points.copy()
    pts[:5, 6] = np.nan
    sel = select(Trial(trial.labels, pts, 120.0, first_frame=10), Settings())
    assert sel.ref_index == 5 and sel.ref_frame == 15
    with pytest.raises(SettingsError, match="S3 missing"):
        select(Trial(trial.labels, pts, 120.0, first_frame=10), Settings(ref_frame=12))
    with pytest.raises(SettingsError, match="outside the trial"):
        select(trial, Settings(ref_frame=1))


def test_true_angle_and_estimates_follow_the_pendulum():
    trial, theta = pendulum(wobble=2.0)
    tr = analyse_trial(trial, Settings())
    true = tr.result.angles["true"]
    assert np.allclose(true, np.degrees(theta - theta[0]), atol=0.2)
    for m in ("all", "combined", "E", "dphi", "HD", "RB"):
        assert np.nanmax(np.abs(tr.result.angles[m] - true)) < 5


def test_usage_errors():
    trial, _ = pendulum()
    with pytest.raises(SelectionError, match="at least 3 markers"):
        select(trial, Settings(cluster="S1,S2"))
    with pytest.raises(SelectionError, match="share AX1"):
        select(trial, Settings(cluster="AX1,S1,S2"))
    pts = trial.points.copy()
    pts[:, 1] = pts[:, 0]
    with pytest.raises(SettingsError, match="coincide"):
        select(Trial(trial.labels, pts, 120.0), Settings())
    pts = trial.points.copy()
    pts[:, 4:8] = np.linspace(0, 1, 4)[:, None] * [10.0, 20.0, 30.0]
    with pytest.raises(SettingsError, match="collinear"):
        select(Trial(trial.labels, pts, 120.0), Settings(cluster="S1,S2,S3,S4"))
    pts = trial.points.copy()
    pts[:, 5] = np.nan
    with pytest.raises(SettingsError, match="S2 is missing in every frame"):
        select(Trial(trial.labels, pts, 120.0), Settings())
    with pytest.raises(SettingsError, match="threshold"):
        Settings(threshold=2)
    with pytest.raises(SettingsError, match="3-marker cluster has 1 TCPE, fewer than min_group=3"):
        select(trial, Settings(cluster="S1,S2,S3"))
    with pytest.raises(SettingsError, match="5-marker cluster has 10 TCPEs"):
        select(trial, Settings(cluster="markers5-9", min_group=20))
    wide = Trial(
        [f"M{k}" for k in range(26)], np.random.default_rng(1).normal(size=(3, 26, 3)), 100.0
    )
    with pytest.raises(SelectionError, match="22 markers .1,540 TCPEs.*name them with cluster"):
        select(wide, Settings())
    assert len(select(wide, Settings(cluster="markers5-26")).cluster) == 22


def test_streamed_chunks_equal_the_kept_result():
    trial, _ = pendulum(n_frames=500)
    seen = []
    tr = analyse_trial(trial, Settings(), on_chunk=seen.append)
    kept = analyse_trial(trial, Settings(), keep_tcpes=True)
    assert tr.result.phi is None
    phi = np.concatenate([c.phi for c in seen])
    np.testing.assert_array_equal(phi, kept.result.phi)
    np.testing.assert_array_equal(tr.result.angles["combined"], kept.result.angles["combined"])


def test_table1_numbers_by_hand():
    trial, _ = pendulum()
    tr = analyse_trial(trial, Settings(deformable_strain=0.0))
    te = trial_errors(tr, "t")
    report = table1([te], "t")
    r = tr.result
    e = r.angles["combined"] - r.angles["true"]
    assert report.methods["combined"]["rmse"] == pytest.approx(np.sqrt(np.mean(e**2)))
    assert report.methods["combined"]["error_max"] == pytest.approx(e.max())
    base = report.methods["all"]["rmse"]
    assert report.methods["RB"]["improvement_pct"] == pytest.approx(
        100 * (base - report.methods["RB"]["rmse"]) / base
    )
    assert report.frames_compared == trial.n_frames
    pooled = pooled_report([te, te])
    assert pooled.frames == 2 * trial.n_frames
    assert pooled.methods["combined"]["rmse"] == pytest.approx(report.methods["combined"]["rmse"])
    assert [t.trial for t in pooled.trials] == ["t", "t"]
