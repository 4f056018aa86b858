"""tcpe batch over files of the STA data-sharing format: every trial of every file an item of
the batch, its outputs ``<stem>.<subject>.<trial>.*``, its name ``<path>:<subject>.<trial>``,
pooled with the C3D trials beside them; with worker processes and on a Dask cluster too.

The files are written by the tests (tests/_sta.py): the public STA data carry no licence."""

from __future__ import annotations

import json
import shutil
import warnings

import pyarrow.parquet as pq
import pytest
from _shared import SAMPLE_TRIAL, invoke
from _sta import synthetic_leg, write_sta_mat, write_sta_xml

from tcpe_cli.batching.runner import RunOptions, run_batch
from tcpe_cli.errors import InputFileError, InputFileWarning
from tcpe_cli.output.parquet import METADATA_KEY
from tcpe_cli.pipeline.settings import Settings

#: Frames of each synthetic trial: short, so that the batch is quick.
N = 100
#: Every trial the folder holds, by its name in the pooled report, and its output stem.
TRIALS = {
    "legs.mat:subj01.trial01": "legs.subj01.trial01",
    "legs.mat:subj02.trial01": "legs.subj02.trial01",
    "sub/knee.xml:subj01.trial01": "sub/knee.subj01.trial01",
    "sub/knee.xml:subj01.trial02": "sub/knee.subj01.trial02",
}
RATE = ["--rate", "100"]


def write_legs(folder, *, left=True):
    """legs.mat (subj01's right leg, subj02's left leg, or right with ``left=False``) and
    sub/knee.xml (one subject, two trials), each leg's skin moving by its own amount."""
    folder.mkdir(parents=True, exist_ok=True)
    second = synthetic_leg(N, side="L" if left else "R", skin_motion=4.0, seed=2)
    write_sta_mat(
        folder / "legs.mat",
        {
            "subj01": {"trial01": synthetic_leg(N, skin_motion=5.0)},
            "subj02": {"trial01": second},
        },
        {"sampling_frequency": "100 Hz"},
    )
    (folder / "sub").mkdir(exist_ok=True)
    write_sta_xml(
        folder / "sub" / "knee.xml",
        {
            "subj01": {
                "trial01": synthetic_leg(N, skin_motion=3.0, seed=1),
                "trial02": synthetic_leg(N, skin_motion=6.0, seed=3),
            }
        },
        {"sampling_frequency": "100 Hz"},
    )
    return folder


@pytest.fixture
def legs(tmp_path):
    return write_legs(tmp_path / "data")


def pooled(out) -> dict:
    return json.loads((out / "tcpe-report.json").read_text())


def test_every_trial_of_every_file_is_an_item_named_by_its_key(legs, tmp_path):
    out = tmp_path / "out"
    result = invoke("batch", legs, "--out", out, "--jobs", "1", *RATE)
    assert result.exit_code == 0, result.output
    for stem in TRIALS.values():
        for suffix in (".tcpe.parquet", ".tcpe-markers.parquet", ".tcpe-report.json"):
            assert (out / f"{stem}{suffix}").is_file(), (stem, suffix)
    assert not list(out.glob("legs.tcpe*")) and not list(out.glob("sub/knee.tcpe*"))
    report = pooled(out)
    assert [t["path"] for t in report["trials"]] == list(TRIALS)  # each trial once
    assert report["frames"] == len(TRIALS) * N
    # each trial's outputs are its own trial, named as the pooled report names it
    for name, stem in TRIALS.items():
        table = pq.read_table(out / f"{stem}.tcpe.parquet")
        recorded = json.loads(table.schema.metadata[METADATA_KEY])["source"]
        assert recorded == name
        own = json.loads((out / f"{stem}.tcpe-report.json").read_text())
        assert own["trial"] == stem.rsplit("/", 1)[-1]
    # the two trials of legs.mat are two different trials, not one read twice
    a, b = (pq.read_table(out / f"legs.subj0{k}.trial01.tcpe.parquet") for k in (1, 2))
    assert set(a["segment"].to_pylist()) == {"R_thigh", "R_shank"}
    assert set(b["segment"].to_pylist()) == {"L_thigh", "L_shank"}


