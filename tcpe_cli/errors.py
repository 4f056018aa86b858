"""The exceptions tcpe-cli raises.

The library raises; only :mod:`tcpe_cli.cli` turns an error into one line on stderr and an exit
code. Each error also inherits the built-in it resembles, so callers that catch ``ValueError`` or
``OSError`` keep working::

    TcpeError                         base of everything the tool raises on purpose
    ├── InputFileError (ValueError)   a file that cannot be read as a trial; carries path and line
    │   ├── UnsupportedFormatError    a valid file of a kind the tool does not read (MIPS C3D, ...)
    │   ├── TruncatedFileError        a file shorter than the data it declares
    │   └── ParseFailedError          the C3D parser crashed or timed out on the file
    ├── SelectionError (ValueError)   a marker selection that does not fit the trial
    ├── SettingsError (ValueError)    settings that cannot be used (threshold, axis, ref frame...)
    └── OutputError (OSError)         outputs that cannot be written

A frame that cannot be estimated is not an error: it is NaN in the results and counted. What a
reader works around (blank units, renamed labels...) is an :class:`InputFileWarning` (a
UserWarning), its text also kept in ``Trial.warnings``.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "InputFileError",
    "InputFileWarning",
    "OutputError",
    "ParseFailedError",
    "SelectionError",
    "SettingsError",
    "TcpeError",
    "TruncatedFileError",
    "UnsupportedFormatError",
]


class TcpeError(Exception):
    """Base class of the errors tcpe-cli raises on purpose.

    Examples
    --------
    Catch every error of the tool, and only those (a bug stays a traceback):

    >>> import tcpe_cli
    >>> try:
    ...     tcpe_cli.read_trial("no_such_trial.c3d")
    ... except tcpe_cli.TcpeError as error:
    ...     print(f"{type(error).__name__}: {error}")
    InputFileError: no_such_trial.c3d: no such file
    """


class InputFileError(TcpeError, ValueError):
    """A file that cannot be read as a trial.

    Parameters
    ----------
    message : what was expected and what was found.
    path : the file.
    line : 1-based line number, for text files, when known.

    Examples
    --------
    >>> from tcpe_cli.errors import InputFileError
    >>> error = InputFileError("expected a number, found 'x'", "trial.csv", line=4)
    >>> print(error)
    trial.csv, line 4: expected a number, found 'x'
    >>> isinstance(error, ValueError), error.line
    (True, 4)
    """

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.message = message
        self.path = Path(path) if path is not None else None
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = ""
        if self.path is not None:
            where = f"{self.path}"
            if self.line is not None:
                where += f", line {self.line}"
            where += ": "
        return where + self.message

    def __reduce__(self):  # keep path and line across process boundaries (batch workers)
        return (type(self), (self.message, self.path, self.line))


class UnsupportedFormatError(InputFileError):
    """A file of a kind or variant that the tool does not read.

    Examples
    --------
    >>> from tcpe_cli.errors import InputFileError, UnsupportedFormatError
    >>> error = UnsupportedFormatError("a MIPS (big-endian floating point) C3D file", "a.c3d")
    >>> isinstance(error, InputFileError), str(error)
    (True, 'a.c3d: a MIPS (big-endian floating point) C3D file')
    """


class TruncatedFileError(InputFileError):
    """A file shorter than the data it declares.

    Examples
    --------
    >>> from tcpe_cli.errors import TruncatedFileError
    >>> print(TruncatedFileError("declares 1200 frames, holds 800", "trial.c3d"))
    trial.c3d: declares 1200 frames, holds 800
    """


class ParseFailedError(InputFileError):
    """The C3D parser crashed or did not finish within its time limit.

    Examples
    --------
    >>> from tcpe_cli.errors import ParseFailedError
    >>> print(ParseFailedError("the C3D parser did not finish in 60 s", "trial.c3d"))
    trial.c3d: the C3D parser did not finish in 60 s
    """


class SelectionError(TcpeError, ValueError):
    """A marker selection that does not fit the trial.

    Examples
    --------
    >>> from pathlib import Path
    >>> import tcpe_cli
    >>> path = Path(tcpe_cli.__file__).parents[1] / "sample_data" / "pendulum_trial1.c3d"
    >>> try:
    ...     tcpe_cli.analyse(path, cluster=[4, 5, 40])
    ... except tcpe_cli.SelectionError as error:
    ...     print(error)
    --cluster: index 40 is out of range: this trial has markers 0-10 (0-based)
    """


class SettingsError(TcpeError, ValueError):
    """Settings that cannot be used with this trial.

    Examples
    --------
    >>> import tcpe_cli
    >>> try:
    ...     tcpe_cli.batch("sample_data", jobs=0)
    ... except tcpe_cli.SettingsError as error:
    ...     print(error)
    --jobs must be at least 1, got 0
    """


class OutputError(TcpeError, OSError):
    """Outputs that cannot be written.

    Examples
    --------
    >>> from tcpe_cli.errors import OutputError
    >>> error = OutputError("results/trial1.tcpe.parquet: No space left on device")
    >>> isinstance(error, OSError)
    True
    """


class InputFileWarning(UserWarning):
    """A reader worked around something in a file (blank units, renamed labels...).

    The warning reads ``FILE: message``; the message alone is kept in
    :attr:`tcpe_cli.trial.Trial.warnings`. The command line does not let these warnings through:
    it prints each trial's kept messages once, as ``tcpe: warning: FILE: message``.

    Examples
    --------
    >>> import warnings
    >>> from tcpe_cli.errors import InputFileWarning
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter("ignore", InputFileWarning)  # the reader's notes, silenced
    ...     warnings.warn("trial.c3d: POINT:UNITS is blank: coordinates read as mm",
    ...                   InputFileWarning)
    """
