"""Read and write C3D files: marker trajectories to and from a :class:`~tcpe_cli.trial.Trial`.

Reading is done in three steps, because ezc3d (a C++ library) trusts what a file declares:

1. :func:`~tcpe_cli.io.c3d_header.read_c3d_layout` reads the header and the parameters that size
   the data in plain Python and checks the file holds every frame it declares (ezc3d would
   silently return fewer), refusing MIPS files, which ezc3d does not read.
2. ezc3d parses the file in a child process (:mod:`tcpe_cli.io._c3d_worker`) under a time limit
   and a memory cap, so that a crash (SIGSEGV) or a runaway allocation on a corrupt file is an
   error naming the file, not the end of the tool.
3. The raw arrays are interpreted here: labels made unique, units converted to mm, gaps to NaN.

The child costs one interpreter start plus importing numpy and ezc3d (about 0.07 s), then ezc3d's
parse: 0.28 s in all for a 5-minute, 11-marker, 120 Hz trial (6 MB). It hands its arrays back as
plain .npy files in a private folder on a RAM-backed file system (``/dev/shm`` where there is one,
else the temporary folder); the parent maps them, so the only copy made of the points is the one
into the float64 array of the Trial. The folder is removed whatever happens, child crash, time
limit or an interrupt of the parent included; one left by a reader that was killed (SIGKILL) is
removed by the next read that finds it (the reader holds a lock on it while it lives).
"""

from __future__ import annotations

import contextlib
import math
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Self

import numpy as np

try:
    import fcntl
except ImportError:  # Windows: no flock; its folders are left to the system's cleaning
    fcntl = None  # type: ignore[assignment]

from ..errors import InputFileError, OutputError, ParseFailedError, SettingsError
from ..system.files import atomic_path
from ..trial import POINT_KINDS, Trial
from . import _c3d_worker
from .c3d_header import C3DLayout, read_c3d_layout
from .common import (
    UNIT_TO_MM,
    check_input_file,
    check_writable_points,
    notice,
    point_array,
    unique_labels,
)

__all__ = ["read_c3d", "write_c3d", "write_c3d_arrays"]

# Address space allowed to the child: the interpreter with numpy and ezc3d takes about 100 MB;
# ezc3d holds a frame in about 10 times (float files) to 20 times (integer files) its size on
# disk. A corrupt parameter section can make it ask for many GB; the cap turns that into an
# error within a second instead of swapping the machine.
_MEMORY_BASE = 1 << 30
_MEMORY_PER_DATA_BYTE = 64
# The script the child runs; tests point it at scripts that crash or hang on purpose.
_WORKER_SCRIPT = Path(_c3d_worker.__file__)
# The child does no linear algebra: one BLAS thread keeps its start-up and address space small.
_CHILD_THREADS = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
# Where the child leaves its arrays when it exists, is writable and has room: memory, not disk.
_RAM_FOLDER = "/dev/shm"
_SCRATCH_PREFIX = "tcpe-c3d-"
# Each reader holds an flock on this file in its folder while it lives; a folder whose lock
# is free and that has not changed for _ORPHAN_AGE s belongs to a reader that was killed.
_LOCK_NAME = ".reader.lock"
_ORPHAN_AGE = 60.0
# point_kinds' name for a marker listed in POINT:MODELED_MARKERS
_MODELLED = "modelled"


