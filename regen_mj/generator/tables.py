"""Generator files: a design's FEM ke(x) and cogging F_c(x) as tables the ELEMRD law reads.

``regen-mj generator fem --out FILE`` writes one (TOML); ``regen-mj run --generator FILE`` reads
it (or the ``fem --json`` output) into `regen_mj.params.GeneratorTable`. Importing this module
loads neither gmsh nor scikit-fem.

Coordinates. The file keeps the FEM's: ``positions`` is the mover position relative to the stator
[m] (z along the damper axis, up), ``cogging`` the axial force on the mover [N]. We take the
stator to ride with the body and the mover (magnets, on the piston rod) with the wheel, the axis
pointing up. At static equilibrium the mover sits at x_r (FEM coordinates), the rest offset:

- ``"calibrated"`` (what `fem --out` writes): the offset identified together with the turns from
  the two bench EMF points (`characteristic.calibrate`; ``[suspension] rest_offset``). The bench
  fixes it: at 5 and 10 mm the EMF ratio 20.7/11.3 only holds with the stroke on the ke peak;
- ``"detent"``: the stable cogging detent nearest the centre (F_z = 0, falling). Kept as an
  explicit option for comparison only: ke is near zero there, and the bench rules it out (fitting
  the bench with the mover at a detent needs about 764 turns and still misses by 48 %);
- ``"centre"``: x_r = 0 (the FEM's nominal centre), also the fallback of a file that names none;
- a number: x_r itself [m].

Then, with x = zs - zt,

    x_fem = x_r - x,     F(x) = F_z(x_r - x) - F_z(x_r),     ke(x) = -ke_fem(x_r - x)

``F`` is the force on the wheel, which is the ELEMRD law's sign (wheel +F, body -F). ``F_z(x_r)``
is taken up by the spring's preload (the ride height is set with the generator fitted), so x = 0
stays the static equilibrium. Its stability is the spring's business: with the open-slot FEM
cogging, dF/dx at the calibrated rest can exceed the suspension spring (docs/generator.md). The
sign of ke does not matter to the forces (ke^2) and only sets the sign of the EMF.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..files import read_toml
from ..generator_table import GeneratorTable
from .geometry import geometry_toml

FILE_KIND = "regen-mj generator"
FILE_VERSION = 1
DENSE_SAMPLES = 161
"""Table rows the writer resamples the FEM's cubic splines to (0.5 mm over +-40 mm): linear
interpolation of a 33.3 mm-period cogging then errs by (2 pi 0.5 / 33.3)^2 / 8 = 1.1e-3 of its
amplitude, well below the FEM's remeshing noise."""


REST_POSITIONS = ("calibrated", "detent", "centre")
SUSPENSION_SPAN = 0.060
"""Half-span [m] of suspension deflection the tables `fem --out` writes cover about the rest
offset: the +-40 mm stroke to the bump stop plus 20 mm beyond it."""


def extended_positions(positions: np.ndarray, span: float = SUSPENSION_SPAN) -> np.ndarray:
    """``positions`` (evenly spaced, (n,)) continued at the same spacing out to at least +-span [m]."""
    spacing = float(positions[1] - positions[0])
    extra = max(0, math.ceil((span - float(positions[-1])) / spacing - 1e-9))
    steps = spacing * np.arange(1, extra + 1)
    return np.concatenate([positions[0] - steps[::-1], positions, positions[-1] + steps])


def restrict(char, half: float):
    """The `Characteristic` ``char`` at its positions with |x| <= half [m] (the design stroke)."""
    keep = np.abs(char.positions) <= half + 1e-12
    return type(char)(**{f: (v if f == "polarity" else v[keep]) for f, v in char.to_arrays().items()})


