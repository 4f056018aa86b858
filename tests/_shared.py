"""What the test files share as plain values: the folders they read (the real recordings of
``tests/data``, the shipped sample data), the ``tcpe`` console script of this environment, and
one typer CliRunner with ``invoke`` for the command line in-process.

conftest.py puts this folder on ``sys.path``, so every test file, at any depth, imports it as
``from _shared import DATA, invoke``; the fixtures themselves live in conftest.py.
"""

from __future__ import annotations

import sys
from pathlib import Path

from typer.testing import CliRunner

TESTS = Path(__file__).parent
#: the repository's root (pyproject.toml, README.md, sample_data/, examples/)
ROOT = TESTS.parent
#: real recordings, trimmed (tests/data/PROVENANCE.md)
DATA = TESTS / "data"
#: the sample data the repository ships (``tcpe simulate`` writes them)
SAMPLE_DATA = ROOT / "sample_data"
#: the sample trial the README and the API tests use
SAMPLE_TRIAL = SAMPLE_DATA / "pendulum_trial1.c3d"
#: the ``tcpe`` console script installed beside this Python
TCPE = Path(sys.executable).parent / "tcpe"

#: the command line in-process (each ``invoke`` is isolated: its own streams and environment)
runner = CliRunner()


def invoke(*args):
    """``tcpe ARGS`` through the CliRunner, every argument given as text."""
    from tcpe_cli.cli import app

    return runner.invoke(app, [str(a) for a in args])