def read_c3d(path: str | os.PathLike[str], *, parse_timeout: float = 60.0) -> Trial:
    """Read the marker trajectories of a C3D file.

    Parameters
    ----------
    path : a C3D file: Intel or DEC processor format, float or scaled-integer data.
    parse_timeout : float, s, how long ezc3d may take to parse the file (``math.inf``: no limit).

    Returns
    -------
    Trial
        ``points`` (n_frames, n_markers, 3) in mm, NaN where ezc3d gives NaN, where the residual
        is negative, or where x, y and z are all exactly 0 (how some Vicon files code gaps);
        ``labels`` from POINT:LABELS, LABELS2... stripped, blank ones named ``M012`` by position,
        repeated ones made unique (``LASI_2``); ``rate`` POINT:RATE; ``first_frame`` header word 4.
        Points that POINT:ANGLES, FORCES, MOMENTS, POWERS, SCALARS or REACTIONS list are not
        markers: only their labels are kept, in ``other_points`` (see :func:`point_kinds`);
        those POINT:MODELED_MARKERS lists stay markers and are named in ``modelled``.

    Raises
    ------
    InputFileError
        Missing, empty or not a C3D file; POINT:UNITS other than mm, cm or m; no points, no
        markers among them, or no frames; any error ezc3d raises, with its message.
    UnsupportedFormatError
        A MIPS (SGI) file.
    TruncatedFileError
        A file shorter than the frames it declares ("truncated: 74 of 89 frames").
    ParseFailedError
        ezc3d crashed, ran out of memory, or did not finish within `parse_timeout`.
    SettingsError
        `parse_timeout` is not positive.

    Warns
    -----
    InputFileWarning
        Blank POINT:UNITS (read as mm), renamed labels, or a missing POINT:RATE; the same
        sentences are kept in ``Trial.warnings``.

    Examples
    --------
    >>> import tempfile
    >>> from tcpe_cli.trial import Trial
    >>> points = np.array([[[1.0, 2.0, 3.0]], [[np.nan, np.nan, np.nan]]])  # frame 2: a gap
    >>> path = Path(tempfile.mkdtemp()) / "trial.c3d"
    >>> write_c3d(Trial(("LASI",), points, rate=100.0, first_frame=7), path)
    >>> trial = read_c3d(path)
    >>> trial.labels, trial.first_frame, trial.missing.ravel().tolist()
    (('LASI',), 7, [False, True])
    """
    with C3DReading(path, parse_timeout=parse_timeout) as reading:
        return reading.trial()


