"""Points that are not markers: angles, forces, moments, powers, scalars and reactions that C3D
files store as points (POINT:ANGLES... list them; pyCGM2, Nexus and Vicon Workstation write
them), and modelled markers (POINT:MODELED_MARKERS). Issue 11: they were listed by ``tcpe info``
as markers in mm, numbered, and could be picked by ``markersA-B``."""

from __future__ import annotations

import ezc3d
import numpy as np
import pyarrow.parquet as pq
import pytest
from _shared import DATA, invoke

from tcpe_cli.errors import InputFileError, SelectionError
from tcpe_cli.io import read_trial, write_c3d
from tcpe_cli.io.c3d import write_c3d_arrays
from tcpe_cli.pipeline.analysis import prepare
from tcpe_cli.pipeline.labels import parse_axis, parse_selection
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.simulate import simulate_trial
from tcpe_cli.trial import Trial

PYCGM = DATA / "pycgm_Sample_Static_first40.c3d"
VICON = DATA / "FunctionalStatic_first10.c3d"

#: What the model-output file below stores besides its 11 markers: kind -> labels.
EXTRA = {
    "ANGLES": ["LHipAngles", "LKneeAngles"],
    "FORCES": ["LHipForce"],
    "MOMENTS": ["LHipMoment"],
    "POWERS": ["LHipPower"],
    "SCALARS": ["LStepLength"],
    "REACTIONS": ["LGroundReaction"],
}


@pytest.fixture(scope="module")
def pendulum():
    return simulate_trial(11, n_cycles=1)


@pytest.fixture(scope="module")
def outputs_file(pendulum, tmp_path_factory):
    """The pendulum's 11 markers ('Pend:AXIS1'...) with seven model outputs among them, the
    first between AXIS2 and ROD1 (where it would take the number 3), as Nexus writes them:
    labels with the subject, declared in POINT:ANGLES... without it; SOFT7 declared modelled."""
    folder = tmp_path_factory.mktemp("kinds")
    extra = [label for labels in EXTRA.values() for label in labels]
    labels = [
        f"Pend:{s}" for s in (*pendulum.labels[:2], extra[0], *pendulum.labels[2:], *extra[1:])
    ]
    rng = np.random.default_rng(5)
    angles = rng.uniform(-90, 90, (pendulum.n_frames, len(extra), 3))
    points = np.concatenate(
        [pendulum.points[:, :2], angles[:, :1], pendulum.points[:, 2:], angles[:, 1:]], axis=1
    )
    path = folder / "outputs.c3d"
    write_c3d_arrays(path, labels, points, pendulum.rate)
    c3d = ezc3d.c3d(str(path))
    for name, names in EXTRA.items():
        c3d.add_parameter("POINT", name, names)
    c3d.add_parameter("POINT", "MODELED_MARKERS", ["SOFT7"])
    c3d.write(str(path))
    write_c3d(pendulum, folder / "plain.c3d")
    return path


# --- the readers -----------------------------------------------------------------------------


def test_pycgm_angles_are_kept_apart_from_the_markers():
    trial = read_trial(PYCGM)
    point = ezc3d.c3d(str(PYCGM))["parameters"]["POINT"]
    declared = tuple(point["ANGLES"]["value"])
    assert len(declared) == 26 and trial.other_points == {"angles": declared}
    assert not set(declared) & set(trial.labels)
    assert trial.points.shape == (40, 141 - 26, 3)
    # the markers keep their own points: the file's, without the angles between them
    everything = ezc3d.c3d(str(PYCGM))["data"]["points"][:3].transpose(2, 1, 0)
    labels = list(point["LABELS"]["value"])
    keep = [labels.index(label) for label in trial.labels]
    expected = np.where(
        (everything[:, keep] == 0).all(-1, keepdims=True), np.nan, everything[:, keep]
    )
    np.testing.assert_array_equal(trial.points, expected)


def test_vicon_angles_are_kept_apart_from_the_markers():
    trial = read_trial(VICON)
    assert trial.n_markers == 116 - 12
    assert trial.other_points["angles"][:2] == ("LHipAngles", "LKneeAngles")
    assert {"LF01", "LT05", "LeftHipCenter"} <= set(trial.labels)
    assert trial.kind_of("RFootProgressAngles") == "angles" and trial.kind_of("LF01") is None


def test_every_declared_kind_and_modelled_markers(outputs_file, pendulum):
    trial = read_trial(outputs_file)
    assert trial.labels == tuple(f"Pend:{s}" for s in pendulum.labels)
    assert trial.other_points == {
        kind.lower(): tuple(f"Pend:{s}" for s in names) for kind, names in EXTRA.items()
    }
    assert trial.modelled == {"Pend:SOFT7"}  # a modelled marker stays a marker
    np.testing.assert_allclose(trial.points, pendulum.points, rtol=0, atol=1e-3)


def test_a_file_of_model_outputs_only_is_refused(tmp_path):
    path = tmp_path / "angles.c3d"
    write_c3d_arrays(path, ["LHipAngles", "LKneeAngles"], np.ones((3, 2, 3)), 100.0)
    c3d = ezc3d.c3d(str(path))
    c3d.add_parameter("POINT", "ANGLES", ["LHipAngles", "LKneeAngles"])
    c3d.write(str(path))
    with pytest.raises(InputFileError, match=r"expected markers, found none.*2 angles"):
        read_trial(path)