def detent_position(positions: np.ndarray, cogging: np.ndarray) -> float:
    """The stable detent of the mover nearest the centre [m] (FEM coordinates).

    A zero of the cogging force F_z(x_fem) where it falls (dF_z/dx < 0: a displacement is pushed
    back), found by linear interpolation between table rows. ParameterError if there is none.
    """
    if not np.any(cogging):
        return 0.0  # no cogging: every position is neutral, rest at the centre
    falls = np.flatnonzero((cogging[:-1] > 0) & (cogging[1:] <= 0))
    if falls.size == 0:
        raise ParameterError("generator tables: the cogging force has no stable detent (no zero "
                             'where it falls) to rest the mover at; set rest = "centre" in the file')
    x0, x1, f0, f1 = positions[falls], positions[falls + 1], cogging[falls], cogging[falls + 1]
    roots = x0 + (x1 - x0) * f0 / (f0 - f1)
    return float(roots[np.argmin(np.abs(roots))])


def rest_position(positions: np.ndarray, cogging: np.ndarray, rest: str | float,
                  rest_offset: float | None = None) -> float:
    """The rest offset x_r [m] (FEM coordinates) that ``rest`` names (module docstring);
    ``rest_offset`` is the calibrated one (needed for ``"calibrated"``)."""
    if isinstance(rest, bool) or not isinstance(rest, (str, int, float)):
        raise ParameterError(f"rest = {rest!r}: accepted are {', '.join(REST_POSITIONS)} or a number [m]")
    if isinstance(rest, str):
        if rest not in REST_POSITIONS:
            raise ParameterError(f"rest = {rest!r}: accepted are {', '.join(REST_POSITIONS)} or a number [m]")
        if rest == "detent":
            return detent_position(positions, cogging)
        if rest == "centre":
            return 0.0
        if rest_offset is None:
            raise ParameterError('rest = "calibrated" needs rest_offset [m] (written by '
                                 "`regen-mj generator fem --out` under [suspension])")
        rest = rest_offset
    x_rest = float(rest)
    if not (math.isfinite(x_rest) and positions[0] < x_rest < positions[-1]):
        raise ParameterError(f"rest offset {x_rest!r} m: accepted range is inside the tabulated "
                             f"positions {positions[0]:g} to {positions[-1]:g} m")
    return x_rest


def fem_to_table(positions: Any, ke: Any, cogging: Any, source: str = "", *,
                 rest: str | float = "centre", rest_offset: float | None = None
                 ) -> tuple[GeneratorTable, float, float]:
    """(`GeneratorTable` in suspension coordinates, rest position x_r [m], preload F_z(x_r) [N]).

    ``positions`` [m], ``ke`` [V s/m], ``cogging`` [N]: FEM coordinates (module docstring), (n,).
    ``rest`` says where the mover sits at static equilibrium (`rest_position`): ``"calibrated"``
    (x_r = ``rest_offset``), ``"detent"``, ``"centre"`` or a number x_r [m]. Then
    x_fem = x_r - x, F(x) = F_z(x_r - x) - F_z(x_r) and ke(x) = -ke_fem(x_r - x).
    """
    x = np.asarray(positions, dtype=float)
    k = np.asarray(ke, dtype=float)
    f = np.asarray(cogging, dtype=float)
    if x.ndim != 1 or k.shape != x.shape or f.shape != x.shape or x.size < 2:
        raise ParameterError(
            f"generator tables: positions, ke and cogging need equal 1-D lengths >= 2, got shapes "
            f"{x.shape}, {k.shape} and {f.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(k)) and np.all(np.isfinite(f))):
        raise ParameterError("generator tables: accepted are finite numbers (found NaN or inf)")
    if not np.all(np.diff(x) > 0):
        raise ParameterError("generator tables: positions must be strictly increasing")
    if not x[0] < 0 < x[-1]:
        raise ParameterError(
            f"generator tables: positions span {x[0]:g} to {x[-1]:g} m; accepted is a span with the "
            "mover's centre position 0 strictly inside")
    x_rest = rest_position(x, f, rest, rest_offset)
    preload = float(np.interp(x_rest, x, f))
    table = GeneratorTable(
        positions=tuple((x_rest - x[::-1]).tolist()),
        back_emf=tuple((-k[::-1]).tolist()),
        cogging=tuple((f[::-1] - preload).tolist()),
        source=source,
    )
    return table, x_rest, preload


def _number_list(values: Any, name: str, where: str) -> list[float]:
    if not (isinstance(values, list) and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                             for v in values)):
        raise ParameterError(f"{where}: {name} must be a list of numbers")
    return [float(v) for v in values]


