"""The input checks of the models (and of control/, which raises the same ``ModelError``):
those of ``squadlift.validation``, shared by every package, with ``ModelError`` as the error
they raise. Each names the field and the value, so that one bad number produces the same
message wherever it enters.
"""

from __future__ import annotations

from functools import partial

from squadlift import validation as shared

from .errors import ModelError

finite_array = partial(shared.finite_array, error=ModelError)
finite_scalar = partial(shared.finite_scalar, error=ModelError)
positive = partial(shared.positive, error=ModelError)
non_negative = partial(shared.non_negative, error=ModelError)
inertia_matrix = partial(shared.inertia_matrix, error=ModelError)
boolean_mask = partial(shared.boolean_mask, error=ModelError)

__all__ = ["boolean_mask", "finite_array", "finite_scalar", "inertia_matrix", "non_negative",
           "positive"]
