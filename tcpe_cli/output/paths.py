"""Where a trial's outputs go: every file named from the trial's stem in one output folder."""

from __future__ import annotations

import glob
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FIGURE_NAMES", "OutputPaths", "output_paths"]

#: The figures of a trial, in the order they are drawn and shown.
FIGURE_NAMES = ("angles", "strain", "rotation", "selection")


@dataclass(frozen=True)
class OutputPaths:
    """The files of one trial's outputs.

    Attributes
    ----------
    frames : ``<stem>.tcpe.parquet``, one row a frame.
    triangles : ``<stem>.tcpe-triangles.parquet``, one row a frame and TCPE (``--triangles``).
    report_md, report_json : the trial's Table 1 report.
    report_html : its HTML page (with ``--plots``).
    figures : figure name -> ``<stem>.tcpe-fig-<name>.png`` (with ``--plots``); with segments
        each segment's are named ``<segment>-<name>``, and the joints' figure ``joints``.
    markers : ``<stem>.tcpe-markers.parquet``, one row a frame and reconstructed point.
    joints : ``<stem>.tcpe-joints.parquet``, one row a frame, joint and method.
    c3d, trc : the STA-compensated trial, ``<stem>.tcpe.c3d`` and ``<stem>.tcpe.trc``
        (``--export``).
    """

    frames: Path
    triangles: Path
    report_md: Path
    report_json: Path
    report_html: Path
    figures: dict[str, Path]
    markers: Path
    joints: Path
    c3d: Path
    trc: Path

    def plots(self) -> list[Path]:
        """The files written only with ``--plots``: the figures and the HTML page."""
        return [*self.figures.values(), self.report_html]

    def every_output(self) -> list[Path]:
        """Every file of the trial's outputs that exists in its folder, whatever run wrote it:
        these paths' and any other figure of the stem (``<stem>.tcpe-fig-*.png``)."""
        named = [
            self.frames,
            self.triangles,
            self.report_md,
            self.report_json,
            self.report_html,
            self.markers,
            self.joints,
            self.c3d,
            self.trc,
            *self.figures.values(),
        ]
        folder, prefix = self.frames.parent, self.frames.name[: -len(".tcpe.parquet")]
        figures = sorted(folder.glob(f"{glob.escape(prefix)}.tcpe-fig-*.png"))
        return [p for p in dict.fromkeys(named + figures) if p.is_file()]


def output_paths(
    out_dir: str | Path, stem: str, segments: Sequence[str] | None = None, joints: bool = False
) -> OutputPaths:
    """The output files of the trial named ``stem`` in ``out_dir``.

    ``segments``: the names of a trial's segments (their figures are each segment's); None for
    the one segment of a run without segments. ``joints``: the trial has joints (a figure of
    their angles).

    Examples
    --------
    >>> output_paths("results", "trial1").frames.as_posix()
    'results/trial1.tcpe.parquet'
    """
    out_dir = Path(out_dir)
    p = lambda suffix: out_dir / f"{stem}{suffix}"
    keys = (
        list(FIGURE_NAMES)
        if segments is None
        else [f"{segment}-{k}" for segment in segments for k in FIGURE_NAMES]
    )
    keys += ["joints"] if joints else []
    return OutputPaths(
        frames=p(".tcpe.parquet"),
        triangles=p(".tcpe-triangles.parquet"),
        report_md=p(".tcpe-report.md"),
        report_json=p(".tcpe-report.json"),
        report_html=p(".tcpe-report.html"),
        figures={k: p(f".tcpe-fig-{k}.png") for k in keys},
        markers=p(".tcpe-markers.parquet"),
        joints=p(".tcpe-joints.parquet"),
        c3d=p(".tcpe.c3d"),
        trc=p(".tcpe.trc"),
    )
