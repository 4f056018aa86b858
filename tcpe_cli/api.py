"""The Python API: :func:`analyse` a trial, get a :class:`Result` of DataFrames and objects.

The same analysis as ``tcpe run``, built on the same layers (:func:`~tcpe_cli.io.read_trial`,
:func:`~tcpe_cli.pipeline.prepare`, :mod:`tcpe_cli.table1`, :mod:`tcpe_cli.output`), without
printing: what the command prints as warnings reaches a caller through :func:`warnings.warn`,
as an :class:`~tcpe_cli.errors.InputFileWarning` (the reader's) or a :class:`TcpeWarning` (the
analysis'), and errors are the exceptions of :mod:`tcpe_cli.errors`.
"""

from __future__ import annotations

import json
import numbers
import os
import warnings
from collections.abc import Sequence
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import SelectionError
from .files import sha256_of
from .io import read_trial
from .output.parquet import TriangleTableWriter, frame_table
from .output.paths import output_paths
from .output.report import report_json, report_markdown
from .pipeline import DEFAULT_REFERENCE, Settings, TrialResult, prepare
from .table1 import TABLE_METHODS, Report, table1, trial_errors
from .trial import Trial

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure
    from scipy.spatial.transform import Rotation

__all__ = ["Result", "TableReport", "TcpeWarning", "analyse"]

#: What a selection may be given as: the CLI's text, or a list of labels or 0-based indices.
MarkerSelection = str | Sequence[str | int]


class _Default(str):
    """A default selection: the same text as :data:`~tcpe_cli.pipeline.DEFAULT_REFERENCE`, but
    told apart from that text passed on purpose (``reference="markers1-4"``), which is the
    caller's choice, as it is when typed on the command line."""

    __slots__ = ()


#: The default of ``reference``: markers 1-4, used only where they are rigid.
_DEFAULT_REFERENCE = _Default(DEFAULT_REFERENCE)


class TcpeWarning(UserWarning):
    """What the analysis notices and ``tcpe run`` prints as ``tcpe: warning: ...``: a large
    share of frames without an estimate, a method not available for the cluster, a reference
    that is not rigid... Filter it as any warning:
    ``warnings.simplefilter("ignore", tcpe_cli.TcpeWarning)``."""


def _selection_text(value: MarkerSelection | None, labels: tuple[str, ...], option: str,
                    *, axis: bool = False) -> str | None:  # fmt: skip
    """A selection in the form :func:`~tcpe_cli.selection.parse_selection` takes.

    A string is kept as it is. In a list, an index ``i`` becomes ``markers{i+1}``, a label is
    kept where the parser reads it back as that label, and is otherwise (a ',' in it, spaces
    around it) written by its position. For the axis, a list of three numbers with a float among
    them is a vector.
    """
    if value is None or isinstance(value, str):
        return None if value is None else str(value)  # a plain str, not the _Default
    items = list(np.asarray(value).tolist() if isinstance(value, np.ndarray) else value)
    if axis and len(items) == 3 and any(isinstance(v, float) for v in items) and all(
            isinstance(v, numbers.Real) and not isinstance(v, bool) for v in items):  # fmt: skip
        return ",".join(repr(float(v)) for v in items)
    tokens = []
    for item in items:
        if isinstance(item, numbers.Integral) and not isinstance(item, bool):
            i = int(item)
            if not 0 <= i < len(labels):
                raise SelectionError(
                    f"{option}: index {i} is out of range: this trial has markers 0-"
                    f"{len(labels) - 1} (0-based)"
                )
            tokens.append(f"markers{i + 1}")
        elif isinstance(item, str):
            plain = item and "," not in item and item.strip() == item
            if not plain and item in labels:
                tokens.append(f"markers{labels.index(item) + 1}")
            elif not plain:
                raise SelectionError(f"{option}: no marker {item!r} in this trial. "
                                     f"Available: {', '.join(labels)}")  # fmt: skip
            else:
                tokens.append(item)
        else:
            raise TypeError(f"{option}: a selection is a string or a list of labels or 0-based "
                            f"indices, got an item {item!r}")  # fmt: skip
    return ",".join(tokens)


