"""The export writers of issue 12: the STA-compensated C3D (``--export c3d``) and the OpenSim
TRC (``--export trc``), read back by readers other than the writer: ezc3d and the independent
`c3d` package for the C3D, OpenSim's own TRCFileAdapter for the TRC.

Real files: FunctionalStatic_first10.c3d (Vicon Nexus, DEC float, first frame 16, 116 points of
which 12 angles, 36 analog channels at 1080 Hz, 3 force platforms), pc_int.c3d (c3d.org's
sample02 as 16-bit integers: 2 force platforms, 16 channels, 9 header events, 75 labels for 36
points), ktk_sprintbasket_first60.c3d (metres, ``Subject:Marker`` labels, first frame 0, gaps)
and pyomeca_markers_first60.csv (a Vicon CSV export: the C3D built from scratch).
"""

from __future__ import annotations

import warnings

import ezc3d
import numpy as np
import pytest
from _shared import DATA

from tcpe_cli.errors import OutputError
from tcpe_cli.io import read_c3d, read_trial
from tcpe_cli.io.c3d import write_c3d_arrays
from tcpe_cli.io.common import unique_labels
from tcpe_cli.output.c3d_export import MEASURED_SUFFIX, write_c3d_export
from tcpe_cli.output.trc import write_trc

VICON = DATA / "FunctionalStatic_first10.c3d"
PC_INT = DATA / "pc_int.c3d"
SPRINT = DATA / "ktk_sprintbasket_first60.c3d"
CSV = DATA / "pyomeca_markers_first60.csv"

#: per file: two markers to replace (measured in most frames) and the two a landmark is made of
CASES = {
    "vicon": (VICON, ("LFHD", "RASI"), ("LASI", "RASI")),
    "integer": (PC_INT, ("RFT1", "RSK2"), ("RSK1", "RSK3")),
    "metres_prefix_frame0": (
        SPRINT,
        ("ArmL:Marker1", "ArmL:Marker2"),
        ("ArmL:Marker3", "ArmL:Marker4"),
    ),
}
SETTINGS = {
    "pose_method": "combined",
    "min_group": 2,
    "threshold_deg": 2.5,
    "reference": "",
    "segments": ["thigh", "shank"],
    "axis": [0.0, 0.0, 1.0],
    "bootstrap": True,
}
UNIT_TO_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


# --- helpers -------------------------------------------------------------------------------


