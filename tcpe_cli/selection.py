"""Marker selections: ``markersA-B``, comma lists of labels, or a mix; and the axis.

Positions are 1-based in the file's marker order, as ``tcpe info`` numbers them. A label matches
exactly, or by its bare name without a 'Subject:' prefix (and the other way round) where that is
unambiguous. Only markers are numbered and selected: a point the file stores as an angle, force,
moment, power... (``Trial.other_points``) is refused by name, saying what it is.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping, Sequence

import numpy as np

from .errors import SelectionError
from .trial import POINT_KINDS

__all__ = ["LAB_AXES", "parse_axis", "parse_selection"]

LAB_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
_RANGE = re.compile(r"^markers(\d+)(?:-(\d+))?$")  # not 'Marker1': that is a common label
_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_VECTOR = re.compile(rf"^\s*({_NUMBER})\s*,\s*({_NUMBER})\s*,\s*({_NUMBER})\s*$")
_NUMBERS = re.compile(rf"^\s*{_NUMBER}\s*(?:,\s*{_NUMBER}\s*)*$")


def bare_label(label: str) -> str:
    """A label without its 'Subject:' prefix.

    Examples
    --------
    >>> bare_label("Ann:LKNE"), bare_label("LKNE")
    ('LKNE', 'LKNE')
    """
    return label.rsplit(":", 1)[-1]


def subject_prefix(label: str) -> str:
    """A label's 'Subject:' prefix, without its colon; '' for none."""
    return label.rsplit(":", 1)[0] if ":" in label else ""


def label_matches(token: str, labels: Sequence[str]) -> tuple[list[int], list[str]]:
    """Where a label is among a trial's, as a selection finds it: exactly; else by its bare name
    among the labels of its own subject prefix or of none ('Ann:LKNE' may be a file's 'LKNE',
    never 'Bob:LKNE').

    Returns
    -------
    The indices that match (one, none, or several where ambiguous), and the labels of another
    subject that matched by the bare name alone.

    Examples
    --------
    >>> label_matches("Ann:LKNE", ["LKNE", "Bob:LKNE", "Ann:LANK"])
    ([0], ['Bob:LKNE'])
    """
    if token in labels:
        return [list(labels).index(token)], []
    matches = [i for i, lab in enumerate(labels) if bare_label(lab) == bare_label(token)]
    prefix = subject_prefix(token)
    if not prefix:
        return matches, []
    other = [labels[i] for i in matches if subject_prefix(labels[i]) not in ("", prefix)]
    return [i for i in matches if subject_prefix(labels[i]) in ("", prefix)], other


def _refuse_other_point(token: str, others: Mapping[str, Sequence[str]], option: str) -> None:
    """Raise if `token` names a point that is not a marker (exactly, else by its bare name)."""
    points = [(kind, name) for kind, names in others.items() for name in names]
    hits = [p for p in points if p[1] == token]
    hits = hits or [p for p in points if bare_label(p[1]) == bare_label(token)]
    if hits:
        kind, name = hits[0]
        what = POINT_KINDS.get(kind, kind)
        article = "an" if what[:1] in "aeiou" else "a"
        raise SelectionError(
            f"{option}: '{name}' is {article} {what}, not a marker (the file stores it among its "
            f"{kind}); only markers can be selected, as 'tcpe info' numbers them"
        )


def _find_label(
    token: str, labels: tuple[str, ...], option: str, others: Mapping[str, Sequence[str]]
) -> int:
    matches, other = label_matches(token, labels)
    if not matches and other:
        raise SelectionError(
            f"{option}: no marker '{token}' in this trial: its subject prefix is not the "
            f"file's ({', '.join(other)}); name it as the file does, or without a prefix"
        )
    if len(matches) == 1:
        return matches[0]
    if len(matches) > 1:
        names = ", ".join(labels[i] for i in matches)
        raise SelectionError(f"{option}: marker '{token}' is ambiguous: it matches {names}")
    _refuse_other_point(token, others, option)
    close = difflib.get_close_matches(token, labels, n=3, cutoff=0.6)
    close += [
        c
        for c in difflib.get_close_matches(bare_label(token), [bare_label(s) for s in labels])
        if c not in close
    ]
    hint = f" Did you mean {', '.join(close[:3])}?" if close else ""
    raise SelectionError(
        f"{option}: no marker '{token}' in this trial.{hint} Available: {', '.join(labels)}"
    )


