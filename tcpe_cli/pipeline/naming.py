"""TCPE names: the labels of a triangle's three markers joined by '-', and back."""

from __future__ import annotations

import re
from collections.abc import Sequence

from ..engine.tcpe import triangle_indices
from ..trial import Trial
from .selection import Selection

__all__ = ["split_tcpe_name", "tcpe_name", "tcpe_names"]


def tcpe_names(trial: Trial, selection: Selection) -> list[str]:
    """One name per TCPE, in the engine's order (:func:`tcpe_name`)."""
    labels = [trial.labels[i] for i in selection.cluster]
    return [tcpe_name([labels[k] for k in tri]) for tri in triangle_indices(len(labels))]


_QUOTED = re.compile(r'"((?:[^"]|"")*)"')  # a quoted label of a TCPE's name


def _quote(label: str) -> str:
    return f'"{label.replace(chr(34), chr(34) * 2)}"' if ("-" in label or '"' in label) else label


def tcpe_name(labels: Sequence[str]) -> str:
    """A TCPE's name: its markers' labels joined by '-', each label that holds a '-' or a '"'
    written in double quotes with its '"' doubled, so that a name splits back into its labels
    (:func:`split_tcpe_name`). Names of labels without either are the labels joined by '-'.

    Examples
    --------
    >>> tcpe_name(["LTH1", "LTH2", "LTH3"])
    'LTH1-LTH2-LTH3'
    >>> print(tcpe_name(["L-TH1", "LTH2", 'T"3']))
    "L-TH1"-LTH2-"T""3"
    """
    return "-".join(_quote(label) for label in labels)


def split_tcpe_name(name: str) -> list[str]:
    """The labels of a TCPE's name (:func:`tcpe_name`).

    Raises
    ------
    ValueError : a name that :func:`tcpe_name` does not write.

    Examples
    --------
    >>> split_tcpe_name('"L-TH1"-LTH2-"T""3"')
    ['L-TH1', 'LTH2', 'T"3']
    """
    labels, i = [], 0
    while True:
        if name.startswith('"', i):
            m = _QUOTED.match(name, i)
            if m is None:
                raise ValueError(f"unbalanced quotes in the TCPE name {name!r}")
            labels.append(m.group(1).replace('""', '"'))
            i = m.end()
        else:
            end = name.find("-", i)
            end = len(name) if end < 0 else end
            if '"' in name[i:end]:
                raise ValueError(f"a quote inside an unquoted label in the TCPE name {name!r}")
            labels.append(name[i:end])
            i = end
        if i == len(name):
            return labels
        if name[i] != "-":
            raise ValueError(f"expected '-' after a quoted label in the TCPE name {name!r}")
        i += 1
