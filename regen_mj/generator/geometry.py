"""Geometry of the tubular quasi-Halbach linear generator (paper Fig. 4, Tables 1, 2, 5).

One frozen dataclass holds the dimensions the paper gives and the ones it does not (tooth tips,
yoke, housing), each with its unit. Derived dimensions follow the paper's constraints: pole pitch
``tau_p = tau_mz + tau_mr``, slot pitch ``tau_s = 0.9 tau_p``, stroke
``S = slots tau_s - poles tau_p >= 80 mm`` (paper section 3.1).

Coordinates: axisymmetric r-z, z along the damper axis, stator centred at z = 0, mover centred at
z = x (the mover position). The mover is a row of ``2 poles`` rings starting with a radially
magnetised one: R+ A- R- A+ ..., where R+ points outwards and A- points along -z, so the
axial rings push flux towards the outward pole, the quasi-Halbach rule that strengthens the
field on the stator side.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ParameterError

DESIGN_STROKE = 0.080
"""Suspension stroke the generator must cover, +-40 mm (paper section 3.1) [m]."""


@dataclass(frozen=True)
class MagnetRing:
    """One magnet ring of the mover, in mover coordinates (centre of the mover at z = 0).

    ``direction`` is the unit magnetisation (r, z): (1, 0) radially outwards, (0, -1) along -z.
    """

    z_lo: float  # [m]
    z_hi: float  # [m]
    r_in: float  # [m]
    r_out: float  # [m]
    direction: tuple[float, float]


@dataclass(frozen=True)
class GeneratorGeometry:
    """Dimensions of the generator [m]. Defaults: the paper's initial design (Table 1).

    Paper symbols: r (support_radius), h_m (magnet_thickness), tau_mz (axial_magnet_length),
    tau_mr (radial_magnet_length), g (air_gap), tau_t (slot_width), t (slot_depth). Fields the
    paper does not give are marked "assumed"; docs/generator.md says why each was chosen.
    """

    magnet_thickness: float = 0.0075  # h_m [m], Table 2 bounds [5, 9] mm
    axial_magnet_length: float = 0.023  # tau_mz [m], Table 2 bounds [13, 25] mm
    radial_magnet_length: float = 0.014  # tau_mr [m], Table 2 bounds [13, 25] mm
    support_radius: float = 0.010  # r, aluminium magnet support [m]
    air_gap: float = 0.0015  # g [m]
    slot_width: float = 0.0207  # tau_t, kept fixed when tau_p changes [m]
    slot_depth: float = 0.0105  # t [m]
    yoke_thickness: float = 0.006  # assumed: back iron behind the slots [m]
    slot_opening: float | None = None  # assumed: tooth-tip opening; None = open slots [m]
    tip_height: float = 0.001  # assumed: tooth-tip height, used when slot_opening is set [m]
    end_tooth_width: float | None = None  # assumed: axial width of each end tooth; None = half a tooth [m]
    slotless: bool = False  # teeth replaced by air (coils and yoke kept): the no-slotting limit
    slot_pitch_ratio: float = 0.9  # tau_s / tau_p (paper: 9:10)
    poles: int = 4
    slots: int = 7
    closing_ring: bool = False  # add a last radial ring: a mirror-symmetric mover (tests)
    max_outer_radius: float = 0.040  # the prototype is 80 mm in diameter [m]
    min_stroke: float = DESIGN_STROKE  # S >= 80 mm (paper section 3.1) [m]

    def __post_init__(self) -> None:
        for name in ("magnet_thickness", "axial_magnet_length", "radial_magnet_length",
                     "support_radius", "air_gap", "slot_width", "slot_depth", "yoke_thickness",
                     "tip_height", "slot_pitch_ratio", "max_outer_radius"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ParameterError(
                    f"GeneratorGeometry.{name} = {value!r}: accepted range is a finite number > 0")
        if not (isinstance(self.min_stroke, (int, float)) and self.min_stroke >= 0):
            raise ParameterError(
                f"GeneratorGeometry.min_stroke = {self.min_stroke!r}: accepted range is a number >= 0")
        for name in ("poles", "slots"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ParameterError(
                    f"GeneratorGeometry.{name} = {value!r}: accepted range is an integer >= 1")
        if self.slot_width >= self.slot_pitch:
            raise ParameterError(
                f"GeneratorGeometry.slot_width = {self.slot_width!r}: accepted range is below the "
                f"slot pitch 0.9 tau_p = {self.slot_pitch:.6g} m (teeth need a width > 0)")
        if self.slot_opening is not None:
            if not (math.isfinite(self.slot_opening) and 0 < self.slot_opening <= self.slot_width):
                raise ParameterError(
                    f"GeneratorGeometry.slot_opening = {self.slot_opening!r}: accepted range is "
                    f"(0, slot_width = {self.slot_width:.6g}] m, or None for open slots")
            if self.tip_height >= self.slot_depth:
                raise ParameterError(
                    f"GeneratorGeometry.tip_height = {self.tip_height!r}: accepted range is below "
                    f"slot_depth = {self.slot_depth:.6g} m")
        if self.end_tooth_width is not None and not (
                isinstance(self.end_tooth_width, (int, float)) and math.isfinite(self.end_tooth_width)
                and 0 < self.end_tooth_width <= 0.05):
            raise ParameterError(
                f"GeneratorGeometry.end_tooth_width = {self.end_tooth_width!r}: accepted range is "
                "(0, 0.05] m, or None for half teeth")
        if self.stroke < self.min_stroke - 1e-12:
            raise ParameterError(
                f"GeneratorGeometry stroke S = slots tau_s - poles tau_p = {self.stroke * 1e3:.4g} mm "
                f"(tau_mz + tau_mr = {self.pole_pitch * 1e3:.4g} mm): accepted range is "
                f"S >= {self.min_stroke * 1e3:.4g} mm")
        if self.outer_radius > self.max_outer_radius + 1e-12:
            raise ParameterError(
                f"GeneratorGeometry outer radius = {self.outer_radius * 1e3:.4g} mm: accepted range "
                f"is <= max_outer_radius = {self.max_outer_radius * 1e3:.4g} mm")

    # -- derived dimensions -------------------------------------------------------------------
    @property
    def pole_pitch(self) -> float:
        """tau_p = tau_mz + tau_mr [m]."""
        return self.axial_magnet_length + self.radial_magnet_length

    @property
    def slot_pitch(self) -> float:
        """tau_s = 0.9 tau_p [m]."""
        return self.slot_pitch_ratio * self.pole_pitch

    @property
    def stroke(self) -> float:
        """S = slots tau_s - poles tau_p [m] (2.3 tau_p for 7 slots, 4 poles)."""
        return self.slots * self.slot_pitch - self.poles * self.pole_pitch

    @property
    def tooth_width(self) -> float:
        """Tooth width tau_s - slot width [m]; the end teeth are half as wide."""
        return self.slot_pitch - self.slot_width

    @property
    def magnet_outer_radius(self) -> float:
        return self.support_radius + self.magnet_thickness

    @property
    def stator_inner_radius(self) -> float:
        """Bore radius: magnet surface plus air gap [m]."""
        return self.magnet_outer_radius + self.air_gap

    @property
    def outer_radius(self) -> float:
        """Stator outer radius: bore + slot depth + yoke [m]."""
        return self.stator_inner_radius + self.slot_depth + self.yoke_thickness

    @property
    def end_tooth(self) -> float:
        """Axial width of each end tooth [m]: half a tooth unless ``end_tooth_width`` is set."""
        return self.tooth_width / 2 if self.end_tooth_width is None else self.end_tooth_width

    @property
    def stator_length(self) -> float:
        """l_s = slots tau_s [m] (Table 1: 233.1 mm) with half end teeth; wider end teeth add to it."""
        if self.end_tooth_width is None:
            return self.slots * self.slot_pitch
        return self.slots * self.slot_pitch - self.tooth_width + 2 * self.end_tooth_width

    @property
    def mover_length(self) -> float:
        """l_m = poles tau_p [m] (Table 1: 148 mm), plus a closing ring if any."""
        return self.poles * self.pole_pitch + (self.radial_magnet_length if self.closing_ring else 0.0)

    def slot_centres(self) -> list[float]:
        """z of each slot centre [m], stator centred at 0; shape (slots,)."""
        c = (self.slots - 1) / 2
        return [(k - c) * self.slot_pitch for k in range(self.slots)]

    def coil_polarity(self) -> list[int]:
        """Series connection of the single-phase winding: adjacent coils sit 0.9 pole pitch
        apart (162 electrical degrees), so they are connected in opposite sense: +1, -1, ..."""
        return [1 if k % 2 == 0 else -1 for k in range(self.slots)]

    def magnet_rings(self) -> list[MagnetRing]:
        """The mover's rings in mover coordinates, R+ A- R- A+ ... (quasi-Halbach)."""
        pattern = [(1.0, 0.0), (0.0, -1.0), (-1.0, 0.0), (0.0, 1.0)]
        lengths = [self.radial_magnet_length, self.axial_magnet_length]
        count = 2 * self.poles + (1 if self.closing_ring else 0)
        rings, z = [], -self.mover_length / 2
        for k in range(count):
            length = lengths[k % 2]
            rings.append(MagnetRing(z, z + length, self.support_radius, self.magnet_outer_radius,
                                    pattern[k % 4]))
            z += length
        return rings

    def replace(self, **changes: Any) -> GeneratorGeometry:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def initial_geometry() -> GeneratorGeometry:
    """The paper's initial design (Table 1; Table 5 'Initial')."""
    return GeneratorGeometry()