def read_trial_quietly(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # renamed labels, blank units: the readers' notices
        return read_trial(path)


def reconstruction(trial, label, shift):
    """The measured trajectory moved by `shift` mm, with a gap in every third frame."""
    xyz = trial.points[:, trial.labels.index(label)] + np.asarray(shift)
    xyz[::3] = np.nan
    return xyz


def landmark_label(trial, name):
    """`name` with the subject prefix the trial's first marker has, if any."""
    prefix, colon, _ = trial.labels[0].rpartition(":")
    return f"{prefix}{colon}{name}"


def export(source, tmp_path, replace, between, name="out.tcpe.c3d", parameters=SETTINGS):
    """Export a trial with two markers reconstructed and one landmark; return what was given."""
    trial = read_trial_quietly(source)
    replaced = {
        label: reconstruction(trial, label, (1.5, -2.25, 0.125 * k))
        for k, label in enumerate(replace)
    }
    a, b = (trial.points[:, trial.labels.index(label)] for label in between)
    added = {landmark_label(trial, "LM_mid"): (a + b) / 2}
    out = tmp_path / name
    write_c3d_export(
        out,
        source=source if source.suffix == ".c3d" else None,
        labels=list(trial.labels),
        points=trial.points,
        rate=trial.rate,
        first_frame=trial.first_frame,
        replaced=replaced,
        added=added,
        parameters=parameters,
    )
    return trial, replaced, added, out


def ezc3d_labels(c3d):
    point = c3d["parameters"]["POINT"]
    labels = list(point["LABELS"]["value"])
    k = 2
    while f"LABELS{k}" in point:
        labels += point[f"LABELS{k}"]["value"]
        k += 1
    return labels[: c3d["data"]["points"].shape[1]]


def read_with_c3d_package(path):
    """(reader, points (n_frames, n_points, 5), analogs (n_frames, n_channels, per frame))
    as the `c3d` package reads them; the reader keeps the file open for its parameters."""
    import c3d

    with open(path, "rb") as f, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 'No analog data found in file.'
        reader = c3d.Reader(f)
        frames = list(reader.read_frames())
    points = np.array([frame[1] for frame in frames])
    analogs = np.array([frame[2] for frame in frames])
    return reader, points, analogs


def c3d_package_labels(reader):
    labels = list(reader.get("POINT:LABELS").string_array)
    k = 2
    while reader.get(f"POINT:LABELS{k}") is not None:
        labels += list(reader.get(f"POINT:LABELS{k}").string_array)
        k += 1
    return [label.strip() for label in labels][: reader.point_used]


def platforms(path):
    return ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"]


def expected(xyz_mm, factor):
    """What the file holds for a trajectory given in mm: float32 in the file's units, NaN gaps."""
    out = (np.asarray(xyz_mm) / factor).astype(np.float32).astype(np.float64)
    out[np.isnan(out).any(axis=-1)] = np.nan
    return out


def trc_table(path):
    """(labels, times, points (n_frames, n_markers, 3), metadata) as OpenSim reads a TRC."""
    import opensim

    table = opensim.TimeSeriesTableVec3(str(path))
    flat = table.flatten()  # kept in a name: a temporary's matrix would outlive it
    matrix = flat.getMatrix()
    values = np.array(matrix.to_numpy()).reshape(table.getNumRows(), table.getNumColumns(), 3)
    metadata = {key: table.getTableMetaDataAsString(key) for key in table.getTableMetaDataKeys()}
    return list(table.getColumnLabels()), np.array(table.getIndependentColumn()), values, metadata


# --- C3D: everything of the input kept, read back by ezc3d ---------------------------------


@pytest.mark.parametrize("case", CASES)
def test_export_read_back_by_ezc3d(case, tmp_path):
    source, replace, between = CASES[case]
    trial, replaced, added, out = export(source, tmp_path, replace, between)
    a = ezc3d.c3d(str(source), extract_forceplat_data=True)
    b = ezc3d.c3d(str(out), extract_forceplat_data=True)
    factor = UNIT_TO_MM[trial.units]
    names = ezc3d_labels(a)
    n = len(names)
    index = {label: i for i, label in enumerate(unique_labels(names)[0])}

    # labels: the file's (Subject: prefixes kept), then the measured copies, then the landmark
    assert ezc3d_labels(b) == names + [f"{label}{MEASURED_SUFFIX}" for label in replace] + list(
        added
    )
    # untouched points: coordinates, residuals and camera masks as the input stored them
    kept = [i for i in range(n) if i not in {index[label] for label in replace}]
    xyz_a, xyz_b = a["data"]["points"][:3], b["data"]["points"][:3]
    res_a, res_b = (c["data"]["meta_points"]["residuals"][0] for c in (a, b))
    cam_a, cam_b = (c["data"]["meta_points"]["camera_masks"] for c in (a, b))
    # (ezc3d writes float32: an integer file's int x scale is rounded to it)
    np.testing.assert_array_equal(xyz_b[:, kept], xyz_a[:, kept].astype(np.float32))
    np.testing.assert_array_equal(res_b[kept], res_a[kept])
    valid = res_a[kept] >= 0  # ezc3d writes a gap without its camera masks
    np.testing.assert_array_equal(cam_b[:, kept][:, valid], cam_a[:, kept][:, valid])
    # replaced markers: the reconstruction to float32, gaps as gaps (residual -1), else 0
    for label, xyz in replaced.items():
        i = index[label]
        np.testing.assert_array_equal(xyz_b[:, i].T, expected(xyz, factor))
        gap = np.isnan(xyz).any(axis=-1)
        assert gap.any() and not np.isnan(xyz_a[:, i][:, gap]).all()  # measured there
        np.testing.assert_array_equal(res_b[i], np.where(gap, -1.0, 0.0))
    # the measured copies: the input's trajectories exactly
    for k, label in enumerate(replace):
        i, j = index[label], n + k
        np.testing.assert_array_equal(xyz_b[:, j], xyz_a[:, i].astype(np.float32))
        np.testing.assert_array_equal(res_b[j], res_a[i])
        valid = res_a[i] >= 0
        np.testing.assert_array_equal(cam_b[:, j][:, valid], cam_a[:, i][:, valid])
    (xyz_added,) = added.values()
    np.testing.assert_array_equal(xyz_b[:, -1].T, expected(xyz_added, factor))

    # analogs, force platforms (forces computed from the analogs), first frame, header events
    np.testing.assert_array_equal(b["data"]["analogs"], a["data"]["analogs"])
    assert len(b["data"]["platform"]) == len(a["data"]["platform"])
    for pa, pb in zip(a["data"]["platform"], b["data"]["platform"]):
        for key in (
            "force",
            "moment",
            "center_of_pressure",
            "Tz",
            "corners",
            "origin",
            "cal_matrix",
        ):
            np.testing.assert_array_equal(pb[key], pa[key], err_msg=key)
    assert b["header"]["points"]["first_frame"] == a["header"]["points"]["first_frame"]
    ha, hb = a.c3d_swig.header(), b.c3d_swig.header()
    assert hb.nbEvents() == ha.nbEvents()
    assert hb.eventsTime() == ha.eventsTime()
    assert hb.eventsLabel()[: ha.nbEvents()] == ha.eventsLabel()[: ha.nbEvents()]
    assert hb.eventsDisplay() == ha.eventsDisplay()

    # parameters: every group of the input as it was, but for what the points and ezc3d change
    n_channels = a["data"]["analogs"].shape[1]
    changed = {
        ("POINT", p) for p in ("USED", "FRAMES", "LABELS", "DESCRIPTIONS", "DATA_START", "SCALE")
    }
    for group in a["parameters"]:
        for name, parameter in a["parameters"][group].items():
            if name == "__METADATA__" or (group, name) in changed:
                continue
            value, written = parameter["value"], b["parameters"][group][name]["value"]
            if group == "ANALOG" and name in ("LABELS", "SCALE", "UNITS", "DESCRIPTIONS"):
                value = value[:n_channels]  # sample02 lists 32 channels for its 16
            if (group, name) == ("ANALOG", "OFFSET"):  # ezc3d writes floats that need none
                value = np.zeros(n_channels)
            assert np.array_equal(np.asarray(written), np.asarray(value)), f"{group}:{name}"
    scale = float(a["parameters"]["POINT"]["SCALE"]["value"][0])
    assert b["parameters"]["POINT"]["SCALE"]["value"][0] == -abs(scale)  # float data now
    tcpe = b["parameters"]["TCPE"]
    assert tcpe["RECONSTRUCTED"]["value"] == list(replace)
    assert tcpe["LANDMARKS"]["value"] == list(added)
    assert tcpe["POSE_METHOD"]["value"] == ["combined"]

    # and tcpe's own reader: the same trial, plus the copies and the landmark, in mm
    again = read_trial_quietly(out)
    assert again.labels[: len(trial.labels)] == trial.labels
    assert again.first_frame == trial.first_frame and again.units == trial.units
    for label in trial.labels:
        i = trial.labels.index(label)
        got = again.points[:, i]
        want = (
            expected(replaced[label], factor) * factor if label in replaced else trial.points[:, i]
        )
        np.testing.assert_array_equal(got, want)


# --- C3D: the same, read back by an independent reader (the `c3d` package) -----------------


@pytest.mark.parametrize("case", CASES)
def test_export_read_back_by_the_c3d_package(case, tmp_path):
    source, replace, between = CASES[case]
    trial, replaced, added, out = export(source, tmp_path, replace, between)
    reader_a, points_a, analogs_a = read_with_c3d_package(source)
    reader_b, points_b, analogs_b = read_with_c3d_package(out)
    factor = UNIT_TO_MM[trial.units]
    names = c3d_package_labels(reader_a)
    n = len(names)
    index = {label: i for i, label in enumerate(unique_labels(names)[0])}

    assert c3d_package_labels(reader_b) == names + [
        f"{label}{MEASURED_SUFFIX}" for label in replace
    ] + list(added)
    assert reader_b.first_frame == reader_a.first_frame
    assert reader_b.point_rate == reader_a.point_rate
    # analogs in physical units (offsets and scales applied), identical
    np.testing.assert_array_equal(analogs_b, analogs_a)
    # header events
    header_a, header_b = reader_a.header, reader_b.header
    assert header_b.event_count == header_a.event_count
    np.testing.assert_array_equal(header_b.event_timings, header_a.event_timings)
    assert list(header_b.event_labels) == list(header_a.event_labels)
    np.testing.assert_array_equal(header_b.event_disp_flags, header_a.event_disp_flags)
    # force platform parameters (ezc3d gives a file without them a group with USED 0)
    used = [r.get("FORCE_PLATFORM:USED") for r in (reader_a, reader_b)]
    assert [0 if p is None else p.int16_value for p in used] == [len(platforms(source))] * 2
    for name in ("TYPE", "ZERO", "CORNERS", "ORIGIN", "CHANNEL", "CAL_MATRIX"):
        pa, pb = (r.get(f"FORCE_PLATFORM:{name}") for r in (reader_a, reader_b))
        if pa is not None:
            assert pb.bytes == pa.bytes or np.array_equal(pb.float_array, pa.float_array), name

    gap_a, gap_b = points_a[..., 3] < 0, points_b[..., 3] < 0  # residual -1: invalid
    kept = [i for i in range(n) if i not in {index[label] for label in replace}]
    np.testing.assert_array_equal(points_b[:, kept, :3], points_a[:, kept, :3])
    np.testing.assert_array_equal(gap_b[:, kept], gap_a[:, kept])
    for label, xyz in replaced.items():
        i = index[label]
        want = expected(xyz, factor)
        gap = np.isnan(want).any(axis=-1)
        np.testing.assert_array_equal(gap_b[:, i], gap)
        np.testing.assert_array_equal(points_b[~gap, i, :3], want[~gap])
    for k, label in enumerate(replace):  # the measured copies
        np.testing.assert_array_equal(points_b[:, n + k, :3], points_a[:, index[label], :3])
        np.testing.assert_array_equal(gap_b[:, n + k], gap_a[:, index[label]])
    assert reader_b.get("TCPE:POSE_METHOD").string_value.strip() == "combined"
    assert reader_b.get("TCPE:MIN_GROUP").int16_value == 2


def test_export_keeps_event_parameters(tmp_path):
    """Events as Nexus stores them (EVENT:TIMES, LABELS, CONTEXTS...): two added to the Vicon
    file by ezc3d, then the file exported."""
    events = ezc3d.c3d(str(VICON))
    events.add_event(
        [0, 0.15], context="Left", label="Foot Strike", description="heel", subject="Ann"
    )
    events.add_event([0, 0.2], context="Right", label="Foot Off", subject="Ann", icon_id=2)
    source = tmp_path / "with_events.c3d"
    events.write(str(source))
    _, _, _, out = export(source, tmp_path, ("LFHD", "RFHD"), ("LASI", "RASI"))
    a, b = ezc3d.c3d(str(source)), ezc3d.c3d(str(out))
    for group in ("EVENT", "EVENT_CONTEXT"):
        for name, parameter in a["parameters"][group].items():
            if name != "__METADATA__":
                written = b["parameters"][group][name]["value"]
                assert np.array_equal(np.asarray(written), np.asarray(parameter["value"])), name
    reader, _, _ = read_with_c3d_package(out)
    assert reader.get("EVENT:USED").int16_value == 2
    assert [s.strip() for s in reader.get("EVENT:LABELS").string_array] == [
        "Foot Strike",
        "Foot Off",
    ]
    assert [s.strip() for s in reader.get("EVENT:CONTEXTS").string_array] == ["Left", "Right"]
    np.testing.assert_allclose(reader.get("EVENT:TIMES").float_array[:, 1], [0.15, 0.2], rtol=1e-7)


# --- C3D: more than 255 points, a CSV input, settings, refusals -----------------------------


@pytest.mark.parametrize("n_source", [250, 300])
def test_export_beyond_255_labels_goes_to_labels2(n_source, tmp_path):
    """250 points become 258 with the copies and landmarks; a 300-point input keeps its own
    LABELS2 labels in place."""
    rng = np.random.default_rng(12)
    labels = [f"Ann:M{i:03d}" for i in range(n_source)]
    source = tmp_path / "many.c3d"
    write_c3d_arrays(source, labels, rng.uniform(-1e3, 1e3, (6, n_source, 3)), 100.0, first_frame=3)
    trial = read_c3d(source)
    replaced = {label: trial.points[:, labels.index(label)] + 1.0 for label in labels[-5:]}
    added = {f"Ann:LM{k}": trial.points[:, k] - 1.0 for k in range(3)}
    out = tmp_path / "many.tcpe.c3d"
    write_c3d_export(
        out,
        source=source,
        labels=list(trial.labels),
        points=trial.points,
        rate=trial.rate,
        first_frame=3,
        replaced=replaced,
        added=added,
        parameters={},
    )
    want = labels + [f"{label}_measured" for label in replaced] + list(added)

    b = ezc3d.c3d(str(out))
    point = b["parameters"]["POINT"]
    assert point["LABELS"]["value"] == want[:255]
    assert point["LABELS2"]["value"] == want[255:]
    assert point["USED"]["value"][0] == len(want) == b["data"]["points"].shape[1]
    reader, points, _ = read_with_c3d_package(out)
    assert [s.strip() for s in reader.get("POINT:LABELS").string_array] == want[:255]
    assert [s.strip() for s in reader.get("POINT:LABELS2").string_array] == want[255:]
    assert points.shape[1] == len(want)
    again = read_c3d(out)
    assert list(again.labels) == want
    for label, xyz in {**replaced, **added}.items():
        np.testing.assert_array_equal(again.points[:, want.index(label)], expected(xyz, 1.0))
    for label in replaced:
        np.testing.assert_array_equal(
            again.points[:, want.index(f"{label}_measured")], trial.points[:, labels.index(label)]
        )


def test_export_from_csv_builds_a_c3d(tmp_path):
    """A Vicon CSV export (Subject:Marker labels, 100 Hz, mm): a C3D from scratch."""
    trial, replaced, added, out = export(
        CSV, tmp_path, ("boite:gauche_ext", "Daphnee:T1"), ("boite:droite_int", "boite:droite_ext")
    )
    b = ezc3d.c3d(str(out))
    labels = list(trial.labels) + [f"{label}_measured" for label in replaced] + list(added)
    assert ezc3d_labels(b) == labels
    assert b["parameters"]["POINT"]["UNITS"]["value"] == ["mm"]
    assert b["parameters"]["POINT"]["RATE"]["value"][0] == trial.rate
    assert b["header"]["points"]["first_frame"] == trial.first_frame - 1  # ezc3d counts from 0
    assert b["parameters"]["TCPE"]["SEGMENTS"]["value"] == ["thigh", "shank"]

    reader, points, _ = read_with_c3d_package(out)
    assert c3d_package_labels(reader) == labels
    assert reader.first_frame == trial.first_frame
    again = read_c3d(out)
    assert again.labels == tuple(labels) and again.first_frame == trial.first_frame
    n = len(trial.labels)
    for i, label in enumerate(trial.labels):
        want = (
            expected(replaced[label], 1.0)
            if label in replaced
            else expected(trial.points[:, i], 1.0)
        )
        np.testing.assert_array_equal(again.points[:, i], want)
        gap = np.isnan(want).any(axis=-1)
        np.testing.assert_array_equal(points[:, i, 3] < 0, gap)  # gaps: residual -1
    for k, label in enumerate(replaced):
        np.testing.assert_array_equal(
            again.points[:, n + k], expected(trial.points[:, trial.labels.index(label)], 1.0)
        )
    np.testing.assert_array_equal(again.points[:, -1], expected(*added.values(), 1.0))


def test_export_settings_as_c3d_parameters(tmp_path):
    """Each kind of value, read back by both readers; a long text is cut, not refused."""
    selection = "thigh=" + ",".join(f"Subject:LF{i:02d}" for i in range(1, 31))  # 389 chars
    parameters = {**SETTINGS, "selection": selection, "n_frames": 100_000, "static": None}
    _, _, _, out = export(
        VICON, tmp_path, ("LFHD", "RFHD"), ("LASI", "RASI"), parameters=parameters
    )
    tcpe = ezc3d.c3d(str(out))["parameters"]["TCPE"]
    assert tcpe["POSE_METHOD"]["type"] == -1 and tcpe["POSE_METHOD"]["value"] == ["combined"]
    assert tcpe["MIN_GROUP"]["type"] == 2 and tcpe["MIN_GROUP"]["value"].tolist() == [2]
    assert tcpe["THRESHOLD_DEG"]["type"] == 4 and tcpe["THRESHOLD_DEG"]["value"].tolist() == [2.5]
    assert tcpe["REFERENCE"]["value"] == [""]
    assert tcpe["SEGMENTS"]["value"] == ["thigh", "shank"]
    assert tcpe["AXIS"]["value"].tolist() == [0.0, 0.0, 1.0]
    assert tcpe["BOOTSTRAP"]["value"].tolist() == [1]
    assert tcpe["N_FRAMES"]["type"] == 4 and tcpe["N_FRAMES"]["value"].tolist() == [100_000.0]
    assert "".join(tcpe["SELECTION"]["value"]) == selection
    assert "STATIC" not in tcpe
    reader, _, _ = read_with_c3d_package(out)
    group = reader.get("TCPE")
    assert "".join(group.get("SELECTION").string_array).rstrip() == selection
    assert group.get("THRESHOLD_DEG").float_value == 2.5
    assert [s.strip() for s in group.get("SEGMENTS").string_array] == ["thigh", "shank"]


def test_export_writes_each_file_from_a_fresh_object(tmp_path):
    """ezc3d's write extends POINT:LABELS in place: two exports in a row must not differ."""
    _, _, _, first = export(VICON, tmp_path, ("LFHD", "RFHD"), ("LASI", "RASI"), name="1.c3d")
    _, _, _, second = export(VICON, tmp_path, ("LFHD", "RFHD"), ("LASI", "RASI"), name="2.c3d")
    assert first.read_bytes() == second.read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["1.c3d", "2.c3d"]  # no temporaries


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"replaced": {"NOPE": np.zeros((10, 3))}}, "replaced markers among the trial's labels"),
        ({"added": {"LASI": np.zeros((10, 3))}}, "'LASI' already in the file"),
        ({"added": {"LFHD_measured": np.zeros((10, 3))}}, "'LFHD_measured' already in the file"),
        ({"added": {"LM": np.zeros((9, 3))}}, r"as \(10, 3\), found \(9, 3\)"),
        ({"added": {"LM": np.full((10, 3), np.inf)}}, "finite coordinates or NaN"),
        ({"first_frame": 1}, "the file holds 10 frames from frame 16"),
        (
            {"labels_renamed": True, "replaced": {}},
            "expected the trial's markers among the file's points",
        ),
        ({"parameters": {"min-group": 2}}, "TCPE:min-group: expected a parameter name"),
        ({"parameters": {"reconstructed": "x"}}, "TCPE:RECONSTRUCTED: expected each parameter"),
        ({"parameters": {"settings": {"a": 1}}}, "TCPE:SETTINGS: expected a str, int, float"),
        ({"parameters": {"many": list(range(256))}}, "at most 255 entries"),
    ],
)
def test_export_refusals_leave_the_earlier_file(change, match, tmp_path):
    trial = read_trial_quietly(VICON)
    out = tmp_path / "out.tcpe.c3d"
    out.write_bytes(b"earlier")
    labels = list(trial.labels)
    if change.pop("labels_renamed", False):
        labels[0] = "Someone:LFHD"
    arguments = {
        "source": VICON,
        "labels": labels,
        "points": trial.points,
        "rate": trial.rate,
        "first_frame": trial.first_frame,
        "parameters": {},
        "replaced": {"LFHD": trial.points[:, 0]},
        "added": {},
    }
    arguments.update(change)
    with pytest.raises(OutputError, match=match):
        write_c3d_export(out, **arguments)
    assert out.read_bytes() == b"earlier"
    assert [p.name for p in tmp_path.iterdir()] == ["out.tcpe.c3d"]