def test_the_rate_applies_to_every_file_and_without_it_each_trial_says_where_it_read_it(
    legs, tmp_path
):
    result = invoke("batch", legs, "--out", tmp_path / "out", "--jobs", "1", *RATE)
    assert result.exit_code == 0, result.output
    assert "free text" not in result.output
    result = invoke("batch", legs, "--out", tmp_path / "again", "--jobs", "1")
    assert result.exit_code == 0, result.output
    for name in TRIALS:  # the warning names the trial, not only its file
        assert f"warning: {legs / name}: rate 100 Hz read from the free text" in result.output


def test_the_pooled_report_pools_every_segment_of_every_trial_and_the_c3d(legs, tmp_path):
    shutil.copy(SAMPLE_TRIAL, legs / SAMPLE_TRIAL.name)
    out = tmp_path / "out"
    result = invoke("batch", legs, "--out", out, "--jobs", "1", *RATE)
    assert result.exit_code == 0, result.output
    report = pooled(out)
    names = [t["path"] for t in report["trials"]]
    assert sorted(names) == sorted([*TRIALS, SAMPLE_TRIAL.name])
    c3d_frames = json.loads((out / "pendulum_trial1.tcpe-report.json").read_text())["frames"]
    assert report["frames"] == len(TRIALS) * N + c3d_frames
    by_segment = {n: [t["path"] for t in s["trials"]] for n, s in report["segments"].items()}
    right = [n for n in TRIALS if n != "legs.mat:subj02.trial01"]
    assert by_segment == {
        "R_thigh": right,
        "R_shank": right,
        "L_thigh": ["legs.mat:subj02.trial01"],
        "L_shank": ["legs.mat:subj02.trial01"],
        "cluster": [SAMPLE_TRIAL.name],
    }
    assert report["segments"]["R_thigh"]["frames"] == 3 * N


def test_a_file_that_is_not_of_the_format_is_one_failed_item(tmp_path):
    data = write_legs(tmp_path / "data", left=False)
    (data / "session.xml").write_text("<session><name>walk</name></session>")
    out = tmp_path / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputFileWarning)
        run = run_batch([data], Settings(), out=out, jobs=1, options=RunOptions(rate=100.0))
    (failed,) = run.failures
    assert failed.path.name == "session.xml" and failed.sta_trial is None
    assert isinstance(failed.error, InputFileError) and failed.error.path == failed.path
    assert len(run.finished) == len(TRIALS)
    assert pooled(out)["failures"] == [
        {"file": str(data / "session.xml"), "error": failed.error.render("cli")}
    ]


def test_a_failed_trial_is_named_with_its_key(tmp_path):
    data = write_legs(tmp_path / "data")
    out = tmp_path / "out"
    result = invoke(
        "batch",
        data / "legs.mat",
        "--out",
        out,
        "--jobs",
        "1",
        *RATE,
        "--segment",
        "R_thigh=R_thigh.M01,R_thigh.M02,R_thigh.M03,R_thigh.M04",
    )
    assert result.exit_code == 1, result.output
    assert (out / "legs.subj01.trial01.tcpe.parquet").is_file()  # the right leg's trial ran
    line = next(x for x in result.output.splitlines() if x.startswith("tcpe: error:"))
    assert "no segment 'R_thigh' in subj02.trial01" in line and line.endswith(
        "(trial subj02.trial01)"
    )
    assert pooled(out)["failures"][0]["file"] == f"{data / 'legs.mat'}:subj02.trial01"


