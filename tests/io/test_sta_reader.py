"""The STA data-sharing format's reader (tcpe_cli.io.sta), on files the tests write in the
published layout (tests/_sta.py): MAT and XML alike, the row-major gRa, bone points and
landmarks posed per frame, the rate, the trial chosen by key, malformed files."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.io
from _sta import LEG_LANDMARKS, rotation_z, synthetic_leg, write_sta_mat, write_sta_xml

from tcpe_cli.errors import InputFileError, InputFileWarning, SettingsError
from tcpe_cli.io.sta import (
    BONE_POINTS,
    read_sta,
    read_sta_layout,
    read_sta_trial,
    sta_rate,
)

WRITERS = {"mat": write_sta_mat, "xml": write_sta_xml}
INFO = {"sampling_frequency": "120 Hz", "Reference_data_source": "bone pins"}


def quiet(function, *args, **kwargs):
    """Call a reader with its InputFileWarnings recorded, not raised (pytest makes them errors)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", InputFileWarning)
        result = function(*args, **kwargs)
    return result, [str(w.message) for w in caught]


def two_subjects(n_frames=12):
    return {
        "subj01": {"info": {"sex": "F"}, "trial01": synthetic_leg(n_frames, seed=1)},
        "subj02": {
            "info": {"sex": "M"},
            "trial01": synthetic_leg(n_frames, seed=2, knee_max_deg=40.0),
            "trial02": synthetic_leg(n_frames + 3, seed=3, side="L"),
        },
    }


def pose_trial(R, t, mrk=None, als=None):
    """A trial of one segment 'R_thigh' with the given (N, 3, 3) R and (N, 3) t."""
    seg = {"gRa": np.asarray(R).reshape(-1, 9), "gta": np.asarray(t, dtype=float)}
    if mrk is not None:
        seg["mrk"] = mrk
    if als is not None:
        seg["ALs"] = als
    return {"subj01": {"trial01": {"R_thigh": seg}}}


# ------------------------------------------------------------------------- the published layout


def test_mat_and_xml_give_equal_trials_bit_for_bit(tmp_path):
    subjects = two_subjects()
    mat, _ = quiet(read_sta, write_sta_mat(tmp_path / "leg.mat", subjects, INFO))
    xml, _ = quiet(read_sta, write_sta_xml(tmp_path / "leg.xml", subjects, INFO))
    assert [t.key for t in mat] == ["subj01.trial01", "subj02.trial01", "subj02.trial02"]
    assert [t.key for t in xml] == [t.key for t in mat]
    for a, b in zip(mat, xml, strict=True):
        assert a.trial.labels == b.trial.labels
        assert a.trial.rate == b.trial.rate == 120.0
        assert a.trial.warnings == b.trial.warnings
        assert a.segments == b.segments
        np.testing.assert_array_equal(a.trial.points, b.trial.points)  # NaN == NaN here
        assert a.trial.points.tobytes() == b.trial.points.tobytes()


@pytest.mark.parametrize("form", ["mat", "xml"])
def test_a_file_is_parsed_once_for_its_trials_and_again_when_it_changes(
    form, tmp_path, monkeypatch
):
    """A batch lists a file's trials, then reads each: one parse, not one a trial."""
    from tcpe_cli.io import sta

    loads = []
    load = getattr(sta, f"_load_{form}")
    monkeypatch.setattr(sta, f"_load_{form}", lambda path: loads.append(path) or load(path))
    path = WRITERS[form](tmp_path / f"legs.{form}", two_subjects(), INFO)
    keys = read_sta_layout(path).keys
    trials = [quiet(read_sta_trial, path, key)[0] for key in keys]
    assert len(loads) == 1 and [t.key for t in trials] == list(keys)
    WRITERS[form](path, {"subj01": {"trial01": synthetic_leg(20, seed=4)}}, INFO)
    assert read_sta_layout(path).keys == ("subj01.trial01",)  # the file changed: read again
    assert len(loads) == 2


