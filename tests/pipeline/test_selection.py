"""Marker selections and the axis option."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tcpe_cli.errors import SelectionError
from tcpe_cli.pipeline.labels import parse_axis, parse_selection

LABELS = ("Pend:AX1", "Pend:AX2", "Pend:ROD1", "Pend:ROD2", "Soft:S1", "Soft:S2", "Soft:S3")


def test_ranges_labels_and_mixes():
    assert parse_selection("markers1-4", LABELS) == [0, 1, 2, 3]
    assert parse_selection("markers5", LABELS) == [4]
    assert parse_selection("Soft:S1,S3", LABELS) == [4, 6]
    assert parse_selection("markers1-2,ROD2", LABELS) == [0, 1, 3]
    assert parse_selection(" S2 , markers7 ", LABELS) == [5, 6]


def test_unknown_marker_lists_close_matches_and_labels():
    with pytest.raises(SelectionError, match="Did you mean.*ROD1") as info:
        parse_selection("ROD11", LABELS, "--cluster")
    assert "Available: Pend:AX1" in str(info.value)
    assert "--cluster" in str(info.value)


def test_out_of_range_duplicate_and_empty():
    with pytest.raises(SelectionError, match="out of range.*1-7"):
        parse_selection("markers5-11", LABELS)
    with pytest.raises(SelectionError, match="out of range"):
        parse_selection("markers0", LABELS)
    with pytest.raises(SelectionError, match="selected twice"):
        parse_selection("markers1-3,AX2", LABELS)
    with pytest.raises(SelectionError, match="empty"):
        parse_selection("S1,,S2", LABELS)


def test_labels_that_look_like_positions_stay_labels():
    labels = ("ArmL:Marker1", "ForearmL:Marker1", "ArmL:Marker2")
    with pytest.raises(SelectionError, match="'Marker1' is ambiguous"):
        parse_selection("Marker1", labels)
    assert parse_selection("Marker2,markers1", labels) == [2, 0]
    with pytest.raises(SelectionError, match="runs backwards: write markers1-3"):
        parse_selection("markers3-1", labels)


def test_ambiguous_bare_name():
    labels = ("A:X", "B:X", "A:Y")
    with pytest.raises(SelectionError, match="ambiguous"):
        parse_selection("X", labels)
    assert parse_selection("B:X,Y", labels) == [1, 2]


def test_axis_forms():
    v, m = parse_axis("y", LABELS)
    assert m == [] and np.allclose(v, [0, 1, 0])
    v, m = parse_axis("0, 3, 4", LABELS)
    assert m == [] and np.allclose(v, [0, 0.6, 0.8])
    assert parse_axis("markers1-2", LABELS) == (None, [0, 1])
    with pytest.raises(SelectionError, match="two markers"):
        parse_axis("markers1-3", LABELS)
    with pytest.raises(SelectionError, match="no direction"):
        parse_axis("0,0,0", LABELS)


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=30))
def test_any_text_is_parsed_or_refused_with_a_selection_error(text):
    try:
        out = parse_selection(text, LABELS)
    except SelectionError:
        return
    assert out and len(set(out)) == len(out) and all(0 <= i < len(LABELS) for i in out)


@settings(max_examples=100, deadline=None)
@given(
    st.lists(st.integers(0, len(LABELS) - 1), min_size=1, max_size=7, unique=True), st.booleans()
)
def test_selections_round_trip(indices, by_number):
    text = ",".join(f"markers{i + 1}" if by_number else LABELS[i] for i in indices)
    assert parse_selection(text, LABELS) == indices


def test_a_prefix_names_its_subject():
    """'Ann:LKNE' is the file's 'Ann:LKNE' or its bare 'LKNE', never another subject's: a
    prefix that is not the file's is refused, not guessed."""
    labels = ("Daphnee:ARMl", "Daphnee:ARMm", "LKNE", "boite:gauche")
    assert parse_selection("Daphnee:ARMl,ARMm,Ann:LKNE", labels) == [0, 1, 2]
    with pytest.raises(SelectionError, match="its subject prefix is not the file's"):
        parse_selection("Foo:ARMl", labels)
    # a static of another session's subject name is matched by the bare names of the trial's
    from tcpe_cli.pipeline.static import static_reference
    from tcpe_cli.trial import Trial

    static = Trial(("S2:A", "S2:B"), np.arange(6.0).reshape(1, 2, 3), 100.0)
    np.testing.assert_array_equal(static_reference(static, ["S1:A", "S1:B"]), static.points[0])