MAGNET_FIELDS = ("magnet_thickness", "axial_magnet_length", "radial_magnet_length")
"""The design variables of the paper's study (Table 2); everything else is the stator and housing."""

TIPPED_STATOR = {"slot_opening": 0.004, "tip_height": 0.003}
"""Tooth tips of the shipped tipped tables [m] (assumed: the paper draws none): 3 mm tips leaving
4 mm openings, the thinnest tested that do not saturate 1010 steel (docs/generator.md)."""


def prototype_geometry(stator: GeneratorGeometry | None = None) -> GeneratorGeometry:
    """The paper's optimised design (Table 5), which the prototype of section 3.5 was built to:
    h_m = 9.0 mm, tau_mr = 22.2 mm, tau_mz = 13.0 mm. Used to calibrate the winding.

    ``stator`` given: the prototype's magnets in that design's stator, i.e. every field but
    `MAGNET_FIELDS` (tooth tips, openings, end teeth, yoke, slot size) copied from it. The paper
    gives the prototype's magnets, not its stator details, so a design's assumed stator is taken
    to be the prototype's too. None: the open-slot stator of Table 1.
    """
    magnets = {"magnet_thickness": 0.009, "radial_magnet_length": 0.0222, "axial_magnet_length": 0.013}
    if stator is None:
        return GeneratorGeometry(**magnets)
    return stator.replace(**magnets)


