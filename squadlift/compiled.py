"""numba's ``njit`` as the kernels use it: ``kernel`` for one that Python calls, ``callee`` for
one that other compiled kernels call.

``kernel`` is ``njit(cache=True)`` without the entry point for C callers (numba's
``no_cfunc_wrapper``: a ``cfunc``-style address of the kernel, which nothing here takes).

A plain ``njit`` dispatcher compiles, for every kernel, the entry point that lets Python call
it (the arguments' unboxing, optimised and turned into machine code like the kernel itself),
even for a kernel that only compiled callers use: they call the native function and inline
it. ``callee`` compiles the kernel without that entry point, and without caching it on disk
(its compiled callers are cached, with it inlined). A call from Python still works: it goes
to a twin of the same function, compiled (and cached) with the entry point at its first such
call, so the kernel stays one implementation that both compiled code and Python call. A run
that calls a kernel both ways compiles it twice, so a kernel that a run itself calls from
Python (as a failure transition does the load frame's) is a ``kernel``, not a ``callee``.
"""

from __future__ import annotations

from collections.abc import Callable

from numba import config, njit
from numba.core.registry import CPUDispatcher


class _Callee(CPUDispatcher):
    """A dispatcher compiled without a Python entry point (numba's own ``no_cpython_wrapper``
    and ``no_cfunc_wrapper`` options, those of its ``overload`` implementations), whose calls
    from Python go to an ordinary cached ``njit`` twin of the same function."""

    _python: CPUDispatcher | None = None

    def __call__(self, *args, **kwargs):
        if self._python is None:
            self._python = kernel(self.py_func)
        return self._python(*args, **kwargs)


def kernel(func: Callable) -> Callable:
    """Compile ``func`` for Python callers: ``njit(cache=True)`` without the C-callable entry
    point (see the module docstring).

    Parameters
    ----------
    func : callable
        A function numba compiles in nopython mode.

    Returns
    -------
    callable
        Its dispatcher, or ``func`` itself when ``NUMBA_DISABLE_JIT`` is set.
    """
    return njit(cache=True, no_cfunc_wrapper=True)(func)


def callee(func: Callable) -> Callable:
    """Compile ``func`` for compiled callers (see the module docstring).

    Parameters
    ----------
    func : callable
        A function numba compiles in nopython mode.

    Returns
    -------
    callable
        Its dispatcher, or ``func`` itself when ``NUMBA_DISABLE_JIT`` is set.
    """
    if config.DISABLE_JIT:
        return func
    return _Callee(func, targetoptions={"nopython": True, "no_cpython_wrapper": True,
                                        "no_cfunc_wrapper": True})


__all__ = ["callee", "kernel"]
