"""``tcpe simulate FOLDER``: the sample data; ``tcpe simulate --gait FOLDER``: the gait STA test bed."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from .app import Command, app


@app.command(cls=Command)
def simulate(
    folder: Annotated[Path, typer.Argument(help="Where to write the trials.")],
    n_trials: Annotated[
        int | None,
        typer.Option("--trials", help="How many trials (with --gait: a subject). [default: 5; 2]"),
    ] = None,
    gait: Annotated[
        bool,
        typer.Option(
            "--gait",
            help="Write the gait STA test bed: walking trials of a right leg with bone pins, "
            "a static and a segments TOML a subject.",
        ),
    ] = False,
    subjects: Annotated[
        int | None, typer.Option("--subjects", help="With --gait: subjects. [default: 3]")
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option("--duration", help="With --gait: a trial's duration, s. [default: 3]"),
    ] = None,
    rate: Annotated[
        float | None, typer.Option("--rate", help="With --gait: frame rate, Hz. [default: 100]")
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", help="With --gait: the set's seed. [default: 20]")
    ] = None,
) -> None:
    """Write simulated trials (deterministic): the pendulum sample data, or with --gait the gait
    STA test bed."""
    gait_options = {"n_subjects": subjects, "duration_s": duration, "rate": rate, "seed": seed}
    if not gait:
        given = [
            name
            for name, value in zip(
                ("--subjects", "--duration", "--rate", "--seed"), gait_options.values()
            )
            if value is not None
        ]
        if given:  # the pendulum sample data are the paper's: none of these applies
            options = "is an option" if len(given) == 1 else "are options"
            raise typer.BadParameter(
                f"{', '.join(given)} {options} of the gait test bed: add --gait"
            )
        from ..simulate import write_sample_data

        written = write_sample_data(folder, n_trials=5 if n_trials is None else n_trials)
    else:
        from ..simulate_gait import write_gait_set

        try:
            chosen: dict[str, Any] = {k: v for k, v in gait_options.items() if v is not None}
            chosen["n_trials"] = 2 if n_trials is None else n_trials
            written = write_gait_set(folder, None, **chosen)
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from None
    for p in written:
        typer.echo(str(p))
