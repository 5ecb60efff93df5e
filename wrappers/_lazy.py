"""Lazy attributes for a package's ``__init__`` (PEP 562): names resolved from submodules on first use, so
``import wrappers`` (and the CLI's ``--help``) imports no torch."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Iterable, Mapping
from typing import Any


def lazy_attributes(
    package: str, where: Mapping[str, str], names: Iterable[str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``__getattr__`` and ``__dir__`` for ``package``: ``where`` maps an attribute to its submodule.

    >>> getattr_, dir_ = lazy_attributes("wrappers", {"FalconConfig": "falcon"}, ["FalconConfig"])
    >>> getattr_("FalconConfig").__name__, dir_()
    ('FalconConfig', ['FalconConfig'])
    """
    listed = sorted(names)

    def __getattr__(name: str) -> Any:
        if name in where:
            return getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return listed

    return __getattr__, __dir__
