"""Lazy re-exports for the ``__init__`` of ``studies`` and its subpackages: a name is imported
from its module on first use, so that importing one module (a worker's, the command line's)
stays light.

    __getattr__, __all__ = lazy_exports(__name__, {"run_sweep": ".sweep", ...})
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, exports: Mapping[str, str]
                 ) -> tuple[Callable[[str], Any], list[str]]:
    """A module ``__getattr__`` for ``package`` serving each name of ``exports`` from its
    module (``".sweep"``, relative to ``package``, or an absolute name), and the sorted
    ``__all__``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping of str to str
        Each exported name and the module that defines it.

    Returns
    -------
    (callable, list of str)
        ``__getattr__`` (raising ``AttributeError`` for any other name) and ``__all__``.
    """
    table = dict(exports)

    def __getattr__(name: str) -> Any:
        if name in table:
            return getattr(importlib.import_module(table[name], package), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__, sorted(table)


__all__ = ["lazy_exports"]
