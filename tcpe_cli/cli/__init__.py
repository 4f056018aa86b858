"""The ``tcpe`` command line: one module a command, each a few lines that parse the options'
text into Python values, call the library and print; the library raises and never prints.

- :mod:`.app`: the command group, errors to exit statuses, the console script :func:`entry`;
- :mod:`.options`: the options ``run`` and ``batch`` share, parsed into :class:`Settings`;
- :mod:`.info`, :mod:`.run`, :mod:`.batch`, :mod:`.simulate`: the commands.
"""

from . import info, run, batch, simulate  # noqa: F401, I001 - each registers its command, in this order
from .app import EXIT_STATUS, app, entry, exit_status

__all__ = ["EXIT_STATUS", "app", "entry", "exit_status"]
