"""``python -m tcpe_cli.cli``: the ``tcpe`` command."""

from . import entry

entry()
