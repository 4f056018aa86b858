"""The options ``tcpe run`` and ``tcpe batch`` share, and their text turned into the Python
values the library takes (:func:`settings_from_options`); what both commands print of a
trial's report.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from ..errors import SelectionError, SettingsError
from ..pipeline import defaults

if TYPE_CHECKING:
    from ..pipeline.settings import Markers, Settings
from .app import echo


@contextmanager
def about(file: Path) -> Iterator[None]:
    """Name the file in a selection or settings error raised within (the settings that do not
    fit the trial; they name no file)."""
    try:
        yield
    except (SelectionError, SettingsError) as exc:
        exc.about(file)
        raise


# options shared by run and batch
AxisOpt = Annotated[
    str | None,
    typer.Option(
        "--axis",
        help="Two markers (first -> second), x, y, z or a vector '0,1,0' (default: markers1-2; y with segments).",
    ),
]


ReferenceOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--reference",
        help="Rigid reference markers, or 'none' (the default markers1-4 is used only where it is rigid); with --segment, SEGMENT=SELECTION, repeatable (default none).",
    ),
]


SegmentOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--segment",
        help="NAME=SELECTION: one body segment's cluster markers, repeatable (--cluster is the one-segment form, named 'cluster').",
    ),
]


SegmentsFileOpt = Annotated[
    Path | None,
    typer.Option(
        "--segments",
        help="A TOML file of segment.NAME tables (markers, landmarks, reference) and joint.NAME tables (proximal, distal, sequence).",
    ),
]


StaticOpt = Annotated[
    Path | None,
    typer.Option(
        "--static",
        help="A static trial: each segment's reference configuration is its mean posture there.",
    ),
]


StaticFramesOpt = Annotated[
    str | None,
    typer.Option(
        "--static-frames",
        help="A:B, the static's frames to average (file frame numbers, both included).",
    ),
]


LandmarkOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--landmark",
        help="SEGMENT=SELECTION: points rigidly attached to that segment's bone, measured in the static (or the reference frame); repeatable.",
    ),
]


JointOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--joint",
        help="NAME=PROXIMAL:DISTAL[:SEQUENCE]: R_proximal^T R_distal and its intrinsic angles (default sequence YXZ); repeatable.",
    ),
]


FrameOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--frame",
        help="SEGMENT=origin=P;AXIS=P,Q[,R];PLANE=P,Q[,R]: the segment's anatomical frame from its landmarks (quote it in a shell); repeatable.",
    ),
]


SideOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--side",
        help="SEGMENT=left|right, for the clinical signs of joint angles (default: from the segment's name, L_/R_...); repeatable.",
    ),
]


RateOpt = Annotated[
    float | None,
    typer.Option(
        "--rate",
        help="Hz, the rate of an STA data-sharing file (.mat, .xml); default: the file's sampling_frequency text.",
    ),
]


PoseMethodOpt = Annotated[
    str,
    typer.Option(
        "--pose-method",
        help="The estimate that reconstructs landmarks and exported markers: all, combined, E, dphi, HD, RB, soft, wRB, combined3, or joint (per frame, of each joint's two segments, the pair of estimates that agrees at their shared landmark).",
    ),
]
FallbackOpt = Annotated[
    bool,
    typer.Option(
        "--fallback/--no-fallback",
        help="Where the pose method has no estimate, take the pose frame by frame from the next one that has (combined, E, dphi, all, then RB); --no-fallback keeps the gaps.",
    ),
]


ExportOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--export",
        help="STA-compensated trial formats: c3d, trc or c3d,trc; repeatable (--export c3d --export trc is --export c3d,trc).",
    ),
]


ClusterOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--cluster",
        help="Cluster markers (default: every marker not in the reference); repeatable (--cluster markers5-7 --cluster SOFT4 is --cluster markers5-7,SOFT4).",
    ),
]


RefFrameOpt = Annotated[
    int | None,
    typer.Option(
        "--ref-frame",
        help="Reference frame, a file frame number (default: the first with every selected marker visible).",
    ),
]


ThresholdOpt = Annotated[
    float, typer.Option("--threshold", help="A TCPE is in a group where its N <= threshold.")
]


MinGroupOpt = Annotated[
    int, typer.Option("--min-group", help="The least number of TCPEs in a group.")
]


DeformableOpt = Annotated[
    float,
    typer.Option("--deformable-strain", help="A frame is deformable where ||E||_HD exceeds this."),
]


TimeoutOpt = Annotated[
    float, typer.Option("--parse-timeout", help="Seconds the C3D parser may take per file.")
]


OutOpt = Annotated[Path | None, typer.Option("--out", help="Output folder.")]


TrianglesOpt = Annotated[
    bool,
    typer.Option(
        "--triangles",
        help="Also write the per-TCPE table <stem>.tcpe-triangles.parquet (one row a frame and TCPE).",
    ),
]


ThreadsOpt = Annotated[
    int | None,
    typer.Option(
        "--threads",
        help="Engine threads per trial (default: one per core, shared among a batch's workers).",
    ),
]


def _pair(text: str, option: str, form: str) -> tuple[str, str]:
    """'NAME=VALUE' split at its first '='."""
    name, eq, value = text.partition("=")
    if not eq or not name.strip() or not value.strip():
        raise SettingsError(f"{option}: expected {form}, got '{text}'")
    return name.strip(), value.strip()


def _segments_file(
    path: Path,
) -> tuple[dict[str, dict[str, Any]], dict[str, tuple], dict[str, Any], dict[str, str]]:
    """The segments, joints, frames and sides of a --segments TOML file, as the Python values
    of ``segments``, ``joints``, ``frames`` and ``sides``. A ``[segment.NAME]`` table without
    markers gives the frame and side of a segment of an STA data-sharing file."""
    import tomllib

    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise SettingsError(f"--segments: cannot read {path}: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise SettingsError(f"--segments: {path} is not a TOML file: {exc}") from None
    unknown = sorted(set(data) - {"segment", "joint"})
    if unknown:
        raise SettingsError(
            f"--segments: {path}: unknown table {', '.join(unknown)}; the file "
            "holds [segment.NAME] and [joint.NAME] tables"
        )

    def selection(value: Any, where: str) -> str | list[str]:
        if isinstance(value, str):
            return value
        if (
            isinstance(value, list)
            and value
            and all(isinstance(v, str) and "," not in v for v in value)
        ):
            return value
        raise SettingsError(
            f"--segments: {path}: {where} is a list of marker labels (without "
            f"',') or a selection such as 'markers5-9', got {value!r}"
        )

    segments = {}
    frames: dict[str, Any] = {}
    sides: dict[str, str] = {}
    for name, table in (data.get("segment") or {}).items():
        keys = set(table) - {"markers", "landmarks", "reference", "frame", "side"}
        if keys or ("markers" not in table and not {"frame", "side"} & set(table)):
            raise SettingsError(
                f"--segments: {path}: [segment.{name}] has markers (required, but for a "
                "segment of an STA file), landmarks, reference, frame and side"
                + (f", not {', '.join(sorted(keys))}" if keys else "")
            )
        if "frame" in table:
            frames[name] = table["frame"]
        if "side" in table:
            sides[name] = table["side"]
        if "markers" in table:
            segments[name] = {
                k: selection(v, f"[segment.{name}] {k}")
                for k, v in table.items()
                if k not in ("frame", "side")
            }
    joints = {}
    for name, table in (data.get("joint") or {}).items():
        keys = set(table) - {"proximal", "distal", "sequence"}
        if keys or not {"proximal", "distal"} <= set(table):
            raise SettingsError(
                f"--segments: {path}: [joint.{name}] has proximal and distal "
                "(required) and sequence" + (f", not {', '.join(sorted(keys))}" if keys else "")
            )
        joints[name] = (table["proximal"], table["distal"], table.get("sequence"))
    return segments, joints, frames, sides


def settings_from_options(
    axis: str | None,
    reference: list[str] | None,
    cluster: list[str] | None,
    ref_frame: int | None,
    threshold: float,
    min_group: int,
    deformable: float,
    segment: list[str] | None = None,
    segments_file: Path | None = None,
    landmark: list[str] | None = None,
    joint: list[str] | None = None,
    pose_method: str = defaults.POSE_METHOD,
    static_frames: str | None = None,
    pose_fallback: bool = defaults.POSE_FALLBACK,
    frame: list[str] | None = None,
    side: list[str] | None = None,
) -> Settings:
    """The options' text as the Python values of :class:`~tcpe_cli.pipeline.settings.Settings`
    (the one builder of settings, which the Python API calls with its arguments).

    A repeated list-like option adds up, as a repeated ``--segment`` does: ``--cluster A,B
    --cluster C`` is ``--cluster A,B,C`` (:func:`joined`).
    """
    from ..pipeline.settings import PAPER_REFERENCE, Settings

    segments: dict[str, dict[str, Any]] = {}
    joints: dict[str, Any] = {}
    frames: dict[str, Any] = {}
    sides: dict[str, str] = {}
    if segments_file is not None:
        segments, joints, frames, sides = _segments_file(segments_file)
    from_file = {
        "segments": set(segments),
        "joints": set(joints),
        "frames": set(frames),
        "sides": set(sides),
    }
    for text in frame or []:
        name, value = _pair(text, "--frame", "SEGMENT=origin=P;AXIS=P,Q[,R];PLANE=P,Q[,R]")
        if name in frames:
            raise SettingsError(f"--frame {name} is given twice")
        frames[name] = value
    for text in side or []:
        name, value = _pair(text, "--side", "SEGMENT=left|right")
        if name in sides:
            raise SettingsError(f"--side {name} is given twice")
        sides[name] = value
    for text in segment or []:
        name, markers = _pair(text, "--segment", "NAME=SELECTION")
        if name in segments:
            raise SettingsError(f"--segment {name} is given twice")
        segments[name] = {"markers": markers}
    landmarks: dict[str, list[str]] = {}
    for text in landmark or []:
        name, value = _pair(text, "--landmark", "SEGMENT=SELECTION")
        landmarks.setdefault(name, []).append(value)
    for text in joint or []:
        name, value = _pair(text, "--joint", "NAME=PROXIMAL:DISTAL[:SEQUENCE]")
        parts = value.split(":")
        if len(parts) not in (2, 3) or not all(parts):
            raise SettingsError(f"--joint: expected NAME=PROXIMAL:DISTAL[:SEQUENCE], got '{text}'")
        if name in joints:
            raise SettingsError(f"--joint {name} is given twice")
        joints[name] = value
    references = list(reference or [])
    # the default reference must prove rigid; one typed on the command line is the user's
    ref: str | Markers | None = PAPER_REFERENCE
    if segments:
        for text in references:
            if text.strip().lower() == "none":
                continue
            name, value = _pair(text, "--reference", "SEGMENT=SELECTION or none (with --segment)")
            if name not in segments:
                raise SettingsError(
                    f"--reference {text}: no segment '{name}' (segments: {', '.join(segments)})"
                )
            if segments[name].get("reference"):
                raise SettingsError(f"--reference: segment {name}'s truth markers are given twice")
            segments[name]["reference"] = value
    elif len(references) > 1:
        raise SettingsError(
            "--reference is given more than once: without --segment, the "
            "rigid reference is one selection (or none)"
        )
    elif references:
        ref = references[0]
    try:
        return Settings(
            axis=axis,
            reference=ref,
            cluster=joined(cluster),
            ref_frame=ref_frame,
            threshold=threshold,
            min_group=min_group,
            deformable_strain=deformable,
            segments=segments,
            landmarks={name: ",".join(values) for name, values in landmarks.items()} or None,
            joints=joints,
            pose_method=pose_method,
            static_frames=static_frames,
            pose_fallback=pose_fallback,
            frames=frames,
            sides=sides,
        )
    except SettingsError as exc:  # about a [segment.NAME] or [joint.NAME] of the file: name it
        where = exc.parameter
        if (
            where is None
            or where.key is None
            or where.field is not None
            or where.key not in from_file.get(where.name, ())
        ):
            raise
        if where.name in ("frames", "sides"):  # [segment.NAME] frame or side
            what = where.name.removesuffix("s")
            table = f"[segment.{_toml_key(where.key)}] {what}"
        else:
            table = f"[{where.name.removesuffix('s')}.{_toml_key(where.key)}]"
        raise SettingsError(f"--segments: {segments_file}: {table}: {exc.message}") from None


def _toml_key(key: str) -> str:
    """A table name's key as TOML writes it: bare where it can be, else a quoted string."""
    import json

    from ..pipeline.settings import NAME

    return key if NAME.fullmatch(key) else json.dumps(key)