def test_labels_are_markers_then_landmarks_then_bone_points_by_segment(tmp_path):
    path = write_sta_mat(tmp_path / "leg.mat", {"subj01": {"trial01": synthetic_leg(4)}}, INFO)
    (sta,), _ = quiet(read_sta, path)
    pelvis, thigh, shank = sta.segments
    assert [s.name for s in sta.segments] == ["pelvis", "R_thigh", "R_shank"]
    assert pelvis.markers == ()  # a pose and landmarks, no markers
    assert pelvis.landmarks == ("pelvis.RASIS", "pelvis.LASIS", "pelvis.RPSIS", "pelvis.LPSIS")
    assert thigh.markers == tuple(f"R_thigh.M{k:02d}" for k in range(1, 7))
    assert thigh.landmarks == tuple(f"R_thigh.{a}" for a in LEG_LANDMARKS["thigh"])
    assert shank.bone == ("R_shank.bone_o", "R_shank.bone_x", "R_shank.bone_y", "R_shank.bone_z")
    expected = [lab for s in sta.segments for lab in (*s.markers, *s.landmarks, *s.bone)]
    assert sta.trial.labels == tuple(expected)
    assert sta.trial.first_frame == 1 and sta.trial.source == path and sta.trial.units == "mm"
    assert sta.trial.n_frames == 4


def test_a_struct_of_record_arrays_reads_as_nested_dicts_do(tmp_path):
    """MATLAB writes every struct as a 1 x 1 struct array: savemat of record arrays does too."""
    leg = synthetic_leg(5)

    def record(node):
        if not isinstance(node, dict):
            return np.asarray(node, dtype=float)
        rec = np.empty((1, 1), dtype=[(k, object) for k in node])
        for k, v in node.items():
            rec[0, 0][k] = record(v)
        return rec

    scipy.io.savemat(
        tmp_path / "leg.mat", {"leg": {"info": INFO, "subj01": record({"trial01": leg})}}
    )
    (tmp_path / "dicts").mkdir()
    dicts = write_sta_mat(tmp_path / "dicts" / "leg.mat", {"subj01": {"trial01": leg}}, INFO)
    (a,), _ = quiet(read_sta, tmp_path / "leg.mat")
    (b,), _ = quiet(read_sta, dicts)
    assert a.trial.labels == b.trial.labels
    np.testing.assert_array_equal(a.trial.points, b.trial.points)


def test_the_published_xml_root_and_matlab_literals(tmp_path):
    """As in the published dataSample_*.xml: a <data> root, <info> after the subjects, rows
    apart by ';', an AL a column, 'none' for no warning."""
    n = 2
    R = np.eye(3).ravel()
    text = f"""<?xml version="1.0" encoding="utf-8"?>
<data>
   <subj01>
      <info><sex>M</sex></info>
      <trial01>
         <L_thigh>
            <ALs><LE>[4.5;5.25;-67.5]</LE></ALs>
            <warning>none</warning>
            <gRa>[{" ".join(map(str, R))};{" ".join(map(str, R))}]</gRa>
            <gta>[1 2 3;4 5 6]</gta>
            <mrk><M01>[10 0 0;NaN NaN NaN]</M01></mrk>
         </L_thigh>
      </trial01>
   </subj01>
   <info><sampling_frequency>60 Hz downsample to 30Hz</sampling_frequency></info>
</data>"""
    path = tmp_path / "dataSample_lab_kneeFlex.xml"
    path.write_text(text)
    (sta,), notes = quiet(read_sta, path)
    assert sta.trial.n_frames == n and sta.segments[0].warning is None
    assert sta.trial.labels[:2] == ("L_thigh.M01", "L_thigh.LE")
    np.testing.assert_array_equal(sta.trial.points[:, 0], [[11, 2, 3], [np.nan] * 3])
    np.testing.assert_array_equal(sta.trial.points[:, 1], [[5.5, 7.25, -64.5], [8.5, 10.25, -61.5]])
    assert sta.trial.rate == 60.0
    assert "'60 Hz downsample to 30Hz'" in sta.trial.warnings[0] and "30Hz" in notes[0]


