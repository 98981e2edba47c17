"""Public names imported on first use: a package's ``__getattr__`` / ``__dir__`` from one table,
so importing the package (which the command line does for every command) stays light."""

from __future__ import annotations

import importlib
from collections.abc import Callable


def lazy_exports(package: str, modules: dict[str, tuple[str, ...]], namespace: dict) -> tuple[Callable, Callable, list]:
    """``modules`` maps each module to the public names it defines; returns ``(__getattr__, __dir__,
    __all__)`` for the package."""
    exports = {name: module for module, names in modules.items() for name in names}
    if len(exports) != sum(len(names) for names in modules.values()):
        raise ValueError(f"{package}: a public name is listed under two modules")

    def __getattr__(name: str):
        if name in exports:
            return getattr(importlib.import_module(exports[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__, sorted(exports)
