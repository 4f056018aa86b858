"""The gait STA test bed (``tcpe simulate --gait``): deterministic, pins rigid on the bone,
rigid clusters exact for every method, the written files analysed unchanged, and the artefact's
magnitudes within the ranges the simulator cites."""

import json
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

import tcpe_cli
from tcpe_cli.cli.app import app
from tcpe_cli.engine.lsq import rigid_body
from tcpe_cli.simulate_gait import (
    CITED_RANGES,
    HIP_FLEXION_EVENTS,
    KNEE_FLEXION_EVENTS,
    LANDMARKS,
    SEGMENTS,
    ArtefactModel,
    artefact_in_bone_frame,
    artefact_magnitudes,
    gait_angles,
    simulate_gait_set,
)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gait")
    result = CliRunner().invoke(app, ["simulate", "--gait", str(folder)])
    assert result.exit_code == 0, result.output
    return folder


def test_same_seed_same_bytes_other_seed_other_bytes(written, tmp_path):
    again = CliRunner().invoke(app, ["simulate", "--gait", str(tmp_path / "a")])
    other = CliRunner().invoke(app, ["simulate", "--gait", "--seed", "7", str(tmp_path / "b")])
    assert again.exit_code == 0 and other.exit_code == 0, again.output + other.output
    files = sorted(p.relative_to(written) for p in written.rglob("*") if p.is_file())
    assert len(files) == 3 * 4 + 1
    for f in files:
        assert (tmp_path / "a" / f).read_bytes() == (written / f).read_bytes(), f
    assert (tmp_path / "b" / "subj01" / "walk01.c3d").read_bytes() != (
        written / "subj01" / "walk01.c3d"
    ).read_bytes()


def test_four_marker_clusters_in_the_default_set(written):
    manifest = json.loads((written / "gait-set.json").read_text())
    sizes = [n for s in manifest["subjects"].values() for n in s["clusters"].values()]
    assert min(sizes) == 4 and max(sizes) <= 12
    for segment in SEGMENTS:
        assert 4 in [s["clusters"][segment] for s in manifest["subjects"].values()]


def test_gait_curves_pass_through_the_cited_key_events():
    for events, name in (
        (HIP_FLEXION_EVENTS, "hip_flexion"),
        (KNEE_FLEXION_EVENTS, "knee_flexion"),
    ):
        phase = np.array([e[0] for e in events]) / 100.0
        assert np.abs(gait_angles(phase)[name] - [e[1] for e in events]).max() < 1.0
        assert np.allclose(gait_angles(phase + 1.0)[name], gait_angles(phase)[name])


def test_pins_are_exactly_rigid_on_the_bone():
    gait = simulate_gait_set(n_subjects=2, n_trials=1, duration_s=1.0)
    for subject in gait.subjects:
        for item in gait.trials[subject.name]:
            for segment in SEGMENTS:
                _, pins = subject.labels(segment)
                x = item.trial.points[:, [item.trial.labels.index(p) for p in pins]]
                local = subject.segments[segment].pins
                R, t = item.poses[segment]
                assert np.abs(x - (t[:, None] + np.einsum("fij,nj->fni", R, local))).max() < 1e-9
                assert np.abs(rigid_body(x - t[:, None], local)["R"] - R).max() < 1e-12


def _settings(subject):
    segments = {}
    for segment in SEGMENTS:
        markers, pins = subject.labels(segment)
        segments[segment] = {
            "markers": markers,
            "landmarks": list(LANDMARKS[segment]),
            "reference": pins,
        }
    return segments


def test_without_the_artefact_every_method_is_exact():
    gait = simulate_gait_set(n_trials=1, duration_s=1.5, model=ArtefactModel(scale=0, noise_mm=0))
    for subject in gait.subjects:
        static, walk = gait.trials[subject.name]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # a nearly planar cluster's HD note
            result = tcpe_cli.analyse(walk.trial, segments=_settings(subject), static=static.trial)
        report = result.report.to_dict()
        for segment in SEGMENTS:
            seg = report["segments"][segment]
            errors = seg["poses"]["errors_3d"]
            assert set(errors) >= {"all", "combined", "E", "dphi", "HD", "RB"}
            for method, e in errors.items():
                assert e["angle_max_deg"] < 1e-9, (subject.name, segment, method, e)
            for method, row in seg["methods"].items():
                assert row["rmse"] < 1e-9, (method, row)


def test_batch_of_a_subject_with_its_toml_and_static(written, tmp_path):
    subject = written / "subj02"  # its shank is a 4-marker cluster
    result = CliRunner().invoke(
        app,
        [
            "batch",
            str(subject),
            "--segments",
            str(subject / "segments.toml"),
            "--static",
            str(subject / "static.c3d"),
            "--out",
            str(tmp_path),
            "--jobs",
            "1",
        ],
    )
    assert result.exit_code == 0, result.output
    for walk in ("walk01", "walk02"):
        report = json.loads((tmp_path / f"{walk}.tcpe-report.json").read_text())
        for segment in SEGMENTS:
            seg = report["segments"][segment]
            assert seg["methods"]["RB"]["rmse"] > 0.1  # Table 1 against the pins
            assert seg["poses"]["errors_3d"]["RB"]["angle_rms_deg"] > 0.1
        assert "knee" in report["joints"]