class C3DReading:
    """A C3D file being read: made, it checks the file and starts ezc3d's parse in the child
    process; :meth:`trial` waits for the child and makes the Trial, as :func:`read_c3d` does.

    The caller works on while the child parses (``tcpe run`` imports the engine and the writers
    meanwhile). Use it as a context manager: leaving it, however it is left, kills and reaps the
    child if it still runs and removes its folder. ``parse_timeout`` counts from the child's
    start. The file's errors are raised when it is made, the parse's by :meth:`trial`; both are
    those of :func:`read_c3d`.

    Examples
    --------
    >>> import tempfile
    >>> from tcpe_cli.trial import Trial
    >>> path = Path(tempfile.mkdtemp()) / "trial.c3d"
    >>> write_c3d(Trial(("LASI",), np.ones((2, 1, 3)), rate=100.0), path)
    >>> with C3DReading(path) as reading:  # the parse runs from here...
    ...     reading.trial().n_frames  # ...to here
    2
    """

    def __init__(self, path: str | os.PathLike[str], *, parse_timeout: float = 60.0):
        if not parse_timeout > 0:
            raise SettingsError(f"expected a positive parse_timeout in s, found {parse_timeout!r}")
        self.path = path = check_input_file(path)
        self.layout = layout = read_c3d_layout(path)
        if layout.n_points == 0:
            raise InputFileError("expected 3D points, found none (POINT:USED is 0)", path)
        if layout.n_frames == 0:
            raise InputFileError("expected frames, found none (the file declares 0 frames)", path)
        self._parse_timeout = parse_timeout
        self._limit = _MEMORY_BASE + _MEMORY_PER_DATA_BYTE * layout.data_bytes
        result_bytes = 16 * layout.n_frames * layout.n_points  # float32 x, y, z and residual
        with contextlib.ExitStack() as stack:  # undone here if the child does not start
            self._out = stack.enter_context(_child_folder(result_bytes))
            command = [
                sys.executable,
                "-P",
                os.fspath(_WORKER_SCRIPT),
                os.fspath(path),
                os.fspath(self._out),
                str(self._limit),
            ]
            try:
                self._child = stack.enter_context(_started_child(command))
            except OSError as exc:
                raise ParseFailedError(
                    f"could not start the C3D parser process: {exc}", path
                ) from exc
            self._started = time.monotonic()
            self._stack = stack.pop_all()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Stop the child if it still runs and remove its folder (done on leaving the block)."""
        self._stack.close()

    def trial(self) -> Trial:
        """Wait for the child; return the file's Trial, or raise naming the file."""
        return _trial_from_raw(self.raw(), self.layout, self.path)

    def raw(self) -> dict[str, np.ndarray]:
        """Wait for the child; return its arrays, uninterpreted, or raise naming the file.

        ``points`` comes back already as the Trial holds it: (n_frames, n_points, 3) float64, C
        order, converted from the child's float32 file while it is mapped; the rest as the child
        saved them.
        """
        path, out, timeout = self.path, self._out, self._parse_timeout
        elapsed = time.monotonic() - self._started
        left = None if math.isinf(timeout) else max(0.0, timeout - elapsed)
        try:
            _, stderr = self._child.communicate(timeout=left)
        except subprocess.TimeoutExpired:
            raise ParseFailedError(
                f"the C3D parser did not finish within {timeout:g} s", path
            ) from None
        code = self._child.returncode
        if code < 0:
            raise ParseFailedError(f"the C3D parser crashed ({_signal_name(-code)})", path)
        if code == _c3d_worker.EXIT_REJECTED:
            error = out / _c3d_worker.ERROR
            reason = error.read_text("utf-8").strip() if error.exists() else "no reason given"
            raise InputFileError(f"ezc3d could not read the file: {reason}", path)
        if code == _c3d_worker.EXIT_OUT_OF_MEMORY:
            raise ParseFailedError(
                f"the C3D parser ran out of memory ({self._limit / 2**30:.1f} GiB allowed for "
                f"{self.layout.data_bytes} bytes of declared data): the parameter section is "
                "probably corrupt",
                path,
            )
        if code != _c3d_worker.EXIT_OK:
            lines = stderr.decode("utf-8", "replace").strip().splitlines()
            detail = f": {lines[-1]}" if lines else ""
            raise ParseFailedError(
                f"the C3D parser process failed (exit code {code}){detail}", path
            )
        return _load_result(out)


def _scratch_folder(n_bytes: int) -> str | None:
    """The folder to make the child's scratch folder in: :data:`_RAM_FOLDER` if it is a folder
    this process may write with twice `n_bytes` free, else None (:mod:`tempfile`'s choice)."""
    try:
        stats = os.statvfs(_RAM_FOLDER)
    except (AttributeError, OSError):  # no statvfs (Windows), no such folder
        return None
    if not (os.path.isdir(_RAM_FOLDER) and os.access(_RAM_FOLDER, os.W_OK | os.X_OK)):
        return None
    # other processes share it (a container's is often only 64 MB): keep a margin
    if stats.f_bavail * stats.f_frsize < 2 * n_bytes + (1 << 20):
        return None
    return _RAM_FOLDER


@contextlib.contextmanager
def _child_folder(n_bytes: int) -> Iterator[Path]:
    """A new private folder for the child's `n_bytes` of arrays, removed on leaving, however
    left; this reader holds its lock until then. Folders of killed readers are removed first."""
    root = _scratch_folder(n_bytes)
    _remove_orphans(tempfile.gettempdir() if root is None else root)
    with (
        tempfile.TemporaryDirectory(prefix=_SCRATCH_PREFIX, dir=root) as tmp,
        open(os.path.join(tmp, _LOCK_NAME), "wb") as lock,  # closed (unlocked) before removal
    ):
        if fcntl is not None:
            with contextlib.suppress(OSError):  # a file system without locks: never swept
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        yield Path(tmp)


