"""A note of the analysis that Python warns about as a particular :class:`~tcpe_cli.errors.TcpeWarning`.

An analysis' notes are text (they go into the report, and ``tcpe run`` prints them as ``tcpe:
warning: ...``); the Python API warns each as a TcpeWarning. A :class:`Note` is such a text that
also names the subclass to warn it as, so that a caller can filter one kind of note
(``warnings.simplefilter("ignore", tcpe_cli.errors.StaticMotionWarning)``) without matching its
words. It is a ``str``: the report, the JSON and every comparison see its text; it keeps its
category when pickled (a batch worker's notes reach the parent whole).
"""

from __future__ import annotations

from typing import Self

from ..errors import TcpeWarning

__all__ = ["Note", "warning_category"]


class Note(str):
    """A note's text and the :class:`~tcpe_cli.errors.TcpeWarning` subclass Python warns it as.

    Parameters
    ----------
    text : the note.
    category : the class (:class:`~tcpe_cli.errors.StaticMotionWarning`...); a class pickles
        by its name, so a note keeps it through a batch worker's pickle.

    Examples
    --------
    >>> import pickle
    >>> from tcpe_cli.errors import StaticMotionWarning
    >>> from tcpe_cli.pipeline.notes import Note
    >>> note = Note("the static trial is not still", StaticMotionWarning)
    >>> note == "the static trial is not still", pickle.loads(pickle.dumps(note)).category
    (True, <class 'tcpe_cli.errors.StaticMotionWarning'>)
    """

    category: type[TcpeWarning]

    def __new__(cls, text: str, category: type[TcpeWarning] = TcpeWarning) -> Self:
        note = super().__new__(cls, text)
        note.category = category
        return note

    def __reduce__(self):
        return (Note, (str(self), self.category))


def warning_category(note: str) -> type[TcpeWarning]:
    """The class to warn a note as: its :attr:`Note.category`, or
    :class:`~tcpe_cli.errors.TcpeWarning` for a plain text.

    Examples
    --------
    >>> from tcpe_cli.errors import StaticMotionWarning
    >>> from tcpe_cli.pipeline.notes import Note, warning_category
    >>> warning_category("12 of 100 frames had no rigid-body estimate").__name__
    'TcpeWarning'
    >>> warning_category(Note("not still", StaticMotionWarning)).__name__
    'StaticMotionWarning'
    """
    return note.category if isinstance(note, Note) else TcpeWarning