def test_a_files_mat_and_xml_forms_side_by_side_are_named_apart_and_pooled_once(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    trial = {"subj01": {"trial01": synthetic_leg(N, skin_motion=5.0)}}
    write_sta_mat(data / "leg.mat", trial, {"sampling_frequency": "100 Hz"})
    write_sta_xml(data / "leg.xml", trial, {"sampling_frequency": "100 Hz"})
    out = tmp_path / "out"
    result = invoke("batch", data, "--out", out, "--jobs", "1", *RATE)
    assert result.exit_code == 0, result.output
    assert result.output.count("outputs named leg.mat.<subject>.<trial>.tcpe.*") == 1
    a, b = (
        pq.read_table(out / f"leg.{form}.subj01.trial01.tcpe.parquet") for form in ("mat", "xml")
    )
    assert a.drop(["frame"]).equals(b.drop(["frame"]))  # the same trial, read from either form
    report = pooled(out)
    assert [t["path"] for t in report["trials"]] == ["leg.mat:subj01.trial01"]
    assert "leg.xml:subj01.trial01 is not pooled" in " ".join(report["warnings"])


@pytest.mark.slow
def test_worker_processes_give_what_one_process_gives(tmp_path):
    data = write_legs(tmp_path / "data", left=False)
    one = invoke("batch", data, "--out", tmp_path / "one", "--jobs", "1", *RATE)
    two = invoke("batch", data, "--out", tmp_path / "two", "--jobs", "2", *RATE)
    assert one.exit_code == 0 and two.exit_code == 0, two.output
    for stem in TRIALS.values():
        a = pq.read_table(tmp_path / "one" / f"{stem}.tcpe.parquet")
        b = pq.read_table(tmp_path / "two" / f"{stem}.tcpe.parquet")
        assert a.equals(b), stem
    assert pooled(tmp_path / "one")["methods"] == pooled(tmp_path / "two")["methods"]


@pytest.mark.slow
def test_a_dask_cluster_runs_every_trial_as_the_local_batch_does(cluster, tmp_path):
    address, _ = cluster
    data = write_legs(tmp_path / "data", left=False)
    options = RunOptions(rate=100.0)
    local = run_batch([data], Settings(), out=tmp_path / "local", jobs=1, options=options)
    remote = run_batch(
        [data], Settings(), out=tmp_path / "dask", scheduler=address, options=options
    )
    assert not remote.failures, [i.error for i in remote.failures]
    assert [i.rel for i in remote.items] == list(TRIALS)
    for stem in TRIALS.values():
        a = pq.read_table(tmp_path / "local" / f"{stem}.tcpe.parquet")
        b = pq.read_table(tmp_path / "dask" / f"{stem}.tcpe.parquet")
        assert a.equals(b), stem
    assert remote.report.methods == local.report.methods


def test_a_batch_of_left_and_right_legs_takes_each_knee_where_its_segments_are(legs, tmp_path):
    """Joints and frames for both sides: each trial keeps those of the segments it has (the
    others are left out with a note), in worker processes too (a pickled Settings)."""
    out = tmp_path / "out"
    both = []
    for s in ("R", "L"):
        both += ["--joint", f"{s}_knee={s}_thigh:{s}_shank"]
        to_right = "ME,LE" if s == "R" else "LE,ME"
        a, b = (f"{s}_thigh.{x}" for x in to_right.split(","))
        both += ["--frame", f"{s}_thigh=origin={a};y={a}+{b},{s}_thigh.HJC;yz={a},{b}"]
        to_right = "MM,LM" if s == "R" else "LM,MM"
        a, b = (f"{s}_shank.{x}" for x in to_right.split(","))
        both += ["--frame", f"{s}_shank=origin={a};y={a}+{b},{s}_shank.KJC;yz={a},{b}"]
    result = invoke("batch", legs, *both, "--rate", 100, "--out", out, "--jobs", 2)
    assert result.exit_code == 0, result.output
    report = pooled(out)
    assert set(report["joints"]) == {"R_knee", "L_knee"}
    assert "joint L_knee (L_thigh:L_shank) is left out: subj01.trial01 has no" in result.output
    assert "joint R_knee (R_thigh:R_shank) is left out: subj02.trial01 has no" in result.output
    left = pq.read_table(out / "legs.subj02.trial01.tcpe-joints.parquet").to_pandas()
    assert set(left["joint"]) == {"L_knee"} and left["flexion"].max() > 59


def test_a_trial_without_the_joint_poses_by_the_default_when_the_joint_pose_is_asked(
    legs, tmp_path
):
    """--pose-method joint with a right knee: the left leg's trial keeps no joint, so it has
    nothing to choose its poses by; it takes the default estimate's poses with a note, and
    the batch does not fail it."""
    out = tmp_path / "out"
    knee = ("--joint", "R_knee=R_thigh:R_shank", "--pose-method", "joint")
    result = invoke("batch", legs, *knee, "--rate", 100, "--out", out, "--jobs", 1)
    assert result.exit_code == 0, result.output
    assert "subj02.trial01 keeps none, so its poses are the combined estimate's" in result.output
    left = json.loads((out / "legs.subj02.trial01.tcpe-report.json").read_text())
    right = json.loads((out / "legs.subj01.trial01.tcpe-report.json").read_text())
    assert {s["poses"]["pose_method"] for s in left["segments"].values()} == {"combined"}
    assert {s["poses"]["pose_method"] for s in right["segments"].values()} == {"joint"}
