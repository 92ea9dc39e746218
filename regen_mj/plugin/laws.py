"""How a controller runs inside the ELEMRD plugin: its law's name and operands.

A shipped law owns its native form: it names the plugin law that computes the same desired force
(``native_name``, the ``law`` config of ``regen_mj.elemrd`` in elemrd.c; None where it runs in
Python only) and gives that law's operands for a population (``native_form(nsim, dt)``). The
native engine (`regen_mj.native`) reads nothing else from a controller, so a new native law is
one Python class (these two members) plus one C case. This module is the protocol's low end: it
imports numpy and the plugin's own layout table, so the controllers use it without the engine.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from . import law_names, layout

NPARAM = layout()["NPARAM"]  # law operands per simulation at the head of each ELEMRD plugin state
# The plugin's laws (elemrd.c kLawNames); "current" is the coil current written into ctrl by a
# Python controller or a policy (the dm-control tasks).
NATIVE_LAWS = law_names()


@dataclass(frozen=True)
class NativeLaw:
    """A controller as the plugin runs it: law name, operands (nsim, NPARAM), clipping rule
    (``saturate``: clip the desired yield force to what 0..I_max gives, as `SemiActiveLayer`)."""

    name: str
    params: np.ndarray
    saturate: bool

    @classmethod
    def of(cls, name: str, nsim: int, operands: Sequence[Any] = (), *, saturate: bool = True) -> NativeLaw:
        """The law ``name`` with ``operands`` (each a scalar or an (nsim,) array, at most NPARAM)
        broadcast into its (nsim, NPARAM) parameter block; the unused slots are 0."""
        if name not in NATIVE_LAWS:
            raise ValueError(f"native law {name!r}: accepted are {', '.join(NATIVE_LAWS)}")
        if len(operands) > NPARAM:
            raise ValueError(f"native law {name!r}: {len(operands)} operands, the plugin holds {NPARAM}")
        params = np.zeros((nsim, NPARAM))
        for k, value in enumerate(operands):
            params[:, k] = np.broadcast_to(np.asarray(value, dtype=float).reshape(-1), (nsim,))
        return cls(name=name, params=params, saturate=saturate)

    def rows(self, start: int, stop: int) -> NativeLaw:
        """The same law for simulations ``start:stop`` only (one corner of a corner-major block)."""
        return NativeLaw(name=self.name, params=self.params[start:stop], saturate=self.saturate)


# The methods that compute a law's output: a class that overrides one of them below the class that
# named the plugin law computes something else, and must say so by naming a law itself.
LAW_METHODS = ("desired_force", "__call__", "native_operands", "native_form")


def native_name(controller: Any) -> str | None:
    """The plugin law ``controller`` runs as, or None (a Python-only law, an ideal active one, a
    sensed or composite controller without a native form). Cheap: nothing is reset or solved.

    A subclass of a shipped law that overrides how it computes (``desired_force``, ``__call__``,
    ...) without naming a law of its own gets None: it runs in Python, never as its parent's C
    law (which would silently ignore the override)."""
    name = getattr(controller, "native_name", None)
    if name is None:
        return None
    cls = type(controller)
    owner = next((klass for klass in cls.__mro__ if "native_name" in vars(klass)), None)
    if owner is None:  # named on the instance only: the class computes it
        return name
    for method in LAW_METHODS:
        if getattr(cls, method, None) is not getattr(owner, method, None):
            return None
    return name
