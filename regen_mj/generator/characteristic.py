"""A design's characteristic over the stroke: flux linkage, ke(x), cogging F_c(x), no-load power,
and the winding calibration against the prototype's bench EMF.

Definitions (docs/generator.md gives the reasons):

- Series winding: Psi(x) = N sum_k s_k phi_k(x), s_k = +1, -1, ... (adjacent coils 162 electrical
  degrees apart), phi_k the flux per turn of coil k, N turns per coil; ke(x) = dPsi/dx [V s/m].
- No-load power at mover speed v = 0.4 m/s (paper section 3.2): the mover crosses the +-40 mm
  design stroke at constant speed, EMF e(x) = ke(x) v, and P = e_rms^2 / R0 with R0 = 11.5 ohm.
  This is the bench's own definition (11.3 V -> 11.1 W, section 3.5), applied at constant speed.
- Peak cogging: max |F_z(x)| with no current, over the same +-40 mm stroke (the force the
  suspension feels, end effects of the short mover included).
- Calibration: the turns N and the mover's rest offset x_r identified together from the bench
  EMF RMS at 5 Hz, 5 and 10 mm (sinusoidal stroke x = x_r + A sin(2 pi f t)), on the prototype
  (the paper's optimised magnets, Table 5, in the design's own stator and iron; `calibration_geometry`)
  or on the design itself. Two points, two unknowns: where an exact fit exists there are usually
  two (either side of a ke peak); the one nearest the stator centre is taken and the others are
  reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import ParameterError
from ..params import BenchRecord, ElemrdParams
from .fem import MeshSettings, PositionResult, solve_position
from .geometry import DESIGN_STROKE, GeneratorGeometry, prototype_geometry
from .materials import Materials

NOLOAD_SPEED = 0.4
"""Mover speed of the paper's FEM samples [m/s] (section 3.2)."""


def stroke_positions(count: int, stroke: float = DESIGN_STROKE) -> np.ndarray:
    """`count` evenly spaced mover positions across +-stroke/2 [m], shape (count,)."""
    if not (isinstance(count, int) and count >= 5):
        raise ParameterError(f"positions = {count!r}: accepted range is an integer >= 5")
    return np.linspace(-stroke / 2, stroke / 2, count)


@dataclass(frozen=True)
class Characteristic:
    """FEM results of one design at a row of positions; per-turn quantities (N = 1)."""

    positions: np.ndarray  # mover positions [m], shape (n,)
    coil_flux: np.ndarray  # flux per turn of each coil [Wb], shape (n, slots)
    force: np.ndarray  # cogging (no-load axial) force on the mover [N], shape (n,)
    coenergy: np.ndarray  # [J], shape (n,)
    energy: np.ndarray  # [J], shape (n,)
    iron_b_max: np.ndarray  # [T], shape (n,)
    polarity: np.ndarray  # series connection signs, shape (slots,)

    @property
    def linkage_per_turn(self) -> np.ndarray:
        """Series-winding flux linkage per turn sum_k s_k phi_k [Wb], shape (n,)."""
        return self.coil_flux @ self.polarity

    def ke_per_turn(self, x) -> np.ndarray:
        """dPsi/dx per turn [V s/m] at x [m] (cubic spline through the samples)."""
        return CubicSpline(self.positions, self.linkage_per_turn).derivative()(x)

    def cogging(self, x) -> np.ndarray:
        """Cogging force [N] at x [m] (cubic spline through the samples)."""
        return CubicSpline(self.positions, self.force)(x)

    def dense(self, count: int = 801) -> np.ndarray:
        return np.linspace(self.positions[0], self.positions[-1], count)

    def to_arrays(self) -> dict[str, np.ndarray]:
        return {f: getattr(self, f) for f in self.__dataclass_fields__}

    @staticmethod
    def from_arrays(data) -> Characteristic:
        return Characteristic(**{f: np.asarray(data[f]) for f in Characteristic.__dataclass_fields__})


def characterise(geometry: GeneratorGeometry, positions, *, materials: Materials | None = None,
                 mesh: MeshSettings | None = None, progress=None) -> Characteristic:
    """Solve the FEM at each position [m] (one mesh each) and collect the results.

    ``progress(1)`` is called after each position (e.g. `regen_mj.progress.Progress.update`).
    """
    results: list[PositionResult] = []
    for x in positions:
        results.append(solve_position(geometry, float(x), materials=materials, mesh=mesh))
        if progress is not None:
            progress(1)
    return Characteristic(
        positions=np.asarray(positions, dtype=float),
        coil_flux=np.array([r.coil_flux for r in results]),
        force=np.array([r.force for r in results]),
        coenergy=np.array([r.coenergy for r in results]),
        energy=np.array([r.energy for r in results]),
        iron_b_max=np.array([r.iron_b_max for r in results]),
        polarity=np.array(geometry.coil_polarity(), dtype=float),
    )