def _remove_orphans(root: str) -> None:
    """Remove this user's reader folders in `root` that no living reader holds (POSIX)."""
    if fcntl is None:
        return
    now = time.time()
    try:
        entries = list(os.scandir(root))
    except OSError:
        return
    for entry in entries:
        if not entry.name.startswith(_SCRATCH_PREFIX):
            continue
        try:
            info = entry.stat(follow_symlinks=False)
            if (
                not stat.S_ISDIR(info.st_mode)
                or info.st_uid != os.getuid()
                or now - info.st_mtime < _ORPHAN_AGE  # maybe a reader between mkdtemp and flock
            ):
                continue
            # a folder without the lock file is not one this reader made: left alone
            lock = os.open(os.path.join(entry.path, _LOCK_NAME), os.O_RDONLY | os.O_NOFOLLOW)
        except OSError:
            continue
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held: its reader is alive
            pass
        else:
            shutil.rmtree(entry.path, ignore_errors=True)
        finally:
            os.close(lock)


@contextlib.contextmanager
def _started_child(command: list[str]) -> Iterator[subprocess.Popen]:
    """`command` started as the child; on leaving, however left (the time limit,
    KeyboardInterrupt, any other exception, or no wait at all), a child still running is killed
    and reaped, so it can write nothing more into its folder once the folder is being removed.
    (:func:`subprocess.run` only kills it on an interrupt, and does not wait for it to end.)"""
    with subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env={**os.environ, **_CHILD_THREADS},
    ) as child:
        try:
            yield child
        finally:
            if child.returncode is None:
                child.kill()
                child.communicate()  # drains the pipes and reaps the child


def _load_result(out: Path) -> dict[str, np.ndarray]:
    """The child's arrays, read from `out`; none of them maps a file there any more (Windows
    could not remove the folder while one did)."""
    raw = {
        name: np.load(out / f"{name}.npy", allow_pickle=False)
        for name in _c3d_worker.ARRAYS
        if name != "points"
    }
    # (n_frames, n_points, 3) float64, C order, from (3, n_points, n_frames) float32: the copy
    # the Trial needs anyway, made straight from the file's pages instead of after a read
    mapped = np.load(out / "points.npy", mmap_mode="r", allow_pickle=False)
    raw["points"] = np.ascontiguousarray(mapped.transpose(2, 1, 0), dtype=np.float64)
    del mapped
    return raw


def _signal_name(number: int) -> str:
    """'signal 11, SIGSEGV' (or just 'signal 11' for a number the platform does not name)."""
    try:
        return f"signal {number}, {signal.Signals(number).name}"
    except ValueError:
        return f"signal {number}"


