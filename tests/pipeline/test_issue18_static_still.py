"""Issue 18, item 4: a static must be still. Where a segment's cluster turns or moves over the
static frames used more than a standing subject's does (a motion trial given as the static:
static and motion swapped), the analysis says so, naming the static and what was found.

Real recordings (tests/data/PROVENANCE.md, examples/gait/PROVENANCE.md): BTK's FunctionalStatic
+ FunctionalLHip pair (one subject and session), kineticstoolkit's sample_static +
sample_propulsion pair, pyCGM's Sample_Static.
"""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from _shared import DATA, ROOT
from scipy.spatial.transform import Rotation

import tcpe_cli
from tcpe_cli.errors import TcpeWarning
from tcpe_cli.io import read_trial
from tcpe_cli.pipeline.analysis import prepare_segments
from tcpe_cli.pipeline.notes import Note, warning_category
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.pipeline.static import (
    STATIC_STILL_DEG,
    STATIC_STILL_MM,
    static_frames,
    static_stillness,
)
from tcpe_cli.trial import Trial

GAIT = ROOT / "examples" / "gait"
STATIC = GAIT / "FunctionalStatic.c3d"
MOTION = GAIT / "FunctionalLHip.c3d"
THIGH = ["LF01", "LF02", "LF03", "LF04", "LF05"]
SHANK = ["LT01", "LT02", "LT03", "LT04", "LT05"]
RIGHT_THIGH = ["RF01", "RF02", "RF03", "RF04", "RF05"]
RIGHT_SHANK = ["RT01", "RT02", "RT03", "RT04", "RT05"]
KTK = {name: [f"{name}{i}" for i in (1, 2, 3)] for name in ("ArmR", "ForearmR", "ArmL", "ForearmL")}


def read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the readers' notices (renamed labels, units)
        return read_trial(path)


@pytest.fixture(scope="module")
def gait():
    return read(STATIC), read(MOTION)


def stillness_of(trial, markers):
    return static_stillness(trial, markers, static_frames(trial, markers))


def test_known_rotation_and_translation_are_recovered():
    # a cluster turned +-15 degrees about a tilted axis through its centroid, and carried 40 mm
    # along (3, 4, 0) / 5 between the first and the last of 11 frames
    X = np.array([[-40.0, -30, -20], [60, -30, -20], [-40, 70, -20], [20, -10, 60]])
    X -= X.mean(0)
    turns = np.linspace(-15.0, 15.0, 11)
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    R = Rotation.from_rotvec(np.radians(turns)[:, None] * axis).as_matrix()
    shift = np.linspace(0.0, 40.0, 11)[:, None] * [0.6, 0.8, 0.0]
    points = np.einsum("fij,mj->fmi", R, X) + shift[:, None, :] + [500.0, 200.0, 900.0]
    static = Trial(("A", "B", "C", "D"), points, 100.0, first_frame=7)
    found = static_stillness(static, ["A", "B", "C", "D"], static.frames)
    # the mean posture is the middle frame's (the turns are symmetric), 15 degrees from either end
    assert found.angle == pytest.approx(15.0, abs=0.05)
    assert found.frame in (7, 17)
    assert found.path == pytest.approx(40.0, abs=1e-9)
    assert found.frames == 11 and not found.still
    # still: the same cluster, unmoved but for 0.2 mm of noise
    noisy = X + np.random.default_rng(4).normal(scale=0.2, size=(50, 4, 3))
    quiet = static_stillness(
        Trial(("A", "B", "C", "D"), noisy, 100.0), list("ABCD"), np.arange(1, 51)
    )
    assert quiet.still and quiet.angle < 1.0 and quiet.path < 1.0


