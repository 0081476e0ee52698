"""squadlift: what every package of the project shares, and nothing else.

======================== ==================================================================
``squadlift.errors``     ``FieldError``: bad input naming the field, the value and the reason
``squadlift.validation`` the input checks that raise it (finite arrays and numbers, > 0,
                         >= 0, inertias, boolean masks), each with the caller's error class
``squadlift.geometry``   ``cross_rows``, the row-wise cross product
``squadlift.compiled``   ``callee``: numba's ``njit`` for a kernel that compiled kernels call
======================== ==================================================================

Each package raises its own subclass of ``FieldError`` (``allocation.AllocationError``,
``dynamics.errors.ModelError``, ``studies.errors.ScenarioError``), so ``except FieldError``
catches bad input anywhere and ``except AllocationError`` only the allocator's. Depends on
numpy and numba only, so that ``allocation``, ``dynamics``, ``control`` and ``studies`` can all
import it without a cycle.
"""