class TableReport:
    """Table 1 of a trial, as a notebook shows it: the :class:`~tcpe_cli.table1.Report` with
    its JSON form, a DataFrame and Markdown and HTML reprs.

    Every attribute of the Report (``kind``, ``methods``, ``warnings``...) is read through.

    Examples
    --------
    >>> from tcpe_cli.table1 import table1
    >>> report = TableReport(table1([], "pooled"))
    >>> report.kind.value, report.to_dict()["no_trial"]
    ('empty', 'no trial could be processed')
    """

    def __init__(self, report: Report):
        self.report = report

    def __getattr__(self, name: str) -> Any:
        if name == "report":  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.report, name)

    def to_dict(self) -> dict:
        """The JSON report ``<stem>.tcpe-report.json`` as a dict (NaN as None)."""
        return json.loads(report_json(self.report))

    def to_frame(self) -> pd.DataFrame:
        """Table 1 as a DataFrame: one row a method (:data:`~tcpe_cli.table1.TABLE_METHODS`),
        one column a value of its row (deg and %; NaN where the method is not available)."""
        import pandas as pd

        rows = {m: self.report.methods[m] for m in TABLE_METHODS if m in self.report.methods}
        frame = pd.DataFrame.from_dict(rows, orient="index")
        frame.index.name = "method"
        return frame

    def _repr_markdown_(self) -> str:
        return report_markdown(self.report)

    def _repr_html_(self) -> str:
        from .output.html import table1_html

        return table1_html(self.report)

    def __repr__(self) -> str:
        return f"<TableReport {self.report.trial!r}: {self.report.kind.value}>"


