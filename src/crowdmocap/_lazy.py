"""Lazy exports for subpackages.

Importing a package (or one of its light modules, such as ``options``) then does not
import its heavy modules (scipy...).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any


def lazy_exports(
    package: str, exports: dict[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """Return a module ``__getattr__`` and ``__dir__`` that import names on first use.

    Parameters
    ----------
    package
        The package's ``__name__``.
    exports
        Public name -> module (relative to ``package``, e.g. ``".align"``) defining it.
    """

    def __getattr__(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module, package), name)

    def __dir__() -> list[str]:
        return sorted(exports)

    return __getattr__, __dir__