def test_the_trial_keeps_kinds_apart_from_its_labels():
    points = np.zeros((2, 2, 3))
    with pytest.raises(ValueError, match="both markers and other points: A"):
        Trial(("A", "B"), points, 100.0, other_points={"angles": ("A",)})
    with pytest.raises(ValueError, match="kinds must be among"):
        Trial(("A", "B"), points, 100.0, other_points={"markers": ("C",)})
    with pytest.raises(ValueError, match="modelled markers not among the labels: C"):
        Trial(("A", "B"), points, 100.0, modelled={"C"})
    trial = Trial(("A", "B"), points, 100.0, other_points={"forces": ["F"], "angles": []})
    assert trial.other_points == {"forces": ("F",)}


# --- numbering and selections ----------------------------------------------------------------


def test_marker_numbers_count_markers_only(outputs_file, pendulum):
    trial = read_trial(outputs_file)
    # markers1-4 are the pendulum's first four markers, not AXIS1, AXIS2, LHipAngles, ROD1
    assert parse_selection("markers1-4", trial.labels) == [0, 1, 2, 3]
    assert trial.labels[2] == "Pend:ROD1"
    with pytest.raises(SelectionError, match="this trial has markers 1-115"):
        parse_selection("markers110-116", read_trial(PYCGM).labels)


@pytest.mark.parametrize("option", ["--cluster", "--reference"])
@pytest.mark.parametrize(
    "name,kind",
    [
        ("LHipAngles", "an angle"),
        ("Pend:LHipForce", "a force"),
        ("LHipMoment", "a moment"),
        ("LHipPower", "a power"),
        ("LStepLength", "a scalar"),
        ("LGroundReaction", "a reaction"),
    ],
)
def test_a_model_output_in_a_selection_is_refused_naming_its_kind(outputs_file, option, name, kind):
    trial = read_trial(outputs_file)
    with pytest.raises(SelectionError) as info:
        parse_selection(f"SOFT1,SOFT2,{name}", trial.labels, option, others=trial.other_points)
    message = str(info.value)
    assert message.startswith(
        f"{option}: 'Pend:{name.removeprefix('Pend:')}' is {kind}, not a marker"
    )
    assert "Did you mean" not in message and "Available" not in message


def test_a_model_output_as_the_axis_is_refused(outputs_file):
    trial = read_trial(outputs_file)
    with pytest.raises(SelectionError, match="axis=: 'Pend:LKneeAngles' is an angle"):
        parse_axis("AXIS1,LKneeAngles", trial.labels, others=trial.other_points)


def test_the_engine_never_sees_model_outputs(outputs_file):
    """The default selections (reference markers1-4, axis markers1-2, cluster every other
    marker) resolve to markers only, and a run gives the results of the file without them."""
    analysis = prepare(read_trial(outputs_file), Settings())
    described = analysis.selection.describe(analysis.trial)
    assert described["reference"] == ["Pend:AXIS1", "Pend:AXIS2", "Pend:ROD1", "Pend:ROD2"]
    assert described["cluster"] == [f"Pend:SOFT{k}" for k in range(1, 8)]
    out = outputs_file.parent
    for name in ("outputs", "plain"):
        result = invoke("run", out / f"{name}.c3d", "--out", out / name, "--no-plots")
        assert result.exit_code == 0, result.output
    a = pq.read_table(out / "outputs" / "outputs.tcpe.parquet").to_pandas()
    b = pq.read_table(out / "plain" / "plain.tcpe.parquet").to_pandas()
    for col in ("phi_true", "phi_combined", "phi_HD", "phi_RB"):
        np.testing.assert_allclose(a[col], b[col], atol=1e-3)


def test_run_refuses_an_angle_in_the_cluster_in_one_line(tmp_path):
    result = invoke(
        "run", PYCGM, "--cluster", "LTHI,LKNE,LTIB,LKneeAngles", "--out", tmp_path, "--no-plots"
    )
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("tcpe: error: "), result.output
    assert "'LKneeAngles' is an angle, not a marker" in lines[0]
    assert not any(tmp_path.iterdir())


# --- tcpe info -------------------------------------------------------------------------------


def test_info_lists_model_outputs_apart_without_numbers():
    result = invoke("info", PYCGM)
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert "markers:     115" in lines
    numbered = [ln for ln in lines if ln[:6].strip().isdigit()]
    assert len(numbered) == 115 and numbered[-1].split()[:2] == ["115", "*114"]
    assert not any("Angle" in ln for ln in numbered)
    head = next(ln for ln in lines if ln.startswith("not markers:"))
    assert head == "not markers: 26 model outputs the file declares (not numbered, not selectable):"
    listed = " ".join(lines[lines.index(head) + 1 :])
    assert listed.startswith("  angles (POINT:ANGLES, 26): LHipAngles, LKneeAngles,")
    assert "RFootProgressAngles" in listed
    assert all(len(ln) <= 100 for ln in lines)


def test_info_marks_modelled_markers(outputs_file):
    result = invoke("info", outputs_file)
    assert result.exit_code == 0, result.output
    assert "markers:     11 (1 modelled, marked so)" in result.output
    soft7 = next(ln for ln in result.output.splitlines() if "Pend:SOFT7" in ln)
    assert soft7.split()[0] == "11" and soft7.endswith("  modelled")
    for kind in ("angles", "forces", "moments", "powers", "scalars", "reactions"):
        assert f"  {kind} (POINT:{kind.upper()}, " in result.output


def test_info_of_a_csv_says_its_kinds_are_known_by_name():
    result = invoke("info", DATA / "pycgm_Sample_Static_first40.csv")
    assert result.exit_code == 0, result.output
    assert "markers:     115" in result.output
    assert "not markers: 26 model outputs known by their names" in result.output
    assert "  angles (26): LHipAngles," in result.output