# --- TRC, read back by OpenSim -------------------------------------------------------------


def gait_points():
    """Real marker coordinates (the Vicon static, mm) with gaps, among them the last marker's:
    the field OpenSim's reader refuses when it is left empty."""
    trial = read_trial_quietly(VICON)
    points = trial.points[:, :20].copy()
    points[2, 3] = np.nan
    points[[0, 4, 5], -1] = np.nan
    points[7, 5, 2] = np.nan  # one coordinate missing: the whole marker is a gap
    labels = [f"Ann:{label}" for label in trial.labels[:20]]
    return trial, labels, points


def test_trc_read_back_by_opensim(tmp_path):
    trial, labels, points = gait_points()
    path = tmp_path / "FunctionalStatic.tcpe.trc"
    write_trc(path, labels=labels, points=points, rate=trial.rate, first_frame=trial.first_frame)
    got_labels, times, values, metadata = trc_table(path)
    assert got_labels == labels  # the Subject: prefix kept
    np.testing.assert_array_equal(times, trial.times)  # written exactly
    gap = np.isnan(points).any(axis=-1)
    np.testing.assert_array_equal(np.isnan(values).all(axis=-1), gap)
    np.testing.assert_array_equal(np.isnan(values).any(axis=-1), gap)
    np.testing.assert_allclose(values[~gap], points[~gap], rtol=0, atol=1e-6)
    assert metadata["DataRate"] == metadata["CameraRate"] == metadata["OrigDataRate"] == "120"
    assert metadata["OrigDataStartFrame"] == str(trial.first_frame) == "16"
    assert metadata["NumFrames"] == metadata["OrigNumFrames"] == str(trial.n_frames)
    assert metadata["NumMarkers"] == "20" and metadata["Units"] == "mm"
    assert metadata["header"] == "PathFileType\t4\t(X/Y/Z)\tFunctionalStatic.tcpe.trc"