def load_generator(path: str | Path, *, rest: str | float | None = None) -> GeneratorTable:
    """The `GeneratorTable` of a generator file (TOML from ``fem --out``, or ``fem --json`` output).

    ``rest``: where the mover sits at static equilibrium (`fem_to_table`); None: what the file
    says (``rest`` and ``rest_offset`` under ``[suspension]`` in TOML; in JSON a top-level
    ``rest``, else ``calibration.rest_offset``), else "centre". ``path`` may name a shipped
    generator file (`regen_mj.presets`: "initial", "optimised").

    Raises ParameterError, one line naming the file and what is wrong, for a missing, unreadable or
    malformed file.
    """
    from ..presets import resolve

    path = resolve("generator", path)
    where = f"generator file {str(path)!r}"
    rest_offset = None
    if path.suffix.lower() == ".json":
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise ParameterError(f"{where} does not exist") from None
        except IsADirectoryError:
            raise ParameterError(f"{where} is a folder") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ParameterError(f"{where} is not valid JSON: {exc}") from None
        if not isinstance(data, dict):
            raise ParameterError(f"{where}: expected a JSON object (the output of `generator fem --json`)")
        tables = data
        calibration = data.get("calibration")
        if isinstance(calibration, dict) and "rest_offset" in calibration:
            rest_offset = calibration["rest_offset"]
        elif "rest_offset" in data:
            rest_offset = data["rest_offset"]
        file_rest = data.get("rest", "calibrated" if rest_offset is not None else "centre")
    else:
        data = read_toml(path, "generator file")
        if data.get("kind") != FILE_KIND:
            raise ParameterError(
                f"{where}: kind = {data.get('kind')!r}; accepted is {FILE_KIND!r} (write one with "
                "`regen-mj generator fem --out FILE`)")
        if data.get("version") != FILE_VERSION:
            raise ParameterError(f"{where}: version = {data.get('version')!r}; accepted is {FILE_VERSION}")
        tables = data.get("tables")
        suspension = data.get("suspension", {})
        if not isinstance(suspension, dict):
            raise ParameterError(f"{where}: [suspension] must be a table")
        rest_offset = suspension.get("rest_offset")
        file_rest = suspension.get("rest", "calibrated" if rest_offset is not None else "centre")
        if not isinstance(tables, dict):
            raise ParameterError(f"{where}: missing the [tables] table")
    if rest_offset is not None and (isinstance(rest_offset, bool)
                                    or not isinstance(rest_offset, (int, float))):
        raise ParameterError(f"{where}: rest_offset = {rest_offset!r}; accepted is a number [m]")
    rest = file_rest if rest is None else rest
    missing = [key for key in ("positions", "ke", "cogging") if key not in tables]
    if missing:
        raise ParameterError(f"{where}: missing key(s) {missing}; needs positions, ke, cogging")
    lists = [_number_list(tables[key], key, where) for key in ("positions", "ke", "cogging")]
    try:
        table, _, _ = fem_to_table(*lists, source=str(path), rest=rest, rest_offset=rest_offset)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None
    return table


