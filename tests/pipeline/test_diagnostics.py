"""Reports that say what they can and cannot know: methods that cannot exist for a cluster, an
ill-conditioned homogeneous fit, a reference that is not rigid, and the messages and names of
selections and tables (issue 11, 'Reports that say what they can and cannot know')."""

import json
import pickle

import numpy as np
import pyarrow.parquet as pq
import pytest
from _shared import DATA, runner
from _synthetic import pendulum as swinging_rod

from tcpe_cli.cli import app
from tcpe_cli.engine.lsq import HD_CONDITIONING_LIMIT, cluster_fits
from tcpe_cli.errors import SelectionError, SettingsError
from tcpe_cli.io import read_trial
from tcpe_cli.output.html import batch_html, trial_html
from tcpe_cli.output.parquet import DEFORMABLE_UNRELIABLE_KEY, frame_table
from tcpe_cli.output.report import (
    format_range,
    format_with_pct,
    report_json,
    report_markdown,
    summary_line,
    table_markdown,
)
from tcpe_cli.pipeline.analysis import analyse_trial, prepare
from tcpe_cli.pipeline.diagnostics import RIGID_SPREAD_MM, reference_rigidity
from tcpe_cli.pipeline.naming import split_tcpe_name, tcpe_name, tcpe_names
from tcpe_cli.pipeline.selection import select
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.pipeline.table1 import TABLE_METHODS, ReportKind, pooled_report, table1, trial_errors
from tcpe_cli.simulate import simulate_trial
from tcpe_cli.trial import Trial

#: Real files (tests/data/PROVENANCE.md): a Vicon static trial with 5-marker thigh clusters, and
#: the c3d.org sample whose first four markers are foot and shank markers.
STATIC = DATA / "FunctionalStatic_first10.c3d"
PC_REAL = DATA / "pc_real.c3d"
PYCGM = DATA / "pycgm_Sample_Static_first40.c3d"
PELVIS = "LASI,RASI,LPSI,RPSI"
FLAT = "RF01,RF02,RF04,RF05"  # a nearly planar four-marker thigh cluster


def report_of(tr, name="t"):
    te = trial_errors(tr, name)
    return table1([te], name, warnings=te.warnings)


def pendulum(n_frames=240, n_soft=6, seed=0):
    """The shared swinging rod (_synthetic.py), with a small artefact, its first frame numbered 1."""
    return swinging_rod(n_frames, n_soft, seed, wobble=3.0, first_frame=1)[0]


def with_points(trial, points):
    return Trial(trial.labels, points, trial.rate, first_frame=trial.first_frame)


# --- 1. a method that cannot exist for the cluster ---------------------------------------------


def test_three_marker_cluster_gets_table1_with_hd_not_available():
    tr = analyse_trial(
        read_trial(PC_REAL),
        Settings(cluster="RTH1,RTH2,RTH3", reference="RPV1,RPV2,RPV3", axis="z", min_group=1),
    )
    report = report_of(tr)
    assert report.kind is ReportKind.ERRORS
    assert list(report.unavailable) == ["HD"] and "at least 4" in report.unavailable["HD"]
    # compared where the truth and every available method exist: all frames but the 5 without
    # a true angle (before, no frame was compared: HD exists in none)
    assert report.frames_compared == 84 == tr.result.n_frames - tr.result.counts["no_true"]
    for m in TABLE_METHODS:
        assert np.isfinite(report.methods[m]["rmse"]) == (m != "HD"), m
    assert report.available == ("all", "combined", "E", "dphi", "RB", "soft", "wRB", "combined3")
    # Table 1's rows: the paper's six in its order, then the estimates beyond it
    assert TABLE_METHODS == ("all", "combined", "E", "dphi", "HD", "RB", "soft", "wRB", "combined3")
    assert "no frame can be called deformable" in report.deformable_unreliable
    table = table_markdown(report)
    assert "| HD | n/a | n/a | n/a |" in table
    assert "HD not available: the homogeneous fit (eq. 22) needs at least 4" in table
    assert "(HD not available)" in summary_line(report)
    md = report_markdown(report)
    assert "every available method" in md
    assert "frames had no HD estimate" not in md  # said once, as not available
    assert any(w.startswith("HD is not available") for w in report.warnings)
    page = trial_html(report, {})
    assert '<td>HD</td><td class="num">n/a</td>' in page
    assert "HD not available: the homogeneous fit (eq. 22) needs at least 4" in page
    data = json.loads(report_json(report))
    assert data["unavailable"] == {"HD": report.unavailable["HD"]}
    assert data["methods"]["HD"]["rmse"] is None and data["frames_compared"] == 84