class Result:
    """One analysed trial: its per-frame table, Table 1, per-TCPE table, rotations, figures.

    Made by :func:`analyse`; the tables are those ``tcpe run`` writes.

    Attributes
    ----------
    trial_result : the :class:`~tcpe_cli.pipeline.TrialResult` (with the per-TCPE arrays).
    metadata : the settings and selection, as the Parquet files record them.
    report : :class:`TableReport`, Table 1 of the trial.
    name : the trial's name (its file's stem, or 'trial').

    Examples
    --------
    >>> from pathlib import Path
    >>> import tcpe_cli
    >>> path = Path(tcpe_cli.__file__).parents[1] / "sample_data" / "pendulum_trial1.c3d"
    >>> result = tcpe_cli.analyse(path, cluster="markers5-11")
    >>> result.frames[["frame", "phi_true", "phi_combined"]].shape[1]
    3
    >>> table = result.report.to_frame()  # Table 1, one row a method
    >>> bool(table.loc["combined", "rmse"] < table.loc["all", "rmse"])
    True
    >>> len(result.rotations("combined")) == int(result.frames["q_combined_w"].notna().sum())
    True
    >>> sorted(result.triangles().columns)[:3]
    ['E_norm', 'N_E', 'N_combined']
    """

    def __init__(self, trial_result: TrialResult, metadata: dict, report: Report, name: str,
                 source: Path | None, parse_timeout: float, threads: int | None):  # fmt: skip
        self.trial_result = trial_result
        self.metadata = metadata
        self.report = TableReport(report)
        self.name = name
        self._source = source
        self._parse_timeout = parse_timeout
        self._threads = threads

    def __repr__(self) -> str:
        tr = self.trial_result
        return (f"<Result {self.name!r}: {tr.trial.n_frames} frames, {len(tr.tcpe_labels)} "
                f"TCPEs, {self.report.kind.value}>")  # fmt: skip

    @cached_property
    def frames(self) -> pd.DataFrame:
        """The per-frame table: the columns and values of ``<stem>.tcpe.parquet``, the metadata
        dict in ``DataFrame.attrs``."""
        frame = frame_table(self.trial_result).to_pandas()
        frame.attrs = json.loads(json.dumps(self.metadata))
        return frame

    def triangles(self) -> pd.DataFrame:
        """The per-TCPE table: one row a frame and TCPE, the columns of
        ``<stem>.tcpe-triangles.parquet`` (``tcpe`` a categorical of the TCPE names)."""
        import pandas as pd

        tr = self.trial_result
        r = tr.result
        n_frames, n_tcpes = r.valid.shape
        columns: dict[str, Any] = {
            "frame": np.repeat(tr.trial.frames.astype(np.int64), n_tcpes),
            "tcpe": pd.Categorical.from_codes(
                np.tile(np.arange(n_tcpes, dtype=np.int32), n_frames), tr.tcpe_labels
            ),
        }
        for name, _ in TriangleTableWriter.SCHEMA_FIELDS[2:]:
            columns[name] = np.asarray(getattr(r, name)).ravel()
        frame = pd.DataFrame(columns)
        frame.attrs = json.loads(json.dumps(self.metadata))
        return frame

    def rotations(self, method: str) -> Rotation:
        """A method's whole rotations, as one scipy ``Rotation`` per frame with an estimate.

        Parameters
        ----------
        method : one of :data:`~tcpe_cli.engine.METHODS` ('all', 'combined', 'E', 'dphi',
            'HD', 'RB', 'true').

        Returns
        -------
        Rotation : of the frames where the method has an estimate, in frame order (scipy holds
            no missing rotation): ``result.frames[f"q_{method}_w"].notna()`` marks them. The
            Parquet's quaternions are scalar first (``_w, _x, _y, _z``), scipy's scalar last.

        Raises
        ------
        ValueError : an unknown method, or 'true' without reference markers.
        """
        from scipy.spatial.transform import Rotation

        quaternions = self.trial_result.result.quaternions
        if method not in quaternions:
            raise ValueError(f"method must be one of {', '.join(quaternions)}, got {method!r}")
        q = np.asarray(quaternions[method], dtype=np.float64)  # (n_frames, 4), w x y z
        q = q[np.isfinite(q).all(-1)]
        return Rotation.from_quat(q[:, [1, 2, 3, 0]])

    def figures(self) -> dict[str, Figure]:
        """The trial's figures as matplotlib Figures, by name ('angles', 'strain', 'rotation',
        'selection'); nothing is written. They are not registered with pyplot: show one in a
        notebook by ending a cell with it, or save it with ``fig.savefig``."""
        from .output.figure_data import summarise_trial
        from .output.figures import FIGURE_SIZES, draw_figure

        data = summarise_trial(self.trial_result)
        return {key: draw_figure(key, self.trial_result, self.name, data) for key in FIGURE_SIZES}

    def save(self, folder: str | os.PathLike[str], *, plots: bool = True) -> list[Path]:
        """Write what ``tcpe run --out folder`` writes (``--no-plots`` for ``plots=False``).

        The file is read and analysed again by the same code as ``tcpe run``
        (:func:`~tcpe_cli.run.process_file`), so the files are the command's.

        Parameters
        ----------
        folder : the output folder (created where missing).
        plots : write the figures and the HTML page too.

        Returns
        -------
        list of Path : the files written.

        Raises
        ------
        ValueError : the result was made from a Trial, not a file: analyse the file's path to
            save (the outputs record the file's checksum), or write ``result.frames`` yourself.
        TcpeError : as ``tcpe run``.
        """
        from .run import RunOptions, process_file

        if self._source is None:
            raise ValueError(
                "save needs a file source: this result was analysed from a Trial; call "
                "tcpe_cli.analyse(path) on the trial's file to save what 'tcpe run' writes"
            )
        settings = self.trial_result.settings
        options = RunOptions(plots=plots, parse_timeout=self._parse_timeout,
                             threads=self._threads)  # fmt: skip
        _, report = process_file(self._source, folder, settings, options)
        known = len(self.report.warnings or [])
        for w in (report.warnings or [])[known:]:  # what saving noticed (outputs removed)
            warnings.warn(f"{self._source}: {w}", TcpeWarning, stacklevel=2)
        paths = output_paths(folder, self.name)
        written = [paths.frames, paths.report_md, paths.report_json]
        if plots:
            written += [*paths.figures.values(), paths.report_html]
        return written


