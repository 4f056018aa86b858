"""Issue 18, item 5: a joint's sequence assumes the lab's axes (``YXZ``: flexion about the lab's
Y, X forward, Z up). Where the segments travel along the first axis (a lab whose subjects walk
along Y), the joint's note says so and names the sequence that fits (``XYZ``); where they do not
travel (a pendulum, a subject standing in place), nothing is said.

Real recordings: c3d.org's sample02 (tests/data/pc_int.c3d), a walk along the lab's +Y with
three-marker thigh, shank and foot clusters on both legs; BTK's FunctionalLHip (examples/gait),
a subject standing while the left hip circles; the pendulum sample trials.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _shared import DATA, ROOT, SAMPLE_DATA

import tcpe_cli
from tcpe_cli.errors import TcpeWarning
from tcpe_cli.io import read_trial
from tcpe_cli.kinematics.joints import TRAVEL_AXIS_DEG, sequence_for_travel
from tcpe_cli.kinematics.travel import TRAVEL_MIN_MM, travel
from tcpe_cli.pipeline.analysis import prepare_segments
from tcpe_cli.pipeline.notes import Note
from tcpe_cli.pipeline.settings import Settings
from tcpe_cli.trial import Trial

WALK = DATA / "pc_int.c3d"
STANDING = ROOT / "examples" / "gait" / "FunctionalLHip.c3d"
WALK_SEGMENTS = {"thigh": ["RTH1", "RTH2", "RTH3"], "shank": ["RSK1", "RSK2", "RSK3"]}
STANDING_SEGMENTS = {
    "thigh": ["LF01", "LF02", "LF03", "LF04", "LF05"],
    "shank": ["LT01", "LT02", "LT03", "LT04", "LT05"],
}


def read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return read_trial(path)


def turned(trial, degrees):
    """The trial turned about the lab's Z (the vertical) by ``degrees``."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return Trial(trial.labels, trial.points @ R.T, trial.rate, trial.first_frame, trial.source)


def axes_notes(trial, segments, sequence="YXZ"):
    settings = Settings(
        segments=segments, joints={"knee": f"thigh:shank:{sequence}"}, min_group=1, reference=None
    )
    return {
        a.selection.segment: [n for n in a.notes if "lies along the direction" in n]
        for a in prepare_segments(trial, settings)
    }


def centroids(trial, segments):
    out = []
    for labels in segments.values():
        points = trial.points[:, [trial.labels.index(label) for label in labels]]
        seen = np.isfinite(points).all((1, 2))
        out.append(np.where(seen[:, None], points.mean(1), np.nan))
    return out


# --- the direction and distance travelled ----------------------------------------------------


def test_travel_recovers_a_walk_in_any_horizontal_direction():
    # a 3 m walk in 2.5 s at 37 degrees from X, bobbing 40 mm up and down and swinging 250 mm
    # along the walk twice a second: the direction is the walk's, the vertical does not count
    t = np.linspace(0.0, 2.5, 251)[:, None]
    heading = np.array([np.cos(np.radians(37.0)), np.sin(np.radians(37.0)), 0.0])
    bob = 20.0 * np.sin(4 * np.pi * t) * [0.0, 0.0, 1.0]
    thigh = 1200.0 * t * heading + 125.0 * np.sin(4 * np.pi * t) * heading + bob + [0, 0, 800]
    shank = thigh + [30.0, -20.0, -400.0]
    shank[100:140] = np.nan  # a gap: the frames seen count
    found = travel([thigh, shank])
    np.testing.assert_allclose(found.direction, heading, atol=1e-3)
    assert found.travels and 2000.0 < found.distance < 3000.0
    # walking back the other way: the direction points the way the segments go
    back = travel([thigh[::-1], shank[::-1]])
    np.testing.assert_allclose(back.direction, -heading, atol=1e-3)
    # standing in place with the same swing: no travel
    still = travel([thigh - 1200.0 * t * heading, shank - 1200.0 * t * heading])
    assert not still.travels and still.distance < 100.0
    # too few frames seen to tell
    assert travel([thigh[:3]]) is None