def test_three_marker_cluster_on_the_command_line(tmp_path):
    result = runner.invoke(
        app,
        [
            "run",
            str(PC_REAL),
            "--cluster",
            "RTH1,RTH2,RTH3",
            "--reference",
            "RPV1,RPV2,RPV3",
            "--axis",
            "z",
            "--min-group",
            "1",
            "--out",
            str(tmp_path),
            "--no-plots",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "84 of 89 frames compared (HD not available)" in result.output
    assert "| HD | n/a | n/a | n/a |" in result.output
    assert "tcpe: warning:" in result.output and "HD is not available" in result.output


def test_pooled_report_leaves_out_a_method_any_trial_lacks():
    trial = pendulum()
    three = trial_errors(analyse_trial(trial, Settings(cluster="S1,S2,S3", min_group=1)), "three")
    six = trial_errors(analyse_trial(trial, Settings()), "six")
    pooled = pooled_report([three, six])
    assert pooled.unavailable["HD"].startswith("in 1 of 2 trials (three: the homogeneous fit")
    assert pooled.frames_compared == 2 * trial.n_frames
    assert [t.unavailable for t in pooled.trials] == [three.unavailable, {}]
    assert np.isfinite(pooled.trials[1].methods["HD"]["rmse"])
    md = report_markdown(pooled)
    assert "| three | 240 | 240 | " in md and " | n/a | " in md
    assert '<td class="num">n/a</td>' in batch_html(pooled, [("three", None), ("six", None)])


def test_every_method_available_keeps_table1_bit_for_bit():
    """The compared frames and every number as before availability existed: the frames where
    the true angle and all six methods have an estimate."""
    trial = simulate_trial(3, n_cycles=1)
    points = trial.points.copy()
    points[100:140, 4:8] = np.nan  # 3 soft markers left: no HD, no group of TCPEs
    points[300:310, 0:2] = np.nan  # 2 reference markers left: no true angle
    tr = analyse_trial(with_points(trial, points), Settings())
    report = report_of(tr)
    assert report.unavailable == {}
    r = tr.result
    compared = np.isfinite(np.stack([r.angles[m] for m in ("true", *TABLE_METHODS)])).all(0)
    assert report.frames_compared == compared.sum() == trial.n_frames - 50
    for m in TABLE_METHODS:
        e = (r.angles[m][compared] - r.angles["true"][compared] + 180.0) % 360.0 - 180.0
        assert report.methods[m]["rmse"] == np.sqrt(np.mean(e * e))
        assert report.methods[m]["error_min"] == e.min()
        d = tr.deformable[compared]
        assert report.methods[m]["rmse_deformable"] == np.sqrt(np.mean(e[d] ** 2))


# --- 2. the conditioning of the homogeneous fit ------------------------------------------------


def test_conditioning_known_answer():
    X = np.array([[0.0, 0, 0], [60, 0, 0], [0, 40, 0], [10, 10, 5], [20, 30, 2]])
    points = np.stack([X, X])
    points[1, 3:] = np.nan  # 3 visible: no homogeneous fit
    dX = X - X.mean(0)
    eig = np.linalg.eigvalsh(dX.T @ dX)
    cond = cluster_fits(points, X)["HD_conditioning"]
    np.testing.assert_allclose(cond[0], eig[0] / eig[2], rtol=1e-9)
    assert np.isnan(cond[1])


def test_nearly_planar_real_thigh_cluster_is_flagged():
    """RF01, RF02, RF04, RF05 of a static standing trial: every TCPE strains below 0.01, yet
    ||E||_HD calls most frames deformable and HD's rotation strays by degrees."""
    trial = read_trial(STATIC)
    tr = analyse_trial(trial, Settings(cluster=FLAT, reference=PELVIS, axis="z"))
    r = tr.result
    c = tr.hd_conditioning
    assert c["reference_frame"] < 1e-6
    assert c["frames_ill_conditioned"] == c["frames_with_HD"] == 10
    assert np.nanmax(r.E_max["all"]) < 0.01 and tr.deformable.sum() >= 8  # the paper's rule
    assert "ill-conditioned in 10 of 10 frames" in tr.deformable_unreliable
    assert any("ill-conditioned" in w and "unreliable" in w for w in tr.warnings)
    report = report_of(tr)
    assert report.unavailable == {}
    assert report.methods["HD"]["rmse"] > 1 > 10 * report.methods["combined"]["rmse"]
    table = table_markdown(report)
    assert "deformable frames (unreliable, see below) |" in table
    assert "| HD (ill-conditioned) |" in table and "Deformable frames unreliable:" in table
    assert "deformable (unreliable)" in summary_line(report)
    page = trial_html(report, {})
    assert "deformable frames (unreliable, see below)</th>" in page
    assert "<td>HD (ill-conditioned)</td>" in page and "Deformable frames unreliable:" in page
    data = json.loads(report_json(report))
    assert data["hd_conditioning"]["frames_ill_conditioned"] == 10
    assert data["hd_conditioning"]["limit"] == HD_CONDITIONING_LIMIT
    assert data["deformable_unreliable"] == tr.deformable_unreliable
    field = frame_table(tr).schema.field("deformable")
    assert field.metadata[DEFORMABLE_UNRELIABLE_KEY].decode() == tr.deformable_unreliable
    np.testing.assert_array_equal(frame_table(tr)["deformable"].to_numpy(), r.E_HD > 0.1)


def test_well_conditioned_real_thigh_cluster_is_not_flagged():
    settings = Settings(cluster="RF01,RF02,RF03,RF04,RF05", reference=PELVIS, axis="z")
    tr = analyse_trial(read_trial(STATIC), settings)
    assert tr.hd_conditioning["reference_frame"] > 5 * HD_CONDITIONING_LIMIT
    assert tr.hd_conditioning["frames_ill_conditioned"] == 0 and tr.warnings == []
    assert tr.deformable_unreliable is None
    report = report_of(tr)
    assert "unreliable" not in table_markdown(report)
    assert "ill-conditioned" not in table_markdown(report)
    assert frame_table(tr).schema.field("deformable").metadata is None
    assert "Conditioning of the homogeneous fit" in report_markdown(report)


def test_conditioning_is_measured_frame_by_frame():
    """RF03 missing in half the frames leaves the nearly planar four: those frames are counted,
    and more than a tenth of them flag the trial."""
    trial = read_trial(STATIC)
    points = trial.points.copy()
    points[5:, trial.labels.index("RF03")] = np.nan
    settings = Settings(cluster="RF01,RF02,RF03,RF04,RF05", reference=PELVIS, axis="z")
    tr = analyse_trial(with_points(trial, points), settings)
    c = tr.hd_conditioning
    assert c["reference_frame"] > 5 * HD_CONDITIONING_LIMIT > 1e3 * c["min"]
    assert (c["frames_ill_conditioned"], c["frames_with_HD"]) == (5, 10)
    assert tr.deformable_unreliable is not None


# --- 3. a ground truth that is not rigid -------------------------------------------------------


def test_default_reference_that_is_not_rigid_is_refused():
    trial = read_trial(PC_REAL)  # markers 1-4: three foot markers and one on the shank
    assert not Settings().reference_given
    refused = (
        "default rigid reference, markers1-4 .RFT1, RFT2, RFT3, RSK1., is not rigid"
        ".*reference=LABELS.*reference=None"
    )
    with pytest.raises(SelectionError, match=refused):
        prepare(trial, Settings(cluster="RTH1,RTH2,RTH3,RSK2"))
    result = runner.invoke(app, ["run", str(PC_REAL), "--cluster", "RTH1,RTH2,RTH3,RSK2"])
    assert result.exit_code == 2 and result.output.count("\n") == 1, result.output
    assert "is not rigid in this trial" in result.output


def test_the_default_reference_is_refused_in_a_batch_worker_too():
    """A batch worker's settings are unpickled (the default reference is then an equal copy,
    not the very object): the default is still known as the default, and refused."""
    trial = read_trial(PC_REAL)
    settings = pickle.loads(pickle.dumps(Settings(cluster="RTH1,RTH2,RTH3,RSK2")))
    assert not settings.reference_given
    with pytest.raises(SelectionError, match="default rigid reference, markers1-4"):
        prepare(trial, settings)


def test_a_named_reference_that_is_not_rigid_is_warned_about():
    trial = read_trial(PC_REAL)
    named = Settings(cluster="RTH1,RTH2,RTH3,RSK2", reference="markers1-4")  # passed: chosen
    tr = analyse_trial(trial, named)
    note = [w for w in tr.warnings if w.startswith("the reference markers are not rigid")]
    assert len(note) == 1 and "between RFT1 and RSK1" in note[0] and "41.1 mm" in note[0]
    assert note[0] in report_of(tr).warnings
    assert Settings(reference="RPV1,RPV2,RPV3").reference_given


def test_typing_the_default_reference_on_the_command_line_names_it(tmp_path):
    """--reference markers1-4 typed is the user's choice (a warning); left out, it is refused."""
    args = [
        "run",
        str(PC_REAL),
        "--cluster",
        "RTH1,RTH2,RTH3,RSK2",
        "--no-plots",
        "--out",
        str(tmp_path),
    ]
    assert runner.invoke(app, args).exit_code == 2
    typed = runner.invoke(app, [*args, "--reference", "markers1-4"])
    assert typed.exit_code == 0, typed.output
    assert "tcpe: warning:" in typed.output and "reference markers are not rigid" in typed.output


@pytest.mark.parametrize(
    "path, markers",
    [
        (PYCGM, "markers1-4"),  # a head band, 40 frames
        (STATIC, PELVIS),  # a pelvis standing still
        (None, "markers1-4"),  # the simulated pendulum's axis and rod markers
    ],
)
def test_rigid_references_pass_with_a_margin(path, markers):
    trial = simulate_trial(1, n_cycles=1) if path is None else read_trial(path)
    from tcpe_cli.pipeline.labels import parse_selection

    rigidity = reference_rigidity(trial, parse_selection(markers, trial.labels))
    assert rigidity.rigid and rigidity.spread < 0.6 * rigidity.limit
    assert rigidity.limit >= RIGID_SPREAD_MM


# --- 4. selections, messages, numbers and names ------------------------------------------------


def test_collinear_reference_markers_are_not_called_missing():
    trial = pendulum()
    points = trial.points.copy()
    points[:, 2] = (points[:, 0] + points[:, 1]) / 2  # ROD1 on the line AX1-AX2
    points[:, 3] = 0.25 * points[:, 0] + 0.75 * points[:, 1]
    with pytest.raises(
        SettingsError,
        match="AX1, AX2, ROD1, ROD2 are collinear in the reference "
        "frame 1: they define no rotation",
    ):
        select(with_points(trial, points), Settings())
    points = trial.points.copy()
    points[120:, 2] = (points[120:, 0] + points[120:, 1]) / 2  # collinear only from frame 121
    points[120:, 3] = 0.25 * points[120:, 0] + 0.75 * points[120:, 1]
    points[60:90, 2:4] = np.nan  # and fewer than 3 reference markers in 30 frames
    tr = analyse_trial(with_points(trial, points), Settings(reference="markers1-4"))
    note = [w for w in tr.warnings if "had no true angle" in w]
    expected = (
        "150 of 240 frames had no true angle (30 with fewer than 3 reference markers "
        "visible, 120 with the visible reference markers collinear)"
    )
    assert note == [expected]


def test_axis_markers_never_seen_together_are_named():
    trial = pendulum()
    points = trial.points.copy()
    points[::2, 0] = np.nan
    points[1::2, 1] = np.nan
    with pytest.raises(
        SettingsError, match="axis=: AX1 and AX2 are never visible in the same frame"
    ) as raised:
        select(with_points(trial, points), Settings())
    assert "--ref-frame" not in str(raised.value)
    points = trial.points.copy()
    points[::2, 4] = np.nan
    points[1::2, 5] = np.nan
    with pytest.raises(SettingsError, match="the most complete, frame 1, lacks S1") as raised:
        select(with_points(trial, points), Settings())
    assert "--ref-frame" not in str(raised.value)


def test_reference_none_is_not_advised_when_given():
    trial = pendulum()
    points = trial.points.copy()
    points[:, 5] = np.nan
    with pytest.raises(SettingsError, match="S2 is missing in every frame") as raised:
        select(with_points(trial, points), Settings(reference=None))
    assert "--reference" not in str(raised.value)
    with pytest.raises(SettingsError, match="reference=None"):
        select(with_points(trial, points), Settings())


def test_three_marker_refusal_suggests_min_group_1():
    with pytest.raises(
        SettingsError, match="fewer than min_group=3: no group can be formed; use min_group=1"
    ):
        select(pendulum(), Settings(cluster="S1,S2,S3"))
    with pytest.raises(SettingsError, match="use min_group=4 or less"):
        select(pendulum(), Settings(cluster="S1,S2,S3,S4", min_group=5))


def test_no_negative_zero_in_tables():
    assert format_range(-0.001, 2.0) == "0.00 – 2.00"
    assert format_range(-0.005, 0.004) == "(-0.01) – 0.00"
    assert format_with_pct(1.0, -0.04, "E") == "1.00 (0.0%)"
    tr = analyse_trial(pendulum(), Settings())
    report = report_of(tr)
    report.methods["E"]["error_min"] = -0.0004
    report.methods["E"]["improvement_pct"] = -0.01
    assert "-0.00" not in table_markdown(report) and "-0.0%" not in table_markdown(report)


def test_tcpe_names_split_back_into_their_labels():
    labels = ["A", "A-B", "B-C", "C", 'D"']
    trial = Trial(labels, np.random.default_rng(0).normal(size=(2, 5, 3)) * 50, 100.0)
    sel = select(trial, Settings(reference=None, cluster=",".join(labels), axis="z"))
    names = tcpe_names(trial, sel)
    assert len(set(names)) == len(names) == 10  # joined by '-', (A, B-C, C) was (A-B, C...)
    assert '"A-B"-"B-C"-C' in names and 'A-C-"D"""' in names
    from tcpe_cli.engine.tcpe import triangle_indices

    assert [split_tcpe_name(n) for n in names] == [
        [labels[k] for k in tri] for tri in triangle_indices(5)
    ]
    assert tcpe_name(["SOFT1", "SOFT2", "SOFT3"]) == "SOFT1-SOFT2-SOFT3"  # as before
    with pytest.raises(ValueError, match="unbalanced"):
        split_tcpe_name('"A-B')


def test_tcpe_column_of_the_per_tcpe_table_holds_the_quoted_names(tmp_path):
    trial = pendulum(n_frames=20)
    renamed = Trial([lab.replace("S", "L-S") for lab in trial.labels], trial.points, 120.0)
    from tcpe_cli.io import write_c3d

    write_c3d(renamed, tmp_path / "t.c3d")
    result = runner.invoke(
        app,
        [
            "run",
            str(tmp_path / "t.c3d"),
            "--triangles",
            "--no-plots",
            "--cluster",
            "L-S1,L-S2,L-S3,L-S4",
        ],
    )
    assert result.exit_code == 0, result.output
    column = pq.read_table(tmp_path / "t.tcpe-triangles.parquet").column("tcpe").to_pylist()
    assert column[:4] == [
        '"L-S1"-"L-S2"-"L-S3"',
        '"L-S1"-"L-S2"-"L-S4"',
        '"L-S1"-"L-S3"-"L-S4"',
        '"L-S2"-"L-S3"-"L-S4"',
    ]