def joined(values: list[str] | None) -> str | None:
    """A repeatable option's values as one comma list (None where it was not given): each value
    may itself be a comma list, so ``--cluster A,B --cluster C`` is ``'A,B,C'``.

    Examples
    --------
    >>> joined(["markers5-7", "SOFT4"]), joined(None)
    ('markers5-7,SOFT4', None)
    """
    return None if not values else ",".join(values)


def exports_from_option(export: list[str] | None) -> tuple[str, ...]:
    """The formats of every ``--export``, in order: ``--export c3d --export trc`` is
    ``--export c3d,trc``, ``('c3d', 'trc')`` (a format given twice is written once:
    :class:`~tcpe_cli.batching.work.RunOptions`).

    Examples
    --------
    >>> exports_from_option(["c3d", "TRC"]), exports_from_option(["c3d,trc"])
    (('c3d', 'trc'), ('c3d', 'trc'))
    """
    formats: list[str] = []
    for text in export or []:
        words = [e.strip().lower() for e in text.split(",")]
        if not all(words):
            raise SettingsError(
                f"--export: formats separated by single commas, as 'c3d,trc', got '{text}'"
            )
        formats += words
    return tuple(formats)


def note_threads(threads: int | None) -> None:
    from ..system.process import available_cores

    cores = available_cores()
    if threads is not None and threads > cores:
        typer.echo(
            f"tcpe: note: --threads {threads}: this process may use {cores} "
            f"core{'s' * (cores != 1)}, so {cores} engine thread{'s' * (cores != 1)} "
            "run (more only take memory)",
            err=True,
        )


def all_warnings(warnings, segments) -> list[str]:
    """A trial's warnings, then each segment's own, named (segments: name -> a Report or
    TrialErrors)."""
    return list(warnings or []) + [
        f"segment {name}: {w}" for name, seg in segments.items() for w in seg.warnings or []
    ]


def print_report(report) -> None:
    """Print a report's text (:func:`~tcpe_cli.output.console.report_text`) on stdout."""
    from ..output.console import report_text

    echo(report_text(report))