def test_the_travel_limit_lies_between_walking_and_staying_in_place():
    """The measurements behind TRAVEL_MIN_MM (travel.py's comment)."""
    walk = read(WALK)
    for side in "RL":
        segments = {s: [f"{side}{s}{i}" for i in (1, 2, 3)] for s in ("TH", "SK")}
        found = travel(centroids(walk, segments))
        assert found.distance > 1.5 * TRAVEL_MIN_MM, (side, found)
        assert abs(found.direction[1]) > 0.99  # along Y
    standing = read(STANDING)
    assert travel(centroids(standing, STANDING_SEGMENTS)).distance < TRAVEL_MIN_MM / 10
    for k in (1, 2, 3, 4):
        pendulum = read(SAMPLE_DATA / f"pendulum_trial{k}.c3d")
        rod = {"rod": ["ROD1", "ROD2", "SOFT1"], "soft": [f"SOFT{i}" for i in range(1, 8)]}
        assert travel(centroids(pendulum, rod)).distance < TRAVEL_MIN_MM / 2, k


@pytest.mark.parametrize(
    ("degrees", "along"), [(TRAVEL_AXIS_DEG - 1, True), (TRAVEL_AXIS_DEG + 1, False)]
)
def test_the_first_axis_is_along_the_travel_within_the_tolerance(degrees, along):
    a = np.radians(degrees)
    direction = np.array([np.sin(a), -np.cos(a), 0.0])  # degrees off -Y
    assert sequence_for_travel("YXZ", direction) == ("XYZ" if along else None)
    assert sequence_for_travel("YZX", direction) == ("XZY" if along else None)
    assert sequence_for_travel("ZXY", direction) is None  # a vertical first axis never is


# --- the joint's note ------------------------------------------------------------------------


def test_a_walk_along_y_notes_the_default_sequence_and_names_xyz():
    walk = read(WALK)
    notes = axes_notes(walk, WALK_SEGMENTS)
    assert notes["thigh"] == []  # said once, in the joint's distal segment's notes
    (note,) = notes["shank"]
    assert note.startswith(
        "joint knee (thigh:shank, YXZ): its first axis, the lab's Y, lies along the direction "
        "the segments travel in this trial (1 deg from it; every segment goes 1.8 m or more"
    )
    assert "flexion lands in its second angle" in note
    assert note.endswith("XYZ fits (--joint knee=thigh:shank:XYZ)")
    assert isinstance(note, Note) and note.category is tcpe_cli.LabAxesWarning
    # the sequence that fits is not noted
    assert axes_notes(walk, WALK_SEGMENTS, "XYZ") == {"thigh": [], "shank": []}


def test_the_same_walk_turned_to_go_along_x_is_not_noted():
    along_x = turned(read(WALK), -90.0)  # +Y becomes +X
    assert axes_notes(along_x, WALK_SEGMENTS) == {"thigh": [], "shank": []}
    # there XYZ is the sequence whose first axis lies along the walk
    (note,) = axes_notes(along_x, WALK_SEGMENTS, "XYZ")["shank"]
    assert "the lab's X, lies along" in note and note.endswith(
        "YXZ fits (--joint knee=thigh:shank:YXZ)"
    )


@pytest.mark.parametrize("degrees", [0.0, 90.0])
def test_segments_that_do_not_travel_are_not_noted_however_the_lab_is_turned(degrees):
    # FunctionalLHip: the subject stands while the left leg circles, its shank swinging 0.9 m
    # mostly along X: it shows no walking direction, turned or not
    standing = turned(read(STANDING), degrees)
    assert axes_notes(standing, STANDING_SEGMENTS) == {"thigh": [], "shank": []}


def test_python_warns_of_the_joint_sequence():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        tcpe_cli.analyse(
            WALK,
            segments=WALK_SEGMENTS,
            joints={"knee": "thigh:shank"},
            min_group=1,
            reference=None,
        )
    found = [w for w in caught if "lies along the direction the segments travel" in str(w.message)]
    assert len(found) == 1, [str(w.message) for w in caught]
    assert found[0].category is tcpe_cli.LabAxesWarning  # a subclass of TcpeWarning
    assert issubclass(found[0].category, TcpeWarning)
    assert str(found[0].message).startswith(f"{WALK}: segment shank: joint knee (thigh:shank, YXZ)")
