"""Argument checks of the Python API, with the CLI's wording: a wrong type or value is a
`ParameterError` (a ValueError) naming the argument and what is accepted, never an
AttributeError deep inside, and never a silent conversion (``seeds=[1.7]`` is not seed 1).
"""

from __future__ import annotations

import numbers
from typing import Any

from .errors import ParameterError


MAX_SEED = 2**63 - 1
"""The largest seed: seeds are stored as int64 (sweep tables, sensor noise streams)."""


def is_integer(value: Any) -> bool:
    """An int or numpy integer, not a bool (``True`` is no seed)."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def seeds(values: Any, name: str = "seeds") -> list[int]:
    """``values`` as a non-empty list of integers >= 0."""
    if isinstance(values, (str, bytes)) or not hasattr(values, "__len__"):
        raise ParameterError(f"{name} = {values!r}: accepted is a sequence of integers >= 0")
    out = []
    for k, value in enumerate(values):
        if hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
            value = value.item()
        if not (is_integer(value) and 0 <= value <= MAX_SEED):
            raise ParameterError(f"{name}[{k}] = {value!r}: accepted is an integer from 0 to {MAX_SEED} (a seed)")
        out.append(int(value))
    if not out:
        raise ParameterError(f"{name} = {values!r}: accepted is at least one seed (one simulation)")
    return out


def batch_seeds(values: Any, nsim: int | None, default: int) -> tuple[list[int], list[int], Any]:
    """The seeds of a batch and its common random roads, for every batched engine.

    ``values`` None: ``nsim`` (default 1) simulations on ``default``. Returns (seeds, the
    distinct seeds sorted, road index (nsim,) int64: simulation i drives on road
    ``road_index[i]`` of the distinct ones). ParameterError for non-integer seeds or an ``nsim``
    that disagrees with them.
    """
    import numpy as np

    if nsim is not None:
        integer_at_least(nsim, 1, "nsim")
    out = seeds([default] * (nsim or 1) if values is None else values)
    if nsim is not None and nsim != len(out):
        raise ParameterError(f"nsim = {nsim} but {len(out)} seeds given")
    unique = sorted(set(out))
    return out, unique, np.array([unique.index(s) for s in out], dtype=np.int64)


def integer_at_least(value: Any, low: int, name: str) -> int:
    if not (is_integer(value) and value >= low):
        raise ParameterError(f"{name} = {value!r}: accepted range is an integer >= {low}")
    return int(value)


def instance(value: Any, cls: type, name: str) -> None:
    if not isinstance(value, cls):
        raise ParameterError(f"{name} = {value!r}: accepted is a {cls.__module__}.{cls.__qualname__}")


def controller(value: Any) -> None:
    """A controller: an object with ``output`` ("current" or "force"), ``reset`` and a call."""
    if not (getattr(value, "output", None) in ("current", "force") and callable(value)
            and callable(getattr(value, "reset", None))):
        raise ParameterError(f"controller = {value!r}: accepted is a controller object (regen_mj.control."
                             "make_controller(name, ...) or a class with output, reset and __call__)")