def test_trc_in_metres_keeps_1e_6_mm(tmp_path):
    trial, labels, points = gait_points()
    path = tmp_path / "m.trc"
    write_trc(path, labels=labels, points=points, rate=trial.rate, first_frame=0, units="m")
    _, _, values, metadata = trc_table(path)
    assert metadata["Units"] == "m" and metadata["OrigDataStartFrame"] == "0"
    gap = np.isnan(points).any(axis=-1)
    np.testing.assert_allclose(values[~gap] * 1000.0, points[~gap], rtol=0, atol=1e-6)


def test_trc_layout(tmp_path):
    """What OpenSim's reader needs, line by line: tabs, Frame# from the first frame, NaN gaps,
    a blank line before the data and none after."""
    points = np.array(
        [[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]], [[7.0, 8.0, 9.0], [np.nan, np.nan, np.nan]]]
    )
    path = tmp_path / "t.trc"
    write_trc(path, labels=["A", "B"], points=points, rate=50.0, first_frame=11)
    assert path.read_text().split("\n") == [
        "PathFileType\t4\t(X/Y/Z)\tt.trc",
        (
            "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate"
            "\tOrigDataStartFrame\tOrigNumFrames"
        ),
        "50\t50\t2\t2\tmm\t50\t11\t2",
        "Frame#\tTime\tA\t\t\tB\t\t",
        "\t\tX1\tY1\tZ1\tX2\tY2\tZ2",
        "",
        "11\t0.0\t1.000000\t2.000000\t3.000000\t4.000000\t5.000000\t6.000000",
        "12\t0.02\t7.000000\t8.000000\t9.000000\tNaN\tNaN\tNaN",
        "",
    ]


@pytest.mark.parametrize(
    ("labels", "points", "units", "match"),
    [
        (["A", "A"], np.zeros((2, 2, 3)), "mm", "unique marker labels, found 'A' twice"),
        (["A", " "], np.zeros((2, 2, 3)), "mm", "non-empty marker labels"),
        (["A", "B\tC"], np.zeros((2, 2, 3)), "mm", "without tabs or line breaks"),
        (["A"], np.full((2, 1, 3), np.inf), "mm", "found inf"),
        (["A"], np.zeros((0, 1, 3)), "mm", "at least one frame"),
        (["A", "B"], np.zeros((2, 1, 3)), "mm", r"expected points \(n_frames, 2, 3\)"),
        (["A"], np.zeros((2, 1, 3)), "in", "units 'mm', 'cm' or 'm'"),
    ],
)
def test_trc_refusals(labels, points, units, match, tmp_path):
    with pytest.raises(OutputError, match=match):
        write_trc(
            tmp_path / "t.trc", labels=labels, points=points, rate=100.0, first_frame=1, units=units
        )
    assert list(tmp_path.iterdir()) == []
