"""Public names imported on first use: a package's ``__getattr__`` / ``__dir__`` from one table,
so importing the package (which the command line does for every command) stays light."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_exports(package: str, exports: dict[str, str], namespace: dict) -> tuple[Callable, Callable]:
    """``exports`` maps a public name to the module defining it; returns ``(__getattr__, __dir__)``."""

    def __getattr__(name: str):
        if name in exports:
            return getattr(importlib.import_module(exports[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