def merge(a: Characteristic, b: Characteristic) -> Characteristic:
    """The positions of ``a`` and ``b`` (same design) together, sorted; ``a`` wins on a tie."""
    arrays_a, arrays_b = a.to_arrays(), b.to_arrays()
    keep = ~np.isin(b.positions, a.positions)
    order = np.argsort(np.concatenate([a.positions, b.positions[keep]]), kind="stable")
    return Characteristic(**{f: (v if f == "polarity" else
                                 np.concatenate([v, arrays_b[f][keep]])[order])
                             for f, v in arrays_a.items()})


def emf_rms_per_turn(char: Characteristic, amplitude: float, frequency: float,
                     samples: int = 2048, offset: float = 0.0) -> float:
    """RMS EMF per turn [V] for a sinusoidal stroke x = offset + A sin(2 pi f t) [m]."""
    lo, hi = offset - amplitude, offset + amplitude
    if lo < char.positions[0] - 1e-12 or hi > char.positions[-1] + 1e-12:
        raise ParameterError(
            f"bench stroke {1e3 * lo:.4g} to {1e3 * hi:.4g} mm: beyond the characterised positions "
            f"{1e3 * char.positions[0]:.4g} to {1e3 * char.positions[-1]:.4g} mm")
    theta = 2 * math.pi * np.arange(samples) / samples
    omega = 2 * math.pi * frequency
    emf = char.ke_per_turn(offset + amplitude * np.sin(theta)) * amplitude * omega * np.cos(theta)
    return float(np.sqrt(np.mean(emf ** 2)))


@dataclass(frozen=True)
class Calibration:
    """Turns per coil and the mover's rest offset, identified from the bench EMF."""

    turns: float  # N per coil [-]
    rest_offset: float  # x_r: the mover's centre at rest, relative to the stator centre [m] (FEM z)
    model_emf_per_turn: tuple[float, ...]  # [V], at rest_offset
    bench_emf: tuple[float, ...]  # [V]
    amplitudes: tuple[float, ...]  # [m]
    frequency: float  # [Hz]
    alternatives: tuple[tuple[float, float, float], ...] = ()  # other fits: (turns, rest [m], RMS residual [%])
    centred: tuple[float, tuple[float, ...]] | None = None  # (N, residuals [%]) with x_r fixed at 0

    @property
    def model_emf(self) -> tuple[float, ...]:
        return tuple(self.turns * g for g in self.model_emf_per_turn)

    @property
    def residual_percent(self) -> tuple[float, ...]:
        return tuple(100 * (m - b) / b for m, b in zip(self.model_emf, self.bench_emf))

    def to_dict(self) -> dict:
        out = {"turns": self.turns, "rest_offset": self.rest_offset,
               "residual_percent": list(self.residual_percent), "amplitudes": list(self.amplitudes),
               "frequency": self.frequency, "bench_emf_rms": list(self.bench_emf),
               "model_emf_rms": list(self.model_emf),
               "alternatives": [{"turns": n, "rest_offset": x, "residual_rms_percent": r}
                                for n, x, r in self.alternatives]}
        if self.centred is not None:
            out["centred_fit"] = {"turns": self.centred[0], "rest_offset": 0.0,
                                  "residual_percent": list(self.centred[1])}
        return out


