"""A generator's ke(x) and cogging F_c(x) tables, as the ELEMRD law reads them (`GeneratorTable`).

Below `regen_mj.params` (whose `ElemrdParams.generator` holds one; ``regen_mj.params.GeneratorTable``
re-exports it) and `regen_mj.generator.tables` (which builds one from a generator file), so
that reading a vehicle file that names a generator file does not tie the two together.
Positions in m, ke in V s/m, cogging force in N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import ParameterError


@dataclass(frozen=True)
class GeneratorTable:
    """A generator's ke(x) and cogging F_c(x) sampled over the stroke, in suspension coordinates.

    ``positions`` are suspension deflections x = zs - zt from static equilibrium [m], strictly
    increasing, with x = 0 inside; ``back_emf`` is ke(x) [V s/m] (e = ke v) and ``cogging`` is
    F_c(x) [N] along the ELEMRD law's sign (body gets -F, wheel +F). Between samples the law
    interpolates linearly; beyond the ends it holds the end values (a clamped ke, a constant
    cogging force: still a function of x alone, so still conservative). `VehicleParams` requires
    the table to cover the stroke to the bump stop, +-``QuarterCarParams.stroke_limit``.
    `regen_mj.generator.tables` converts an FEM result (mover coordinates) into one.
    """

    positions: tuple[float, ...]  # x [m], strictly increasing
    back_emf: tuple[float, ...]  # ke(x) [V s/m]
    cogging: tuple[float, ...]  # F_c(x) [N]
    source: str = ""  # where the table came from (file, design), for the record

    def __post_init__(self) -> None:
        n = len(self.positions)
        if n < 2 or len(self.back_emf) != n or len(self.cogging) != n:
            raise ParameterError(
                "GeneratorTable.positions, back_emf and cogging: need equal lengths >= 2, got "
                f"{len(self.positions)}, {len(self.back_emf)} and {len(self.cogging)}"
            )
        from .plugin.bounds import bounds  # the plugin's ranges of table_x, table_ke, table_fc

        for name, key in (("positions", "table_x"), ("back_emf", "table_ke"), ("cogging", "table_fc")):
            values = getattr(self, name)
            bad = [v for v in values if not (isinstance(v, (int, float)) and not isinstance(v, bool)
                                             and math.isfinite(v))]
            if bad:
                raise ParameterError(
                    f"GeneratorTable.{name} holds {bad[0]!r}: accepted are finite numbers")
            bound = bounds()[key]
            outside = [v for v in values if not bound.accepts(float(v))]
            if outside:  # a 1e300 ke overflowed in the numpy law's ke^2 / R (OverflowError)
                raise ParameterError(
                    f"GeneratorTable.{name} holds {outside[0]!r}: {bound.text()} (the plugin's {key})")
        steps = [b - a for a, b in zip(self.positions, self.positions[1:])]
        if min(steps) <= 0:
            i = steps.index(min(steps))
            raise ParameterError(
                f"GeneratorTable.positions must be strictly increasing; {self.positions[i]!r} is "
                f"followed by {self.positions[i + 1]!r}")
        if not self.positions[0] < 0 < self.positions[-1]:
            raise ParameterError(
                f"GeneratorTable.positions span {self.positions[0]!r} to {self.positions[-1]!r} m: "
                "accepted is a range with the static equilibrium x = 0 strictly inside")