def test_run_of_a_walk_with_the_toml_and_static(written, tmp_path):
    subject = written / "subj01"
    result = CliRunner().invoke(
        app,
        [
            "run",
            str(subject / "walk01.c3d"),
            "--segments",
            str(subject / "segments.toml"),
            "--static",
            str(subject / "static.c3d"),
            "--out",
            str(tmp_path),
            "--no-plots",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "joint knee (ZXY" in result.output


def test_artefact_magnitudes_within_the_cited_ranges():
    m = artefact_magnitudes(simulate_gait_set())
    for key, (low, high, source) in CITED_RANGES.items():
        segment, _, name = key.rpartition(".")
        value = m[segment or "pooled"][name] if segment else m["pooled"].get(name)
        if value is None:  # a per-segment measure given without a segment: every segment
            for segment in SEGMENTS:
                assert low <= m[segment][name] <= high, (segment, name, m[segment][name], source)
        else:
            assert low <= value <= high, (key, value, source)
    assert m["R_thigh"]["rms_mm"] > 1.5 * m["R_shank"]["rms_mm"]  # thigh larger than shank
    assert m["R_thigh"]["proximal_rms_mm"] > m["R_thigh"]["distal_rms_mm"]
    for segment in SEGMENTS:
        assert m[segment]["low_share"] > 0.9  # low-pass: the movement's own frequencies


def test_the_artefact_is_linear_in_the_hip_and_knee_angles():
    """As Bonci et al. (2014) and Andersen et al. (2012) model it: each skin marker's
    displacement over the bone (in the bone's frame) is, but for the heel-strike wobble and
    the noise, a linear function of hip flexion, hip adduction and knee flexion; no one angle
    alone explains it."""
    gait = simulate_gait_set(n_subjects=1, n_trials=1)
    static, walk = gait.trials[gait.subjects[0].name][:2]
    joints = ("hip_flexion", "hip_adduction", "knee_flexion")
    for prefix in ("THIGH", "SHANK"):
        labels = walk.trial.labels
        markers = [x for x in labels if x.startswith(prefix) and "_PIN" not in x]
        pins = [x for x in labels if x.startswith(prefix + "_PIN")]
        d = artefact_in_bone_frame(walk.trial, static.trial, markers, pins)
        d = d.reshape(len(d), -1)

        unexplained = 1 - explained(d, walk.angles, joints)
        assert unexplained < 0.02, prefix
        for name in joints:  # each single angle leaves at least five times as much
            assert 1 - explained(d, walk.angles, (name,)) > 5 * unexplained, (prefix, name)


def explained(d: np.ndarray, angles: dict, names) -> float:
    """R^2 of the least-squares fit of d (n_frames, k) by a constant and the named angles."""
    A = np.column_stack([np.ones(len(d))] + [angles[k] for k in names])
    residual = d - A @ np.linalg.lstsq(A, d, rcond=None)[0]
    return 1 - (residual**2).sum() / ((d - d.mean(0)) ** 2).sum()


def test_the_artefact_scales_and_vanishes():
    none = artefact_magnitudes(
        simulate_gait_set(n_subjects=1, n_trials=1, model=ArtefactModel(scale=0, noise_mm=0))
    )
    assert none["R_thigh"]["peak_mm"] < 1e-9 and none["R_shank"]["peak_mm"] < 1e-9


def test_bad_sizes_are_one_line(tmp_path):
    result = CliRunner().invoke(app, ["simulate", "--gait", "--subjects", "0", str(tmp_path)])
    assert result.exit_code == 2
    assert "n_subjects >= 1" in result.output


def test_the_gait_options_without_gait_are_refused_not_ignored(tmp_path):
    result = CliRunner().invoke(app, ["simulate", str(tmp_path), "--seed", "3", "--rate", "50"])
    assert result.exit_code == 2
    assert "--rate, --seed are options of the gait test bed: add --gait" in result.output
    assert not any(tmp_path.iterdir())  # nothing written


def test_the_static_holds_the_landmarks_the_test_bed_names(written):
    """The issue's landmarks, HJC, LE, ME, KJC on the thigh and KJC, LM, MM, TT, HF on the
    shank, are in every subject's static, and its TOML gives them to the segments."""
    names = {"R_thigh": {"HJC", "LE", "ME", "KJC"}, "R_shank": {"KJC", "LM", "MM", "TT", "HF"}}
    assert {s: set(LANDMARKS[s]) for s in SEGMENTS} == names
    for subject in sorted(written.glob("subj*")):
        static = tcpe_cli.read_trial(subject / "static.c3d")
        assert set().union(*names.values()) <= set(static.labels), subject.name
        toml = (subject / "segments.toml").read_text()
        assert all(f'"{name}"' in toml for name in set().union(*names.values()))