def _fit_turns(g: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(N, J): N minimising J = sum ((N g_i - y_i) / y_i)^2, the relative misfits."""
    u = g / y
    turns = float(u.sum() / (u @ u))
    return turns, float(np.sum((turns * u - 1.0) ** 2))


EXACT_FIT = 1e-3
"""RMS relative residual below which a fit counts as exact (0.1 %, well below the remeshing noise
of the EMF); among exact fits the rest offset nearest the stator centre is chosen."""


def calibrate(char: Characteristic, bench: BenchRecord | None = None, *,
              rest_offset: float | None = None, step: float = 2.5e-4) -> Calibration:
    """Identify N and the rest offset x_r [m] so that N * EMF-per-turn(x_r) matches the bench EMF
    RMS at both amplitudes (relative least squares).

    ``rest_offset`` given: only N is fitted, at that offset (0.0 is the old centred fit). Else the
    offset is scanned every ``step`` [m] over every offset the characterised positions allow, each
    local minimum of the misfit refined (bounded Brent); the best fit wins, and among fits within
    `EXACT_FIT` the one nearest the centre. The other minima within 1 % are `alternatives`.
    """
    from scipy.optimize import minimize_scalar

    bench = bench or BenchRecord()
    y = np.asarray(bench.emf_rms, dtype=float)
    amplitudes = tuple(float(a) for a in bench.emf_amplitude)

    def per_turn(x0: float) -> np.ndarray:
        return np.array([emf_rms_per_turn(char, a, bench.emf_frequency, offset=x0) for a in amplitudes])

    def misfit(x0: float) -> float:
        return _fit_turns(per_turn(x0), y)[1]

    def result(x0: float, alternatives=(), centred=None) -> Calibration:
        g = per_turn(x0)
        return Calibration(turns=_fit_turns(g, y)[0], rest_offset=float(x0),
                           model_emf_per_turn=tuple(g.tolist()), bench_emf=tuple(y.tolist()),
                           amplitudes=amplitudes, frequency=bench.emf_frequency,
                           alternatives=tuple(alternatives), centred=centred)

    if rest_offset is not None:
        return result(float(rest_offset))
    reach = max(amplitudes)
    lo, hi = float(char.positions[0]) + reach, float(char.positions[-1]) - reach
    if not lo < hi:
        raise ParameterError(
            f"calibration: the characterised positions {1e3 * char.positions[0]:.4g} to "
            f"{1e3 * char.positions[-1]:.4g} mm leave no room for a {1e3 * reach:.4g} mm bench stroke")
    grid = np.linspace(lo, hi, max(3, int(round((hi - lo) / step)) + 1))
    values = np.array([misfit(x0) for x0 in grid])
    minima = []
    for i in range(len(grid)):
        left = values[i - 1] if i > 0 else np.inf
        right = values[i + 1] if i < len(grid) - 1 else np.inf
        if values[i] <= left and values[i] <= right:
            a, b = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
            found = minimize_scalar(misfit, bounds=(a, b), method="bounded",
                                    options={"xatol": 1e-7}) if b > a else None
            x0, j = (float(found.x), float(found.fun)) if found is not None else (float(grid[i]), values[i])
            minima.append((x0, j))
    rms = {x0: math.sqrt(j / len(y)) for x0, j in minima}
    best = min(rms.values())
    exact = [x0 for x0 in rms if rms[x0] <= max(best, EXACT_FIT)]
    chosen = min(exact, key=abs) if best <= EXACT_FIT else min(rms, key=rms.get)
    alternatives = []
    for x0 in sorted(rms):
        if x0 != chosen and rms[x0] < 0.01 and all(abs(x0 - a[1]) > 2 * step for a in alternatives):
            alternatives.append((_fit_turns(per_turn(x0), y)[0], x0, 100 * rms[x0]))
    centred = None
    if lo <= 0.0 <= hi:
        c = result(0.0)
        centred = (c.turns, c.residual_percent)
    return result(chosen, alternatives, centred)


CALIBRATION_TARGETS = ("prototype", "design")
"""What the winding is calibrated on: ``"prototype"``, the benched machine (the paper's optimised
magnets in the design's stator, `geometry.prototype_geometry(stator=design)`), or ``"design"``
(the design itself, for a design file that describes the benched machine)."""


def calibration_geometry(design: GeneratorGeometry, on: str = "prototype") -> GeneratorGeometry:
    """The geometry whose FEM ke(x) is matched to the bench EMF when calibrating ``design``."""
    if on not in CALIBRATION_TARGETS:
        raise ParameterError(f"calibrate on {on!r}: accepted are {', '.join(CALIBRATION_TARGETS)}")
    if on == "design":
        return design
    try:
        return prototype_geometry(stator=design)
    except ParameterError as exc:
        raise ParameterError(f"calibrate on prototype: the prototype's magnets (Table 5) do not fit "
                             f"this design's stator ({exc}); calibrate on the design or give the "
                             "turns") from None


def identify_winding(design: GeneratorGeometry, positions, *, on: str = "prototype",
                     materials: Materials | None = None, mesh: MeshSettings | None = None,
                     design_char: Characteristic | None = None, bench: BenchRecord | None = None,
                     rest_offset: float | None = None, progress=None
                     ) -> tuple[Calibration, Characteristic, GeneratorGeometry]:
    """Turns and rest offset of ``design``'s winding from the bench EMF (`calibrate`), with the
    FEM of `calibration_geometry(design, on)` at ``positions`` [m] and the same iron and mesh.

    ``design_char``: the design's own characteristic at ``positions``, reused when the calibration
    geometry is the design. Returns (calibration, the calibration geometry's characteristic, that
    geometry).
    """
    target = calibration_geometry(design, on)
    if target == design and design_char is not None:
        char = design_char
    else:
        char = characterise(target, positions, materials=materials, mesh=mesh, progress=progress)
    return calibrate(char, bench, rest_offset=rest_offset), char, target


def metrics(char: Characteristic, turns: float, *, speed: float = NOLOAD_SPEED,
            resistance: float | None = None) -> dict[str, float]:
    """ke_peak, ke_rms [V s/m], power_noload [W], cogging_peak [N] and friends."""
    resistance = ElemrdParams().coil_resistance if resistance is None else resistance
    x = char.dense()
    ke = turns * char.ke_per_turn(x)
    ke_rms = float(np.sqrt(np.mean(ke ** 2)))
    centre = float(turns * char.ke_per_turn(0.0))
    return {
        "ke_peak": float(np.max(np.abs(ke))),
        "ke_rms": ke_rms,
        "ke_centre": abs(centre),
        "cogging_peak": float(np.max(np.abs(char.cogging(x)))),
        "power_noload": (speed * ke_rms) ** 2 / resistance,
        "emf_rms": speed * ke_rms,
        "iron_b_max": float(np.max(char.iron_b_max)),
        "turns": float(turns),
        "speed": speed,
        "resistance": resistance,
    }