def parse_selection(
    text: str,
    labels: tuple[str, ...] | list[str],
    option: str = "selection",
    *,
    others: Mapping[str, Sequence[str]] | None = None,
) -> list[int]:
    """Marker indices (0-based) of a selection, in the order given.

    Parameters
    ----------
    text : e.g. 'markers5-11', 'LTHI,LKNE,LTHAP', 'markers1-2,RTOE'.
    labels : the trial's (marker) labels.
    option : the option's name, for messages.
    others : the labels of the trial's points that are not markers, by kind
        (``Trial.other_points``): named in a selection, they are refused saying what they are.

    Raises
    ------
    SelectionError : unknown label (with close matches and the available labels), a point that
        is not a marker, a position out of range, a marker selected twice, or an empty selection.

    Examples
    --------
    >>> parse_selection('markers2-3,D', ('A', 'B', 'C', 'D'))
    [1, 2, 3]
    >>> parse_selection('A,LHipAngles', ('A', 'B'), '--cluster',
    ...                 others={'angles': ('LHipAngles',)})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    tcpe_cli.errors.SelectionError: --cluster: 'LHipAngles' is an angle, not a marker ...
    """
    labels = tuple(labels)
    others = others or {}
    indices: list[int] = []
    tokens = [t.strip() for t in text.split(",")]
    if not text.strip() or any(not t for t in tokens):
        raise SelectionError(f"{option}: empty marker name in '{text}'")
    for token in tokens:
        m = _RANGE.match(token)
        if m and token not in labels:
            first = int(m.group(1))
            last = int(m.group(2)) if m.group(2) else first
            if first > last:
                raise SelectionError(
                    f"{option}: '{token}' runs backwards: write markers{last}-{first}"
                )
            if first < 1 or last > len(labels):
                raise SelectionError(
                    f"{option}: '{token}' is out of range: this trial has markers 1-{len(labels)}"
                )
            indices.extend(range(first - 1, last))
        else:
            indices.append(_find_label(token, labels, option, others))
    seen: set[int] = set()
    for i in indices:
        if i in seen:
            raise SelectionError(
                f"{option}: marker '{labels[i]}' (number {i + 1}) is selected twice"
            )
        seen.add(i)
    return indices


def parse_axis(
    text: str,
    labels: tuple[str, ...] | list[str],
    *,
    others: Mapping[str, Sequence[str]] | None = None,
) -> tuple[np.ndarray | None, list[int]]:
    """The axis option: a lab axis ('x', 'y', 'z'), a vector ('0,1,0') or two markers.

    Parameters
    ----------
    text : the option's value.
    labels, others : as :func:`parse_selection`.

    Returns
    -------
    vector : (3,) unit ndarray, or None when the axis is given by markers.
    markers : the two marker indices (first -> second), or [] for a fixed vector.

    Raises
    ------
    SelectionError : a vector without direction or without three components ('1,2'), or a
        marker selection that is not two markers.

    Examples
    --------
    >>> from tcpe_cli.selection import parse_axis
    >>> vector, markers = parse_axis("0, 3, 4", ("A", "B"))
    >>> vector.tolist(), markers
    ([0.0, 0.6, 0.8], [])
    >>> parse_axis("B,A", ("A", "B"))  # from marker B to marker A
    (None, [1, 0])
    """
    key = text.strip().lower()
    if key in LAB_AXES:
        return np.array(LAB_AXES[key]), []
    m = _VECTOR.match(text)
    if m:
        v = np.array([float(g) for g in m.groups()])
        norm = np.linalg.norm(v)
        if not np.isfinite(norm) or norm == 0:
            raise SelectionError(f"--axis: the vector '{text}' has no direction")
        return v / norm, []
    tokens = [t.strip() for t in text.split(",")]
    if _NUMBERS.match(text) and not all(
        t in labels or t in map(bare_label, labels) for t in tokens
    ):
        raise SelectionError(
            f"--axis: a vector needs three components x,y,z (as '0,1,0'), got {len(tokens)} in "
            f"'{text}'; or give two markers, or a lab axis x, y or z"
        )
    markers = parse_selection(text, labels, "--axis", others=others)
    if len(markers) != 2:
        raise SelectionError(
            f"--axis: expected two markers (first -> second), a lab axis x, y, z or a vector "
            f"'0,1,0', got {len(markers)} markers in '{text}'"
        )
    return None, markers