def _trial_from_raw(raw: dict[str, np.ndarray], layout: C3DLayout, path: Path) -> Trial:
    """Interpret the child's arrays: shapes checked, gaps to NaN, mm, unique labels."""
    points = raw["points"]  # (n_frames, n_points, 3) float64, C order, this reader's own copy
    residuals = raw["residuals"].T  # (n_frames, n_points)
    if (
        points.shape[:2] != (layout.n_frames, layout.n_points)
        or residuals.shape != points.shape[:2]
    ):
        raise InputFileError(
            f"expected {layout.n_frames} frames of {layout.n_points} points as the file declares, "
            f"ezc3d returned {points.shape[0]} frames of {points.shape[1]} points",
            path,
        )
    notes: list[str] = []

    gap = ~np.isfinite(points).all(axis=-1) | (residuals < 0) | (points == 0.0).all(axis=-1)
    points[gap] = np.nan

    names = [str(s) for s in raw["labels"][: layout.n_points]]
    names += [""] * (layout.n_points - len(names))
    labels, renamed = unique_labels(names)
    for message in renamed:
        notice(f"POINT:LABELS: {message}", notes, path)
    kinds = point_kinds(names, raw["kinds"])
    markers = [i for i, kind in enumerate(kinds) if kind is None or kind == _MODELLED]
    if not markers:  # so no kind is None
        named = dict.fromkeys(k for k in kinds if k is not None)
        found = ", ".join(f"{kinds.count(k)} {k} (POINT:{k.upper()})" for k in named)
        raise InputFileError(f"expected markers, found none: the file's points are {found}", path)
    other_points = {
        kind: tuple(label for label, k in zip(labels, kinds) if k == kind) for kind in POINT_KINDS
    }
    modelled = frozenset(label for label, k in zip(labels, kinds) if k == _MODELLED)
    if len(markers) < len(labels):  # the Trial keeps the markers' points only
        points = points[:, markers]
        labels = [labels[i] for i in markers]

    units = str(raw["units"][0]).strip() if raw["units"].size else ""
    if not units:
        units = "mm"
        notice("POINT:UNITS is blank: coordinates read as mm", notes, path)
    elif units.lower() in UNIT_TO_MM:
        units = units.lower()
    else:
        raise InputFileError(f"expected POINT:UNITS 'mm', 'cm' or 'm', found {units!r}", path)
    points *= UNIT_TO_MM[units]

    rate = float(raw["rate"][0]) if raw["rate"].size else float("nan")
    if not (np.isfinite(rate) and rate > 0):
        if not (np.isfinite(layout.rate) and layout.rate > 0):
            raise InputFileError(
                f"expected a positive frame rate in POINT:RATE or the header, found "
                f"{rate:g} and {layout.rate:g}",
                path,
            )
        notice(
            f"POINT:RATE is missing or not positive: used the header's {layout.rate:g} Hz",
            notes,
            path,
        )
        rate = float(layout.rate)

    return Trial(
        labels=tuple(labels),
        points=points,
        rate=rate,
        first_frame=layout.first_frame,
        source=path,
        units=units,
        warnings=tuple(notes),
        other_points=other_points,
        modelled=modelled,
    )


def point_kinds(names: Sequence[str], declared: np.ndarray) -> list[str | None]:
    """The kind of each point: a :data:`~tcpe_cli.trial.POINT_KINDS` key, ``'modelled'`` for
    a modelled marker, None for a marker.

    Parameters
    ----------
    names : the points' labels as POINT:LABELS gives them, in the file's order.
    declared : (n, 2) str ndarray, (parameter, label) pairs from POINT:ANGLES, FORCES...
        (:data:`~tcpe_cli.io._c3d_worker.KIND_PARAMETERS`).

    A declared label names the point of the same label (both stripped), else the one point
    whose label without a 'Subject:' prefix is the same; a declared label that names no point
    is ignored. A point declared as a model output and a modelled marker is a model output.

    Examples
    --------
    >>> declared = np.array([["ANGLES", "Ann:LHipAngles"], ["MODELED_MARKERS", "LHJC"]])
    >>> point_kinds(["Ann:LASI", "Ann:LHipAngles", "Ann:LHJC"], declared)
    [None, 'angles', 'modelled']
    """
    stripped = [name.strip() for name in names]
    bare: dict[str, list[int]] = {}
    for i, name in enumerate(stripped):
        bare.setdefault(name.rpartition(":")[2], []).append(i)
    kinds: list[str | None] = [None] * len(names)
    for parameter, label in declared.tolist():
        kind = _MODELLED if parameter == "MODELED_MARKERS" else parameter.lower()
        label = label.strip()
        if not label:
            continue
        hits = [i for i, name in enumerate(stripped) if name == label]
        if not hits and len(bare.get(label.rpartition(":")[2], [])) == 1:
            hits = bare[label.rpartition(":")[2]]
        for i in hits:
            if kinds[i] is None or kinds[i] == _MODELLED:
                kinds[i] = kind
    return kinds


