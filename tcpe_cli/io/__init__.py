"""Trial files in and out: C3D and Vicon Nexus CSV.

:func:`read_trial` chooses the reader by the file's suffix; the writers are what the sample-data
simulator uses, and round-trip with the readers (``read_c3d(write_c3d(t))`` equals ``t`` to
float32 precision, the CSV to its 6 printed decimals; gaps stay NaN).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Self

from ..errors import InputFileError, TcpeError
from ..trial import Trial
from .c3d import C3DReading, read_c3d, write_c3d
from .common import InputFileWarning, check_input_file
from .vicon_csv import read_vicon_csv, write_vicon_csv

__all__ = [
    "SUFFIXES",
    "InputFileWarning",
    "TrialReading",
    "read_c3d",
    "read_trial",
    "read_vicon_csv",
    "start_reading",
    "write_c3d",
    "write_vicon_csv",
]

#: The suffixes :func:`read_trial` reads, compared case-insensitively.
SUFFIXES = (".c3d", ".csv")


def read_trial(path: str | os.PathLike[str], *, parse_timeout: float = 60.0) -> Trial:
    """Read a trial from a C3D file or a Vicon Nexus CSV export, chosen by suffix.

    Parameters
    ----------
    path : a ``.c3d`` or ``.csv`` file (any case: ``.C3D`` too).
    parse_timeout : float, s, how long the C3D parser may take (ignored for CSV).

    Returns
    -------
    Trial
        Points in mm, NaN for gaps; see :func:`read_c3d` and :func:`read_vicon_csv`.

    Raises
    ------
    InputFileError
        A missing path, a folder, an empty file, an unsupported suffix, or what the reader
        raises (its subclasses included).

    Examples
    --------
    A CSV export written and read back (the suffix in any case):

    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from tcpe_cli.io import read_trial, write_vicon_csv
    >>> from tcpe_cli.trial import Trial
    >>> trial = Trial(("LASI", "RASI"), np.arange(12.0).reshape(2, 2, 3), rate=100.0)
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = Path(folder) / "trial.CSV"
    ...     write_vicon_csv(trial, path, subject="Ann")
    ...     read_trial(path).labels
    ('LASI', 'RASI')
    """
    path = Path(path)
    check_input_file(path)  # a missing path or a folder is said so first
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputFileError(
            f"expected a file ending in {' or '.join(SUFFIXES)} (any case), found "
            f"{path.suffix or 'no suffix'!r}",
            path,
        )
    if suffix == ".c3d":
        return read_c3d(path, parse_timeout=parse_timeout)
    return read_vicon_csv(path)


class TrialReading:
    """A trial file being read (:func:`start_reading`): ``trial()`` gives its Trial.

    A C3D file's parse is started when this is made, in the parser's child process
    (:class:`~tcpe_cli.io.c3d.C3DReading`), and runs while the caller works on; a CSV file is
    read by ``trial()``. Where the parse cannot be started (a missing file, a bad header, a bad
    ``parse_timeout``...), nothing is raised here: ``trial()`` then reads the file as
    :func:`read_trial` does and raises its error, so the caller's own checks, made in between,
    come first, as they would without the head start.

    Use it as a context manager: leaving it stops a parse still running and removes its files.
    """

    def __init__(self, path: str | os.PathLike[str], *, parse_timeout: float = 60.0):
        self.path = Path(path)
        self.parse_timeout = parse_timeout
        self._c3d: C3DReading | None = None
        if self.path.suffix.lower() == ".c3d":
            try:
                self._c3d = C3DReading(self.path, parse_timeout=parse_timeout)
            except (TcpeError, OSError):
                pass  # read_trial raises it again, from trial()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop a parse still running and remove its files (done on leaving the block)."""
        if self._c3d is not None:
            self._c3d.close()

    def trial(self) -> Trial:
        """The file's Trial (waiting for the parse), or the error :func:`read_trial` raises."""
        if self._c3d is not None:
            return self._c3d.trial()
        return read_trial(self.path, parse_timeout=self.parse_timeout)


def start_reading(path: str | os.PathLike[str], *, parse_timeout: float = 60.0) -> TrialReading:
    """Start reading a trial file; its Trial comes from ``.trial()``, as :func:`read_trial`
    would give it. See :class:`TrialReading`.

    Examples
    --------
    >>> import tempfile
    >>> from pathlib import Path
    >>> import numpy as np
    >>> from tcpe_cli.io import start_reading, write_c3d
    >>> from tcpe_cli.trial import Trial
    >>> path = Path(tempfile.mkdtemp()) / "trial.c3d"
    >>> write_c3d(Trial(("LASI", "RASI"), np.ones((3, 2, 3)), rate=100.0), path)
    >>> with start_reading(path) as reading:  # ezc3d parses in its child meanwhile
    ...     reading.trial().labels
    ('LASI', 'RASI')
    """
    return TrialReading(path, parse_timeout=parse_timeout)
