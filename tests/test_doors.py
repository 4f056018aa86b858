"""One core, two doors: the command line and the Python API build the same settings with the one
builder, share the defaults and the products function, and name a setting each in its own way."""

from __future__ import annotations

import inspect
import pickle
import warnings

import numpy as np
import pytest
from _shared import DATA, SAMPLE_TRIAL, runner

import tcpe_cli
from tcpe_cli.cli import app
from tcpe_cli.cli.options import settings_from_options
from tcpe_cli.errors import (
    InputFileError,
    InputFileWarning,
    OutputError,
    Parameter,
    ParseFailedError,
    SelectionError,
    SettingsError,
    TcpeError,
    TcpeWarning,
    TruncatedFileError,
    UnsupportedFormatError,
)
from tcpe_cli.pipeline import defaults
from tcpe_cli.pipeline.settings import Settings

SAMPLE = SAMPLE_TRIAL
MOTION = DATA / "FunctionalLHip_first120.c3d"
STATIC = DATA / "FunctionalStatic_first10.c3d"
THIGH = ["LF01", "LF02", "LF03", "LF04", "LF05"]
SHANK = ["LT01", "LT02", "LT03", "LT04", "LT05"]


def test_the_command_lines_options_are_the_apis_values():
    from_text = settings_from_options(
        "y",
        ["thigh=LF06,LF07,LF08"],
        None,
        None,
        0.2,
        2,
        0.05,
        segment=["thigh=LF01,LF02,LF03,LF04,LF05", "shank=markers6-10"],
        landmark=["thigh=LKNE", "shank=LKNE", "shank=LANK"],
        joint=["knee=thigh:shank:YXY"],
        pose_method="RB",
        static_frames="1:5",
    )
    from_values = Settings(
        axis="y",
        threshold=0.2,
        min_group=2,
        deformable_strain=0.05,
        pose_method="RB",
        segments={
            "thigh": {"markers": THIGH, "reference": ["LF06", "LF07", "LF08"]},
            "shank": list(range(5, 10)),
        },
        landmarks={"thigh": ["LKNE"], "shank": ["LKNE", "LANK"]},
        joints={"knee": ("thigh", "shank", "YXY")},
        static_frames=(1, 5),
    )

    def items(markers):
        return None if markers is None else markers.items

    for a, b in zip(from_text.segments, from_values.segments, strict=True):
        assert a.name == b.name
        for what in ("markers", "landmarks", "reference"):
            assert items(getattr(a, what)) == items(getattr(b, what)), (a.name, what)
    assert items(from_values.segments[0].reference) == ("LF06", "LF07", "LF08")
    assert from_text.joints == from_values.joints
    assert (from_text.static_frames, from_text.axis, from_text.reference) == (
        from_values.static_frames,
        from_values.axis,
        from_values.reference,
    )
    assert (from_text.threshold, from_text.min_group, from_text.pose_method) == (0.2, 2, "RB")


def test_every_default_is_the_one_of_defaults():
    settings = Settings()
    assert (settings.threshold, settings.min_group, settings.deformable_strain) == (
        defaults.THRESHOLD,
        defaults.MIN_GROUP,
        defaults.DEFORMABLE_STRAIN,
    )
    assert settings.axis.text == defaults.AXIS and settings.reference.text == (
        defaults.DEFAULT_REFERENCE
    )
    assert Settings(segments={"s": "markers1-3"}).axis.text == defaults.SEGMENT_AXIS
    expected = {
        "threshold": defaults.THRESHOLD,
        "min_group": defaults.MIN_GROUP,
        "deformable_strain": defaults.DEFORMABLE_STRAIN,
        "pose_method": defaults.POSE_METHOD,
        "parse_timeout": defaults.PARSE_TIMEOUT,
    }
    for function in (tcpe_cli.analyse, tcpe_cli.batch):
        parameters = inspect.signature(function).parameters
        for name, value in expected.items():
            assert parameters[name].default == value, (function.__name__, name)
    import typer.main

    for command in typer.main.get_command(app).commands.values():
        for param in command.params:
            name = param.name
            if name in expected and command.name in ("run", "batch"):
                assert param.default == expected[name], (command.name, name)


