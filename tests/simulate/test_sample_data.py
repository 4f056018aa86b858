"""The sample data reproduce the paper's finding (Table 1): the filtered TCPE groups beat the
unfiltered average and both least-squares fits."""

import pytest
from _shared import SAMPLE_DATA

from tcpe_cli.batching.runner import run_batch
from tcpe_cli.pipeline.settings import Settings


@pytest.fixture(scope="module")
def pooled(tmp_path_factory):
    result = run_batch([SAMPLE_DATA], Settings(), out=tmp_path_factory.mktemp("sample"), jobs=2)
    assert not result.failures, [i.error for i in result.failures]
    return result.report


def test_five_trials_four_c3d_one_csv_each_under_1_mb():
    files = sorted(SAMPLE_DATA.iterdir())
    assert [f.suffix for f in files] == [".c3d"] * 4 + [".csv"]
    assert all(f.stat().st_size < 1_000_000 for f in files)


@pytest.mark.slow
def test_combined_beats_all_and_filtered_groups_beat_least_squares(pooled):
    rmse = {m: row["rmse"] for m, row in pooled.methods.items()}
    assert rmse["combined"] < rmse["all"]
    for group in ("combined", "E", "dphi"):
        for lsq in ("HD", "RB"):
            assert rmse[group] < rmse[lsq], (group, lsq, rmse)


@pytest.mark.slow
def test_pooled_over_25_cycles_at_the_papers_order_of_deformation(pooled):
    assert len(pooled.trials) == 5
    d = pooled.deformation
    assert 0.5 < d["E_max_all"] < 2.0
    assert 0.2 < d["E_HD_max"] < 0.8
    assert d["E_max_combined"] < d["E_max_all"]
    assert d["dphi_max_combined"] < d["dphi_max_all"]