def write_c3d(trial: Trial, path: str | os.PathLike[str]) -> None:
    """Write a trial's marker trajectories to a C3D file (Intel, float, POINT:UNITS 'mm').

    Gaps are written as coordinates 0 with residual -1, the C3D mark of an invalid sample, so
    :func:`read_c3d` reads them back as NaN. The file is written under a temporary name in the
    same folder and then moved into place: no partial file is ever left at `path`.

    Parameters
    ----------
    trial : the trial; ``trial.first_frame`` becomes header word 4.
    path : the file to write (replaced if it exists).

    Raises
    ------
    OutputError
        Infinite coordinates, frame numbers beyond the header's 16 bits (first_frame 0 to
        65535, at most 65535 frames), or a folder that cannot be written.
    """
    path = Path(path)
    check_writable_points(trial.points, path)
    missing = trial.missing
    points = np.where(missing[..., None], 0.0, trial.points)
    residuals = np.where(missing, -1.0, 0.0)
    write_c3d_arrays(
        path,
        trial.labels,
        points,
        trial.rate,
        residuals=residuals,
        first_frame=trial.first_frame,
        units="mm",
    )


def write_c3d_arrays(
    path: str | os.PathLike[str],
    labels: Sequence[str],
    points: np.ndarray,
    rate: float,
    *,
    residuals: np.ndarray | None = None,
    first_frame: int = 1,
    units: str = "mm",
) -> None:
    """Write exactly the given arrays to a C3D file, without interpreting them.

    The lower-level writer behind :func:`write_c3d`, also used to make test files with what a
    trial cannot hold (gaps coded as zeros, blank or other units, repeated labels).

    Parameters
    ----------
    path : the file to write (replaced if it exists).
    labels : one per point, written to POINT:LABELS (and LABELS2... beyond 255).
    points : (n_frames, n_points, 3) ndarray, in `units`, written as float32.
    rate : float, Hz, POINT:RATE.
    residuals : (n_frames, n_points) ndarray, or None for all 0 (valid).
    first_frame : header word 4; 0 is written as 0 (non-standard, as some writers do).
    units : POINT:UNITS, written as given ('' for blank).

    Raises
    ------
    OutputError
        Frame numbers that do not fit the header, mismatched shapes, or a write that fails.
    """
    path = Path(path)
    points = point_array(points, labels, path)
    n_frames, n_points = points.shape[:2]
    if residuals is None:
        residuals = np.zeros((n_frames, n_points))
    residuals = np.asarray(residuals, dtype=np.float64)
    if residuals.shape != (n_frames, n_points):
        raise OutputError(
            f"{path}: expected residuals {(n_frames, n_points)}, found {residuals.shape}"
        )
    last_frame = first_frame + n_frames - 1
    if first_frame < 0 or last_frame > 0xFFFF:
        raise OutputError(
            f"{path}: the C3D header holds frame numbers 0 to 65535, the trial runs from frame "
            f"{first_frame} to {last_frame}"
        )

    import ezc3d  # here only: files are read in the parser's child, so a run never loads it

    c3d = ezc3d.c3d()
    point = c3d["parameters"]["POINT"]
    point["RATE"]["value"] = [float(rate)]
    point["LABELS"]["value"] = [str(label) for label in labels]
    point["UNITS"]["value"] = [units] if units else []
    data = np.ones((4, n_points, n_frames))
    data[:3] = points.transpose(2, 1, 0)
    c3d["data"]["points"] = data
    c3d["data"]["meta_points"] = {"residuals": residuals.T[np.newaxis]}
    # ezc3d keeps the first frame 0-based and writes it + 1, unless told to write it as is
    c3d["header"]["points"]["first_frame"] = max(first_frame - 1, 0)
    with atomic_path(path, suffix=".c3d", make_folder=False) as tmp:
        try:
            c3d.write(os.fspath(tmp), first_frame_as_zero=first_frame == 0)
        except (RuntimeError, ValueError, TypeError) as exc:
            raise OutputError(f"{path}: ezc3d could not write the file: {exc}") from exc
