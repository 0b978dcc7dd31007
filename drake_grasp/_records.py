"""Equality for the library's frozen result records that hold numpy arrays.

A dataclass's generated ``__eq__`` compares its fields as a tuple, so a record with array fields
raises numpy's "truth value of an array ... is ambiguous" (or compares NaN results unequal)
when a user writes ``a == b``. :func:`array_equality` gives such a class an ``__eq__`` that
compares field by field (the fields with ``compare=True``): arrays by shape and value, NaN equal
to NaN at the same place (two solves of one failed problem give equal records), sequences,
mappings and nested records element by element. Hashing stays the dataclass's: a record holding
arrays is unhashable, as its arrays are.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping

import numpy as np

__all__ = ["array_equality", "same_value"]


def same_value(a, b) -> bool:
    """Whether ``a`` and ``b`` are equal as record fields (arrays by value, NaN == NaN)."""
    if a is b:
        return True
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        try:
            a, b = np.asarray(a), np.asarray(b)
        except (TypeError, ValueError):
            return False
        if a.shape != b.shape:
            return False
        numeric = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        return bool(np.array_equal(a, b, equal_nan=numeric))
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (tuple, list)) and isinstance(b, (tuple, list)):
        return type(a) is type(b) and len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, Mapping) and isinstance(b, Mapping):  # dicts, MappingProxyType, lazy mappings
        return set(a.keys()) == set(b.keys()) and all(same_value(a[k], b[k]) for k in a)
    if dataclasses.is_dataclass(a) and not isinstance(a, type) and type(a) is type(b):
        return all(same_value(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a) if f.compare)
    result = a == b
    if isinstance(result, np.ndarray):  # an object whose == compares element-wise
        return bool(result.all())
    return bool(result)


def _eq(self, other) -> bool:
    if other.__class__ is not self.__class__:
        return NotImplemented
    return all(same_value(getattr(self, f.name), getattr(other, f.name))
               for f in dataclasses.fields(self) if f.compare)


def array_equality(cls):
    """Class decorator (above ``@dataclass``): field-wise, array-aware ``==``. Hashing is the
    dataclass's own (a frozen record of hashable values hashes; one holding arrays raises)."""
    cls.__eq__ = _eq
    return cls


def suffix_repeats(names, renamable=None) -> list[str]:
    """``names`` with each repeated one (among the ``renamable``, default all) made ``name[1]``, ``name[2]``, ...
    in order: how discovery names several contacts on one body."""
    names, seen = list(names), {}
    renamable = [True] * len(names) if renamable is None else list(renamable)
    original = list(names)
    for k, (nm, r) in enumerate(zip(original, renamable, strict=True)):
        if r and original.count(nm) > 1:
            seen[nm] = seen.get(nm, 0) + 1
            names[k] = f"{nm}[{seen[nm]}]"
    return names
