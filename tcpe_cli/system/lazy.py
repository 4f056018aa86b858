"""Names a package gives on first use: importing it stays light (no numpy, pyarrow or engine
until a name that needs them is asked for)."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["lazy_names"]


def lazy_names(
    package: str, modules: Mapping[str, str], namespace: dict[str, Any], public: Sequence[str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """A package's ``__getattr__`` and ``__dir__`` giving ``modules``' names on first use.

    Parameters
    ----------
    package : the package's ``__name__``.
    modules : name -> the package's submodule that defines it ('Settings': 'settings').
    namespace : the package's ``globals()``, where a name is kept once imported.
    public : the package's ``__all__``.

    Examples
    --------
    >>> import tcpe_cli.pipeline as pipeline
    >>> pipeline.Settings.__module__
    'tcpe_cli.pipeline.settings'
    """

    def getattr_(name: str) -> Any:
        if name in modules:
            value = getattr(importlib.import_module(f".{modules[name]}", package), name)
            namespace[name] = value
            return value
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def dir_() -> list[str]:
        return sorted(set(namespace) | set(public))

    return getattr_, dir_