@pytest.mark.slow
def test_a_python_caller_reads_its_parameter_the_command_line_its_option(tmp_path):
    with pytest.raises(SelectionError) as caught:
        tcpe_cli.analyse(SAMPLE, cluster=["NOPE1", "NOPE2", "NOPE3"])
    assert str(caught.value).startswith("cluster=: no marker 'NOPE1' in this trial")
    assert caught.value.parameter == Parameter("cluster") and caught.value.path is None
    result = runner.invoke(
        app, ["run", str(SAMPLE), "--cluster", "NOPE1,NOPE2,NOPE3", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2, result.output
    assert f"tcpe: error: {SAMPLE}: --cluster: no marker 'NOPE1' in this trial" in result.output
    # a setting named inside a message follows the door too
    with pytest.raises(SettingsError, match="use min_group=1 "):
        tcpe_cli.analyse(SAMPLE, cluster="markers5-7")
    result = runner.invoke(
        app, ["run", str(SAMPLE), "--cluster", "markers5-7", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2 and "use --min-group 1 " in result.output, result.output
    # a segment's selection: segments['thigh'] from Python, --segment thigh on the command line
    with pytest.raises(SelectionError) as caught:
        tcpe_cli.analyse(MOTION, segments={"thigh": ["LF01", "LF02", "NOPE"]})
    assert str(caught.value).startswith("segments['thigh']['markers']: no marker 'NOPE'")
    assert caught.value.render("cli").startswith("--segment thigh: no marker 'NOPE'")


@pytest.mark.parametrize(
    "error",
    [
        InputFileError("expected a number, found 'x'", "trial.csv", line=4),
        UnsupportedFormatError("a MIPS C3D file", "a.c3d"),
        TruncatedFileError("declares 1200 frames, holds 800", "a.c3d"),
        ParseFailedError("the C3D parser did not finish in 60 s", "a.c3d"),
        SelectionError(
            "no marker 'X' in this trial", Parameter("segments", "thigh", "markers"), path="t.c3d"
        ),
        SettingsError("must be at least 1, got 0", "jobs"),
        SettingsError("outside the trial's frames 1-9", Parameter("ref_frame", value="12")),
        OutputError("No space left on device", "out/t.tcpe.parquet"),
    ],
)
def test_an_error_crosses_a_process_whole(error):
    again = pickle.loads(pickle.dumps(error))
    assert type(again) is type(error)
    assert (again.message, again.parameter, again.path, again.line) == (
        error.message,
        error.parameter,
        error.path,
        error.line,
    )
    assert str(again) == str(error) and again.render("cli") == error.render("cli")


@pytest.mark.slow
def test_a_workers_failure_reaches_the_caller_as_its_exception(tmp_path):
    trials = tmp_path / "trials"
    trials.mkdir()
    for name in ("one.c3d", "two.c3d"):
        (trials / name).write_bytes(SAMPLE.read_bytes())
    (trials / "empty.csv").write_text("")
    with pytest.warns(TcpeWarning, match="1 of 3 files failed"):
        result = tcpe_cli.batch(trials, out=tmp_path / "out", jobs=2)  # worker processes
    (failed,) = result.failed
    assert isinstance(failed.exception, InputFileError) and failed.exception.path == failed.path
    assert failed.path.name == "empty.csv" and str(failed.exception) == failed.error
    with pytest.warns(TcpeWarning, match="3 of 3 files failed"):
        result = tcpe_cli.batch(trials, out=tmp_path / "out2", jobs=2, cluster=["NOPE", 5, 6])
    by_name = {f.path.name: f.exception for f in result.failed}
    for name in ("one.c3d", "two.c3d"):
        assert isinstance(by_name[name], SelectionError)
        assert by_name[name].parameter == Parameter("cluster")
        assert by_name[name].render("cli").startswith(f"{trials / name}: --cluster: no marker")


def test_the_library_warns_under_one_base():
    assert issubclass(InputFileWarning, TcpeWarning) and issubclass(TcpeWarning, UserWarning)
    assert tcpe_cli.TcpeWarning is TcpeWarning
    assert issubclass(TcpeError, Exception)


@pytest.mark.slow
def test_save_writes_the_result_it_holds_without_reading_or_analysing_again(tmp_path, monkeypatch):
    from tcpe_cli.batching.work import process_file
    from tcpe_cli.pipeline.analysis import Analysis
    from tcpe_cli.pipeline.settings import Settings as S

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TcpeWarning)
        result = tcpe_cli.analyse(
            MOTION,
            static=STATIC,
            segments={"thigh": THIGH, "shank": SHANK},
            landmarks={"thigh": "LKNE"},
            joints={"knee": "thigh:shank"},
            export=["trc"],
        )

    def refuse(*args, **kwargs):
        raise AssertionError("save read or analysed the trial again")

    monkeypatch.setattr("tcpe_cli.io.read_trial", refuse)
    monkeypatch.setattr("tcpe_cli.batching.work.read_trial", refuse)
    monkeypatch.setattr(Analysis, "run", refuse)
    written = result.save(tmp_path / "saved")
    assert {p.name for p in written} == {p.name for p in (tmp_path / "saved").iterdir()}
    monkeypatch.undo()
    # what tcpe run writes with the same settings, column for column
    import pyarrow.parquet as pq

    from tcpe_cli.batching.work import RunOptions

    settings = S(
        segments={"thigh": THIGH, "shank": SHANK},
        landmarks={"thigh": "LKNE"},
        joints={"knee": "thigh:shank"},
    )
    process_file(
        MOTION, tmp_path / "run", settings, RunOptions(plots=True, static=STATIC, export=("trc",))
    )
    assert sorted(p.name for p in (tmp_path / "run").iterdir()) == sorted(p.name for p in written)
    for path in written:
        ran = tmp_path / "run" / path.name
        if path.suffix == ".parquet":
            a, b = pq.read_table(path), pq.read_table(ran)
            assert a.schema.equals(b.schema, check_metadata=True), path.name
            for name in a.column_names:  # floats bit for bit (NaN where NaN)
                x = a[name].to_numpy(zero_copy_only=False)
                y = b[name].to_numpy(zero_copy_only=False)
                if x.dtype.kind == "f":
                    x, y = x.view(np.uint64), y.view(np.uint64)
                assert np.array_equal(x, y), (path.name, name)
        elif path.suffix in (".json", ".md", ".trc"):
            assert path.read_bytes() == ran.read_bytes(), path.name


def test_both_doors_plan_a_trial_with_plan_trial(tmp_path, monkeypatch):
    from tcpe_cli.batching import work
    from tcpe_cli.pipeline import products

    planned = []
    real = products.plan_trial

    def counting(*args, **kwargs):
        planned.append(kwargs["stem"])
        return real(*args, **kwargs)

    monkeypatch.setattr(products, "plan_trial", counting)
    monkeypatch.setattr(work, "plan_trial", counting)
    tcpe_cli.analyse(SAMPLE)
    runner.invoke(app, ["run", str(SAMPLE), "--out", str(tmp_path), "--no-plots"])
    assert planned == ["pendulum_trial1", "pendulum_trial1"]