def analyse(
    source: str | os.PathLike[str] | Trial,
    *,
    axis: MarkerSelection = "markers1-2",
    reference: MarkerSelection | None = _DEFAULT_REFERENCE,
    cluster: MarkerSelection | None = None,
    ref_frame: int | None = None,
    threshold: float = 0.1,
    min_group: int = 3,
    deformable_strain: float = 0.1,
    threads: int | None = None,
    parse_timeout: float = 60.0,
) -> Result:
    """Analyse one trial as ``tcpe run`` does, without writing anything.

    Parameters
    ----------
    source : a .c3d or .csv file, or a :class:`~tcpe_cli.trial.Trial` (points in mm).
    axis : the rotation axis: two markers (``"markers1-2"``, ``["A", "B"]``, ``[0, 1]``), a lab
        axis ``"x"``, ``"y"``, ``"z"``, or a vector (``"0,1,0"``, ``[0.0, 1.0, 0.0]``).
    reference : the rigid reference markers (``--reference``), or None to run without ground
        truth. Left out, it is markers 1-4, used only where they are rigid (else SelectionError);
        a reference passed, even ``"markers1-4"``, is the caller's choice: where it is not rigid
        it is used, with a TcpeWarning. As on the command line.
    cluster : the cluster markers; None means every marker not in the reference.
    ref_frame : the file's frame number of the reference configuration; None means the first
        frame in which every selected marker is visible.
    threshold, min_group : the filter's settings (sec. 2.3 of the paper).
    deformable_strain : a frame is deformable where ||E||_HD exceeds this.
    threads : the engine's threads; None means one per core.
    parse_timeout : float, s, how long the C3D parser may take.

    A selection is the text the command line takes (``"markers5-11"``, ``"LTHI,LKNE"``), or a
    list of labels, of 0-based indices, or of both.

    Returns
    -------
    Result

    Raises
    ------
    InputFileError : the file cannot be read.
    SelectionError, SettingsError : the settings do not fit the trial.

    Warns
    -----
    InputFileWarning : what the reader works around (renamed labels...).
    TcpeWarning : what the analysis notices (the warnings of ``tcpe run``).

    Examples
    --------
    >>> from pathlib import Path
    >>> import tcpe_cli
    >>> path = Path(tcpe_cli.__file__).parents[1] / "sample_data" / "pendulum_trial1.c3d"
    >>> result = tcpe_cli.analyse(path)
    >>> len(result.frames) == result.trial_result.trial.n_frames
    True
    >>> result.report.to_dict()["trial"]
    'pendulum_trial1'
    >>> tcpe_cli.analyse(path, reference=None).report.kind.value
    'angles'
    """
    if isinstance(source, Trial):
        trial, path = source, None
    else:
        path = Path(source)
        trial = read_trial(path, parse_timeout=parse_timeout)
    labels = trial.labels
    given = reference is not _DEFAULT_REFERENCE
    if isinstance(reference, str) and reference.strip().lower() == "none":
        reference = None
    settings = Settings(
        axis=_selection_text(axis, labels, "--axis", axis=True),
        reference=_selection_text(reference, labels, "--reference"),
        cluster=_selection_text(cluster, labels, "--cluster"), ref_frame=ref_frame,
        threshold=threshold, min_group=min_group, deformable_strain=deformable_strain,
        reference_given=given,
    )  # fmt: skip
    analysis = prepare(trial, settings)
    metadata = analysis.metadata(source_sha256=sha256_of(path) if path is not None else None)
    tr = analysis.run(keep_tcpes=True, threads=threads)
    name = path.stem if path is not None else (trial.source.stem if trial.source else "trial")
    errors = trial_errors(tr, name)
    report = table1([errors], name, warnings=errors.warnings)
    where = f"{path}: " if path is not None else ""
    read = len(trial.warnings)
    for w in tr.warnings[read:]:  # the reader's were warned as it read
        warnings.warn(f"{where}{w}", TcpeWarning, stacklevel=2)
    return Result(tr, metadata, report, name, path, parse_timeout, threads)