def test_the_files_own_warning_is_kept(tmp_path):
    leg = synthetic_leg(3)
    leg["R_shank"]["warning"] = "M03 lost in frames 40-52"
    path = write_sta_xml(tmp_path / "w.xml", {"subj01": {"trial01": leg}}, INFO)
    (sta,), _ = quiet(read_sta, path)
    assert [s.warning for s in sta.segments] == [None, None, "M03 lost in frames 40-52"]


# ------------------------------------------------------------------------------ the bone's pose


@pytest.mark.parametrize("form", WRITERS)
def test_gra_is_row_major_a_90_deg_turn_about_z_takes_x_to_y(tmp_path, form):
    Rz = np.array([[[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]])  # 90 deg about z
    np.testing.assert_allclose(Rz, rotation_z(np.array([90.0])), atol=1e-15)
    subjects = pose_trial(Rz, [[0.0, 0, 0]], mrk={"M01": [[1.0, 0, 0]]})
    gRa = subjects["subj01"]["trial01"]["R_thigh"]["gRa"]
    assert gRa.tolist() == [[0.0, -1, 0, 1, 0, 0, 0, 0, 1]]  # stored row by row
    sta = read_sta_trial(WRITERS[form](tmp_path / f"z.{form}", subjects), rate=100.0)
    np.testing.assert_allclose(sta.trial.points[0, 0], [0.0, 1.0, 0.0], atol=1e-15)
    # a column-major (Fortran-order) reading would take (1, 0, 0) to (0, -1, 0) instead
    column_major = gRa[0].reshape(3, 3, order="F") @ [1.0, 0, 0]
    assert not np.allclose(sta.trial.points[0, 0], column_major)
    np.testing.assert_allclose(column_major, [0.0, -1.0, 0.0], atol=1e-15)


def test_landmarks_and_bone_points_are_r_local_plus_t_in_every_frame(tmp_path, rng):
    n = 6
    leg = synthetic_leg(n, skin_motion=8.0)
    (sta,), _ = quiet(
        read_sta, write_sta_mat(tmp_path / "leg.mat", {"subj01": {"trial01": leg}}, INFO)
    )
    points = dict(zip(sta.trial.labels, np.swapaxes(sta.trial.points, 0, 1), strict=True))
    for name, fields in leg.items():
        R = fields["gRa"].reshape(n, 3, 3)
        t = fields["gta"]
        for k in range(n):  # one frame at a time, as written in the format's paper
            for al, local in fields["ALs"].items():
                np.testing.assert_allclose(
                    points[f"{name}.{al}"][k], R[k] @ local + t[k], atol=1e-9
                )
            for bone, local in BONE_POINTS.items():
                np.testing.assert_allclose(
                    points[f"{name}.{bone}"][k], R[k] @ local + t[k], atol=1e-9
                )
            for m, local in fields.get("mrk", {}).items():
                np.testing.assert_allclose(
                    points[f"{name}.{m}"][k], R[k] @ local[k] + t[k], atol=1e-9
                )
    # the synthetic knee: one joint centre, the thigh's and the shank's
    np.testing.assert_allclose(points["R_thigh.KJC"], points["R_shank.KJC"], atol=1e-9)


def test_a_missing_pose_makes_every_point_of_that_frame_nan(tmp_path):
    leg = synthetic_leg(5)
    leg["R_thigh"]["gRa"][1, 4] = np.nan  # one element of frame 2's R
    leg["R_thigh"]["gta"][3] = np.nan  # frame 4's origin
    leg["R_thigh"]["mrk"]["M02"][0] = np.nan  # a marker missing in frame 1
    (sta,), _ = quiet(
        read_sta, write_sta_xml(tmp_path / "nan.xml", {"subj01": {"trial01": leg}}, INFO)
    )
    thigh = sta.segments[1]
    columns = [
        sta.trial.labels.index(lab) for lab in (*thigh.markers, *thigh.landmarks, *thigh.bone)
    ]
    missing = sta.trial.missing[:, columns]
    assert missing[[1, 3]].all()  # the whole frame, every point, not only the NaN element's row
    assert not missing[[2, 4]].any()
    assert missing[0].tolist() == [
        lab == "R_thigh.M02" for lab in (*thigh.markers, *thigh.landmarks, *thigh.bone)
    ]
    assert not sta.trial.missing[:, [sta.trial.labels.index("R_shank.bone_o")]].any()


# --------------------------------------------------------------------------------------- rate


def test_sta_rate_reads_the_first_number():
    assert sta_rate("120 Hz") == 120.0
    assert sta_rate("240") == 240.0
    assert sta_rate("60 Hz downsample to 30Hz") == 60.0
    assert sta_rate("sampled at 1 kHz") == 1000.0
    assert sta_rate(np.array(100.0)) == 100.0
    assert sta_rate("n/a") is None and sta_rate("") is None and sta_rate("-5 Hz") is None


@pytest.mark.parametrize("form", WRITERS)
def test_the_free_text_rate_is_warned_quoting_the_text(tmp_path, form):
    path = WRITERS[form](tmp_path / f"r.{form}", {"subj01": {"trial01": synthetic_leg(3)}}, INFO)
    with pytest.warns(InputFileWarning, match=r"rate 120 Hz read from the free text"):
        sta = read_sta_trial(path)
    assert sta.trial.rate == 120.0
    assert sta.trial.warnings == (
        (
            "rate 120 Hz read from the free text of info.sampling_frequency, '120 Hz': give the "
            "rate (--rate, or rate= in Python) if that is not the trial's"
        ),
    )


def test_the_subjects_info_gives_the_rate_when_the_top_one_does_not(tmp_path):
    subjects = {"subj01": {"info": {"sampling_frequency": "240"}, "trial01": synthetic_leg(3)}}
    path = write_sta_mat(tmp_path / "s.mat", subjects, {"Contact_person": "someone"})
    sta, notes = quiet(read_sta_trial, path)
    assert sta.trial.rate == 240.0 and "subj01.info.sampling_frequency, '240'" in notes[0]


def test_without_a_rate_the_error_asks_for_rate(tmp_path):
    path = write_sta_mat(tmp_path / "n.mat", {"subj01": {"trial01": synthetic_leg(3)}}, {"x": "y"})
    with pytest.raises(InputFileError, match=r"no rate: .*give it with --rate") as error:
        read_sta(path)
    assert error.value.path == path
    path = write_sta_mat(
        tmp_path / "t.mat",
        {"subj01": {"trial01": synthetic_leg(3)}},
        {"sampling_frequency": "unknown"},
    )
    with pytest.raises(
        InputFileError, match=r"info.sampling_frequency holds no positive number, 'unknown'"
    ):
        read_sta(path)


def test_the_rate_given_wins_without_a_warning(tmp_path):
    path = write_sta_mat(tmp_path / "g.mat", {"subj01": {"trial01": synthetic_leg(3)}}, INFO)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sta = read_sta_trial(path, rate=30.0)
    assert sta.trial.rate == 30.0 and sta.trial.warnings == ()
    with pytest.raises(SettingsError, match=r"rate=-1: must be a positive frame rate") as error:
        read_sta(path, rate=-1)
    assert error.value.render("cli").startswith("--rate -1: ")


# ---------------------------------------------------------------------------- trials by key


@pytest.mark.parametrize("form", WRITERS)
def test_read_sta_trial_picks_the_trial_by_its_key(tmp_path, form):
    subjects = two_subjects()
    path = WRITERS[form](tmp_path / f"two.{form}", subjects, INFO)
    everything, _ = quiet(read_sta, path)
    for expected in everything:
        sta, _ = quiet(read_sta_trial, path, expected.key)
        assert (sta.subject, sta.name) == tuple(expected.key.split("."))
        np.testing.assert_array_equal(sta.trial.points, expected.trial.points)
    picked, _ = quiet(read_sta_trial, path, "subj02.trial02")
    assert [s.name for s in picked.segments] == ["pelvis", "L_thigh", "L_shank"]
    assert picked.trial.n_frames == 15
    first, _ = quiet(read_sta_trial, path)
    assert first.key == "subj01.trial01"
    # the second subject's first trial flexes its knee to 40 deg, not 60: a different trial
    assert not np.allclose(
        quiet(read_sta_trial, path, "subj02.trial01")[0].trial.points, first.trial.points
    )


def test_an_unknown_key_is_refused_naming_the_trials(tmp_path):
    path = write_sta_mat(tmp_path / "two.mat", two_subjects(), INFO)
    message = (
        "no trial 'subj03.trial01': the file holds subj01.trial01, subj02.trial01, subj02.trial02"
    )
    with pytest.raises(InputFileError, match=message):
        read_sta_trial(path, "subj03.trial01", rate=100.0)


def test_the_layout_needs_no_rate(tmp_path):
    leg = synthetic_leg(7)
    del leg["R_shank"]["gRa"], leg["R_shank"]["gta"]
    path = write_sta_xml(tmp_path / "lay.xml", {"subj01": {"info": {"sex": "F"}, "trial01": leg}})
    layout = read_sta_layout(path)
    assert layout.form == "XML" and layout.struct == "data" and layout.rate_text is None
    assert layout.keys == ("subj01.trial01",) and layout.subject_info == {"subj01": {"sex": "F"}}
    (trial,) = layout.trials
    assert trial.n_frames == 7
    assert [(s.name, s.has_pose) for s in trial.segments] == [
        ("pelvis", True),
        ("R_thigh", True),
        ("R_shank", False),
    ]
    assert trial.segments[2].markers == ("M01", "M02", "M03", "M04")


def test_a_segment_without_a_pose_is_skipped_with_a_warning(tmp_path):
    leg = synthetic_leg(4)
    del leg["R_shank"]["gRa"], leg["R_shank"]["gta"]
    path = write_sta_mat(tmp_path / "skip.mat", {"subj01": {"trial01": leg}}, INFO)
    with pytest.warns(InputFileWarning, match="subj01.trial01.R_shank has no pose"):
        sta = read_sta_trial(path, rate=50.0)
    assert [s.name for s in sta.segments] == ["pelvis", "R_thigh"]
    assert not any(lab.startswith("R_shank") for lab in sta.trial.labels)


def test_a_marker_named_as_a_landmark_is_renamed_with_a_warning(tmp_path):
    leg = synthetic_leg(3)
    leg["R_thigh"]["mrk"]["LE"] = leg["R_thigh"]["mrk"].pop("M01")
    path = write_sta_mat(tmp_path / "le.mat", {"subj01": {"trial01": leg}}, INFO)
    with pytest.warns(InputFileWarning, match="repeated labels renamed: R_thigh.LE_2"):
        sta = read_sta_trial(path, rate=50.0)
    assert "R_thigh.LE" in sta.segments[1].markers and "R_thigh.LE_2" in sta.segments[1].landmarks


# --------------------------------------------------------------------------- malformed files


def malformed(tmp_path, form, subjects, info=INFO):
    path = WRITERS[form](tmp_path / f"bad.{form}", subjects, info)
    with pytest.raises(InputFileError) as error:
        read_sta(path, rate=100.0)
    message = str(error.value)
    assert "\n" not in message and error.value.path == path
    return message


def leg_with(change):
    leg = synthetic_leg(4)
    change(leg)
    return {"subj01": {"trial01": leg}}


def _shorter_shank(leg):
    shank = leg["R_shank"]
    shank["gRa"], shank["gta"] = shank["gRa"][:3], shank["gta"][:3]
    shank["mrk"] = {m: xyz[:3] for m, xyz in shank["mrk"].items()}


def _no_pose(leg):
    for seg in leg.values():
        del seg["gRa"], seg["gta"]


def _set(segment, field, value):
    def change(leg):
        leg[segment][field] = value(leg[segment][field]) if callable(value) else value

    return change


def _set_in(segment, group, name, value):
    def change(leg):
        leg[segment][group][name] = value

    return change


MALFORMED = {
    "gRa-shape": (
        _set("R_thigh", "gRa", np.zeros((4, 3))),
        (
            "subj01.trial01.R_thigh.gRa: expected N x 9 (a row-major rotation matrix a frame), "
            "found 4 x 3"
        ),
    ),
    "gta-frames": (
        _set("R_thigh", "gta", np.zeros((3, 3))),
        "subj01.trial01.R_thigh.gta: expected 4 x 3 (gRa's frames), found 3 x 3",
    ),
    "gta-missing": (
        lambda leg: leg["R_thigh"].pop("gta"),
        "subj01.trial01.R_thigh: expected gRa and gta, found no gta",
    ),
    "marker-frames": (
        _set_in("R_thigh", "mrk", "M01", np.zeros((5, 3))),
        "subj01.trial01.R_thigh.mrk.M01: expected 4 x 3 (the pose's frames), found 5 x 3",
    ),
    "al-size": (
        _set_in("R_thigh", "ALs", "HJC", np.zeros(2)),
        "subj01.trial01.R_thigh.ALs.HJC: expected 3 coordinates, found 2",
    ),
    "not-rotation": (
        _set("R_thigh", "gRa", lambda gRa: 2 * gRa),
        "subj01.trial01.R_thigh.gRa: expected a rotation matrix in every frame, found frame 1",
    ),
    "text": (
        _set("R_thigh", "gta", "far away"),
        "subj01.trial01.R_thigh.gta: expected numbers, found 'far away'",
    ),
    "lengths": (
        _shorter_shank,
        (
            "subj01.trial01: expected segments of one length, found pelvis 4, R_thigh 4, "
            "R_shank 3 frames"
        ),
    ),
    "no-pose": (_no_pose, "subj01.trial01: expected segments with a pose (gRa, gta), found none"),
}


@pytest.mark.parametrize("form", WRITERS)
@pytest.mark.parametrize("case", MALFORMED)
def test_malformed_segments_are_one_line_errors(tmp_path, form, case):
    change, expected = MALFORMED[case]
    assert expected in malformed(tmp_path, form, leg_with(change))


@pytest.mark.parametrize("form", WRITERS)
def test_a_file_without_subjects_or_trials_is_refused(tmp_path, form):
    message = malformed(tmp_path, form, {"patient1": {"trial01": synthetic_leg(2)}})
    assert (
        "expected the STA data-sharing layout (Cereatti et al. 2017): subjNN structs in" in message
    )
    assert message.endswith(("found info, patient1", "found patient1, info"))
    message = malformed(tmp_path, form, {"subj01": {"walk": synthetic_leg(2)}})
    assert "subj01: expected trialNN structs, found walk" in message


def test_a_mat_file_without_its_struct_is_refused(tmp_path):
    scipy.io.savemat(tmp_path / "leg.mat", {"a": np.zeros(3), "b": np.ones(2)})
    with pytest.raises(
        InputFileError, match=r"expected one struct named after the file, 'leg', found a, b"
    ):
        read_sta(tmp_path / "leg.mat")
    scipy.io.savemat(tmp_path / "solo.mat", {"solo": np.zeros(3)})
    with pytest.raises(
        InputFileError,
        match=r"expected the variable 'solo' to be a struct, found a 3 float64 array",
    ):
        read_sta(tmp_path / "solo.mat")


def test_a_struct_of_another_name_is_read_when_it_is_the_only_one(tmp_path):
    scipy.io.savemat(
        tmp_path / "renamed.mat",
        {"dataSample_X": {"info": INFO, "subj01": {"trial01": synthetic_leg(2)}}},
    )
    (sta,), _ = quiet(read_sta, tmp_path / "renamed.mat")
    assert sta.trial.n_frames == 2


def test_files_that_are_neither_mat_nor_xml_are_refused(tmp_path):
    (tmp_path / "text.mat").write_text("not a MATLAB file at all, only text " * 10)
    with pytest.raises(InputFileError, match=r"text.mat: expected a MATLAB v5 file"):
        read_sta(tmp_path / "text.mat")
    (tmp_path / "broken.xml").write_text("<data><subj01>\n<trial01></subj01>")
    with pytest.raises(
        InputFileError, match=r"broken.xml, line 2: expected XML, found: mismatched tag"
    ) as error:
        read_sta(tmp_path / "broken.xml")
    assert error.value.line == 2
    (tmp_path / "trial.c3d").write_bytes(b"\x02\x50" + bytes(510))
    with pytest.raises(InputFileError, match=r"expected a file ending in .mat or .xml"):
        read_sta(tmp_path / "trial.c3d")
    with pytest.raises(InputFileError, match="no such file"):
        read_sta(tmp_path / "none.mat")


def test_an_hdf5_mat_file_is_told_apart(tmp_path):
    path = tmp_path / "v73.mat"
    header = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Mon Jan  1 00:00:00 2018 HDF5 schema 1.00 ."
    path.write_bytes(header.ljust(116, b" ") + bytes(8) + b"\x00\x02IM" + bytes(400))
    with pytest.raises(
        InputFileError, match=r"MATLAB v7.3 \(HDF5\) file: expected a MATLAB v5 file"
    ):
        read_sta(path)


@pytest.mark.parametrize("form", WRITERS)
def test_an_empty_mrk_is_no_markers_and_als_of_text_is_refused(tmp_path, form):
    leg = synthetic_leg(3)
    leg["pelvis"]["mrk"] = "" if form == "xml" else np.zeros((0, 0))  # <mrk/>, or []
    path = WRITERS[form](tmp_path / f"empty.{form}", {"subj01": {"trial01": leg}}, INFO)
    (sta,), _ = quiet(read_sta, path)
    assert sta.segments[0].markers == ()
    leg["R_thigh"]["ALs"] = "HJC"
    message = malformed(tmp_path, form, {"subj01": {"trial01": leg}})
    assert message.endswith("subj01.trial01.R_thigh.ALs: expected a struct, found text 'HJC'")


def test_a_mat_file_that_is_not_matlab_at_all_is_one_line(tmp_path):
    """A few bytes of text named .mat: scipy's MatReadError, said as the reader's own error."""
    from tcpe_cli.errors import InputFileError
    from tcpe_cli.io.sta import read_sta_layout

    path = tmp_path / "broken.mat"
    path.write_text("hello", encoding="utf-8")
    with pytest.raises(InputFileError, match="expected a MATLAB v5 file") as caught:
        read_sta_layout(path)
    assert "\n" not in str(caught.value)


def test_a_run_of_a_c3d_does_not_import_the_sta_reader():
    """Telling an STA file apart takes its suffixes (io.common), not its reader: a run or a
    batch of C3D files never loads tcpe_cli.io.sta (10 ms of every start)."""
    import subprocess
    import sys

    code = (
        "import sys, tcpe_cli.batching.runner, tcpe_cli.batching.work, tcpe_cli.cli.run; "
        "print('tcpe_cli.io.sta' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"