def generator_file_text(geometry, char, turns: float, *, calibration=None, calibrated_on: str = "",
                        rest_offset: float = 0.0,
                        inductance: dict | None = None, mesh: str = "", header: str = "",
                        metrics: dict[str, float] | None = None, samples: int = DENSE_SAMPLES) -> str:
    """TOML text of a generator file for ``char`` (a `Characteristic`) at ``turns`` per coil.

    The tables are the FEM's cubic splines (ke = N dPsi/dx, F_z) resampled to ``samples`` evenly
    spaced positions over the characterised positions. ``rest_offset`` [m] (FEM coordinates) is
    written under ``[suspension]``, with ``rest = "calibrated"`` when ``calibration`` is given (its
    offset), else ``rest`` = the number itself; ``calibrated_on`` says on which geometry (under
    ``[winding]``). ``inductance``: `fem.winding_inductance`'s result, written under
    ``[winding]``. ``header``: comment lines put first (what the file is, how to regenerate it).
    """
    x = np.linspace(char.positions[0], char.positions[-1], samples)
    ke = turns * char.ke_per_turn(x)
    cogging = char.cogging(x)
    if calibration is not None:
        rest_offset = calibration.rest_offset

    def floats(values) -> str:
        return "[" + ", ".join(repr(float(v)) for v in values) + "]"

    lines = [f"# {line}".rstrip() for line in header.splitlines()]
    lines += [
        "# Generator file: ke(x) and cogging F_c(x) of one design from the axisymmetric FEM.",
        "# Written by `regen-mj generator fem --out`; read by `regen-mj run --generator FILE`.",
        "# FEM coordinates: positions = mover relative to stator [m], cogging = axial force on the",
        "# mover [N]; regen_mj/generator/tables.py maps them onto the suspension (x = x_r - x_fem).",
        f'kind = "{FILE_KIND}"',
        f"version = {FILE_VERSION}",
        "",
    ]
    lines += geometry_toml(geometry).splitlines()  # `fem --design FILE` reads it back exactly
    lines += ["", "[winding]", f"turns = {float(turns)!r}  # turns per coil, series winding",
              f'calibrated = {"true" if calibration is not None else "false"}']
    if calibration is not None:
        c = calibration.to_dict()
        lines += [f"bench_emf_rms = {floats(c['bench_emf_rms'])}  # [V] at {c['frequency']} Hz",
                  f"model_emf_rms = {floats(c['model_emf_rms'])}  # [V]",
                  f"residual_percent = {floats(c['residual_percent'])}",
                  f"amplitudes = {floats(c['amplitudes'])}  # [m], about rest_offset"]
        if calibrated_on:
            lines.append(f"calibrated_on = {json.dumps(calibrated_on)}  # the geometry fitted to the bench")
    if inductance is not None:
        lines += [f"inductance = {float(inductance['inductance'])!r}  # L_g [H], flux linkage per "
                  f"unit current, magnets off, mover at {1e3 * inductance['position']:.4g} mm",
                  f"inductance_energy = {float(inductance['inductance_energy'])!r}  # 2 W / I^2 [H]"]
    lines += ["", "[fem]", f'mesh = "{mesh}"', f"positions = {floats(char.positions)}  # solved [m]",
              f"cogging = {floats(char.force)}  # at the solved positions [N]"]
    if metrics:
        lines += ["", "[metrics]"]
        for key, value in metrics.items():
            if isinstance(value, (int, float)) and math.isfinite(value):
                lines.append(f"{key} = {float(value)!r}")
    rest = '"calibrated"' if calibration is not None else repr(float(rest_offset))  # given, not identified
    lines += ["", "[suspension]",
              f'rest = {rest}  # mover at static equilibrium: {", ".join(REST_POSITIONS)} or a number [m]',
              f"rest_offset = {float(rest_offset)!r}  # x_r, mover centre at rest, FEM coordinates [m]"]
    lines += ["", "[tables]", f"positions = {floats(x)}  # [m]", f"ke = {floats(ke)}  # [V s/m]",
              f"cogging = {floats(cogging)}  # [N]", ""]
    return "\n".join(lines)