def initial_tipped_geometry() -> GeneratorGeometry:
    """The initial design (Table 1) with `TIPPED_STATOR`'s tooth tips (3 mm, 4 mm openings)."""
    return initial_geometry().replace(**TIPPED_STATOR)


_FIELDS = {f.name for f in dataclasses.fields(GeneratorGeometry)}


def geometry_from_dict(table: dict[str, Any], where: str = "[generator]") -> GeneratorGeometry:
    unknown = sorted(set(table) - _FIELDS)
    if unknown:
        raise ParameterError(f"{where}: unknown key(s) {', '.join(unknown)}; accepted: "
                             f"{', '.join(sorted(_FIELDS))}")
    kwargs = dict(table)
    for name in ("poles", "slots"):
        if name in kwargs and isinstance(kwargs[name], float) and kwargs[name].is_integer():
            kwargs[name] = int(kwargs[name])
    return GeneratorGeometry(**kwargs)


def load_geometry(path: str | Path) -> GeneratorGeometry:
    """Read a design TOML: a ``[generator]`` table of GeneratorGeometry fields [m]."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ParameterError(f"--design {path}: no such file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"--design {path}: not valid TOML ({exc})") from None
    table = data.get("generator")
    if not isinstance(table, dict):
        raise ParameterError(f"--design {path}: needs a [generator] table")
    return geometry_from_dict(table, f"{path} [generator]")


def geometry_toml(geometry: GeneratorGeometry, comment: str = "") -> str:
    """A design TOML that `load_geometry` reads back exactly (floats written with repr)."""
    lines = [f"# {line}" for line in comment.splitlines()] + ["[generator]"]
    for key, value in geometry.to_dict().items():
        if value is None:
            continue  # TOML has no null: an absent key means the default (open slots)
        if isinstance(value, bool):
            lines.append(f"{key} = {'true' if value else 'false'}")
        else:
            lines.append(f"{key} = {value!r}")
    return "\n".join(lines) + "\n"