def test_the_limits_lie_between_real_statics_and_motions_used_as_statics(gait):
    """The measurements behind STATIC_STILL_DEG and STATIC_STILL_MM (static.py's comment):
    every segment of the real statics within both, with room; every segment of the motions
    beyond one of them, the standing leg of FunctionalLHip included."""
    static, motion = gait
    statics = [
        (static, [THIGH, SHANK, RIGHT_THIGH, RIGHT_SHANK]),
        (read(DATA / "ktk_sample_static.c3d"), list(KTK.values())),
        (
            read(DATA / "pycgm_Sample_Static_first40.c3d"),
            [["LASI", "RASI", "LPSI", "RPSI"], ["LKNE", "LTIB", "LANK"], ["LELB", "LWRA", "LWRB"]],
        ),
    ]
    largest_angle = largest_path = 0.0
    for trial, segments in statics:
        for markers in segments:
            found = stillness_of(trial, markers)
            largest_angle, largest_path = (
                max(largest_angle, found.angle),
                max(largest_path, found.path),
            )
    assert largest_angle < STATIC_STILL_DEG / 1.5 and largest_path < STATIC_STILL_MM / 2.0
    motions = [
        (motion, [THIGH, SHANK, RIGHT_THIGH, RIGHT_SHANK]),
        (read(DATA / "ktk_sample_propulsion.c3d"), list(KTK.values())),
    ]
    for trial, segments in motions:
        for markers in segments:
            found = stillness_of(trial, markers)
            assert found.angle > 1.5 * STATIC_STILL_DEG or found.path > 2.0 * STATIC_STILL_MM, (
                trial.source.name,
                markers,
                found,
            )


def test_static_and_motion_swapped_are_noted_naming_the_static_and_the_motion(gait):
    static, motion = gait
    settings = Settings(segments={"thigh": THIGH, "shank": SHANK}, reference=None)
    (thigh, shank) = prepare_segments(static, settings, static=motion)  # swapped
    for analysis, turned, moved in ((thigh, 48.5, 321), (shank, 53.9, 902)):
        notes = [n for n in analysis.notes if "is not still" in n]
        assert len(notes) == 1, analysis.notes
        note = notes[0]
        assert "the static trial FunctionalLHip.c3d is not still" in note
        assert "over the 1577 frames averaged (frames 165-1741)" in note
        assert f"up to {turned} deg" in note and f"moves over {moved} mm" in note
        assert "--static-frames" in note
        assert isinstance(note, Note) and note.category is tcpe_cli.StaticMotionWarning
        assert issubclass(warning_category(note), TcpeWarning)
        assert pickle.loads(pickle.dumps(note)).category is tcpe_cli.StaticMotionWarning
    # the right way round, nothing is said of the static
    for analysis in prepare_segments(motion, settings, static=static):
        assert not [n for n in analysis.notes if "not still" in n], analysis.notes


def test_still_frames_of_a_motion_chosen_as_its_static_are_not_warned(gait):
    # FunctionalLHip's right leg stands while the left one swings: over its frames 800-919 (1 s)
    # it turns less than 3 degrees, over the whole trial 11.6 (the thigh) and 11.7 (the shank)
    _, motion = gait
    segments = {"thigh": RIGHT_THIGH, "shank": RIGHT_SHANK}
    still = Settings(segments=segments, reference=None, static_frames=(800, 919))
    for analysis in prepare_segments(motion, still, static=motion):
        assert not [n for n in analysis.notes if "not still" in n], analysis.notes
    whole = Settings(segments=segments, reference=None)
    for analysis in prepare_segments(motion, whole, static=motion):
        assert [n for n in analysis.notes if "not still" in n], analysis.notes


def test_python_warns_of_the_swapped_static():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tcpe_cli.analyse(
            DATA / "ktk_sample_static.c3d",
            segments={"arm": KTK["ArmR"]},
            static=DATA / "ktk_sample_propulsion.c3d",
            min_group=1,
            reference=None,
        )
    found = [w for w in caught if "is not still" in str(w.message)]
    assert len(found) == 1, [str(w.message) for w in caught]
    assert found[0].category is tcpe_cli.StaticMotionWarning  # a subclass of TcpeWarning
    assert issubclass(found[0].category, TcpeWarning)
    message = str(found[0].message)
    assert "segment arm: the static trial ktk_sample_propulsion.c3d is not still" in message
    # the pair the right way round: no such warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tcpe_cli.analyse(
            DATA / "ktk_sample_propulsion.c3d",
            segments={"arm": KTK["ArmR"]},
            static=DATA / "ktk_sample_static.c3d",
            min_group=1,
            reference=None,
        )
    assert not [w for w in caught if "not still" in str(w.message)]
